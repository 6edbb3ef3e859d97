"""The verdicts every report reaches on a claim, and the finding that carries one.

One vocabulary for ``rspm verify`` (what the analysis proves), ``rspm reproduce`` (how far a
claim of the paper holds in the runs), the fault matrix and the campaigns: each verdict is
written once below, as the words the reports print, with what it means (:data:`MEANINGS`).
:class:`Finding` is the claim, its verdict and the evidence; the findings of each report
build on it and are constructed by keyword.

Plain data with no imports from the rest of the package, so every layer may read it.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "CANNOT_BE_CHECKED",
    "DOES_NOT_HOLD",
    "HOLDING",
    "HOLDS",
    "HOLDS_BY_A_WIDER_MARGIN",
    "HOLDS_IN_PART",
    "HOLDS_QUALITATIVELY",
    "MEANINGS",
    "NOT_PROVED",
    "NOT_RUN",
    "NOT_SUPPORTED",
    "NOT_SUPPORTED_SAMPLED",
    "NOT_SUPPORTED_SAMPLED_AND_SIMULATION",
    "NOT_SUPPORTED_SIMULATION",
    "NOT_VERIFIED",
    "PROVED",
    "PROVED_ASSUMPTIONS",
    "PROVED_CONTINUUM",
    "PROVED_IN_TUBE",
    "PROVED_SAMPLED",
    "REFUTED",
    "SIMULATION_ONLY",
    "VERDICTS",
    "Finding",
]

# -- what an analysis proves (rspm verify), from the strongest to the weakest ------------------
PROVED_CONTINUUM = "proved on the continuum"
PROVED = "proved"
PROVED_SAMPLED = "proved (sampled set)"
PROVED_ASSUMPTIONS = "proved (stated assumptions)"
PROVED_IN_TUBE = "proved only if the error stays in the tube"
SIMULATION_ONLY = "supported by simulation only"
# "not supported", and the evidence that goes against the claim in brackets
NOT_SUPPORTED = "not supported"
NOT_SUPPORTED_SIMULATION = f"{NOT_SUPPORTED} (simulation)"
NOT_SUPPORTED_SAMPLED = f"{NOT_SUPPORTED} (sampled-data analysis)"
NOT_SUPPORTED_SAMPLED_AND_SIMULATION = f"{NOT_SUPPORTED} (sampled-data analysis and simulation)"
REFUTED = "refuted"
NOT_PROVED = "not proved"
NOT_VERIFIED = "not verified here"

# -- how far a claim holds in the runs (rspm reproduce, the fault matrix) ----------------------
HOLDS_BY_A_WIDER_MARGIN = "holds, by a wider margin"
HOLDS = "holds"
HOLDS_QUALITATIVELY = "holds only qualitatively"
HOLDS_IN_PART = "holds in part"
DOES_NOT_HOLD = "does not hold"
CANNOT_BE_CHECKED = "cannot be checked"
NOT_RUN = "not run"

MEANINGS: dict[str, str] = {
    PROVED_CONTINUUM: "a certificate for every point of a region and every model of the "
    "uncertainty box (a sound covering of the continuum, every cell re-checked), not only at "
    "samples",
    PROVED: "a certificate for the claim as stated: a closed-form argument, or an SDP "
    "solution re-checked in numpy",
    PROVED_SAMPLED: "a re-checked certificate over the sampled models and poses, under the "
    "stated assumptions; between the samples it is not proved",
    PROVED_ASSUMPTIONS: "a bound whose stated assumptions hold where it is used",
    PROVED_IN_TUBE: "proved only if: a bound whose assumptions hold only while the error "
    "stays in the tube it was computed over",
    SIMULATION_ONLY: "supported by simulation only: the runs agree with the claim, no "
    "certificate does",
    NOT_SUPPORTED: "not supported, for the reason the finding gives (a structure no analysis "
    "covers, evidence against it)",
    NOT_SUPPORTED_SIMULATION: "not supported, because the runs go against the claim",
    NOT_SUPPORTED_SAMPLED: "not supported, because the sampled-data analysis (the loop with "
    "its zero-order hold) goes against the claim",
    NOT_SUPPORTED_SAMPLED_AND_SIMULATION: "not supported, because both the sampled-data "
    "analysis and the runs go against the claim",
    REFUTED: "refuted with a counterexample: a witness state, an eigenvalue of the wrong sign, "
    "a frozen model that destabilizes, a run from inside a certified region that diverges",
    NOT_PROVED: "not proved: no certificate was found (within the budget); not a refutation",
    NOT_VERIFIED: "not verified here: this run holds nothing that speaks to the claim",
    HOLDS_BY_A_WIDER_MARGIN: "the runs meet the claim beyond what is claimed",
    HOLDS: "the runs meet the claim as stated, by the rule it is judged by",
    HOLDS_QUALITATIVELY: "the runs go the claimed way, but by less than is claimed",
    HOLDS_IN_PART: "some parts of the claim hold in the runs, others do not",
    DOES_NOT_HOLD: "the runs go against the claim",
    CANNOT_BE_CHECKED: "the runs exist but cannot judge the claim (an unstable run, a missing "
    "row, nothing logged to judge it by)",
    NOT_RUN: "the runs the claim needs were not made",
}
# Every verdict, in the order above.
VERDICTS = tuple(MEANINGS)
# The verdicts of a claim that holds in the runs, at least in some form.
HOLDING = (HOLDS_BY_A_WIDER_MARGIN, HOLDS, HOLDS_QUALITATIVELY, HOLDS_IN_PART)


@dataclass(frozen=True, kw_only=True)
class Finding:
    """A claim and the verdict reached on it; constructed by keyword only.

    The findings of every report build on it, adding the numbers the verdict was reached
    on (units in their names) and what the report prints beside it.

    Attributes
    ----------
    claim : str
        The claim in words.
    verdict : str
        One of :data:`VERDICTS`.
    evidence : str
        What the evidence shows, in words with its numbers. A finding that holds its
        evidence as data (the certificates and runs of ``rspm verify``, in its own fields)
        leaves it empty: its report words them.

    Raises
    ------
    ValueError
        The verdict is not one of :data:`VERDICTS`.
    """

    claim: str
    verdict: str
    evidence: str = ""

    def __post_init__(self):
        if self.verdict not in MEANINGS:
            raise ValueError(
                f"verdict = {self.verdict!r} of the claim {self.claim!r} is not valid; "
                f"expected one of {list(VERDICTS)}"
            )
