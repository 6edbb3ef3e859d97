"""Exercise protocols beyond the paper's sinusoid: range-of-motion exercise, continuous passive
motion with holds, stepwise ROM increments; and the check of a protocol against the patient's
and the robot's limits before a run starts.

Every protocol is a ``SegmentedTrajectory``: waypoints of x joined by quintic smooth steps
(zero velocity and acceleration at both ends of each segment), so position, velocity and
acceleration are continuous everywhere and holds are exact. A segment that moves by d (largest
over the three angles) at a peak speed v lasts T = 1.875 d / v (the quintic's peak rate is
1.875 d / T).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rspm_drake.errors import ParameterError, ProtocolError
from rspm_drake.model.limits import DIRECTIONS, PatientProfile, RobotLimits, direction_of
from rspm_drake.model.trajectory import AXIS_NAMES, smooth_step

QUINTIC_PEAK_RATE = 1.875  # max of d/dτ (10τ³ - 15τ⁴ + 6τ⁵), at τ = 1/2
STOP_PEAK_RATE = 1.5  # max of |d/dτ (1 - 3τ² + 2τ³)|, at τ = 1/2


@dataclass(frozen=True)
class SegmentedTrajectory:
    """x_d(t) through ``waypoints`` (K, 3) rad, segment k lasting ``durations[k]`` s (K - 1);
    a segment between equal waypoints is a hold. Constant after the last waypoint."""

    waypoints: np.ndarray
    durations: np.ndarray
    name: str = "protocol"

    def __post_init__(self):
        points = np.array(self.waypoints, dtype=float)
        times = np.array(self.durations, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise ParameterError(f"waypoints has shape {points.shape}; expected (K >= 2, 3)")
        if times.shape != (len(points) - 1,):
            raise ParameterError(
                f"durations has shape {times.shape}; expected ({len(points) - 1},)"
            )
        if not (np.isfinite(points).all() and np.isfinite(times).all() and (times > 0).all()):
            raise ParameterError("waypoints and durations must be finite, durations > 0 s")
        points.setflags(write=False)
        times.setflags(write=False)
        object.__setattr__(self, "waypoints", points)
        object.__setattr__(self, "durations", times)

    @property
    def duration_s(self) -> float:
        return float(self.durations.sum())

    @property
    def starts(self) -> np.ndarray:
        """Start time of each segment (K - 1,)."""
        return np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])

    def evaluate(self, t):
        """x_d, xdot_d, xddot_d at time(s) t: (3,) each for a scalar, (N, 3) for N times."""
        scalar = np.ndim(t) == 0
        times = np.atleast_1d(np.asarray(t, dtype=float))
        index = np.clip(np.searchsorted(self.starts, times, side="right") - 1, 0, None)
        index = np.minimum(index, len(self.durations) - 1)
        local = np.clip(times - self.starts[index], 0.0, None)
        length = self.durations[index]
        tau = np.clip(local / length, 0.0, 1.0)
        s, s_dot, s_ddot = smooth_step(tau, 1.0)  # derivatives by τ = local time / length
        step = self.waypoints[index + 1] - self.waypoints[index]
        x = self.waypoints[index] + s[:, None] * step
        xd = (s_dot / length)[:, None] * step
        xdd = (s_ddot / length**2)[:, None] * step
        if scalar:
            return x[0], xd[0], xdd[0]
        return x, xd, xdd

    def desired_vector(self, t: float) -> np.ndarray:
        """(x_d, xdot_d, xddot_d) stacked into one (9,) vector: the controllers' input."""
        return np.concatenate(self.evaluate(float(t)))

    def peak_norms(self, duration_s: float | None = None, samples_per_s: int = 2000):
        """max_t ‖x_d‖ and max_t ‖xdot_d‖ over the protocol (dense sampling)."""
        duration = self.duration_s if duration_s is None else duration_s
        n = max(int(np.ceil(duration * samples_per_s)), 2) + 1
        x, xd, _ = self.evaluate(np.linspace(0.0, duration, n))
        return float(np.linalg.norm(x, axis=1).max()), float(np.linalg.norm(xd, axis=1).max())


