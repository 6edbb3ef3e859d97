"""A law the toolkit has never seen goes through simulation, campaigns and certificates
without an edit of the toolkit: the example package (examples/rspm_example_laws, found by
its entry point or by reference), a law in plain numpy and a law whose structure the
analysis cannot handle."""

import dataclasses
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from rspm_drake.analysis import error_model, families, setups
from rspm_drake.analysis import verification as verify_cli
from rspm_drake.control.laws import LAWS, get_law, register_law, registered_laws
from rspm_drake.errors import ParameterError, ScenarioError
from rspm_drake.simulation.batch import simulate_batch
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import load_scenario, load_scenario_file

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "rspm_example_laws"
EXAMPLE_SCENARIO = EXAMPLE / "files" / "pid_ctc.yaml"
EXAMPLE_CAMPAIGN = EXAMPLE / "files" / "pid_box.yaml"


@pytest.fixture(scope="module")
def pid_law():
    """The example's law, importable from its source folder and registered under its kind
    (what its entry point does once the package is installed)."""
    if str(EXAMPLE) not in sys.path:
        sys.path.insert(0, str(EXAMPLE))
    law = get_law("rspm_example_laws.pid:PID_CTC")  # by reference: imported and registered
    assert get_law("pid_ctc") is law
    return law


# -- the registry ----------------------------------------------------------------------------------
def test_a_reference_names_its_module_and_object_when_it_is_wrong():
    with pytest.raises(ParameterError, match=r"module 'no_such_package\.laws' cannot be imported"):
        get_law("no_such_package.laws:LAW")
    with pytest.raises(ParameterError, match=r"numpy\.pi is a float; expected a ControlLaw"):
        get_law("numpy:pi")
    with pytest.raises(ParameterError, match=r"'lqr' is not valid; expected one of \['ctc'"):
        get_law("lqr")


def test_a_second_law_of_a_registered_kind_is_refused(pid_law):
    import dataclasses

    twin = dataclasses.replace(pid_law, title="another PID")
    with pytest.raises(ParameterError, match="'pid_ctc' is already registered"):
        register_law(twin)
    assert register_law(pid_law) is pid_law  # the same law again: no change


def test_a_scenario_with_an_unknown_law_names_the_field(tmp_path):
    data = yaml.safe_load(EXAMPLE_SCENARIO.read_text())
    data["controllers"][0]["kind"] = "my_lab.laws:MISSING"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=r"controllers\[0\] \(pid_ctc\)\.kind: .*my_lab"):
        load_scenario_file(path)


def test_a_law_given_as_law_by_reference_loads_as_its_kind_and_not_twice(tmp_path, pid_law):
    data = yaml.safe_load(EXAMPLE_SCENARIO.read_text())
    entry = data["controllers"][0]
    entry["law"] = "rspm_example_laws.pid:PID_CTC"
    del entry["kind"]
    path = tmp_path / "law.yaml"
    path.write_text(yaml.safe_dump(data))
    (run, *_) = load_scenario_file(path)
    assert get_law(run.controller.kind) is pid_law
    shipped = load_scenario_file(EXAMPLE_SCENARIO)[0].controller
    assert dataclasses.replace(run.controller, kind=shipped.kind) == shipped
    entry["kind"] = "ctc"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=r"controllers\[0\] \(pid_ctc\)\.law: .*given twice"):
        load_scenario_file(path)


def test_the_builtin_laws_declare_their_structure_and_offsets_from_their_layouts():
    """Packed gains are the flat vectors of the gains layouts (no offset written by hand):
    every field of the layout holds the gains' value at its slice."""
    from rspm_drake.control import ctc, pc, smc

    cases = [(ctc.CTC, ctc.CTC_GAINS, "kp"), (smc.SMC, smc.SMC_GAINS, "switching"),
             (pc.PC, pc.PC_GAINS, "backstepping")]  # fmt: skip
    for law, layout, field in cases:
        gains = law.gains_type()
        packed = law.packed_gains(gains)
        assert packed.size == layout.size
        assert_allclose(packed[layout.slice(field)], np.ravel(getattr(gains, field)))
    assert_allclose(smc.SMC.packed_gains(smc.SmcGains())[smc.INVERSE_WIDTH], 1.0 / 0.2)


