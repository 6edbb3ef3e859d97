"""One verdict vocabulary, one finding type, one rule per claim and one number formatter for
every report: each written once, and the reports of ``rspm verify`` and ``rspm reproduce``
judging the paper's reduction claims alike."""

from __future__ import annotations

import ast
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from test_layers import MODULES

from rspm_drake import tables, verdicts
from rspm_drake.analysis import findings as verify_findings
from rspm_drake.analysis.verification_results import has_noise
from rspm_drake.paper import REDUCTION_CLAIMS, REDUCTION_HOLDS_FROM, TABLE_IV
from rspm_drake.reports import faults, table_iv
from rspm_drake.reports import findings as reproduce_findings


# -- the vocabulary ---------------------------------------------------------------------------
def test_every_verdict_is_one_distinct_word_with_a_meaning():
    assert verdicts.VERDICTS == tuple(verdicts.MEANINGS)
    assert len(set(verdicts.VERDICTS)) == len(verdicts.VERDICTS)
    for verdict, meaning in verdicts.MEANINGS.items():
        assert verdict and verdict == verdict.strip() and len(meaning) > len(verdict)
    collections = {"VERDICTS", "HOLDING", "MEANINGS"}
    names = [name for name in verdicts.__all__ if name.isupper() and name not in collections]
    assert sorted(getattr(verdicts, name) for name in names) == sorted(verdicts.VERDICTS)
    assert set(verdicts.HOLDING) <= set(verdicts.VERDICTS)


def _module_level_strings(tree: ast.Module):
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
            if isinstance(node.value.value, str):
                yield node.lineno, node.value.value


def test_no_module_but_the_vocabulary_defines_a_verdict_word():
    """A verdict written a second time (a constant of its own) could drift from the one the
    other reports print."""
    words = set(verdicts.VERDICTS)
    for name, path in MODULES.items():
        if name == "rspm_drake.verdicts":
            continue
        tree = ast.parse(path.read_text())
        again = [(line, value) for line, value in _module_level_strings(tree) if value in words]
        assert not again, f"{name} defines verdict words of its own: {again}"


def test_both_report_families_read_the_one_vocabulary():
    assert verify_findings.PROVED_SAMPLED is verdicts.PROVED_SAMPLED
    assert verify_findings.REFUTED is verdicts.REFUTED
    assert reproduce_findings.HOLDS is verdicts.HOLDS
    assert reproduce_findings.VERDICTS is verdicts.VERDICTS


# -- the finding type --------------------------------------------------------------------------
def test_a_finding_is_built_by_keyword_and_refuses_a_word_outside_the_vocabulary():
    found = verdicts.Finding(claim="the error stays bounded", verdict=verdicts.REFUTED)
    assert (found.claim, found.verdict, found.evidence) == (
        "the error stays bounded",
        "refuted",
        "",
    )
    with pytest.raises(TypeError):
        verdicts.Finding("the error stays bounded", verdicts.REFUTED)  # positional
    with pytest.raises(ValueError, match=r"verdict = 'mostly' of the claim 'c'.*expected one of"):
        verdicts.Finding(claim="c", verdict="mostly")
    with pytest.raises(dataclasses.FrozenInstanceError):
        found.verdict = verdicts.PROVED  # type: ignore[misc]


def test_every_finding_with_a_verdict_builds_on_the_one_finding_type():
    judged = [
        value
        for value in vars(verify_findings).values()
        if isinstance(value, type)
        and dataclasses.is_dataclass(value)
        and value.__module__ == verify_findings.__name__
        and "verdict" in {f.name for f in dataclasses.fields(value)}
    ]
    assert len(judged) >= 12
    assert all(issubclass(cls, verdicts.Finding) for cls in judged)
    assert issubclass(reproduce_findings.ClaimFinding, verdicts.Finding)
    # A reproduction finding keeps the base's check.
    with pytest.raises(ValueError, match="expected one of"):
        reproduce_findings.ClaimFinding(claim="c", source="abstract", verdict="mostly")


def _outcome(fault: str, passed: bool) -> SimpleNamespace:
    return SimpleNamespace(
        fault=fault,
        model="nominal",
        passed=passed,
        detection_delay_ms=3.0,
        detected_s=0.303,
        time_to_rest_s=0.2,
        worst_rom_excess_deg=-1.0,
        injected_s=0.3,
        why="" if passed else "not detected",
    )


def test_the_fault_matrix_findings_judge_each_kind_by_its_runs():
    kind = next(iter(faults.matrix_runs.STATED_DETECTION_S))
    outcomes = [_outcome("none", True), _outcome(kind, True), _outcome(kind, False)]
    found = faults.findings(outcomes)
    assert all(isinstance(f, verdicts.Finding) for f in found)
    assert [f.verdict for f in found] == [
        verdicts.HOLDS_IN_PART,  # 2 of 3 runs passed
        verdicts.HOLDS_IN_PART,  # 1 of the kind's 2
        verdicts.DOES_NOT_HOLD,  # the failed run
    ]
    assert found[0].evidence.startswith("2 of 3 runs passed")
    assert found[-1].evidence.startswith(f"FAILED: nominal {kind}")
    all_passed = faults.findings([_outcome("none", True), _outcome(kind, True)])
    assert {f.verdict for f in all_passed} == {verdicts.HOLDS}


