"""A claim of the paper checked against the runs: the finding, its verdict and how it prints.

A :class:`Finding` holds the claim, where the paper makes it, the numbers it was judged on,
a verdict from the fixed vocabulary :data:`VERDICTS` (with an optional reason in words) and
the evidence. A claim judged part by part (one Table IV row, one Table V model at a time)
holds its parts as findings of their own; its verdict combines theirs (:func:`combined`).
The report prints findings with :func:`claims_table`; ``summary.json`` stores them as
:func:`finding_as_dict`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

__all__ = [
    "CANNOT_BE_CHECKED",
    "DOES_NOT_HOLD",
    "HOLDS",
    "HOLDS_BY_A_WIDER_MARGIN",
    "HOLDS_IN_PART",
    "HOLDS_QUALITATIVELY",
    "NOT_RUN",
    "VERDICTS",
    "Finding",
    "by_parts",
    "claims_table",
    "combined",
    "finding_as_dict",
    "verdict_text",
]

# The verdicts a finding may reach, from the claim holding beyond what is claimed to it not
# being checked at all.
HOLDS_BY_A_WIDER_MARGIN = "holds, by a wider margin"
HOLDS = "holds"
HOLDS_QUALITATIVELY = "holds only qualitatively"
HOLDS_IN_PART = "holds in part"
DOES_NOT_HOLD = "does not hold"
CANNOT_BE_CHECKED = "cannot be checked"
NOT_RUN = "not run"
VERDICTS = (
    HOLDS_BY_A_WIDER_MARGIN,
    HOLDS,
    HOLDS_QUALITATIVELY,
    HOLDS_IN_PART,
    DOES_NOT_HOLD,
    CANNOT_BE_CHECKED,
    NOT_RUN,
)
# Verdicts under which the claim holds, at least in some form.
_HOLDING = (HOLDS_BY_A_WIDER_MARGIN, HOLDS, HOLDS_QUALITATIVELY, HOLDS_IN_PART)


@dataclass(frozen=True)
class Finding:
    """One claim of the paper (or one part of it) checked against the runs.

    Attributes
    ----------
    claim : str
        The claim in words (for a part: the whole claim's words).
    source : str
        Where the paper makes it ("abstract", "Section 8.2, Fig. 22").
    verdict : str
        One of :data:`VERDICTS`.
    evidence : str
        What the runs show, in words with the numbers.
    numbers : Mapping[str, float]
        The numbers the verdict was reached on, by name (units in the names).
    reason : str
        Why the verdict is what it is, when the vocabulary word alone does not say.
    part : str
        What this part of a claim covers (a Table IV row, a model); "" for a whole claim.
    parts : tuple[Finding, ...]
        The parts of a claim judged part by part; empty otherwise.
    """

    claim: str
    source: str
    verdict: str
    evidence: str
    numbers: Mapping[str, float] = field(default_factory=dict)
    reason: str = ""
    part: str = ""
    parts: tuple[Finding, ...] = ()

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(
                f"verdict = {self.verdict!r} of the claim {self.claim!r} is not valid; "
                f"expected one of {list(VERDICTS)}"
            )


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
    if any(v in _HOLDING for v in verdicts):
        return HOLDS_IN_PART
    if DOES_NOT_HOLD in verdicts:
        return DOES_NOT_HOLD
    return CANNOT_BE_CHECKED


def by_parts(claim: str, source: str, parts: Sequence[Finding], evidence: str = "") -> Finding:
    """A claim judged part by part: its verdict combines the parts'; the evidence, unless
    given, lists each part's as "part: evidence"."""
    if not evidence:
        evidence = "; ".join(f"{p.part}: {p.evidence}" for p in parts if p.evidence)
    verdict = combined([p.verdict for p in parts])
    return Finding(claim, source, verdict, evidence, parts=tuple(parts))


def verdict_text(finding: Finding) -> str:
    """The verdict as the report prints it: the word and its reason, or those of each part."""
    if finding.parts:
        return "; ".join(f"{p.part}: {verdict_text(p)}" for p in finding.parts)
    return f"{finding.verdict}: {finding.reason}" if finding.reason else finding.verdict


def claims_table(findings: Sequence[Finding]) -> str:
    """The report's table of the paper's claims, one row per finding (Markdown)."""
    rows = [f"| {f.claim} | {f.source} | **{verdict_text(f)}** | {f.evidence} |" for f in findings]
    return (
        "| claim | where | verdict | evidence (this reproduction) |\n"
        "|---|---|---|---|\n" + "\n".join(rows) + "\n"
    )


def finding_as_dict(finding: Finding) -> dict:
    """A JSON-ready finding: its fields, and the verdict as printed (``verdict_text``)."""
    data = dataclasses.asdict(finding)
    data["numbers"] = dict(finding.numbers)
    data["parts"] = [finding_as_dict(p) for p in finding.parts]
    data["verdict_text"] = verdict_text(finding)
    return data