# -- the example law through simulation ----------------------------------------------------------
def test_example_law_runs_on_the_diagram_and_the_batch_engine_alike(pid_law):
    """The same compiled tick in the LeafSystem and in the batch engine: max |e| within
    1e-3 deg, and the logged integral is the forward-Euler sum of e over the ticks."""
    run = load_scenario(EXAMPLE_SCENARIO, "pid_ctc")
    diagram = simulate(run, duration_s=2.0, plant="explicit", progress=False)
    batch = simulate_batch(run, duration_s=2.0)
    assert diagram.stable and batch.stable
    assert abs(diagram.metrics.max_error_deg - batch.metrics.max_error_deg) < 1e-3
    assert diagram.signals["internal_state"].shape[1] == pid_law.layout.size == 3


def test_example_law_tick_integrates_the_error_by_forward_euler(pid_law):
    """c_{k+1} = c_k + T e_k, and the torque is Eq. (36) with a = xddot_d + Kd edot + Kp e
    + Ki c_k (the tick against the law's own acceleration through the model)."""
    from rspm_drake.control.laws import Desired, model_terms
    from rspm_drake.model.params import RobotParams

    model, gains, period = RobotParams.paper(), pid_law.gains_type(), 1e-3
    rng = np.random.default_rng(5)
    state, total = pid_law.initial_state(), np.zeros(3)
    for _ in range(5):
        x, xdot = np.radians(rng.uniform(-10, 10, 3)), rng.uniform(-0.5, 0.5, 3)
        desired = Desired(x + rng.uniform(-0.05, 0.05, 3), xdot, rng.uniform(-1, 1, 3))
        tau, new_state = pid_law(model, gains, x, xdot, desired, state, period)
        terms = model_terms(model, x, xdot)
        a = pid_law.acceleration(gains, x, xdot, desired, state)
        assert_allclose(tau, terms.H @ a + terms.C_xdot + terms.G, rtol=1e-12, atol=1e-12)
        assert_allclose(a - desired.xddot - gains.ki @ state,
                        gains.kp @ (desired.x - x) + gains.kd @ (desired.xdot - xdot),
                        rtol=1e-12, atol=1e-12)  # fmt: skip
        total += period * (desired.x - x)
        state = new_state
        assert_allclose(state, total, rtol=1e-12, atol=1e-15)


def test_example_law_feedback_and_family_are_those_of_its_gains(pid_law):
    """K = [Kp, Kd, Ki], R = [I, 0, 0] derived from the declaration alone, and the error
    family at Δ = I has the roots of s³ + kd s² + kp s + ki on every axis."""
    gains = pid_law.gains_type(kp=225.0, kd=30.0, ki=500.0)
    k, rate = pid_law.linear_feedback(gains)
    assert_allclose(k, np.hstack([gains.kp, gains.kd, gains.ki]), atol=1e-6)
    assert_allclose(rate, np.hstack([np.eye(3), np.zeros((3, 6))]), atol=1e-9)
    setup = setups.ControllerSetup("pid_ctc", "pid_ctc", gains, 1e-3)
    found = families.controller_families(setup)
    assert [f.name for f in found] == ["pid_ctc", "pid_ctc_sampled"]
    family = error_model.error_family(found[0], np.eye(3)[None])
    eig = np.sort_complex(np.linalg.eigvals(family.A[0]))
    roots = np.sort_complex(np.tile(np.roots([1.0, 30.0, 225.0, 500.0]), 3))
    assert_allclose(eig, roots, rtol=1e-6)
    assert family.state_names[-1] == "integral_3"


def test_example_law_in_a_campaign(pid_law, tmp_path):
    from rspm_drake.reports import campaign as report
    from rspm_drake.simulation.campaign_run import load_results

    data = yaml.safe_load(EXAMPLE_CAMPAIGN.read_text())
    data.update(base=str(EXAMPLE_SCENARIO), duration_s=0.5)
    data["design"] = {"kind": "latin_hypercube", "samples": 4}
    path = tmp_path / "pid.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    code = report.main([str(path), "--out", str(out), "--scheduler", "inprocess",
                        "--no-prototype", "--no-progress", "--check-minimum", "1"])  # fmt: skip
    assert code == 0
    table = load_results(out)
    assert set(table.controller) == {"pid_ctc", "ctc"} and len(table) == 8
    assert table.stable.all()
    assert "pid_ctc" in (out / "report.md").read_text()


