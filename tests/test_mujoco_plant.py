"""The MuJoCo plant (the MJCF export stepped by MuJoCo) against the explicit model and the
Drake prototype: the same ports, the same state, the same closed loops.

Every test but the first needs the ``mujoco`` extra and is skipped, with the reason, where
it is not installed (CI installs it).
"""

import dataclasses
import sys

import numpy as np
import pytest
import yaml
from conftest import assert_scenario_error, random_states
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem

from rspm_drake.errors import ScenarioError, SimulationError
from rspm_drake.model.dynamics import (
    accelerations_unchecked,
    kinetic_energy,
    potential_energy,
    task_space_dynamics,
)
from rspm_drake.model.params import with_payload
from rspm_drake.simulation.closed_loop import ExtensionPorts, make_plant
from rspm_drake.simulation.prototype_validation import (
    FOOT,
    mujoco_stage_law_run,
    orientation_difference,
    simulate_open_loop,
)
from rspm_drake.simulation.run import main, simulate
from rspm_drake.simulation.runs import load_run, run_directory
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path
from rspm_drake.systems import controllers
from rspm_drake.systems.mujoco_plant import MUJOCO_EXTRA, MujocoRspmPlant, mujoco_available
from rspm_drake.systems.prototype import make_prototype

requires_mujoco = pytest.mark.skipif(
    not mujoco_available(), reason=f"the mujoco extra is not installed ({MUJOCO_EXTRA})"
)


def ideal_ctc(**plant_changes):
    scenario = load_scenario(paper_scenario_path("ideal"), "ctc")
    return scenario.replace(plant=dataclasses.replace(scenario.plant, **plant_changes))


def test_asking_for_mujoco_without_the_package_names_the_extra(paper, monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # "import mujoco" raises ImportError
    with pytest.raises(ScenarioError, match=r"pip install -e '\.\[mujoco\]'"):
        make_plant("mujoco", paper)
    assert not mujoco_available()


# -- the plant at a state ---------------------------------------------------------------------
@requires_mujoco
def test_outputs_at_an_assembled_state_match_the_prototype_and_the_explicit_model(paper):
    mujoco = pytest.importorskip("mujoco")
    plant = MujocoRspmPlant(paper)
    prototype = make_prototype(paper)
    context, prototype_context = plant.CreateDefaultContext(), prototype.CreateDefaultContext()
    probe = mujoco.MjData(plant.model)
    mp_body = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "mp")
    plant_context = prototype.plant_context(prototype_context)
    for x, xdot in zip(*random_states(seed=11, n=5), strict=True):
        plant.set_initial_state(context, x, xdot)
        prototype.set_initial_state(prototype_context, x, xdot)
        state = plant.get_state_output_port().Eval(context)
        assert_allclose(state, np.concatenate([x, xdot]), atol=1e-12)
        for port in ("state", "actuated_state"):
            assert_allclose(
                plant.GetOutputPort(port).Eval(context),
                prototype.GetOutputPort(port).Eval(prototype_context),
                atol=1e-12,
            )
        # The MP's pose as MuJoCo computes it from qpos is the prototype's (and Q(x)).
        probe.qpos[:] = plant.mujoco_state(context)[0]
        mujoco.mj_kinematics(plant.model, probe)
        R_WM_drake = prototype.plant.EvalBodyPoseInWorld(
            plant_context, prototype.tree.bodies["mp"]
        ).rotation()
        assert_allclose(probe.xmat[mp_body].reshape(3, 3), R_WM_drake.matrix(), atol=1e-12)
        assert plant.get_loop_error_output_port().Eval(context)[0] < 1e-12
        explicit = kinetic_energy(paper, x, xdot) + potential_energy(paper, x)
        assert plant.mechanical_energy(context) == pytest.approx(explicit, rel=1e-12)
        assert prototype.mechanical_energy(prototype_context) == pytest.approx(explicit, rel=1e-12)


@requires_mujoco
def test_the_foot_rides_on_the_mp_as_in_the_explicit_model_with_the_payload(paper):
    plant = MujocoRspmPlant(paper, payload=FOOT)
    merged = with_payload(paper, *FOOT)
    context = plant.CreateDefaultContext()
    for x, xdot in zip(*random_states(seed=12, n=3), strict=True):
        plant.set_initial_state(context, x, xdot)
        explicit = kinetic_energy(merged, x, xdot) + potential_energy(merged, x)
        assert plant.mechanical_energy(context) == pytest.approx(explicit, rel=1e-12)


