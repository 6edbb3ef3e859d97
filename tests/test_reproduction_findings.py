"""The reproduction's findings as data: the paper's claims judged from the runs' records.

Short runs (0.3 s, explicit plant) through the same ``simulate()`` and record builders that
``rspm reproduce`` uses; the verdicts are checked against what the records say, not against
the report's wording.
"""

import csv
import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rspm_drake.model.ankle import TABLE_V_CASES
from rspm_drake.paper import (
    CASES_3_4_UNSTABLE_WITHOUT_OBSERVER,
    CONTROLLERS,
    REDUCTION_CLAIMS,
    REDUCTION_HOLDS_FROM,
    RLPM_ERROR_BELOW_BOUND,
    RLPM_ERROR_BOUND_DEG,
    TABLE_IV,
)
from rspm_drake.reports import findings as fd
from rspm_drake.reports import table_iv, table_v
from rspm_drake.reports.formatting import write_records_csv
from rspm_drake.reports.runs import companion_runs
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

DURATION_S = 0.3


def short_results(scenarios) -> dict:
    results = {}
    for scenario in scenarios:
        result = simulate(scenario, duration_s=DURATION_S, plant="explicit")
        results[(scenario.name, scenario.controller.name)] = result
    return results


@pytest.fixture(scope="module")
def tracking_records():
    runs = [load_scenario(paper_scenario_path("disturbance"), n) for n in ("ctc", "smc", "pc")]
    runs += [load_scenario(paper_scenario_path("upper_bound"), n) for n in CONTROLLERS]
    runs += [r for r in companion_runs() if r.name == "upper_bound_no_noise"]
    return table_iv.table_records(short_results(runs))


@pytest.fixture(scope="module")
def ankle_records():
    runs = []
    for case in TABLE_V_CASES:
        for compensation in ("lpm", "rlpm"):
            runs.append(
                load_scenario(paper_scenario_path(f"ankle_case{case}"), f"pc_{compensation}")
            )
        runs.append(load_scenario(paper_scenario_path(f"ankle_case{case}_uncertain"), "pc_rlpm"))
    return table_v.table_v_records(short_results(runs))


def every_finding(findings):
    for finding in findings:
        yield finding
        yield from every_finding(finding.parts)


def test_every_claim_gets_a_verdict_from_the_vocabulary(tracking_records, ankle_records):
    checked = table_iv.claims(tracking_records) + table_v.table_v_claims(ankle_records)
    assert len(checked) == len(REDUCTION_CLAIMS) + 4 + 5
    for finding in every_finding(checked):
        assert finding.verdict in fd.VERDICTS
        assert finding.claim and finding.source
    # A claim judged part by part combines its parts' verdicts.
    for finding in checked:
        if finding.parts:
            assert finding.verdict == fd.combined([p.verdict for p in finding.parts])


def test_reduction_claims_measure_one_minus_the_ratio_of_the_records_max_errors(
    tracking_records,
):
    index = table_iv.index_records(tracking_records)
    checked = table_iv.claims(tracking_records)[: len(REDUCTION_CLAIMS)]
    judged = 0
    for claim, finding in zip(REDUCTION_CLAIMS, checked, strict=True):
        assert finding.claim == claim.text and finding.source == claim.source
        paper = 1 - TABLE_IV[(claim.row, claim.better)][0] / TABLE_IV[(claim.row, claim.worse)][0]
        assert_allclose(finding.numbers["table_iv"], paper, rtol=1e-15)
        better, worse = index.get((claim.row, claim.better)), index.get((claim.row, claim.worse))
        if better is None or worse is None:
            assert finding.verdict == fd.NOT_RUN
            continue
        if not (better.stable and worse.stable):
            assert finding.verdict == fd.CANNOT_BE_CHECKED
            continue
        judged += 1
        measured = 1 - better.max_error_deg / worse.max_error_deg
        assert_allclose(finding.numbers["measured"], measured, rtol=1e-15)
        holds = measured >= REDUCTION_HOLDS_FROM * claim.fraction
        assert (finding.verdict in (fd.HOLDS, fd.HOLDS_BY_A_WIDER_MARGIN)) == holds
        assert (finding.verdict == fd.DOES_NOT_HOLD) == (measured <= 0)
    assert judged == len(REDUCTION_CLAIMS)  # every pair was run, and stable


def test_a_reduction_verdict_moves_with_the_measured_reduction(tracking_records):
    """Scaling the better run's max error walks the verdict through the vocabulary."""
    claim = REDUCTION_CLAIMS[0]
    index = table_iv.index_records(tracking_records)
    worse = index[(claim.row, claim.worse)]
    verdicts = []
    for measured in (-0.2, 0.5 * claim.fraction, claim.fraction, 2 * claim.fraction + 0.1):
        better = dataclasses.replace(
            index[(claim.row, claim.better)], max_error_deg=(1 - measured) * worse.max_error_deg
        )
        finding = table_iv.reduction_finding({**index, (claim.row, claim.better): better}, claim)
        assert_allclose(finding.numbers["measured"], measured, rtol=1e-12, atol=1e-15)
        verdicts.append(finding.verdict)
    assert verdicts == [
        fd.DOES_NOT_HOLD,
        fd.HOLDS_QUALITATIVELY,
        fd.HOLDS,
        fd.HOLDS_BY_A_WIDER_MARGIN,
    ]
    unstable = dataclasses.replace(index[(claim.row, claim.better)], stable=False)
    finding = table_iv.reduction_finding({**index, (claim.row, claim.better): unstable}, claim)
    assert finding.verdict == fd.CANNOT_BE_CHECKED and "measured" not in finding.numbers