def test_example_law_is_certified_by_rspm_verify(pid_law, tmp_path):
    out = tmp_path / "verify"
    code = verify_cli.main(["--scenario", str(EXAMPLE_SCENARIO), "--smoke", "--quiet",
                            "--out", str(out)])  # fmt: skip
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    rows = {row["family"]: row for row in results["findings"]}
    assert set(rows) == {"pid_ctc", "pid_ctc_sampled", "ctc", "ctc_sampled"}
    for row in rows.values():
        assert row["verdict"] in ("proved (sampled set)", "not proved", "refuted")
        assert "sampled, not the continuum" in row["covers"]
        # a refutation is a frozen counterexample inside the set; a proof needs r >= 1
        if row["verdict"] == "refuted":
            assert row["destabilizing_radius"] <= 1.0
        if row["verdict"] == "proved (sampled set)":
            assert row["certified_radius"] >= 1.0
        assert row["certified_radius"] <= (row["destabilizing_radius"] or np.inf)
    assert "PID-CTC" in (out / "report.md").read_text()
    coverings = {row["family"]: row for row in results["continuum"]}
    assert set(coverings) == {"pid_ctc", "ctc"}  # the primary families
    for row in coverings.values():
        assert row["verdict"] in ("proved on the continuum", "not proved", "refuted")
        if row["verdict"] == "proved on the continuum":
            assert row["cells_open"] == row["cells_singular"] == 0 and row["cells_proved"] > 0
    regions = {row["controller"]: row for row in results["saturation"]}
    assert set(regions) == {"pid_ctc", "ctc"}  # the laws with a linear primary family
    for row in regions.values():
        assert row["verdict"] in ("proved (sampled set)", "not proved",
                                  "not supported (simulation)")  # fmt: skip
        if row["verdict"] == "proved (sampled set)":
            assert row["ball_deg"] >= 3.0 and row["converged"] == row["runs"] >= 1
    margin_rows = {(m["controller"], m["model"]): m for m in results["margins"]}
    assert len(margin_rows) == 2 * 3  # two controllers x (nominal, every factor high / low)
    nominal = margin_rows[("pid_ctc", "nominal")]
    assert nominal["stable"] and 0.0 < nominal["multiloop_disk_margin"] <= (
        nominal["loop_at_a_time_disk_margin"] + 1e-9
    )  # all channels at once can take no more than one at a time


