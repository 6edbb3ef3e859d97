"""Laws the toolkit has never seen, for the plug-in tests (imported by reference
``law_plugins:NAME``; this folder is on sys.path under pytest).

- ``NUMPY_CTC``: computed torque written in plain numpy (no compiled tick): the diagram
  engines run it, the batch engine refuses it.
- ``SPLIT_STATE``: an adapted law whose internal state holds a field beyond the adapted one,
  a structure the analysis does not handle (its families are "not supported").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rspm_drake.control.common import gain_matrix, model_terms, tracking_errors
from rspm_drake.control.law import ControlLaw
from rspm_drake.control.state import StateLayout, scalar_field, task_field


@dataclass(frozen=True, eq=False)
class PdGains:
    """Kp (1/s²) and Kd (1/s)."""

    kp: float = 225.0
    kd: float = 225.0

    def __post_init__(self):
        object.__setattr__(self, "kp", gain_matrix(self.kp, "kp"))
        object.__setattr__(self, "kd", gain_matrix(self.kd, "kd"))


def pd_acceleration(gains, x, xdot, desired, state=None):
    e, edot = tracking_errors(np.asarray(x), np.asarray(xdot), desired)
    return desired.xddot + gains.kd @ edot + gains.kp @ e


def numpy_tick(model, gains, x, xdot, desired, state, period_s):
    terms = model_terms(model, x, xdot)
    a = pd_acceleration(gains, x, xdot, desired)
    return terms.H @ a + terms.C_xdot + terms.G, np.asarray(state, dtype=float)


NUMPY_CTC = ControlLaw(
    kind="numpy_ctc",
    title="CTC in numpy",
    gains_type=PdGains,
    acceleration=pd_acceleration,
    tick=numpy_tick,
)


class SplitState(NamedTuple):
    integral: np.ndarray
    counter: float


SPLIT_LAYOUT = StateLayout(SplitState, (task_field("integral"), scalar_field("counter")))


def split_tick(model, gains, x, xdot, desired, state, period_s):
    terms = model_terms(model, x, xdot)
    a = pd_acceleration(gains, x, xdot, desired)
    e, _ = tracking_errors(np.asarray(x), np.asarray(xdot), desired)
    new = np.concatenate([state[:3] + period_s * e, [state[3] + 1.0]])
    return terms.H @ a + terms.C_xdot + terms.G, new


SPLIT_STATE = ControlLaw(
    kind="split_state",
    title="PD with a counter",
    gains_type=PdGains,
    acceleration=pd_acceleration,
    layout=SPLIT_LAYOUT,
    tick=split_tick,
    adaptation=lambda gains, x, xdot, desired, state: desired.x - np.asarray(x),
    adapted_field="integral",
)
