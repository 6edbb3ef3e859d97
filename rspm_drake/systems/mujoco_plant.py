"""The RSPM on MuJoCo: the MJCF export of a robot description, stepped as a discrete system.

``MujocoRspmPlant`` holds an ``MjModel`` compiled from ``model_text(params, "mjcf")`` (the
same 7-body tree as the Drake prototype, limbs 2 and 3 closed by ``connect`` equalities,
motors whose control is the paper's tau; ``model/files/mjcf.py``) and advances it by one
``mj_step`` per plant time step, with the inputs held over the step, as the prototype's SAP
step does. It is an ``RspmPlant`` (``systems.plant``) with the ports of
``RspmPrototype``, so every scenario runs on it (``plant: {kind: mujoco}``).

What it does with MuJoCo, and why:

- Its discrete state is MuJoCo's (qpos, qvel, qacc_warmstart): each step is a function of
  the context alone (the warm start only speeds up the constraint solver). The joint angles
  are those of the Drake tree (zero at home, the MJCF's ``qpos0``), so the MP's (x, xdot)
  is read from limb 1's joints by the prototype's ``PlatformChain``.
- Outputs are computed from the state in the context, never read from ``MjData`` after
  ``mj_step``: there the body poses still belong to the state before the step, so a sensor
  reading them would lag the law by one step. The loop gap and the energy are evaluated on
  a second ``MjData`` at the context's qpos (``mj_kinematics`` / ``mj_fwdPosition``).
- The loop constraints get the stiffest reference MuJoCo allows at the plant's step
  (solref time constant = 2 time steps, damping ratio 1) and the MJCF's ``solimp``: with
  MuJoCo's default softness the loop gap is ~160 um at 0.5 ms; with these it is below
  0.2 um (implicitfast) and 0.001 um (RK4) on the validation's swings. Tied to the step,
  the gap and the pose error it causes shrink with the step squared, which caps RK4's
  order at 2 (``rspm validate-prototype``).
- tau + joint_disturbance is the motors' ``ctrl``; the platform moment is the MP body's
  ``xfrc_applied`` torque (world frame; a pure moment, so about O as about the centre of
  mass where MuJoCo applies it).
- MuJoCo resets ``MjData`` to ``qpos0`` when an acceleration is not finite or beyond 1e10,
  and zeroes such a control, and only warns (on stderr and in ``MUJOCO_LOG.TXT`` in the
  working directory); the plant refuses non-finite inputs and stops at any MuJoCo warning
  with SimulationError instead, as it does when a loop gap exceeds its limit (checked
  every ``loop_check_period``, like the prototype's ``LoopClosureMonitor``).

``mujoco`` is an optional extra (``pip install -e '.[mujoco]'``), imported only when a plant
is built: the package imports without it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from rspm_drake.errors import ParameterError, SimulationError, positive_number
from rspm_drake.model import kinematics
from rspm_drake.model.files import model_text
from rspm_drake.model.params import RobotParams
from rspm_drake.model.tree import JOINT_NAMES, tree_description
from rspm_drake.systems.plant import (
    DEFAULT_LOOP_ERROR_LIMIT,
    DEFAULT_TIME_STEP,
    RspmPlant,
    check_time_step,
    watchdog_period,
)
from rspm_drake.systems.sensors import PlatformChain

__all__ = [
    "DEFAULT_MUJOCO_INTEGRATOR",
    "MUJOCO_EXTRA",
    "MujocoRspmPlant",
    "StageLawRun",
    "import_mujoco",
    "mujoco_available",
    "mujoco_integrator",
    "run_with_stage_law",
    "tree_joint_state",
]

MUJOCO_EXTRA = "pip install -e '.[mujoco]'"
# RK4: second order and ~4e-6° from the explicit model over the validation's 2 s at 0.5 ms;
# implicitfast: first order and ~2e-3°, at about a third of RK4's cost per step.
DEFAULT_MUJOCO_INTEGRATOR = "rk4"
LOOP_TIME_CONSTANT_STEPS = 2.0  # solref time constant in plant steps: MuJoCo's stiffest
CHAIN = ("actuated_1", "passive_1", "platform_1")  # limb 1: base -> proximal_1 -> distal_1 -> MP


def import_mujoco():
    """The ``mujoco`` module.

    Raises
    ------
    ImportError
        It is not installed; the message names the extra that installs it.
    """
    try:
        import mujoco
    except ImportError as e:
        raise ImportError(
            f"the MuJoCo plant needs the mujoco package, an optional extra: {MUJOCO_EXTRA}"
        ) from e
    return mujoco


def mujoco_available() -> bool:
    """Whether ``mujoco`` can be imported."""
    try:
        import_mujoco()
    except ImportError:
        return False
    return True


def mujoco_integrator(mujoco, name):
    """MuJoCo's ``mjtIntegrator`` called ``name`` in lower case ("rk4" is ``mjINT_RK4``).

    Raises
    ------
    ParameterError
        MuJoCo has no such integrator; the message names the ones it has.
    """
    members = {
        key.removeprefix("mjINT_").lower(): value
        for key, value in mujoco.mjtIntegrator.__members__.items()
    }
    if name not in members:
        raise ParameterError(
            f"MuJoCo integrator {name!r} is not known; expected one of {sorted(members)}"
        )
    return members[name]


def tree_joint_state(params: RobotParams, home, x, xdot) -> tuple[dict, dict]:
    """Joint angles and rates of the tree (rad, rad/s, by joint name) at the pose (x, xdot).

    ``home`` is the ``KinematicState`` of ``params`` at home (``tree.assemble_home``), where
    every joint angle is zero.

    The angles are (Theta_i, beta_i, zeta_1) minus their home values, wrapped to [-π, π),
    as ``multibody.RspmTree.joint_angles``; the rates are S xdot, S = dq/dx (the natural
    orthogonal complement), so the loop constraints hold exactly at the start.

    Parameters
    ----------
    params : RobotParams
        The robot.
    home : KinematicState
        ``params``' state at home (the joints' zero).
    x, xdot : (3,) array
        The MP's orientation (rad) and Euler-angle rates (rad/s).

    Returns
    -------
    angles, rates : dict of str to float
        By joint name ("actuated_i", "passive_i", "platform_1"), rad and rad/s.

    Raises
    ------
    WorkspaceError, SingularityError
        (x, xdot) cannot be assembled.
    """
    state = kinematics.kinematic_state(params, x, xdot)
    rows = {}
    for i in range(3):
        rows[f"actuated_{i + 1}"] = (state.theta[i] - home.theta[i], state.J_sigma[i])
        rows[f"passive_{i + 1}"] = (state.beta[i] - home.beta[i], state.J_p[i])
    rows["platform_1"] = (state.zeta[0] - home.zeta[0], state.J_zeta[0])
    angles = {name: _wrapped(angle) for name, (angle, _) in rows.items()}
    rates = {name: float(row @ state.xdot) for name, (_, row) in rows.items()}
    return angles, rates


def _wrapped(angle) -> float:
    return float((angle + math.pi) % (2.0 * math.pi) - math.pi)


class MujocoRspmPlant(RspmPlant, LeafSystem):
    """The RSPM as MuJoCo steps it: MJCF tree + connect constraints, inputs held per step.

    .. pydrake_system::

        name: MujocoRspmPlant
        input_ports:
        - tau
        - joint_disturbance
        - platform_moment
        output_ports:
        - state
        - actuated_state
        - loop_error
        - plant_state

    An ``RspmPlant`` with both optional ports, which mean what they mean on
    ``RspmPrototype``: ``tau`` motor torques (N·m, required), ``joint_disturbance`` added to
    tau, ``platform_moment`` the world-frame moment on the MP about O (N·m; these two read
    as zero when unconnected); ``state`` = (x, xdot) of the MP, ``actuated_state`` = (Theta,
    Thetadot), ``loop_error`` the largest connect-point gap (m), ``plant_state`` MuJoCo's
    (qpos, qvel) (its joint order, ``joint_names``), its own state (``assembled_state``:
    qpos the tree's joint angles of ``tree_joint_state``). Discrete state: (qpos, qvel,
    qacc_warmstart), updated every ``time_step`` from t = 0 (module docstring).

    Parameters
    ----------
    params : RobotParams
        Robot description (nominal or perturbed).
    time_step : float
        The plant step (s), > 0 and <= 0.01 (default 0.5 ms, as the prototype).
    payload : (mass, com, inertia), optional
        A rigid foot welded to the MP as its own body (``RspmPrototype``'s payload).
    integrator : str
        MuJoCo's integrator in lower case: "rk4" (default), "implicitfast", "implicit" or
        "euler".
    loop_error_limit : float
        A run whose connect-point gap exceeds this (m) stops with SimulationError.
    loop_check_period : float, optional
        How often the gap is checked (s); default 5 ms (or the time step if longer).

    Attributes: ``params``, ``payload``, ``rigid_body_params`` (params with the payload
    merged into the MP: the explicit model of the same rigid bodies), ``time_step``,
    ``integrator``, ``loop_error_limit``, ``mjcf`` (the model's text), ``model`` (the
    ``MjModel``), ``home`` (the kinematic state at home), ``joint_names`` (qpos order).

    Raises
    ------
    ImportError
        ``mujoco`` is not installed.
    ParameterError
        Bad time step, limit, payload or integrator.
    WorkspaceError
        The description cannot be assembled at the home pose.
    """

    optional_output_ports = ("loop_error", "plant_state")

    def __init__(
        self,
        params: RobotParams,
        time_step: float = DEFAULT_TIME_STEP,
        payload=None,
        integrator: str = DEFAULT_MUJOCO_INTEGRATOR,
        loop_error_limit: float = DEFAULT_LOOP_ERROR_LIMIT,
        loop_check_period: float | None = None,
    ):
        super().__init__()
        mujoco = import_mujoco()
        self._mujoco = mujoco
        self.time_step = check_time_step(time_step)
        self.integrator = integrator
        self._integrator = mujoco_integrator(mujoco, integrator)
        self.loop_error_limit = positive_number("loop_error_limit", loop_error_limit, "m")
        check_period = watchdog_period(self.time_step, loop_check_period)
        self._hold_description(params, payload)
        self._description = tree_description(params, self.payload)
        self.home = self._description.home
        self.mjcf = model_text(params, "mjcf", self.payload)
        self.model = self._compiled_model(mujoco)
        self._data = mujoco.MjData(self.model)  # the step's workspace
        self._probe = mujoco.MjData(self.model)  # poses and energy at the context's state
        self._index_model()

        nq, nv = self.model.nq, self.model.nv
        initial = np.zeros(nq + 2 * nv)
        initial[:nq] = self.model.qpos0
        self._state_index = self.DeclareDiscreteState(BasicVector(initial))
        self.DeclarePeriodicDiscreteUpdateEvent(self.time_step, 0.0, self._step)
        self.DeclarePeriodicPublishEvent(check_period, 0.0, self._check)
        self._tau = self.DeclareVectorInputPort("tau", 3)
        self._disturbance = self.DeclareVectorInputPort("joint_disturbance", 3)
        self._moment = self.DeclareVectorInputPort("platform_moment", 3)
        state_ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort(
            "state", 6, self._calc_state, prerequisites_of_calc=state_ticket
        )
        self.DeclareVectorOutputPort(
            "actuated_state", 6, self._calc_actuated, prerequisites_of_calc=state_ticket
        )
        self.DeclareVectorOutputPort(
            "loop_error", 1, self._calc_loop_error, prerequisites_of_calc=state_ticket
        )
        self.DeclareVectorOutputPort(
            "plant_state", nq + nv, self._calc_plant_state, prerequisites_of_calc=state_ticket
        )

    # -- construction ---------------------------------------------------------------------------
    def _compiled_model(self, mujoco):
        model = mujoco.MjModel.from_xml_string(self.mjcf)
        model.opt.timestep = self.time_step
        model.opt.integrator = self._integrator
        model.eq_solref[:, 0] = LOOP_TIME_CONSTANT_STEPS * self.time_step
        return model

    def _index_model(self) -> None:
        """Addresses of the joints, motors, MP body and connect points in the MjModel."""
        mujoco, model = self._mujoco, self.model
        joint = mujoco.mjtObj.mjOBJ_JOINT
        self.joint_names = tuple(mujoco.mj_id2name(model, joint, j) for j in range(model.njnt))
        if sorted(self.joint_names) != sorted(JOINT_NAMES) or model.nq != model.nv:
            raise ParameterError(
                f"the MJCF has the joints {list(self.joint_names)}; expected the hinges "
                f"{list(JOINT_NAMES)}"
            )
        qpos_of = {name: int(model.jnt_qposadr[j]) for j, name in enumerate(self.joint_names)}
        dof_of = {name: int(model.jnt_dofadr[j]) for j, name in enumerate(self.joint_names)}
        nq = model.nq
        self._chain = PlatformChain([self._description.joint(name).axis_W for name in CHAIN])
        self._chain_q = np.array([qpos_of[name] for name in CHAIN], dtype=np.int64)
        self._chain_v = nq + np.array([dof_of[name] for name in CHAIN], dtype=np.int64)
        actuated = [joint.name for joint in self._description.motors]
        self._actuated_q = np.array([qpos_of[name] for name in actuated])
        self._actuated_v = nq + np.array([dof_of[name] for name in actuated])
        driven = [self.joint_names[int(model.actuator_trnid[a][0])] for a in range(model.nu)]
        if driven != actuated:  # ctrl is tau in motor order
            raise ParameterError(f"the MJCF's motors drive {driven}; expected {actuated}")
        self._mp_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "mp")
        self._loops = [
            (
                int(model.eq_obj1id[e]),
                model.eq_data[e][0:3].copy(),
                int(model.eq_obj2id[e]),
                model.eq_data[e][3:6].copy(),
            )
            for e in range(model.neq)
        ]
        # The discrete state's layout, one call each way: (qpos, qvel, qacc_warmstart).
        spec = mujoco.mjtState
        self._state_spec = spec.mjSTATE_QPOS | spec.mjSTATE_QVEL | spec.mjSTATE_WARMSTART
        self._scratch = np.empty(6)

    # -- state (RspmPlant) ---------------------------------------------------------------------
    def _assembled_plant_state(self, x, xdot):
        """(qpos, qvel): the tree's joint angles and rates (``tree_joint_state``)."""
        angles, rates = tree_joint_state(self.params, self.home, x, xdot)
        qpos = np.array([angles[name] for name in self.joint_names])
        qvel = np.array([rates[name] for name in self.joint_names])
        return qpos, qvel

    def _set_plant_state(self, context, qpos, qvel) -> None:
        values = np.concatenate([qpos, qvel, np.zeros(self.model.nv)])
        context.get_mutable_discrete_state(self._state_index).SetFromVector(values)

    def mujoco_state(self, context) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's (qpos, qvel) in this system's context (views of its discrete state)."""
        s = context.get_discrete_state(self._state_index).value()
        nq, nv = self.model.nq, self.model.nv
        return s[:nq], s[nq : nq + nv]

    def platform_state_at(self, qpos, qvel) -> np.ndarray:
        """(x, xdot) of the MP (6,) at MuJoCo's (qpos, qvel), from limb 1's joints."""
        out = np.empty(6)
        self._chain.platform_state_into(
            np.concatenate([qpos, qvel]), self._chain_q, self._chain_v, out
        )
        return out

    def energy_at(self, qpos, qvel) -> float:
        """Kinetic + potential energy (J; V = 0 at the world origin) at (qpos, qvel)."""
        probe = self._probe
        probe.qpos[:], probe.qvel[:] = qpos, qvel
        self._mujoco.mj_fwdPosition(self.model, probe)  # poses and the mass matrix
        self._mujoco.mj_energyPos(self.model, probe)
        self._mujoco.mj_energyVel(self.model, probe)
        return float(probe.energy[0] + probe.energy[1])

    def loop_gap_at(self, qpos) -> float:
        """The largest distance (m) between the two points of a connect constraint at qpos."""
        probe = self._probe
        probe.qpos[:] = qpos
        self._mujoco.mj_kinematics(self.model, probe)
        worst = 0.0
        for body_a, p_AP, body_b, p_BQ in self._loops:
            gap = (
                probe.xmat[body_a].reshape(3, 3) @ p_AP
                + probe.xpos[body_a]
                - probe.xmat[body_b].reshape(3, 3) @ p_BQ
                - probe.xpos[body_b]
            )
            squared = float(gap @ gap)
            if not squared <= worst:  # also propagates NaN, which max() would drop
                worst = squared
        return math.sqrt(worst)

    def mechanical_energy(self, context) -> float:
        """Kinetic + potential energy of MuJoCo's bodies in ``context`` (J), as the
        prototype's ``mechanical_energy``."""
        return self.energy_at(*self.mujoco_state(context))

    # -- outputs --------------------------------------------------------------------------------
    def _calc_state(self, context, output):
        s = context.get_discrete_state(self._state_index).value()
        self._chain.platform_state_into(s, self._chain_q, self._chain_v, self._scratch)
        output.SetFromVector(self._scratch)

    def _calc_actuated(self, context, output):
        s = context.get_discrete_state(self._state_index).value()
        output.SetFromVector(
            np.concatenate([s[self._actuated_q] + self.home.theta, s[self._actuated_v]])
        )

    def _calc_loop_error(self, context, output):
        output.SetAtIndex(0, self.loop_gap_at(self.mujoco_state(context)[0]))

    def _calc_plant_state(self, context, output):
        output.SetFromVector(np.concatenate(self.mujoco_state(context)))

    # -- the step and the watchdog ----------------------------------------------------------------
    def _step(self, context, discrete_state):
        model, data = self.model, self._data
        tau = self._tau.Eval(context)
        if self._disturbance.HasValue(context):
            tau = tau + self._disturbance.Eval(context)
        moment = self._moment.Eval(context) if self._moment.HasValue(context) else _ZERO3
        if not math.isfinite(tau[0] + tau[1] + tau[2] + moment[0] + moment[1] + moment[2]):
            raise SimulationError(
                f"the MuJoCo plant's inputs are not finite at t = {context.get_time():.4f} s: "
                f"tau + joint_disturbance = {np.asarray(tau).tolist()} N·m, platform_moment = "
                f"{np.asarray(moment).tolist()} N·m"
            )
        s = context.get_discrete_state(self._state_index).value()
        mujoco = self._mujoco
        mujoco.mj_setState(model, data, s, self._state_spec)
        data.ctrl[:] = tau
        data.xfrc_applied[self._mp_body, 3:] = moment
        mujoco.mj_step(model, data)
        if data.warning.number.any():  # MuJoCo has reset MjData or dropped a constraint
            raise SimulationError(
                f"MuJoCo warned of {self._warnings()} in the step at t = "
                f"{context.get_time():.4f} s from {kinematics.format_pose(self._x(s))}"
            )
        out = discrete_state.get_mutable_vector(self._state_index).get_mutable_value()
        mujoco.mj_getState(model, data, out, self._state_spec)

    def _warnings(self) -> str:
        counts = self._data.warning.number
        names = {int(w): name for name, w in self._mujoco.mjtWarning.__members__.items()}
        return ", ".join(names[k] for k, n in enumerate(counts) if n)

    def _x(self, s) -> np.ndarray:
        self._chain.platform_state_into(s, self._chain_q, self._chain_v, self._scratch)
        return self._scratch[:3].copy()

    def _check(self, context):
        s = context.get_discrete_state(self._state_index).value()
        t = context.get_time()
        error = self.loop_gap_at(self.mujoco_state(context)[0])
        if not (math.isfinite(error) and np.all(np.isfinite(s))):
            raise SimulationError(f"the MuJoCo plant's state is not finite at t = {t:.4f} s")
        if error > self.loop_error_limit:
            raise SimulationError(
                f"loop closure lost at t = {t:.4f} s: the connect points are "
                f"{error * 1e3:.4g} mm apart (limit {self.loop_error_limit * 1e3:.4g} mm) at "
                f"{kinematics.format_pose(self._x(s))}"
            )
        return EventStatus.Succeeded()


_ZERO3 = np.zeros(3)


@dataclass(frozen=True, eq=False)
class StageLawRun:
    """Samples of ``run_with_stage_law``: one row per plant step, t = 0, h, 2h, ...

    Attributes
    ----------
    time_step : float
        s.
    integrator : str
    t : ndarray (N,)
        s.
    x, xdot : ndarray (N, 3)
        The MP's orientation and rates (rad, rad/s).
    theta, theta_dot : ndarray (N, 3)
        Actuated angles and rates (rad, rad/s).
    tau : ndarray (N, 3)
        The law at each sample (N·m).
    energy : ndarray (N,)
        Kinetic + potential energy (J).
    loop_gap : ndarray (N,)
        The largest connect-point gap (m).
    wall_s : float
        Wall time of the run, the sampling included (s).
    """

    time_step: float
    integrator: str
    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    tau: np.ndarray
    energy: np.ndarray
    loop_gap: np.ndarray
    wall_s: float


def run_with_stage_law(
    plant: MujocoRspmPlant, law, duration_s: float, x0=None, xdot0=None
) -> StageLawRun:
    """Step ``plant``'s MjModel alone, the law evaluated at every stage of its integrator.

    Inside a diagram the plant holds its inputs over each step, as any discrete plant: a
    state-feedback law held so is a first-order approximation of the same law applied
    continuously, which hides the integrator's own order. Here MuJoCo's control callback
    (``mjcb_control``, called at each of RK4's four stages with the stage's time and state)
    evaluates ``law``, so the run integrates the closed-loop ODE itself, to compare with the
    explicit model under the same law. No Drake system is involved.

    Parameters
    ----------
    plant : MujocoRspmPlant
        Its model, step and integrator are used; its context is not.
    law : callable
        ``law(t, x, xdot) -> tau`` (s, rad, rad/s -> N·m, shape (3,)).
    duration_s : float
    x0, xdot0 : array (3,), optional
        The assembled start (default: rest at home).

    Raises
    ------
    SimulationError
        MuJoCo warned (a non-finite or huge acceleration: it would have reset the state).
    """
    mujoco, model = plant._mujoco, plant.model
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = plant.assembled_state(np.zeros(3) if x0 is None else x0, xdot0)
    stage = np.empty(6)
    state = np.empty(model.nq + model.nv)

    def control(model, data):
        nq = model.nq
        state[:nq], state[nq:] = data.qpos, data.qvel
        plant._chain.platform_state_into(state, plant._chain_q, plant._chain_v, stage)
        data.ctrl[:] = law(data.time, stage[:3], stage[3:])

    steps = round(duration_s / plant.time_step)
    rows = np.zeros((steps + 1, 18))
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(control)
    wall = time.perf_counter()
    try:
        for n in range(steps + 1):
            x = plant.platform_state_at(data.qpos, data.qvel)
            rows[n, :7] = data.time, *x
            rows[n, 7:10] = data.qpos[plant._actuated_q] + plant.home.theta
            rows[n, 10:13] = data.qvel[plant._actuated_v - model.nq]
            rows[n, 13:16] = law(data.time, x[:3], x[3:])
            rows[n, 16] = plant.energy_at(data.qpos, data.qvel)
            rows[n, 17] = plant.loop_gap_at(data.qpos)
            if n < steps:
                mujoco.mj_step(model, data)
                if data.warning.number.any():
                    raise SimulationError(
                        f"MuJoCo warned in the step at t = {data.time:.4f} s; the law's last "
                        f"torque was {data.ctrl.tolist()} N·m"
                    )
    finally:
        mujoco.set_mjcb_control(previous)
    wall = time.perf_counter() - wall
    return StageLawRun(
        plant.time_step,
        plant.integrator,
        rows[:, 0],
        rows[:, 1:4],
        rows[:, 4:7],
        rows[:, 7:10],
        rows[:, 10:13],
        rows[:, 13:16],
        rows[:, 16],
        rows[:, 17],
        wall,
    )