@dataclass(frozen=True)
class SoftStop:
    """x_d after a stop requested at ``start_s`` from the desired (x0, v0, a0) (rad, rad/s,
    rad/s²; (3,) each): the velocity falls to zero over ``duration_s`` along

        v(τ) = v0 (1 - 3τ² + 2τ³) + a0 T τ (1 - τ)²,   τ = (t - start) / T,

    so position, velocity and acceleration are continuous at the stop and at rest; then the
    pose x0 + T (v0 / 2 + a0 T / 12) is held. ``from_desired`` picks T for a deceleration
    limit."""

    start_s: float
    x0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    duration_s: float

    @classmethod
    def from_desired(
        cls, start_s: float, desired, deceleration_rad_s2: float, min_duration_s: float = 0.05
    ) -> SoftStop:
        """The stop from the stacked (x_d, xdot_d, xddot_d) (9,) at ``start_s``: T = max(
        ``min_duration_s``, 1.5 max ``|v0|`` / deceleration) (the v0 term's peak deceleration is
        1.5 ``|v0|`` / T).

        Parameters
        ----------
        start_s : float
            When the stop is requested, s.
        desired : (9,) array
            The desired (x_d, xdot_d, xddot_d) at ``start_s`` (rad, rad/s, rad/s²): the
            stop's x0, v0 and a0.
        deceleration_rad_s2 : float
            The deceleration limit, rad/s², > 0.
        min_duration_s : float
            The shortest stop T, s.
        """
        desired = np.asarray(desired, dtype=float)
        v0 = desired[3:6]
        duration = max(
            min_duration_s, STOP_PEAK_RATE * float(np.abs(v0).max()) / deceleration_rad_s2
        )
        return cls(float(start_s), desired[:3].copy(), v0.copy(), desired[6:9].copy(), duration)

    @property
    def rest_pose(self) -> np.ndarray:
        T = self.duration_s
        return self.x0 + T * (0.5 * self.v0 + self.a0 * T / 12.0)

    def evaluate(self, t: float):
        """x_d, xdot_d, xddot_d (3,) at time ``t`` >= ``start_s``."""
        T = self.duration_s
        tau = min(max((t - self.start_s) / T, 0.0), 1.0)
        position = self.x0 + T * (
            self.v0 * (tau - tau**3 + 0.5 * tau**4)
            + self.a0 * T * (0.5 * tau**2 - 2.0 * tau**3 / 3.0 + 0.25 * tau**4)
        )
        velocity = (
            self.v0 * (1.0 - 3.0 * tau**2 + 2.0 * tau**3) + self.a0 * T * tau * (1 - tau) ** 2
        )
        acceleration = self.v0 * (6.0 * tau**2 - 6.0 * tau) / T + self.a0 * (1 - tau) * (
            1 - 3 * tau
        )
        return position, velocity, acceleration

    def desired_vector(self, t: float) -> np.ndarray:
        """(x_d, xdot_d, xddot_d) stacked (9,) at ``t``."""
        return np.concatenate(self.evaluate(t))


def _segment_time(start: np.ndarray, end: np.ndarray, speed_rad_s: float) -> float:
    return QUINTIC_PEAK_RATE * float(np.abs(end - start).max()) / speed_rad_s