@requires_mujoco
@pytest.mark.parametrize("integrator", ["rk4", "implicitfast"])
def test_one_step_accelerates_as_the_explicit_model_under_each_input(paper, integrator):
    """tau, the joint disturbance (added to tau) and the MP moment (world frame, about O)."""
    time_step = 1e-5
    x, xdot = np.radians([8.0, -6.0, 4.0]), np.array([0.3, -0.2, 0.1])
    tau = task_space_dynamics(paper, x, xdot)[2] + np.array([0.2, -0.1, 0.05])
    disturbance, moment = np.array([0.05, 0.1, -0.08]), np.array([0.3, -0.2, 0.4])
    plant = MujocoRspmPlant(paper, time_step=time_step, integrator=integrator)

    def stepped(tau, disturbance=None, moment=None):
        context = plant.CreateDefaultContext()
        plant.set_initial_state(context, x, xdot)
        plant.get_tau_input_port().FixValue(context, tau)
        if disturbance is not None:
            plant.get_joint_disturbance_input_port().FixValue(context, disturbance)
        if moment is not None:
            plant.get_platform_moment_input_port().FixValue(context, moment)
        next_state = plant.EvalUniquePeriodicDiscreteUpdate(context).get_vector().value()
        context.SetDiscreteState(next_state)
        return plant.get_state_output_port().Eval(context).copy()

    after = stepped(tau, disturbance, moment)
    xddot = accelerations_unchecked(paper, x, xdot, tau + disturbance, moment)
    assert_allclose((after[3:] - xdot) / time_step, xddot, rtol=2e-3, atol=2e-3)
    assert_array_equal(stepped(tau + disturbance, None, moment), after)
    without_moment = accelerations_unchecked(paper, x, xdot, tau + disturbance, np.zeros(3))
    assert np.abs(xddot - without_moment).max() > 1.0  # the moment test is not vacuous


# -- failures ---------------------------------------------------------------------------------
class LateNan(LeafSystem):
    """A torque that turns NaN after 0.1 s (a term that diverged)."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort(
            "torque", 3, self._calc, prerequisites_of_calc={self.time_ticket()}
        )

    def _calc(self, context, output):
        output.SetFromVector(np.full(3, np.nan) if context.get_time() > 0.1 else np.zeros(3))


def late_nan(builder, loop):
    return ExtensionPorts(torque=[builder.AddSystem(LateNan()).get_output_port()])


@requires_mujoco
def test_a_non_finite_torque_ends_the_run_unstable_naming_the_inputs():
    result = simulate(ideal_ctc(), duration_s=0.3, plant="mujoco", extensions=[late_nan])
    assert not result.stable
    assert 0.1 <= result.verdict.end_time_s < 0.11
    assert "the MuJoCo plant's inputs are not finite" in result.verdict.reason
    assert np.all(np.isfinite(result.x)) and np.all(np.isfinite(result.tau))


@requires_mujoco
@pytest.mark.parametrize(("torque", "warning"), [(1e9, "BADQACC"), (1e11, "BADCTRL")])
def test_what_mujoco_would_reset_or_drop_stops_the_run_instead(
    paper, torque, warning, tmp_path, monkeypatch
):
    """Finite but absurd torques: an acceleration over 1e10 (MuJoCo resets the state to
    qpos0) or a control over 1e10 (MuJoCo zeroes it); MuJoCo only warns."""
    monkeypatch.chdir(tmp_path)  # MuJoCo also appends its warning to ./MUJOCO_LOG.TXT
    plant = MujocoRspmPlant(paper)
    context = plant.CreateDefaultContext()
    plant.get_tau_input_port().FixValue(context, np.full(3, torque))
    with pytest.raises(SimulationError, match=f"mjWARN_{warning}"):
        Simulator(plant, context).AdvanceTo(0.01)


@requires_mujoco
def test_a_loop_gap_over_the_limit_stops_the_run(paper):
    plant = MujocoRspmPlant(paper, loop_error_limit=1e-13)
    context = plant.CreateDefaultContext()
    plant.get_tau_input_port().FixValue(context, np.array([0.9, 0.4, 0.6]))
    with pytest.raises(SimulationError, match=r"loop closure lost at t = 0\.0050 s"):
        Simulator(plant, context).AdvanceTo(0.1)


# -- convergence to the explicit model -----------------------------------------------------------
def observed_orders(errors, time_steps):
    return [
        np.log(errors[k] / errors[k + 1]) / np.log(time_steps[k] / time_steps[k + 1])
        for k in range(len(errors) - 1)
    ]


@requires_mujoco
def test_with_the_law_at_every_stage_rk4_converges_at_second_order_implicitfast_at_first(paper):
    """The ODE of the validation's continuous law: RK4's order is capped at 2 by the loop
    constraints, critically damped springs whose time constant is 2 steps (their gap and
    the pose error they cause scale with the step squared)."""
    time_steps = (1e-3, 5e-4, 2.5e-4)
    reference = simulate_open_loop(paper, plant="explicit", duration_s=0.5)
    for integrator, order in (("rk4", 2.0), ("implicitfast", 1.0)):
        runs = [
            mujoco_stage_law_run(paper, time_step=h, integrator=integrator, duration_s=0.5)
            for h in time_steps
        ]
        errors = [orientation_difference(reference, run)[1].max() for run in runs]
        gaps = [run.loop_error.max() for run in runs]
        assert_allclose(observed_orders(errors, time_steps), order, atol=0.15)
        assert_allclose(observed_orders(gaps, time_steps), 2.0, atol=0.15)
    assert np.degrees(errors[1]) < 0.05 and gaps[1] < 10e-6  # the prototype's targets


@requires_mujoco
def test_with_the_law_held_implicitfast_and_the_prototype_agree_better_than_with_explicit(paper):
    """The law held over each 1 ms step, as a discrete plant holds its inputs: implicitfast
    and SAP are both semi-implicit first-order steps and make nearly the same error; RK4's
    loop gap is far below implicitfast's."""
    options = dict(time_step=1e-3, duration_s=0.5)
    reference = simulate_open_loop(paper, plant="explicit", duration_s=0.5)
    prototype = simulate_open_loop(paper, plant="prototype", **options)
    held = {
        integrator: simulate_open_loop(
            paper, plant="mujoco", mujoco_integrator=integrator, **options
        )
        for integrator in ("implicitfast", "rk4")
    }
    to_explicit = orientation_difference(reference, held["implicitfast"])[1].max()
    to_prototype = orientation_difference(prototype, held["implicitfast"])[1].max()
    assert to_prototype < to_explicit / 5.0
    assert held["rk4"].loop_error.max() < held["implicitfast"].loop_error.max() / 100.0


