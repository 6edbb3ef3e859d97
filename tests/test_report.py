"""``rspm verify``: never overwrites silently, writes atomically, and says what it found."""

import csv
import dataclasses
import json
import math
import sys
import types

import control.exception
import control.margins
import pytest

from rspm_drake.analysis import findings, margins
from rspm_drake.analysis import report as words
from rspm_drake.analysis import verification as report
from rspm_drake.model.params import RobotParams


def test_refuses_a_non_empty_out_before_running(tmp_path, capsys):
    out = tmp_path / "verify"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert report.main(["--out", str(out), "--quick", "--quiet"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["verify"]  # no staging left


def test_refuses_an_out_that_is_a_file(tmp_path):
    out = tmp_path / "report.md"
    out.write_text("x")
    with pytest.raises(FileExistsError, match="not a directory"):
        report.write_report(None, out, overwrite=True)  # refused before any use of the results


@pytest.fixture(scope="module")
def quick_results():
    return report.run_verification(report.VerifyConfig.quick(), quiet=True)


SECTIONS = (
    "## Verdicts",
    "## Misprints found",
    "## 1. Eq. (50)",
    "## 2. V_C of Eq. (51)",
    "## 3. Certified robustness",
    "## 3b. Certificates on the continuum",
    "## 4. Ultimate error bound vs simulation",
    "## 5. Margins of the linearized loops: continuous and sampled",
    "## 6. SDP log and timing",
)


def test_quick_verify_report_has_its_sections_and_every_sdp_is_rechecked(tmp_path, quick_results):
    """Smoke test of run_verification(VerifyConfig.quick()) + write_report (default suite)."""
    out = report.write_report(quick_results, tmp_path / "verify")
    text = (out / "report.md").read_text()
    positions = [text.find(heading) for heading in SECTIONS]
    assert all(p >= 0 for p in positions) and positions == sorted(positions)
    # every Markdown table keeps its shape (no stray "|" inside a cell)
    tables, current = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            current.append(line.count("|"))
        elif current:
            tables.append(current)
            current = []
    assert len(tables) >= 8
    assert all(len(set(table)) == 1 for table in tables)
    # the sampled margins, the explicit-plant validation and V_C on real runs are in it
    assert "sampled: max abs z" in text and "PM sampled (°)" in text
    assert "explicit max ‖e‖ (°)" in text
    assert "V_C along PC runs of the full explicit model" in text
    with (out / "sdp_log.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(quick_results.sdp_records()) > 0
    for row in rows:
        assert row["solver"] == "CLARABEL"
        recheck = float(row["recheck"])  # recorded for every solve
        assert not math.isnan(recheck)
        if row["status"] in ("optimal", "optimal_inaccurate"):
            assert math.isfinite(recheck)  # an accepted status was re-checked in numpy
    with (out / "covering_log.csv").open() as f:
        log = list(csv.DictReader(f))
    assert log and all(int(row["proved"]) <= int(row["cells"]) for row in log)
    data = json.loads((out / "results.json").read_text())
    assert data["printed_equation_has_pd_solution"] is False
    assert data["continuum"]["cells_enclosed"] > 0
    assert data["error_model_validation"] and data["vc_increasing_share_real_runs"]
    # the multiloop disk margins beside the loop-at-a-time ones, with the worst corner
    assert "worst corner: multiloop α (disk GM, PM at ω)" in text
    multiloop = data["multiloop_disk_margins"]
    assert multiloop["computed"] == margins.slycot_importable()
    assert {(x["controller"], x["loop"]) for x in multiloop["loops"]} >= {("ctc", "sampled")}


def test_without_slycot_the_report_says_so_and_the_rest_runs(monkeypatch, quick_results):
    """The margins stage as it runs where slycot is not installed, rendered into the quick
    report: one sentence says why there are no multiloop margins; the loop-at-a-time
    margins, the worst corner (by them) and every other section are still there."""
    monkeypatch.setitem(sys.modules, "slycot", None)
    monkeypatch.setattr(control.margins, "ab13md", None)
    monkeypatch.setattr(control.exception, "slycot_installed", False)
    config = report.VerifyConfig(
        margin_times=(4.0,), margin_models=("upper_bound",), margin_controllers=("ctc",)
    )
    without = report.analyse_margins(config, RobotParams.paper(), quiet=True)
    assert without.multiloop_note == margins.SLYCOT_MISSING
    assert len(without.corners) == 4 and len(without.corner_rows) == 3
    found = findings.multiloop_margins(without)
    assert not found.computed and found.worst_by == "loop-at-a-time"
    for loop in found.margins:
        assert loop.worst_corner.multiloop is None and loop.worst_corner.loop_at_a_time > 0.0
        severities = [corner.severity for corner in loop.corners]
        assert loop.worst_corner.severity == min(severities) and len(severities) == 4
    text = words.render_markdown(dataclasses.replace(quick_results, margins=without))
    sentence = "Multiloop disk margins not computed: slycot is not importable (pip install "
    assert sentence + "'slycot>=0.7')." in text
    positions = [text.find(heading) for heading in SECTIONS]
    assert all(p >= 0 for p in positions) and positions == sorted(positions)


@pytest.mark.slow
def test_quick_verify_writes_the_report_and_replaces_only_when_asked(tmp_path, quick_results):
    out = tmp_path / "verify"
    report.write_report(quick_results, out)
    names = {p.name for p in out.iterdir()}
    assert {"report.md", "sdp_log.csv", "results.json", "fig_vc.png", "fig_radius.png",
            "fig_bounds.png", "fig_runs.png", "fig_eigenvalues.png"} <= names  # fmt: skip
    text = (out / "report.md").read_text()
    for heading in ("## Verdicts", "## Misprints", "Eq. (50)", "Certified robustness",
                    "Ultimate error bound", "Margins", "SDP log"):  # fmt: skip
        assert heading in text
    data = json.loads((out / "results.json").read_text())
    assert data["printed_equation_has_pd_solution"] is False
    verdict = {v["claim"][:22]: v["verdict"] for v in data["verdicts"]}
    assert verdict["Eq. (50) as printed (B"] == "refuted"
    log = (out / "sdp_log.csv").read_text().splitlines()
    assert log[0].startswith("group,name,solver,status,solve_time_s")
    assert all(",CLARABEL," in line for line in log[1:])
    with pytest.raises(FileExistsError):
        report.write_report(quick_results, out)
    (out / "stale.txt").write_text("old")
    report.write_report(quick_results, out, overwrite=True)
    assert not (out / "stale.txt").exists() and (out / "report.md").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["verify"]


@pytest.mark.slow
def test_every_bound_is_at_least_every_simulation(quick_results):
    for comparison in quick_results.bounds.comparisons.values():
        for value in comparison.simulated.values():
            assert value <= comparison.ellipsoid.bound


def test_a_second_verify_with_the_same_code_and_config_reuses_the_report(tmp_path, monkeypatch):
    """``cached_report``: the first call computes and stores, the second restores the same
    folder without computing, and a changed configuration (another seed) is a miss."""
    monkeypatch.setenv("RSPM_CACHE_DIR", str(tmp_path / "cache"))
    computed = []

    def run(config, quiet):
        computed.append(config.seed)
        return types.SimpleNamespace(timings={})

    def write(results, out, overwrite=False):
        out.mkdir(parents=True, exist_ok=overwrite)
        (out / "report.md").write_text(f"report {len(computed)}")
        return out

    monkeypatch.setattr(report, "run_verification", run)
    monkeypatch.setattr(report, "write_report", write)
    config = report.VerifyConfig.quick()
    first, reused = report.cached_report(config, tmp_path / "a", False, True)
    assert not reused and computed == [config.seed]
    second, reused = report.cached_report(config, tmp_path / "b", False, True)
    assert reused and computed == [config.seed]
    assert (second / "report.md").read_text() == (first / "report.md").read_text()
    other = dataclasses.replace(config, seed=config.seed + 1)
    _, reused = report.cached_report(other, tmp_path / "c", False, True)
    assert not reused and len(computed) == 2