def exercise(
    patient: PatientProfile,
    directions=("dorsiflexion", "plantarflexion"),
    repetitions: int = 2,
    speed_deg_s: float | None = None,
    hold_s: float = 0.5,
    start_fraction: float = 1.0,
    step_fraction: float = 0.0,
    name: str = "exercise",
) -> SegmentedTrajectory:
    """From the neutral pose, to the end of each direction in turn (its ROM less the
    patient's protocol margin, times the repetition's fraction), holding ``hold_s`` there,
    back to neutral after each repetition. Repetition k reaches
    min(start_fraction + k step_fraction, 1) of that range; peak speed ``speed_deg_s``
    (default 3/4 of the patient's maximum).

    Parameters
    ----------
    patient : PatientProfile
        Gives each direction's ROM, the protocol margin and the maximum speed.
    directions : sequence of str
        Anatomical directions of ``limits.DIRECTIONS`` ("dorsiflexion", "plantarflexion",
        "inversion", "eversion", "adduction", "abduction"), visited in this order in every
        repetition.
    repetitions : int
        How many times, >= 1.
    speed_deg_s : float, optional
        Peak speed of each segment (on the angle that moves most), deg/s, > 0.
    hold_s : float
        Hold at the end of each direction, s, >= 0 (0: no hold).
    start_fraction : float
        The fraction of the range the first repetition reaches, in (0, 1].
    step_fraction : float
        What each further repetition adds to it, in [0, 1].
    name : str
        The trajectory's name.

    Returns
    -------
    SegmentedTrajectory
        Starting and ending at the neutral pose x = 0.

    Raises
    ------
    ParameterError
        An unknown direction or none, or a repetitions, speed, hold or fraction out of range.
    """
    for direction in directions:
        if direction not in DIRECTIONS:
            raise ParameterError(
                f"direction = {direction!r} is not valid; expected one of {list(DIRECTIONS)}"
            )
    if not directions:
        raise ParameterError("directions is empty; expected at least one direction")
    if int(repetitions) != repetitions or repetitions < 1:
        raise ParameterError(
            f"repetitions = {repetitions!r} is not valid; expected an integer >= 1"
        )
    speed = 0.75 * patient.max_speed_deg_s if speed_deg_s is None else float(speed_deg_s)
    if not (np.isfinite(speed) and speed > 0):
        raise ParameterError(f"speed_deg_s = {speed_deg_s!r} is not valid; expected > 0 deg/s")
    if not (np.isfinite(hold_s) and hold_s >= 0):
        raise ParameterError(f"hold_s = {hold_s!r} s is not valid; expected >= 0 s")
    if not (0 < start_fraction <= 1 and 0 <= step_fraction <= 1):
        raise ParameterError(
            f"start_fraction = {start_fraction!r}, step_fraction = {step_fraction!r}; expected "
            "0 < start_fraction <= 1 and 0 <= step_fraction <= 1"
        )
    speed_rad = np.radians(speed)
    points, times = [np.zeros(3)], []

    def go(target):
        times.append(_segment_time(points[-1], target, speed_rad))
        points.append(target)
        if hold_s > 0:
            times.append(hold_s)
            points.append(target)

    for k in range(int(repetitions)):
        fraction = min(start_fraction + k * step_fraction, 1.0)
        for direction in directions:
            axis, sign = DIRECTIONS[direction]
            target = np.zeros(3)
            reach = patient.rom_deg(direction) - patient.protocol_margin_deg
            target[axis] = sign * np.radians(fraction * reach)
            go(target)
        times.append(_segment_time(points[-1], np.zeros(3), speed_rad))
        points.append(np.zeros(3))
    # a hold of zero length is not a segment
    keep = [i for i, dt in enumerate(times) if dt > 0]
    waypoints = [points[0]] + [points[i + 1] for i in keep]
    return SegmentedTrajectory(np.array(waypoints), np.array([times[i] for i in keep]), name)


def rom_exercise(patient: PatientProfile, directions, repetitions: int = 2, **options):
    """Range-of-motion exercise over ``directions``, scaled to the patient's ROM less the
    margin.

    Parameters
    ----------
    patient : PatientProfile
    directions : sequence of str
        Anatomical directions, visited in order (:func:`exercise`).
    repetitions : int
        How many times, >= 1.
    **options
        The other keywords of :func:`exercise` (``speed_deg_s``, ``hold_s``,
        ``start_fraction``, ``step_fraction``); the name is "ROM exercise".
    """
    return exercise(patient, directions, repetitions, name="ROM exercise", **options)


def continuous_passive_motion(
    patient: PatientProfile, axis, cycles: int = 3, speed_deg_s: float = 20.0, hold_s: float = 2.0
) -> SegmentedTrajectory:
    """Continuous passive motion on one axis ('phi', 'theta', 'psi'): between its two ROM ends
    at ``speed_deg_s``, holding ``hold_s`` at each end, for ``cycles`` cycles.

    Parameters
    ----------
    patient : PatientProfile
    axis : str or int
        'phi', 'theta' or 'psi', or its index 0, 1, 2.
    cycles : int
        Each cycle goes to the positive end, to the negative end, and back to neutral; >= 1.
    speed_deg_s : float
        Peak speed, deg/s, > 0.
    hold_s : float
        Hold at each end, s, >= 0.

    Raises
    ------
    ParameterError
        An axis index other than 0, 1, 2, or values :func:`exercise` refuses.
    ValueError
        An unknown axis name.
    """
    index = AXIS_NAMES.index(axis) if isinstance(axis, str) else int(axis)
    pair = (direction_of(index, +1), direction_of(index, -1))
    return exercise(
        patient, pair, cycles, speed_deg_s=speed_deg_s, hold_s=hold_s,
        name=f"continuous passive motion ({AXIS_NAMES[index]})",
    )  # fmt: skip


