"""Why a closed-loop run stops: the project's own checks on the plant's state.

At the end of each chunk of a run ``operating_violation`` checks the plant's true state:
inside the operating box, tracking error below its limit, a reachable pose away from
singularities (``kinematics.check_operating_pose``).

When ``Simulator.AdvanceTo`` raises a RuntimeError, ``runtime_failure_reason`` decides
whether it is the robot's behaviour (the run ends unstable, with the reason) or a
programming or wiring error (it propagates). It is the robot's behaviour only when one of
the project's checks says so, tried in this order on the state at the failure time:

1. the project's own systems raised it: SimulationError (the prototype's loop-closure
   watchdog: the ball-constraint gap over its limit, or a non-finite state) or
   ConvergenceError (forward kinematics);
2. the state (continuous or discrete) of a system of the loop is not finite: the plant's,
   or the held torque or internal state of a digital system;
3. ``operating_violation`` (box, error limit, workspace, conditioning);
4. the explicit plant's integrator was driven to its minimum step (``step_floor_reached``).
"""

from __future__ import annotations

import numpy as np

from rspm_drake.errors import ConvergenceError, SimulationError
from rspm_drake.model import kinematics
from rspm_drake.simulation.closed_loop import ClosedLoop
from rspm_drake.simulation.metrics import first_violation

# Drake's error control shrinks a rejected step at most tenfold per attempt
# (IntegratorBase::CalcAdjustedStepSize: kMinShrink = 0.1), so an integrator that throws
# because it wants a step below its minimum h_min was trying one below 10 h_min. A smallest
# error-controlled step taken in that band shows the error control drove it down there; a
# sudden blow-up that skips the band has to be explained by a state check, or propagates.
STEP_FLOOR_FACTOR = 10.0


def operating_violation(loop: ClosedLoop, root_context) -> str | None:
    """The first of the scenario's limits the plant's current state breaks, or None.

    Parameters
    ----------
    loop : ClosedLoop
        A scenario's loop (its ``scenario.limits``, ``robot`` and desired trajectory).
    root_context : Context
        The diagram's context.
    """
    t = root_context.get_time()
    state = loop.plant_state(root_context)
    x_d = loop.trajectory_source.trajectory.evaluate(t)[0]
    limits = loop.scenario.limits
    violation = first_violation(
        [t], state[None, :3], x_d[None, :], limits.operating_box_deg, limits.max_error_deg
    )
    if violation is not None:
        return violation[1]
    try:
        kinematics.check_operating_pose(
            loop.robot, state[:3], limits.operating_box_deg, limits.cond_limit
        )
    except ValueError as e:
        return f"stopped at t = {t:.3f} s: {e}"
    return None


def non_finite_systems(diagram, root_context) -> list[str]:
    """The names of the diagram's systems whose continuous or discrete state is not finite."""
    names = []
    for system in diagram.GetSystems():
        context = system.GetMyContextFromRoot(root_context)
        discrete = context.get_discrete_state()
        values = [context.get_continuous_state_vector().CopyToVector()]
        values += [discrete.get_vector(i).CopyToVector() for i in range(discrete.num_groups())]
        if not all(np.all(np.isfinite(v)) for v in values):
            names.append(system.get_name())
    return names


def step_floor_reached(integrator) -> str | None:
    """Whether an integrator set to throw below its minimum step has been stepping there.

    Parameters
    ----------
    integrator : IntegratorBase or None
        The explicit plant's error-controlled integrator (None: a discrete plant).

    Returns
    -------
    str or None
        What the integrator did, or None (no integrator, not set to throw, or its smallest
        error-controlled step is above ``STEP_FLOOR_FACTOR`` times its minimum).
    """
    if integrator is None or not integrator.get_throw_on_minimum_step_size_violation():
        return None
    floor = integrator.get_requested_minimum_step_size()
    smallest = integrator.get_smallest_adapted_step_size_taken()
    if not smallest <= STEP_FLOOR_FACTOR * floor:  # NaN: no error-controlled step yet
        return None
    return (
        f"the explicit plant's integrator reached its minimum step of {floor:g} s "
        f"(smallest step taken {smallest:.3g} s)"
    )


def runtime_failure_reason(
    error: RuntimeError, loop: ClosedLoop, simulator, integrator=None
) -> str | None:
    """Why the run stopped when ``simulator.AdvanceTo`` raised ``error``, or None.

    Parameters
    ----------
    error : RuntimeError
        What ``Simulator.AdvanceTo`` raised.
    loop : ClosedLoop
        The scenario's loop.
    simulator : Simulator
        The run's simulator, its context as the failure left it.
    integrator : IntegratorBase, optional
        The explicit plant's integrator.

    Returns
    -------
    str or None
        The stop reason (it names the check and quotes ``error``); None when no check
        explains the error: it is not the robot's behaviour and the caller re-raises it.
    """
    context = simulator.get_context()
    stopped = f"stopped at t = {context.get_time():.3f} s"
    if isinstance(error, SimulationError | ConvergenceError):
        return f"{stopped}: {error}"
    non_finite = non_finite_systems(simulator.get_system(), context)
    if non_finite:
        check = f"{stopped}: the state of {', '.join(non_finite)} is not finite"
    else:
        try:
            check = operating_violation(loop, context)
        except (ValueError, ArithmeticError, ConvergenceError) as e:
            check = f"{stopped}: the plant's pose cannot be evaluated: {e}"
        if check is None:
            floor = step_floor_reached(integrator)
            check = None if floor is None else f"{stopped}: {floor}"
    if check is None:
        return None
    return f"{check} (the simulator then raised: {error})"


__all__ = [
    "STEP_FLOOR_FACTOR",
    "non_finite_systems",
    "operating_violation",
    "runtime_failure_reason",
    "step_floor_reached",
]
