"""Faults to inject into a closed loop (scenarios.md, "Limits, patients and populations"), as
data and pure functions of time: what the sensor reads, what the motors give, what the ankle
adds, whether the controller meets its deadline.

A :class:`Fault` is one kind at one time; ``systems.faults.FaultInjector`` applies it in a
diagram, ``simulation.faults`` runs the matrix of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rspm_drake.errors import ParameterError

# kind -> what it does (the defaults of scenarios.md)
FAULT_KINDS = {
    "sensor_nan": "the measured state reads NaN from the fault on",
    "sensor_stuck": "the measured state freezes at its value for duration_s (>= 50 ms)",
    "encoder_jump": "the measured angle of `axis` jumps by magnitude (deg) and stays offset",
    "motor_loss": "motor `motor` gives no torque from the fault on",
    "torque_spike": "motor `motor` gives magnitude (N·m) more than told for duration_s",
    "spasm": "the ankle's resistance rises by magnitude (N·m) over rise_s (a plantarflexor "
    "spasm: the added moment pushes toward plantarflexion, -phi)",
    "overrun": "the controller's tick at the fault misses its deadline (its torque held)",
}
# (magnitude, duration_s) defaults per kind
DEFAULTS = {
    "sensor_nan": (0.0, math.inf),
    "sensor_stuck": (0.0, 0.1),
    "encoder_jump": (5.0, math.inf),
    "motor_loss": (0.0, math.inf),
    "torque_spike": (4.0, 0.2),
    "spasm": (6.0, math.inf),
    "overrun": (0.0, 0.0),
}


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` (``FAULT_KINDS``) from ``time_s`` on.

    ``magnitude`` (deg for encoder_jump, N·m for torque_spike and spasm) and ``duration_s``
    default to scenarios.md's (``DEFAULTS``, NaN: the default); ``motor`` and ``axis`` pick
    the motor (0-2) or angle (0-2); ``rise_s`` is the spasm's rise time.
    """

    kind: str
    time_s: float
    magnitude: float = math.nan
    duration_s: float = math.nan
    motor: int = 0
    axis: int = 0
    rise_s: float = 0.05

    def __post_init__(self):
        if self.kind not in FAULT_KINDS:
            raise ParameterError(
                f"fault kind {self.kind!r} is not valid; expected one of {list(FAULT_KINDS)}"
            )
        if not (math.isfinite(self.time_s) and self.time_s >= 0.0):
            raise ParameterError(f"fault time_s = {self.time_s!r} is not valid; expected >= 0 s")
        for name in ("motor", "axis"):
            if getattr(self, name) not in (0, 1, 2):
                raise ParameterError(
                    f"fault {name} = {getattr(self, name)!r} is not valid; expected 0, 1 or 2"
                )
        magnitude, duration = DEFAULTS[self.kind]
        if math.isnan(self.magnitude):
            object.__setattr__(self, "magnitude", magnitude)
        if math.isnan(self.duration_s):
            object.__setattr__(self, "duration_s", duration)
        if not self.duration_s >= 0.0:
            raise ParameterError(f"fault duration_s = {self.duration_s!r}; expected >= 0 s")
        if self.kind == "sensor_stuck" and self.duration_s < 0.05:
            raise ParameterError(
                f"sensor_stuck duration_s = {self.duration_s!r} s; expected >= 0.05 s"
            )
        if not self.rise_s > 0.0:
            raise ParameterError(f"fault rise_s = {self.rise_s!r}; expected > 0 s")

    def active(self, t: float) -> bool:
        """Whether the fault acts at time ``t`` (on [time_s, time_s + duration_s))."""
        return self.time_s <= t < self.time_s + self.duration_s

    def __str__(self) -> str:
        return f"{self.kind} at {self.time_s:g} s"


def sensor_reading(fault: Fault | None, measured, held):
    """What the sensor reads while ``fault`` acts (None: none does): ``measured`` (6,), or
    the fault's version of it; ``held`` is the reading at the fault's onset (stuck).

    Parameters
    ----------
    fault : Fault or None
        The fault acting now (the caller decides whether it acts); kinds other than
        sensor_nan, sensor_stuck and encoder_jump leave the reading as it is.
    measured : (6,) array
        The measured state (x, xdot), rad and rad/s.
    held : (6,) array
        The reading at the fault's onset, returned while sensor_stuck acts.

    Returns
    -------
    (6,) array
        ``measured``; all NaN (sensor_nan); ``held`` (sensor_stuck); or ``measured`` with the
        angle ``fault.axis`` offset by ``fault.magnitude`` deg (encoder_jump).
    """
    if fault is None:
        return measured
    if fault.kind == "sensor_nan":
        return np.full(6, np.nan)
    if fault.kind == "sensor_stuck":
        return held
    if fault.kind == "encoder_jump":
        reading = np.array(measured, dtype=float)
        reading[fault.axis] += math.radians(fault.magnitude)
        return reading
    return measured


def motor_torque(fault: Fault | None, command):
    """What the motors give (3,) when told ``command`` while ``fault`` acts (None: none)."""
    if fault is None or fault.kind not in ("motor_loss", "torque_spike"):
        return command
    torque = np.array(command, dtype=float)
    if fault.kind == "motor_loss":
        torque[fault.motor] = 0.0
    else:
        torque[fault.motor] += fault.magnitude
    return torque


def added_moment(fault: Fault | None, t: float) -> np.ndarray:
    """The moment the fault adds on the MP (3,), N·m: a spasm's, -magnitude s(t) about x
    (the resistance F_x grows by magnitude s(t); s a smooth step over ``rise_s``)."""
    moment = np.zeros(3)
    if fault is not None and fault.kind == "spasm" and fault.active(t):
        tau = min((t - fault.time_s) / fault.rise_s, 1.0)
        moment[0] = -fault.magnitude * tau * tau * (3.0 - 2.0 * tau)
    return moment


def deadline_met(fault: Fault | None, tick_time_s: float, period_s: float) -> bool:
    """Whether the controller's tick at ``tick_time_s`` meets its deadline: not for the tick
    nearest the overrun's time.

    Parameters
    ----------
    fault : Fault or None
        The scenario's fault; only an overrun misses a deadline.
    tick_time_s : float
        The time of the controller's tick, s.
    period_s : float
        The control period, s: the tick less than half a period from the overrun's
        ``time_s`` misses its deadline.
    """
    if fault is None or fault.kind != "overrun":
        return True
    return abs(tick_time_s - fault.time_s) >= 0.5 * period_s
