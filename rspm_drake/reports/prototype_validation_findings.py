"""What ``rspm validate-prototype`` concludes, as data: each target of the validation with
the number measured against it and its verdict.

:func:`validation_findings` judges the numbers of the experiment
(:mod:`rspm_drake.simulation.prototype_validation`) against the targets below into
:class:`ValidationFindings`; :mod:`rspm_drake.reports.prototype_validation` puts them into
words.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from rspm_drake.simulation.prototype_validation import DynamicValidation, MujocoValidation
from rspm_drake.verdicts import DOES_NOT_HOLD, HOLDS, Finding

# What the prototype has to achieve.
TARGET_STATIC_RELATIVE = 1e-8
TARGET_ORIENTATION_DEG = 0.05  # at 0.5 ms
TARGET_LOOP_ERROR_M = 10e-6
TARGET_REALTIME_FACTOR = 4.0


@dataclass(frozen=True, kw_only=True)
class TargetCheck(Finding):
    """One target of the validation: what is checked, with its unit (``claim``), the number
    measured, the target and the verdict ("holds": the target is met)."""

    measured: float
    target: float

    @property
    def met(self) -> bool:
        """Whether the target is met."""
        return self.verdict == HOLDS


def _check(claim: str, measured: float, target: float, met: bool) -> TargetCheck:
    verdict = HOLDS if met else DOES_NOT_HOLD
    return TargetCheck(claim=claim, verdict=verdict, measured=measured, target=target)


@dataclass(frozen=True)
class ValidationFindings:
    """The numbers of checks 1-4 and their verdicts against the targets.

    ``static_checks`` has one entry per row of ``static_rows``; ``half_step_checks`` the
    orientation and loop-error targets at the 0.5 ms step (empty when it was not run);
    ``realtime_checks`` one entry per speed run; ``mujoco_checks`` the same two targets for
    each MuJoCo integrator and law at 0.5 ms (``mujoco`` None: the check was not run).
    """

    static_rows: tuple[dict, ...]
    static_checks: tuple[TargetCheck, ...]
    dynamic: DynamicValidation
    half_step_row: dict | None
    half_step_checks: tuple[TargetCheck, ...]
    foot_row: dict | None
    realtime: tuple[dict, ...]
    realtime_checks: tuple[TargetCheck, ...]
    mujoco: MujocoValidation | None = None
    mujoco_checks: tuple[TargetCheck, ...] = ()

    @property
    def missed_mujoco_claims(self) -> tuple[str, ...]:
        """The claims of ``mujoco_checks`` whose target was missed."""
        return tuple(check.claim for check in self.mujoco_checks if not check.met)


def _below(claim: str, measured: float, target: float) -> TargetCheck:
    return _check(claim, measured, target, measured < target)


def validation_findings(
    static_rows: Sequence[dict],
    dynamic: DynamicValidation,
    foot_row: dict | None,
    realtime: Sequence[dict],
    mujoco: MujocoValidation | None = None,
) -> ValidationFindings:
    """Judge the numbers of ``static_validation``, ``dynamic_validation``, the speed runs and
    (optionally) ``mujoco_validation``.

    Parameters
    ----------
    static_rows : sequence of dict
        ``static_validation``'s rows (nominal, with the foot), each checked against
        ``TARGET_STATIC_RELATIVE``.
    dynamic : DynamicValidation
        ``dynamic_validation``'s runs; its 0.5 ms row is checked against
        ``TARGET_ORIENTATION_DEG`` and ``TARGET_LOOP_ERROR_M``.
    foot_row : dict or None
        The row of the prototype run with the foot welded to the MP (reported, not checked).
    realtime : sequence of dict
        ``realtime_run``'s records, each checked against ``TARGET_REALTIME_FACTOR``.
    mujoco : MujocoValidation, optional
        ``mujoco_validation``'s rows; None: not run.
    """
    static_checks = tuple(
        _below(
            f"largest relative error of Eq. (35), {'with foot' if row['payload'] else 'nominal'}",
            max(row["mass_matrix"], row["coriolis"], row["gravity"]),
            TARGET_STATIC_RELATIVE,
        )
        for row in static_rows
    )
    half = next((r for r in dynamic.rows if abs(r["time_step_ms"] - 0.5) < 1e-9), None)
    half_checks = ()
    if half is not None:
        half_checks = (
            _below(
                "max Δx at 0.5 ms (deg)",
                half["max_orientation_difference_deg"],
                TARGET_ORIENTATION_DEG,
            ),
            _below(
                "max loop error at 0.5 ms (µm)",
                half["max_loop_error_um"],
                TARGET_LOOP_ERROR_M * 1e6,
            ),
        )
    realtime_checks = tuple(
        _check(
            "real-time factor (wall)",
            run["realtime_factor"],
            TARGET_REALTIME_FACTOR,
            run["realtime_factor"] >= TARGET_REALTIME_FACTOR,
        )
        for run in realtime
    )
    return ValidationFindings(
        static_rows=tuple(static_rows),
        static_checks=static_checks,
        dynamic=dynamic,
        half_step_row=half,
        half_step_checks=half_checks,
        foot_row=foot_row,
        realtime=tuple(realtime),
        realtime_checks=realtime_checks,
        mujoco=mujoco,
        mujoco_checks=_mujoco_checks(mujoco),
    )


def _mujoco_checks(mujoco: MujocoValidation | None) -> tuple[TargetCheck, ...]:
    """The prototype's 0.5 ms targets for every MuJoCo integrator and law run at 0.5 ms."""
    checks = []
    for row in [] if mujoco is None else mujoco.rows:
        if abs(row["time_step_ms"] - 0.5) > 1e-9:
            continue
        name = f"MuJoCo {row['integrator']}, law {row['law']}"
        checks += [
            _below(
                f"{name}: max Δx at 0.5 ms (deg)",
                row["max_orientation_difference_deg"],
                TARGET_ORIENTATION_DEG,
            ),
            _below(
                f"{name}: max loop gap at 0.5 ms (µm)",
                row["max_loop_error_um"],
                TARGET_LOOP_ERROR_M * 1e6,
            ),
        ]
    return tuple(checks)