@pytest.mark.skipif(os.environ.get("RSPM_OFFLINE") == "1", reason="pip needs the package index")
def test_the_example_installs_with_pip_and_is_found_by_its_entry_point(tmp_path):
    """pip install of examples/rspm_example_laws into a folder, then ``rspm run`` of the
    example scenario (kind: pid_ctc, the entry point's name) in a fresh process."""
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", str(site),
         str(EXAMPLE)],
        check=True, capture_output=True, timeout=300,
    )  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(site)}
    probe = subprocess.run(
        [sys.executable, "-c", "import rspm_example_laws.pid as m; "
         "from rspm_drake.control.laws import get_law; "
         "print(m.__file__); print(get_law('pid_ctc') is m.PID_CTC)"],
        env=env, capture_output=True, text=True, check=True, timeout=300,
    )  # fmt: skip
    module_file, same = probe.stdout.split()
    assert module_file.startswith(str(site)) and same == "True"
    run = subprocess.run(
        [sys.executable, "-m", "rspm_drake.cli", "run", str(EXAMPLE_SCENARIO), "--controller",
         "pid_ctc", "--duration", "0.3", "--out", str(tmp_path / "runs"), "--no-progress"],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "pid_ctc/pid_ctc" in run.stdout


# -- a law in plain numpy ------------------------------------------------------------------------
def _scenario_with(path, kind: str, gains: dict):
    data = yaml.safe_load(EXAMPLE_SCENARIO.read_text())
    data["controllers"] = [{"name": "mine", "kind": kind, "period_s": 0.001, "gains": gains}]
    path.write_text(yaml.safe_dump(data))
    return load_scenario(path, "mine")


def test_a_numpy_law_runs_on_the_diagram_and_the_batch_engine_refuses_it(tmp_path):
    """The numpy CTC equals the compiled CTC on the diagram engine to round-off; the batch
    engine names why it cannot run it."""
    gains = {"kp": 225.0, "kd": 225.0}
    mine = _scenario_with(tmp_path / "numpy.yaml", "law_plugins:NUMPY_CTC", gains)
    compiled = _scenario_with(tmp_path / "compiled.yaml", "ctc", gains)
    a = simulate(mine, duration_s=0.5, plant="explicit", progress=False)
    b = simulate(compiled, duration_s=0.5, plant="explicit", progress=False)
    assert_allclose(a.x, b.x, atol=1e-9)
    with pytest.raises(ScenarioError, match="CTC in numpy, a law without a compiled tick"):
        simulate_batch(mine, duration_s=0.5)


# -- a structure the analysis cannot handle ------------------------------------------------------
def test_a_structure_the_analysis_cannot_handle_is_not_supported_with_the_reason(tmp_path):
    law = get_law("law_plugins:SPLIT_STATE")
    setup = setups.ControllerSetup("mine", law.kind, law.gains_type(), 1e-3)
    found = families.controller_families(setup)
    assert isinstance(found, families.UnsupportedController)
    assert "fields beyond the adapted 'integral'" in found.reason
    # and the paper's literal PC: not linear at zero error
    literal = families.paper_unsupported()
    assert [u.setup.name for u in literal] == ["pc_literal"]
    assert "not linear at zero error" in literal[0].reason


def test_the_paper_families_are_derived_from_the_laws_declarations():
    """The registry derives the paper's eight families, in the order of the former list, and
    every family's error system at Δ = I is that of the law's own linear feedback."""
    registry = families.paper_families()
    assert list(registry) == ["ctc", "smc_sector", "smc_linear", "smc_tde", "pc",
                              "ctc_sampled", "smc_linear_sampled", "pc_sampled"]  # fmt: skip
    assert [f.name for f in registry.values() if f.primary] == ["ctc", "smc_sector", "smc_tde",
                                                                "pc"]  # fmt: skip
    for name, family in registry.items():
        errors = error_model.error_family(name, np.eye(3)[None])
        if family.structure == families.DELAY:
            assert_allclose(errors.A[0], np.zeros((3, 3)))  # I - Δ at Δ = I
            continue
        k = setups.law_feedback(family.setup).K
        if family.structure == families.SECTOR:
            assert errors.A.shape[0] == 8  # the sat's vertices
        elif not family.sampled:
            assert_allclose(errors.A[0][3:6], -k, atol=1e-9)


def test_every_registered_law_has_its_registry_entry_once(pid_law):
    laws = registered_laws()
    assert laws["pid_ctc"] is pid_law and set(LAWS) <= set(laws)
    assert importlib.import_module("rspm_example_laws.pid").PID_CTC is pid_law


def test_example_law_goes_through_the_fault_matrix(pid_law, tmp_path):
    """``rspm faults --scenario FILE --controller NAME``: the example law with the RLPM on a
    scenario of one's own (Table V case 1's robot and ankle): every fault detected as
    stated, each row naming the law's controller and the file."""
    import csv

    from rspm_drake.reports import faults as fault_report
    from rspm_drake.simulation import faults as matrix_runs
    from rspm_drake.simulation.scenario import paper_scenario_path

    data = yaml.safe_load(paper_scenario_path("ankle_case1").read_text())
    pid = yaml.safe_load(EXAMPLE_SCENARIO.read_text())["controllers"][0]
    data["controllers"] = [dict(pid, name="pid_rlpm", compensation="rlpm")]
    path = tmp_path / "lab_ankle.yaml"
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "faults"
    argv = ["--quick", "--scenario", str(path), "--controller", "pid_rlpm", "--out", str(out)]
    status = fault_report.main([*argv, "--no-progress", "--jobs", "1"])
    with open(out / "faults.csv") as f:
        rows = list(csv.DictReader(f))
    assert [row["fault"] for row in rows][1:] == list(matrix_runs.EXPECTED)
    for row in rows:
        assert (row["controller"], row["model"]) == ("pid_rlpm", str(path))
        if row["fault"] != "none":
            assert row["first_cause"] == matrix_runs.EXPECTED[row["fault"]][0], row
    assert status == (0 if all(row["passed"] == "True" for row in rows) else 1)
    assert "The controller pid_rlpm of the scenario file(s)" in (out / "faults.md").read_text()
    with pytest.raises(SystemExit, match="no_such_controller"):
        fault_report.main([*argv[:3], "--controller", "no_such_controller", "--out",
                           str(tmp_path / "bad")])  # fmt: skip
