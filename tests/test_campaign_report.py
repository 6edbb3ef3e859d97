"""The campaign report's findings (reports/campaign.py), from tables whose answers are known,
and ``rspm campaign`` end to end on a small campaign with its diagram cross-check."""

import numpy as np
import pandas as pd
import pytest

from rspm_drake.reports import campaign as report
from rspm_drake.simulation.campaign import campaign_from_dict

SPEC = campaign_from_dict({
    "name": "known",
    "description": "a table with known answers",
    "base": "ideal",
    "controllers": ["ctc"],
    "seed": 0,
    "design": {"kind": "random", "samples": 400},
    "factors": [
        {"name": "platform_inertia", "range": [0.7, 1.3], "units": "relative"},
        {"name": "alpha1", "range": [0.85, 1.15], "units": "relative"},
    ],
})  # fmt: skip


def _table(unstable: int = 0):
    rng = np.random.default_rng(0)
    n = SPEC.sample_count
    inertia, alpha = rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    error = 0.1 + inertia**2 + 0.01 * rng.standard_normal(n)  # driven by the inertia only
    stable = np.ones(n, dtype=bool)
    stable[:unstable] = False
    return pd.DataFrame({
        "sample": np.arange(n), "controller": "ctc", "seed": 0, "platform_inertia": inertia,
        "alpha1": alpha, "max_error_deg": error, "mean_error_deg": 0.5 * error,
        "stable": stable, "reason": np.where(stable, "", "diverged"),
    })  # fmt: skip


def test_percentiles_and_worst_sample_are_those_of_the_stable_rows():
    table = _table(unstable=0)
    found = report.judge(SPEC, table, "batch")
    dist = next(d for d in found.distributions if d.metric == "max_error_deg")
    np.testing.assert_allclose(dist.percentiles,
                               np.percentile(table.max_error_deg, report.PERCENTILES))  # fmt: skip
    assert dist.maximum == table.max_error_deg.max()
    assert found.worst[0].sample == int(table.max_error_deg.idxmax())


def test_instability_has_an_exact_interval_and_the_worst_sample_is_an_unstable_one():
    found = report.judge(SPEC, _table(unstable=4), "batch")
    inst = found.instability[0]
    assert (inst.unstable, inst.total) == (4, 400)
    assert inst.low < 0.01 < inst.high  # Clopper-Pearson holds the observed share
    assert not found.worst[0].stable and found.worst[0].reason == "diverged"


def test_the_driving_factor_is_found():
    found = report.judge(SPEC, _table(), "batch")
    by_factor = {i.factor: i for i in found.importance}
    assert by_factor["platform_inertia"].spearman > 0.95
    assert abs(by_factor["alpha1"].spearman) < 0.15
    assert by_factor["platform_inertia"].s1 > 0.8 > by_factor["alpha1"].s1


def test_a_disagreeing_cross_check_fails_the_report():
    agree = report.CrossCheck("ctc", 1, 0.5, 0.5 + 1e-4, True, True)
    late = report.CrossCheck("ctc", 2, 0.5, 0.5 + 2e-3, True, True)
    verdict = report.CrossCheck("ctc", 3, 11.0, 11.0, False, True)
    assert agree.agrees and not late.agrees and not verdict.agrees
    found = report.judge(SPEC, _table(), "batch", checks=[agree, late])
    assert not found.engines_agree
    assert "DISAGREE" in report.render_markdown(found)


def test_rspm_campaign_writes_its_report(tmp_path):
    from pathlib import Path

    import yaml

    data = {
        "name": "tiny", "description": "tiny", "base": "ideal", "controllers": ["ctc", "pc"],
        "seed": 1, "duration_s": 0.5, "noise": True,
        "design": {"kind": "latin_hypercube", "samples": 4},
        "factors": [{"name": "distal_inertia", "range": [0.7, 1.3], "units": "relative"}],
    }  # fmt: skip
    path = Path(tmp_path / "tiny.yaml")
    path.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    code = report.main([str(path), "--out", str(out), "--scheduler", "inprocess",
                        "--no-prototype", "--no-progress", "--check-minimum", "2"])  # fmt: skip
    assert code == 0
    text = (out / "report.md").read_text()
    assert "the engines agree" in text and (out / "cdf.png").exists()
    cross_checks = text[text.index("## Cross-check") :]
    assert cross_checks.count("| yes |") == 4  # two cross-checked samples per controller
    assert "## The Table IV corners in the distribution" in text
    line = next(x for x in text.splitlines() if x.startswith("Largest difference between"))
    for name in ("max_error_deg", "mean_error_deg", "rms_error_deg", "peak_torque_nm"):
        value = float(line.split(f"{name} ")[1].split(",")[0].split(" ")[0])
        assert value <= report.AGREEMENT_DEG  # every metric agrees, not only max ‖e‖


@pytest.mark.parametrize("bad", ["nonexistent.yaml"])
def test_a_bad_campaign_file_is_an_error_before_anything_runs(tmp_path, bad, capsys):
    assert report.main([bad, "--out", str(tmp_path / "x"), "--scheduler", "inprocess"]) == 2
    assert "rspm campaign: error" in capsys.readouterr().err


def test_certificate_checks_flag_unstable_samples_inside_the_certified_radius(tmp_path):
    import json

    table = _table(unstable=3)
    radius = {i: report.sample_radius(SPEC, i, "ctc") for i in range(3)}
    certified = sorted(radius.values())[1]  # two of the three unstable ones inside it
    (tmp_path / "results.json").write_text(json.dumps({
        "certified_radius": {"ctc": certified},
        "ellipsoid_bound_deg": {"upper_bound/ctc": 0.5, "lower_bound/ctc": 1.0},
    }))  # fmt: skip
    check = report.certificate_checks(SPEC, table, tmp_path)[0]
    assert set(check.unstable_inside) == {i for i, r in radius.items() if r <= certified}
    assert len(check.unstable_inside) == 2 and check.contradicted
    above = table[table.stable & (table.max_error_deg > 1.0)]["sample"]
    assert set(check.above_bound) == set(above)  # every sample of this box has radius <= 1
    text = report.render_markdown(report.judge(SPEC, table, "batch", certificates=[check]))
    assert "color:red" in text


def test_the_table_iv_corners_are_placed_in_the_distribution():
    table = _table()
    corners = report.corner_placements(SPEC, table)
    assert [c.corner for c in corners] == list(report.BOX_SCENARIOS)
    for corner in corners:
        share = 100.0 * (table.max_error_deg <= corner.max_error_deg).mean()
        assert corner.percentile == pytest.approx(share)
        assert corner.stable


def test_the_sensitivity_indices_are_reproducible_with_seed_zero():
    """SALib seeds its resampling for a non-zero seed only; the report's S1 and its
    confidence are the same from one call to the next with the campaign seed 0 too."""
    first = report.judge(SPEC, _table(), "batch").importance
    np.random.seed(12345)  # whatever the global generator holds before
    second = report.judge(SPEC, _table(), "batch").importance
    assert [(i.s1, i.s1_confidence) for i in first] == [(i.s1, i.s1_confidence) for i in second]
    assert any(np.isfinite(i.s1) for i in first)