@requires_mujoco
def test_the_closed_loop_converges_to_the_explicit_plant(monkeypatch):
    """The scenario's CTC at 1 kHz on MuJoCo and on the explicit plant (tight accuracy).

    The controllers tick 1 us before each sample and the desired trajectory is evaluated
    there, while a discrete plant still holds its state of the sample: a 1 us offset of the
    reference (~4e-5°) that the continuous plant does not see. With the lead at 1 ns that
    floor is gone: implicitfast converges at its order, 1; RK4 is far closer, and converges
    at first order too (MuJoCo's velocities carry a first-order error at each torque step,
    which the law's velocity feedback passes on).
    """
    monkeypatch.setattr(controllers, "SAMPLE_LEAD_S", 1e-9)
    reference = simulate(ideal_ctc(kind="explicit", integrator_accuracy=1e-10), duration_s=0.5)
    time_steps = (1e-3, 5e-4, 2.5e-4)
    errors = {}
    for integrator in ("rk4", "implicitfast"):
        errors[integrator] = []
        for h in time_steps:
            run = ideal_ctc(kind="mujoco", time_step_s=h, mujoco_integrator=integrator)
            result = simulate(run, duration_s=0.5)
            assert result.stable and result.t.shape == reference.t.shape
            errors[integrator].append(np.abs(result.x - reference.x).max())
    assert_allclose(observed_orders(errors["implicitfast"], time_steps), 1.0, atol=0.15)
    assert min(observed_orders(errors["rk4"], time_steps)) > 0.85
    assert errors["rk4"][1] < errors["implicitfast"][1] / 100.0


# -- scenarios and the command line -------------------------------------------------------------
@requires_mujoco
def test_a_scenario_file_with_a_mujoco_plant_runs_through_simulate(tmp_path):
    data = yaml.safe_load(paper_scenario_path("disturbance").read_text())
    data["plant"] = {"kind": "mujoco", "time_step_s": 5e-4, "mujoco_integrator": "implicitfast"}
    path = tmp_path / "mujoco.yaml"
    path.write_text(yaml.safe_dump(data))
    scenario = load_scenario(path, "pc")
    assert (scenario.plant.kind, scenario.plant.mujoco_integrator) == ("mujoco", "implicitfast")
    result = simulate(scenario, duration_s=0.3)
    assert result.stable, result.verdict.reason
    explicit = simulate(scenario, duration_s=0.3, plant="explicit")
    # Same law, noise and disturbance: only the plant's integration differs (first order).
    assert np.degrees(np.abs(result.x - explicit.x).max()) < 0.05
    bad = dict(data, plant={"kind": "mujoco", "mujoco_integrator": "rk5"})
    assert_scenario_error(bad, "plant.mujoco_integrator", tmp_path)


@requires_mujoco
def test_rspm_run_writes_a_mujoco_run_folder(tmp_path):
    scenario = str(paper_scenario_path("ideal"))
    args = [scenario, "--out", str(tmp_path), "--controller", "ctc", "--no-progress"]
    assert main([*args, "--plant", "mujoco", "--duration", "0.2"]) == 0
    saved = load_run(run_directory(tmp_path, load_scenario(scenario, "ctc")))
    assert saved.scenario.plant.kind == "mujoco" and saved.stable
    assert saved.t.shape == (201,)
