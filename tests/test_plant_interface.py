"""The one plant interface (``systems.plant.RspmPlant``) and the builder that wires by it.

Every plant kind is an ``RspmPlant`` whose Drake ports are the interface's ports plus the
optional ones it declares (and its ``.. pydrake_system::`` block lists exactly those); every
plant starts at the same (x, xdot) and energy from ``set_initial_state``; the closed-loop
builder connects the optional inputs only when something drives them and offers the
``loop_error`` log only for a plant that has the port.
"""

import inspect
import textwrap

import numpy as np
import pytest
import yaml
from conftest import random_states
from numpy.testing import assert_allclose
from pydrake.systems.framework import DiagramBuilder

from rspm_drake.errors import WorkspaceError
from rspm_drake.model import kinematics
from rspm_drake.model.dynamics import kinetic_energy, potential_energy
from rspm_drake.simulation.closed_loop import add_scenario_closed_loop, make_plant
from rspm_drake.simulation.scenario import load_scenario_file, paper_scenario_path
from rspm_drake.systems.mujoco_plant import MUJOCO_EXTRA, mujoco_available
from rspm_drake.systems.plant import (
    INPUT_PORTS,
    OPTIONAL_OUTPUT_PORTS,
    OUTPUT_PORTS,
    RspmPlant,
)

KINDS = [
    "explicit",
    "prototype",
    pytest.param(
        "mujoco",
        marks=pytest.mark.skipif(
            not mujoco_available(), reason=f"the mujoco extra is not installed ({MUJOCO_EXTRA})"
        ),
    ),
]
# The plants of closed chains have both optional outputs; the explicit model has neither.
EXPECTED_OPTIONAL = {
    "explicit": (),
    "prototype": ("loop_error", "plant_state"),
    "mujoco": ("loop_error", "plant_state"),
}


def port_names(system) -> tuple[list[str], list[str]]:
    inputs = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    outputs = [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]
    return inputs, outputs


def pydrake_system_block(cls) -> dict:
    """The ``.. pydrake_system::`` block of ``cls``'s docstring, as YAML."""
    lines = inspect.cleandoc(cls.__doc__).splitlines()
    start = lines.index(".. pydrake_system::") + 1
    block = []
    for line in lines[start:]:
        if line and not line.startswith(" "):
            break
        block.append(line)
    return yaml.safe_load(textwrap.dedent("\n".join(block)))


@pytest.mark.parametrize("kind", KINDS)
def test_each_plant_has_exactly_the_interface_ports_and_the_optional_ones_it_declares(paper, kind):
    plant = make_plant(kind, paper)
    assert isinstance(plant, RspmPlant)
    assert tuple(plant.optional_output_ports) == EXPECTED_OPTIONAL[kind]
    assert set(plant.optional_output_ports) <= set(OPTIONAL_OUTPUT_PORTS)
    inputs, outputs = port_names(plant)
    assert inputs == list(INPUT_PORTS)
    assert outputs == [*OUTPUT_PORTS, *plant.optional_output_ports]
    for name in OPTIONAL_OUTPUT_PORTS:
        assert getattr(plant, f"has_{name}_output_port")() == plant.HasOutputPort(name)
    getters = {
        "tau": plant.get_tau_input_port,
        "joint_disturbance": plant.get_joint_disturbance_input_port,
        "platform_moment": plant.get_platform_moment_input_port,
        "state": plant.get_state_output_port,
        "actuated_state": plant.get_actuated_state_output_port,
        "loop_error": plant.get_loop_error_output_port,
        "plant_state": plant.get_plant_state_output_port,
    }
    for name, getter in getters.items():
        if name in (*INPUT_PORTS, *OUTPUT_PORTS, *plant.optional_output_ports):
            assert getter().get_name() == name
        else:
            with pytest.raises(LookupError, match=f"{type(plant).__name__} has no '{name}'"):
                getter()
    block = pydrake_system_block(type(plant))
    assert block["input_ports"] == inputs
    assert block["output_ports"] == outputs


@pytest.mark.parametrize("kind", KINDS)
def test_every_plant_starts_at_the_same_state_and_energy(paper, kind):
    plant = make_plant(kind, paper)
    context = plant.CreateDefaultContext()
    for x, xdot in zip(*random_states(seed=21, n=3), strict=True):
        plant.set_initial_state(context, x, xdot)
        assert_allclose(plant.get_state_output_port().Eval(context), [*x, *xdot], atol=1e-12)
        state = kinematics.kinematic_state(paper, x, xdot)
        assert_allclose(
            plant.get_actuated_state_output_port().Eval(context),
            [*state.theta, *state.theta_dot],
            atol=1e-12,
        )
        energy = kinetic_energy(paper, x, xdot) + potential_energy(paper, x)
        assert plant.mechanical_energy(context) == pytest.approx(energy, rel=1e-12)
        # Started from the actuated angles instead, the plant reaches the same (x, xdot).
        plant.set_initial_actuated_state(context, state.theta, state.theta_dot)
        assert_allclose(plant.get_state_output_port().Eval(context), [*x, *xdot], atol=1e-9)


@pytest.mark.parametrize("kind", KINDS)
def test_assembled_state_refuses_a_pose_outside_the_operating_box(paper, kind):
    plant = make_plant(kind, paper)
    with pytest.raises(WorkspaceError):
        plant.assembled_state(np.radians([45.0, 45.0, 45.0]), box_deg=30.0)


def test_the_explicit_plant_starts_unchecked_where_its_assembled_state_refuses(paper):
    """The explicit model integrates x itself: a start outside the box is kept as given."""
    plant = make_plant("explicit", paper)
    x, xdot = np.radians([45.0, 0.0, 0.0]), np.zeros(3)
    with pytest.raises(WorkspaceError):
        plant.assembled_state(x, xdot, box_deg=30.0)
    context = plant.CreateDefaultContext()
    plant.set_initial_state(context, x, xdot)
    assert_allclose(plant.get_state_output_port().Eval(context), [*x, *xdot], atol=0.0)


def scenario_run(name: str, kind: str):
    return load_scenario_file(paper_scenario_path(name))[0].with_plant(kind)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(
    ("scenario", "driven"),
    [
        ("ideal", ()),
        ("disturbance", ("joint_disturbance",)),
        ("ankle_case1", ("platform_moment",)),
    ],
)
def test_the_builder_wires_the_plant_by_its_interface(kind, scenario, driven):
    builder = DiagramBuilder()
    loop = add_scenario_closed_loop(builder, scenario_run(scenario, kind))
    plant = loop.plant
    assert isinstance(plant, RspmPlant)
    assert builder.IsConnectedOrExported(plant.get_tau_input_port())
    for name, port in (
        ("joint_disturbance", plant.get_joint_disturbance_input_port()),
        ("platform_moment", plant.get_platform_moment_input_port()),
    ):
        assert builder.IsConnectedOrExported(port) == (name in driven), name
        assert (getattr(loop, name) is not None) == (name in driven), name
    ports = loop.loggable_ports()
    assert ("loop_error" in ports) == plant.has_loop_error_output_port()
    if plant.has_loop_error_output_port():
        assert ports["loop_error"].get_system() is plant
        assert ports["loop_error"].get_name() == "loop_error"
        loop.add_loggers(builder, 0.01, ("loop_error",))
    else:
        with pytest.raises(ValueError, match="loop_error"):
            loop.add_loggers(builder, 0.01, ("loop_error",))
    assert ports["state"].get_system() is plant
    assert ports["actuated_state"].get_system() is plant