def test_the_rlpm_bound_verdict_follows_from_the_records(ankle_records):
    finding = next(
        f for f in table_v.table_v_claims(ankle_records) if f.claim == RLPM_ERROR_BELOW_BOUND.text
    )
    assert [p.part for p in finding.parts] == [table_v.MODEL_TITLES[m] for m in table_v.MODELS]
    for model, part in zip(table_v.MODELS, finding.parts, strict=True):
        rlpm = [
            r
            for r in ankle_records
            if (r.model, r.compensation, r.variant) == (model, "rlpm", "proof")
        ]
        assert len(rlpm) == len(TABLE_V_CASES)
        below = all(r.stable and r.max_error_deg < RLPM_ERROR_BOUND_DEG for r in rlpm)
        assert part.verdict == (fd.HOLDS if below else fd.DOES_NOT_HOLD)
        for r in rlpm:
            assert part.numbers[f"case_{r.case}.max_error_deg"] == r.max_error_deg
    # One run over the bound turns the verdict for its model.
    worst = max(ankle_records, key=lambda r: (r.compensation == "rlpm", r.max_error_deg))
    over = dataclasses.replace(worst, max_error_deg=2 * RLPM_ERROR_BOUND_DEG)
    changed = [over if r is worst else r for r in ankle_records]
    finding = next(
        f for f in table_v.table_v_claims(changed) if f.claim == RLPM_ERROR_BELOW_BOUND.text
    )
    part = finding.parts[table_v.MODELS.index(worst.model)]
    assert part.verdict == fd.DOES_NOT_HOLD


def test_cases_3_and_4_verdict_follows_the_stability_of_the_lpm_runs(ankle_records):
    claim = next(
        f
        for f in table_v.table_v_claims(ankle_records)
        if f.claim == CASES_3_4_UNSTABLE_WITHOUT_OBSERVER.text
    )
    (nominal,) = claim.parts  # no LPM run with the uncertain model here
    assert nominal.part == table_v.MODEL_TITLES["nominal"]
    lpm = [r for r in ankle_records if r.case in (3, 4) and r.compensation == "lpm"]
    assert {r.model for r in lpm} == {"nominal"} and len(lpm) == 2
    unstable = [not r.stable for r in lpm]
    if all(unstable):
        assert nominal.verdict == fd.HOLDS
    elif any(unstable):
        assert nominal.verdict == fd.HOLDS_IN_PART
    else:
        assert nominal.verdict == fd.DOES_NOT_HOLD


def test_without_their_runs_the_claims_are_not_run():
    checked = table_iv.claims([]) + table_v.table_v_claims([])
    assert {f.verdict for f in checked} == {fd.NOT_RUN}


@pytest.mark.parametrize(
    ("parts", "expected"),
    [
        ((), fd.NOT_RUN),
        ((fd.HOLDS, fd.HOLDS), fd.HOLDS),
        ((fd.HOLDS, fd.DOES_NOT_HOLD), fd.HOLDS_IN_PART),
        ((fd.HOLDS_QUALITATIVELY, fd.CANNOT_BE_CHECKED), fd.HOLDS_IN_PART),
        ((fd.DOES_NOT_HOLD, fd.CANNOT_BE_CHECKED), fd.DOES_NOT_HOLD),
        ((fd.CANNOT_BE_CHECKED, fd.NOT_RUN), fd.CANNOT_BE_CHECKED),
    ],
)
def test_combined_verdict_of_a_claim_judged_part_by_part(parts, expected):
    assert fd.combined(parts) == expected


def test_a_finding_refuses_a_verdict_outside_the_vocabulary():
    with pytest.raises(ValueError, match=r"verdict = 'mostly'.*expected one of"):
        fd.ClaimFinding(claim="claim", source="abstract", verdict="mostly")


def test_records_csv_holds_every_record_number_exactly(tracking_records, tmp_path):
    path = tmp_path / "table_iv.csv"
    write_records_csv(tracking_records, path)
    with path.open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(tracking_records)
    assert "reason" not in rows[0]  # for the findings, not the table
    for row, record in zip(rows, tracking_records, strict=True):
        assert (row["scenario"], row["controller"]) == (record.scenario, record.controller)
        for name in ("max_error_deg", "mean_error_deg", "torque_variation_nm_per_s"):
            value = getattr(record, name)
            assert float(row[name]) == value or (np.isnan(value) and row[name] == "nan")
