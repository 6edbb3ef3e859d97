"""A claim of the paper checked against the runs: the finding, its verdict and how it prints.

A :class:`ClaimFinding` is a :class:`rspm_drake.verdicts.Finding` (the claim, a verdict of
the one vocabulary :data:`~rspm_drake.verdicts.VERDICTS`, the evidence) with where the paper
makes the claim, the numbers it was judged on and an optional reason in words. A claim
judged part by part (one Table IV row, one Table V model at a time) holds its parts as
findings of their own; its verdict combines theirs (:func:`combined`). The report prints
findings with :func:`claims_table`; ``summary.json`` stores them as :func:`finding_as_dict`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from rspm_drake.tables import markdown_table
from rspm_drake.verdicts import (
    CANNOT_BE_CHECKED,
    DOES_NOT_HOLD,
    HOLDING,
    HOLDS,
    HOLDS_BY_A_WIDER_MARGIN,
    HOLDS_IN_PART,
    HOLDS_QUALITATIVELY,
    NOT_RUN,
    VERDICTS,
    Finding,
)

__all__ = [
    "CANNOT_BE_CHECKED",
    "DOES_NOT_HOLD",
    "HOLDS",
    "HOLDS_BY_A_WIDER_MARGIN",
    "HOLDS_IN_PART",
    "HOLDS_QUALITATIVELY",
    "NOT_RUN",
    "VERDICTS",
    "ClaimFinding",
    "by_parts",
    "claims_table",
    "combined",
    "finding_as_dict",
    "verdict_text",
]

# The header of the report's table of claims.
CLAIMS_HEADER = ("claim", "where", "verdict", "evidence (this reproduction)")


@dataclass(frozen=True, kw_only=True)
class ClaimFinding(Finding):
    """One claim of the paper (or one part of it) checked against the runs.

    Attributes
    ----------
    claim, verdict, evidence : str
        Those of :class:`~rspm_drake.verdicts.Finding` (for a part: the whole claim's
        words; the evidence: what the runs show, in words with the numbers).
    source : str
        Where the paper makes it ("abstract", "Section 8.2, Fig. 22").
    numbers : Mapping[str, float]
        The numbers the verdict was reached on, by name (units in the names).
    reason : str
        Why the verdict is what it is, when the vocabulary word alone does not say.
    part : str
        What this part of a claim covers (a Table IV row, a model); "" for a whole claim.
    parts : tuple[ClaimFinding, ...]
        The parts of a claim judged part by part; empty otherwise.
    """

    source: str
    numbers: Mapping[str, float] = field(default_factory=dict)
    reason: str = ""
    part: str = ""
    parts: tuple[ClaimFinding, ...] = ()


def combined(verdicts: Sequence[str]) -> str:
    """The verdict on a claim judged part by part, from the verdicts of its parts.

    The common verdict when all parts agree; "holds in part" when some part holds in some
    form; otherwise "does not hold" if some part does not, "cannot be checked" if none could
    be; "not run" without parts.
    """
    if not verdicts:
        return NOT_RUN
    if len(set(verdicts)) == 1:
        return verdicts[0]
    if any(v in HOLDING for v in verdicts):
        return HOLDS_IN_PART
    if DOES_NOT_HOLD in verdicts:
        return DOES_NOT_HOLD
    return CANNOT_BE_CHECKED


def by_parts(
    claim: str, source: str, parts: Sequence[ClaimFinding], evidence: str = ""
) -> ClaimFinding:
    """A claim judged part by part: its verdict combines the parts'; the evidence, unless
    given, lists each part's as "part: evidence".

    Parameters
    ----------
    claim : str
        The whole claim, in words.
    source : str
        Where the paper makes it ("Table IV").
    parts : sequence of ClaimFinding
        The parts' findings (each with its ``part``); their verdicts are :func:`combined`.
    evidence : str
        The whole claim's evidence; "" lists the parts' (those that have one).
    """
    if not evidence:
        evidence = "; ".join(f"{p.part}: {p.evidence}" for p in parts if p.evidence)
    verdict = combined([p.verdict for p in parts])
    return ClaimFinding(
        claim=claim, source=source, verdict=verdict, evidence=evidence, parts=tuple(parts)
    )


def verdict_text(finding: ClaimFinding) -> str:
    """The verdict as the report prints it: the word and its reason, or those of each part."""
    if finding.parts:
        return "; ".join(f"{p.part}: {verdict_text(p)}" for p in finding.parts)
    return f"{finding.verdict}: {finding.reason}" if finding.reason else finding.verdict


def claims_table(findings: Sequence[ClaimFinding]) -> str:
    """The report's table of the paper's claims, one row per finding (Markdown)."""
    rows = [(f.claim, f.source, f"**{verdict_text(f)}**", f.evidence) for f in findings]
    return markdown_table(CLAIMS_HEADER, rows) + "\n"


def finding_as_dict(finding: ClaimFinding) -> dict:
    """A JSON-ready finding: its fields (the claim's first, as the table reads), and the
    verdict as printed (``verdict_text``)."""
    return {
        "claim": finding.claim,
        "source": finding.source,
        "verdict": finding.verdict,
        "evidence": finding.evidence,
        "numbers": dict(finding.numbers),
        "reason": finding.reason,
        "part": finding.part,
        "parts": [finding_as_dict(p) for p in finding.parts],
        "verdict_text": verdict_text(finding),
    }
