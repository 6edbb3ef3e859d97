"""The verdicts of ``rspm verify`` as data: the findings of one quick run, read from the
dataclasses of ``rspm_drake.analysis.findings`` rather than from the report's prose.

The quick configuration samples 4 orientations of the box (the full report 48), so it
cannot refute SMC + TDE's common Lyapunov function at the paper's box (the full report's
destabilizing pose is not among its samples): here SMC + TDE is judged by its sampled-data
loop, which the quick run does linearize at the upper-bound model.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from rspm_drake.analysis import findings as F
from rspm_drake.analysis import margins, verification
from rspm_drake.paper import REDUCTION_CLAIMS

PROVED_VERDICTS = (F.PROVED, F.PROVED_SAMPLED, F.PROVED_ASSUMPTIONS)


@pytest.fixture(scope="module")
def results():
    return verification.run_verification(verification.VerifyConfig.quick(), quiet=True)


@pytest.fixture(scope="module")
def findings(results):
    return F.judge(results)


def test_printed_eq_50_has_no_positive_definite_solution(findings):
    printed = findings.printed_equation
    assert not printed.has_pd_solution
    assert printed.eigenvalues.max() < 0.0  # the unique solution is negative definite
    assert printed.verdict == F.REFUTED


def test_corrected_eq_50_gives_the_identity_and_solves_the_equation(results, findings):
    corrected = findings.corrected_equation
    gains = results.equations.pc_gains
    b, upsilon = gains.backstepping, gains.upsilon
    assert_allclose((-b).T @ corrected.P + corrected.P @ (-b), -upsilon, rtol=0.0, atol=1e-9)
    assert_allclose(corrected.P, np.eye(3), rtol=0.0, atol=1e-12)
    assert corrected.is_identity and np.linalg.eigvalsh(corrected.P).min() > 0.0
    assert corrected.verdict == F.PROVED


@pytest.mark.parametrize("family", ["ctc", "smc_sector", "pc"])
def test_ctc_smc_and_pc_are_certified_over_the_papers_box(results, findings, family):
    stability = findings.robust_stability_of(family)
    assert stability is not None, f"the quick run does not analyse {family}"
    assert stability.certified and stability.recheck < 0.0  # found and re-checked in numpy
    assert stability.radius >= 1.0
    assert stability.verdict == F.PROVED_SAMPLED
    certificate = results.robustness.cqlf[family].P
    assert np.linalg.eigvalsh(0.5 * (certificate + certificate.T)).min() > 0.0


def test_smc_tde_is_not_supported_over_the_box(findings):
    tde = findings.smc_tde
    assert tde is not None
    assert tde.verdict not in PROVED_VERDICTS
    assert tde.verdict.startswith("not supported")
    # what the quick run shows it by: a pole of the sampled loop on or outside the unit
    # circle with the upper-bound model
    assert tde.sampled_radii["upper_bound"] >= 1.0
    assert tde.unstable_models == ["upper_bound"]


def test_the_quadratic_forms_of_vdot_are_indefinite_with_the_papers_gains(findings):
    for finding in (findings.cross_term, findings.assumption_1):
        assert not finding.form.negative_definite
        assert finding.form.witness_value > 0.0  # a state at which the form is positive
        assert finding.verdict == F.REFUTED
    assert findings.assumption_1.decoupled_max_eigenvalue < 0.0  # the Kp that would fix it


def test_the_literal_law_leaves_a_positive_term_in_vdot(findings):
    literal = findings.literal_law
    assert literal.leftover_peak > 0.0
    assert literal.verdict == F.REFUTED


def test_every_claimed_certificate_passes_its_numpy_recheck(results, findings):
    assert findings.certificates
    for certificate in findings.certificates:
        assert certificate.recheck < 0.0, certificate.what
    for group, record in results.sdp_records():
        if record.recheck < 0.0:  # an accepted solve rests on a solution, not a status
            assert record.status in ("optimal", "optimal_inaccurate"), (group, record.name)
    for family, radius in results.robustness.radii.items():
        certified_steps = sum(1 for step in radius.steps if step[1])
        passing = sum(1 for record in radius.records if record.recheck < 0.0)
        assert passing >= certified_steps, family


def test_the_reduction_claim_is_the_papers_first(findings):
    reduction = findings.reduction
    assert reduction is not None and reduction.source == REDUCTION_CLAIMS[0]
    assert reduction.claim == REDUCTION_CLAIMS[0].text


def test_multiloop_disk_margins_never_exceed_the_loop_at_a_time_ones(results):
    """Perturbing one channel is a special case of perturbing all at once, so on the same
    grid the multiloop α can only be smaller than every single-loop α (AB13MD's bound is
    exact for three complex scalars: 1e-9 is rounding)."""
    pytest.importorskip("slycot")
    checked = 0
    for row in [*results.margins.rows, *results.margins.corner_rows]:
        for summary in (row.continuous, row.sampled):
            if summary is None or not summary.stable:
                continue
            assert summary.multiloop is not None, summary.multiloop_note
            assert summary.multiloop.disk_margin <= summary.min_disk_margin() * (1 + 1e-9)
            gain_db, phase_deg = margins.disk_implied_margins(summary.multiloop.disk_margin)
            assert_allclose(summary.multiloop.gain_margin_db, gain_db, rtol=1e-9)
            assert_allclose(summary.multiloop.phase_margin_deg, phase_deg, rtol=1e-9)
            checked += 1
    assert checked >= 4


def test_the_worst_corner_is_the_corner_with_the_smallest_multiloop_margin(results, findings):
    pytest.importorskip("slycot")
    found = findings.multiloop
    assert found.computed and found.worst_by == "multiloop"
    ctc = [m for m in found.margins if m.controller == "ctc"]
    assert {m.loop for m in ctc} == {"continuous", "sampled"}
    for loop in found.margins:
        corners = loop.corners
        assert loop.worst_corner.severity == min(corner.severity for corner in corners)
        if loop.controller == "ctc":  # the quick run analyses CTC at all four corners
            assert len(corners) == 4 and {c.model for c in corners} == set(results.margins.corners)
        for corner in corners:
            if corner.stable and corner.multiloop is not None:
                overstated = (
                    corner.multiloop.disk_margin < (1 - F.OVERSTATEMENT) * corner.loop_at_a_time
                )
                assert corner.overstated == overstated
    # SMC + TDE's sampled loop is unstable with the upper-bound model (the TDE finding's
    # spectral radius): that corner is its worst, with no margin
    tde = next(m for m in found.margins if m.controller == "smc_tde")
    assert tde.loop == "sampled" and tde.worst_corner.model == "upper_bound"
    assert not tde.worst_corner.stable and tde.worst_corner.multiloop is None
    assert findings.smc_tde.sampled_radii["upper_bound"] >= 1.0


def test_ctc_is_proved_on_the_continuum_of_both_tubes_and_every_verdict_is_known(findings):
    """The quick run covers both trajectory tubes × the paper's box for CTC (section 3b)."""
    ctc = [f for f in findings.continuum if f.family == "ctc"]
    assert {f.covering.region for f in ctc} == {"tube phi 20° ± 3°", "tube theta 15° ± 3°"}
    for f in ctc:
        assert f.verdict == F.PROVED_CONTINUUM
        c = f.covering
        assert c.n_proved > 0 and c.n_open == 0 and c.n_singular == 0
        assert c.proved_volume == pytest.approx(1.0)
        assert 0 < c.largest_radius < 1
    allowed = (F.PROVED_CONTINUUM, F.NOT_PROVED, F.REFUTED)
    assert all(f.verdict in allowed for f in findings.continuum)


@pytest.mark.parametrize("controller", ["ctc", "pc"])
def test_saturation_region_is_judged_from_its_certificate_and_runs(results, findings, controller):
    found = next(f for f in findings.saturation if f.controller == controller)
    region = results.saturation.regions[controller]
    assert region.certified and region.recheck < 0.0
    assert found.boundary_runs and all(run.converged for run in found.boundary_runs)
    assert not found.contradictions
    assert found.verdict == F.PROVED_SAMPLED
    certificate = next(c for c in findings.certificates if c.what.endswith(controller)
                       and c.what.startswith("saturation"))  # fmt: skip
    assert certificate.recheck == region.recheck < 0.0