def stepwise_rom(
    patient: PatientProfile, directions, repetitions: int = 4, start_fraction: float = 0.4,
    **options,
) -> SegmentedTrajectory:  # fmt: skip
    """ROM increments across repetitions: from ``start_fraction`` of the range up to all of
    it at the last repetition, in equal steps.

    Parameters
    ----------
    patient : PatientProfile
    directions : sequence of str
        Anatomical directions, visited in order (:func:`exercise`).
    repetitions : int
        How many times, >= 1 (one repetition reaches only ``start_fraction``).
    start_fraction : float
        The fraction of the range the first repetition reaches, in (0, 1].
    **options
        The other keywords of :func:`exercise` (``speed_deg_s``, ``hold_s``); the name is
        "stepwise ROM".
    """
    step = (1.0 - start_fraction) / max(int(repetitions) - 1, 1)
    return exercise(
        patient, directions, repetitions, start_fraction=start_fraction, step_fraction=step,
        name="stepwise ROM", **options,
    )  # fmt: skip


def check_protocol(
    trajectory,
    patient: PatientProfile,
    robot: RobotLimits,
    duration_s: float | None = None,
    step_s: float = 1e-3,
    jacobian=None,
) -> None:
    """Refuse a protocol that would leave the patient's ROM, exceed their speed, leave the
    robot's operating box or (with ``jacobian``: x -> J_sigma (N, 3, 3)) exceed the actuated
    joints' speed, naming the first time and direction where it would.

    Parameters
    ----------
    trajectory : object
        Anything with ``evaluate(t)`` giving (x_d, xdot_d, xddot_d), (N, 3) each for N
        times (rad, rad/s, rad/s²), e.g. a :class:`SegmentedTrajectory`.
    patient : PatientProfile
        The ROM (its full range, without the protocol margin) and the maximum speed.
    robot : RobotLimits
        The operating box and the actuated joints' speed limit.
    duration_s : float, optional
        How long to check, s (default: ``trajectory.duration_s``).
    step_s : float
        The sampling step, s.
    jacobian : callable, optional
        x (N, 3) -> J_sigma (N, 3, 3), e.g. ``lambda X: jacobian_sigma_batch(params, X)``;
        without it the joint speeds are not checked.

    Raises
    ------
    ProtocolError
        At the first sample that leaves a limit.
    ParameterError
        The patient's ROM leaves the robot's operating box, or no ``duration_s`` for a
        trajectory without its own.
    """
    patient.check_against(robot)
    duration = getattr(trajectory, "duration_s", None) if duration_s is None else duration_s
    if duration is None:
        raise ParameterError("duration_s is needed for a trajectory without its own duration")
    t = np.arange(0.0, duration + 0.5 * step_s, step_s)
    x, xd, _ = trajectory.evaluate(t)
    lower, upper = patient.rom_bounds_rad()
    tolerance = 1e-9
    speed = np.radians(patient.max_speed_deg_s)
    box = np.radians(robot.operating_box_deg)
    checks = [
        (x > upper + tolerance, "the patient's {direction} ROM of {limit:g}°", "x", upper),
        (x < lower - tolerance, "the patient's {direction} ROM of {limit:g}°", "x", lower),
        (np.abs(xd) > speed * (1 + 1e-9), "the patient's speed limit of {limit:g}°/s", "xd",
         np.full(3, speed)),
        (np.abs(x) > box + tolerance, "the robot's operating box ±{limit:g}°", "x",
         np.full(3, box)),
    ]  # fmt: skip
    first = None
    for mask, text, kind, limits in checks:
        rows, axes = np.nonzero(mask)
        if rows.size and (first is None or rows[0] < first[0]):
            first = (rows[0], axes[0], text, kind, limits)
    if jacobian is not None:
        joint = np.abs(np.einsum("nij,nj->ni", jacobian(x), xd))
        rows = np.nonzero((joint > robot.joint_speed_rad_s).any(axis=1))[0]
        if rows.size and (first is None or rows[0] < first[0]):
            k = rows[0]
            raise ProtocolError(
                f"protocol exceeds the robot's joint speed limit {robot.joint_speed_rad_s:g} "
                f"rad/s at t = {t[k]:.3f} s: actuated joint speeds {joint[k].round(3).tolist()}"
            )
    if first is None:
        return
    k, axis, text, kind, limits = first
    value = xd[k, axis] if kind == "xd" else x[k, axis]
    direction = direction_of(axis, value)
    unit = "°/s" if kind == "xd" else "°"
    raise ProtocolError(
        f"protocol exceeds {text.format(direction=direction, limit=abs(np.degrees(limits[axis])))} "
        f"at t = {t[k]:.3f} s: {AXIS_NAMES[axis]}{'dot' if kind == 'xd' else ''} = "
        f"{np.degrees(value):.3f}{unit} ({direction})"
    )