# -- one rule per claim ------------------------------------------------------------------------
@pytest.mark.parametrize("claim", REDUCTION_CLAIMS, ids=lambda c: f"{c.row}-{c.better}-{c.worse}")
def test_the_papers_own_table_iv_meets_each_reduction_claim(claim):
    table = 1 - TABLE_IV[(claim.row, claim.better)][0] / TABLE_IV[(claim.row, claim.worse)][0]
    assert claim.holds(table)
    assert math.isclose(claim.threshold, REDUCTION_HOLDS_FROM * claim.fraction, rel_tol=1e-15)


def _verify_verdict(claim, measured: float) -> str:
    """The verdict of ``rspm verify`` on ``claim`` from explicit-plant runs whose max errors
    differ by ``measured``."""
    key = claim.row
    noisy = has_noise(key)

    def run(max_error_deg):
        return SimpleNamespace(stable=True, metrics=SimpleNamespace(max_error_deg=max_error_deg))

    worse = 2.0
    results = SimpleNamespace(
        error_model=SimpleNamespace(runs={}),
        explicit=SimpleNamespace(
            runs={
                (key, claim.better, noisy): run((1 - measured) * worse),
                (key, claim.worse, noisy): run(worse),
            }
        ),
    )
    found = verify_findings.reduction(results, claim)
    assert math.isclose(found.change_percent, 100 * measured, rel_tol=1e-9, abs_tol=1e-9)
    assert found.threshold_percent == 100 * claim.threshold
    return found.verdict


@pytest.mark.parametrize("claim", REDUCTION_CLAIMS, ids=lambda c: f"{c.row}-{c.better}-{c.worse}")
def test_verify_and_reproduce_judge_a_reduction_by_the_same_rule(claim):
    """Around the threshold, far below and far above it: verify's "supported by simulation
    only" exactly where reproduce's "holds" (or "holds, by a wider margin")."""
    t = claim.threshold
    for measured in (-0.1, 0.5 * t, t * (1 - 1e-6), t * (1 + 1e-6), claim.fraction, 0.9):
        holds = measured >= REDUCTION_HOLDS_FROM * claim.fraction
        verify = _verify_verdict(claim, measured)
        reproduce, _ = table_iv.reduction_verdict(measured, claim)
        assert (verify == verdicts.SIMULATION_ONLY) == holds, measured
        assert (verify == verdicts.NOT_SUPPORTED_SIMULATION) == (not holds), measured
        holding = reproduce in (verdicts.HOLDS, verdicts.HOLDS_BY_A_WIDER_MARGIN)
        assert holding == holds, measured
        if claim.holds_by_a_wider_margin(measured):
            assert reproduce == verdicts.HOLDS_BY_A_WIDER_MARGIN


# -- one formatter -----------------------------------------------------------------------------
@pytest.mark.parametrize("missing", [None, math.nan, np.nan, np.float64("nan"), np.float32("nan")])
def test_a_missing_value_prints_as_the_one_mark(missing):
    for format_value in (
        tables.format_number,
        tables.format_significant,
        tables.format_percent,
        tables.format_degrees,
    ):
        assert format_value(missing) == tables.MISSING == "—"


@pytest.mark.parametrize(("value", "shown"), [(math.inf, "∞"), (-np.inf, "-∞")])
def test_an_infinite_value_is_a_value_not_a_missing_one(value, shown):
    assert tables.format_number(value) == tables.format_significant(value) == shown
    assert tables.format_degrees(value) == shown


@pytest.mark.parametrize("value", [0.0, 1.23456, -0.000123, 987654.321, np.float64(2.5), 7])
def test_a_finite_value_prints_as_its_format_spec(value):
    assert tables.format_number(value) == f"{value:.3f}"
    assert tables.format_number(value, 1) == f"{value:.1f}"
    assert tables.format_significant(value, 4) == f"{value:.4g}"
    assert tables.format_percent(value) == f"{100 * value:+.0f} %"
    assert tables.format_degrees(value) == f"{np.degrees(value):.3f}"


def test_a_markdown_table_keeps_its_shape_and_refuses_a_short_row():
    text = tables.markdown_table(("a", "b", "c"), [[1, None, "x"], ["", 2.5, tables.MISSING]])
    lines = text.splitlines()
    assert lines[:2] == ["| a | b | c |", "|---|---|---|"]
    assert lines[2:] == ["| 1 | None | x |", "|  | 2.5 | — |"]
    assert all(line.count("|") == 4 for line in lines) and not text.endswith("\n")
    with pytest.raises(ValueError, match="row 1 of the table has 2 cells; expected 3"):
        tables.markdown_table(("a", "b", "c"), [[1, 2, 3], [1, 2]])
