"""What one closed-loop run returns: its samples, Table IV metrics and stability verdict."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rspm_drake.simulation.metrics import StabilityVerdict, TrackingMetrics
from rspm_drake.simulation.scenario import Scenario


@dataclass
class RunResult:
    """One run: samples at the control period, metrics and verdict.

    ``t`` (N,), ``x``/``xdot``/``x_d``/``xdot_d`` (N, 3) rad and rad/s, ``tau`` (N, 3) N·m:
    the motor torque held over [t_k, t_k + T). ``signals`` holds the other logs by name
    (``measured``, ``joint_disturbance``, ``internal_state`` etc., each (N, n)); held outputs
    of the digital systems (the internal state, the compensation, xi_e) at t_k are those of
    their tick at t_k (``controllers.declare_sampling``: SAMPLE_LEAD_S before t_k), i.e. the
    values *after* that tick's update: the PC's etâ logged at t_k is the one its tick at t_k
    produced (and the next tick uses), not the one it used.
    """

    scenario: Scenario
    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    x_d: np.ndarray
    xdot_d: np.ndarray
    tau: np.ndarray
    verdict: StabilityVerdict
    metrics: TrackingMetrics | None
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    wall_time_s: float = float("nan")

    @property
    def stable(self) -> bool:
        """Whether the run went to its end inside every limit (``verdict.stable``)."""
        return self.verdict.stable

    def summary(self) -> dict:
        """The JSON-ready record of this run (metrics.json of a run folder)."""
        simulated = float(self.t[-1]) if self.t.size else 0.0
        return {
            "run": self.scenario.run_name,
            "scenario": self.scenario.name,
            "controller": self.scenario.controller.name,
            "controller_kind": self.scenario.controller.kind,
            "plant": self.scenario.plant.kind,
            "stable": self.verdict.stable,
            "end_time_s": self.verdict.end_time_s,
            "reason": self.verdict.reason,
            "metrics": None if self.metrics is None else self.metrics.as_dict(),
            "wall_time_s": self.wall_time_s,
            "real_time_factor": simulated / self.wall_time_s if self.wall_time_s > 0 else None,
        }


__all__ = ["RunResult"]
