"""The paper's published numbers and claims, written once (Ahmadi, Kamali Eigoli and
Taghvaeipour, Robotica 2024). Reports compare the runs with these; nothing here is tuned.

Plain data with no imports from the rest of the package, so every layer may read it.
"""

from __future__ import annotations

from dataclasses import dataclass

# Controllers of Table III, in the paper's order.
CONTROLLERS = ("ctc", "smc", "smc_tde", "pc")

# Table IV: (max ‖e‖, mean ‖e‖) in degrees, keyed by (scenario file, controller). The
# disturbance row has no SMC + TDE entry.
TABLE_IV: dict[tuple[str, str], tuple[float, float]] = {
    ("upper_bound", "ctc"): (0.845, 0.324),
    ("upper_bound", "smc"): (0.736, 0.304),
    ("upper_bound", "smc_tde"): (0.863, 0.406),
    ("upper_bound", "pc"): (0.558, 0.209),
    ("lower_bound", "ctc"): (0.445, 0.273),
    ("lower_bound", "smc"): (0.3942, 0.228),
    ("lower_bound", "smc_tde"): (0.446, 0.293),
    ("lower_bound", "pc"): (0.371, 0.271),
    ("disturbance", "ctc"): (2.166, 0.963),
    ("disturbance", "smc"): (1.92, 0.862),
    ("disturbance", "pc"): (1.261, 0.605),
}

# Table IV's rows, by scenario file.
TABLE_IV_ROWS = ("upper_bound", "lower_bound", "disturbance")

# Section 7 / Table V: with the RLPM the tracking error stays below this bound, degrees.
RLPM_ERROR_BOUND_DEG = 0.6


# How a claimed reduction is judged, by every report: it holds when the measured reduction
# is at least this share of the claimed one ...
REDUCTION_HOLDS_FROM = 0.8
# ... and holds by a wider margin beyond this multiple of the claim plus this offset.
REDUCTION_WIDER_FACTOR = 1.5
REDUCTION_WIDER_OFFSET = 0.05


@dataclass(frozen=True)
class ReductionClaim:
    """ "In ``row``, ``better``'s max ‖e‖ is ``fraction`` below ``worse``'s" (``source``).

    The rule that judges it (:meth:`holds`, :meth:`holds_by_a_wider_margin`) is the one of
    every report: ``rspm reproduce`` on the prototype runs, ``rspm verify`` on the
    explicit-model and error-model runs. A measured reduction r (a fraction of ``worse``'s
    max ‖e‖, like ``fraction``) supports the claim when r >= ``REDUCTION_HOLDS_FROM`` ×
    ``fraction``: a tolerance relative to the claim, because the claim is itself relative.
    A fixed slack of 7.5 percentage points would treat the paper's claims unequally: it
    agrees with the relative rule for the abstract's 37.5 % (both ask for 30 %) but accepts
    4.5 % for a claimed 12 % (not two fifths of it) and asks 34.5 % for a claimed 42 % (more
    than four fifths). The paper's own Table IV numbers meet every claim under the relative
    rule (e.g. 34.3 % for the abstract's 37.5 %).
    """

    row: str  # scenario file of the Table IV row
    better: str  # controller kind
    worse: str  # controller kind
    fraction: float  # the claimed relative reduction of the max error norm
    text: str  # the claim in words
    source: str  # where the paper makes it

    @property
    def threshold(self) -> float:
        """The smallest measured reduction (a fraction) under which the claim holds."""
        return REDUCTION_HOLDS_FROM * self.fraction

    def holds(self, measured: float) -> bool:
        """Whether a measured reduction ``measured`` (1 - better's / worse's max ‖e‖)
        supports the claim: at least :attr:`threshold`."""
        return bool(measured >= self.threshold)

    def holds_by_a_wider_margin(self, measured: float) -> bool:
        """Whether ``measured`` exceeds the claim clearly: beyond
        ``REDUCTION_WIDER_FACTOR`` × ``fraction`` + ``REDUCTION_WIDER_OFFSET``."""
        return bool(measured > REDUCTION_WIDER_FACTOR * self.fraction + REDUCTION_WIDER_OFFSET)


REDUCTION_CLAIMS = (
    ReductionClaim(
        "disturbance",
        "pc",
        "smc",
        0.375,
        "Under the external disturbance the PC's max tracking-error norm is 37.5 % less "
        "than the SMC's",
        "abstract",
    ),
    ReductionClaim(
        "upper_bound",
        "smc",
        "ctc",
        0.12,
        "Upper-bound uncertainty: SMC reduces the max error norm by 12 % vs CTC",
        "conclusion",
    ),
    ReductionClaim(
        "upper_bound",
        "pc",
        "ctc",
        0.34,
        "Upper-bound uncertainty: the PC reduces the max error norm by 34 % vs CTC",
        "conclusion",
    ),
    ReductionClaim(
        "disturbance",
        "smc",
        "ctc",
        0.12,
        "Disturbance: SMC reduces the max error norm by 12 % vs CTC",
        "conclusion",
    ),
    ReductionClaim(
        "disturbance",
        "pc",
        "ctc",
        0.42,
        "Disturbance: the PC reduces the max error norm by 42 % vs CTC",
        "conclusion",
    ),
)


@dataclass(frozen=True)
class Claim:
    """A claim of the paper that the reports check against the runs."""

    text: str  # the claim in words
    source: str  # where the paper makes it


# Section 8.2 and Table IV: the tracking comparison.
PC_LOWEST_ERROR = Claim(
    "The PC gives the lowest max and mean error norm in every Table IV row",
    "Table IV (bold), Section 8.2",
)
TDE_TORQUE_OSCILLATES_WITH_NOISE = Claim(
    "With measurement noise the SMC + TDE torques are very oscillatory, because TDE "
    "differentiates the measured rate (Figs. 15-16)",
    "Section 8.2",
)
NOISE_HARDLY_INCREASES_ERROR = Claim(
    "The tracking error is not much increased by the noise",
    "Section 8.2",
)
IDEAL_SAME_LEVEL = Claim(
    "In ideal conditions the controllers track at the same level",
    "Section 8.2",
)

# Section 8.2 and Table V: passive exercise against the ankle resistance.
CASE_1_LPM_AND_RLPM_ALIKE = Claim(
    "Case 1 (accurate LPM): the tracking error is negligible and LPM and RLPM differ little",
    "Section 8.2, Fig. 20(a)",
)
CASE_2_RLPM_REDUCES_ERROR = Claim(
    "Case 2 (F0 = 6 N·m): the LPM keeps the loop stable with a visible error; the RLPM "
    "reduces it significantly",
    "Section 8.2, Fig. 20(b)",
)
CASES_3_4_UNSTABLE_WITHOUT_OBSERVER = Claim(
    "Cases 3 and 4: the robot becomes unstable without the observer",
    "Section 8.2",
)
RLPM_ERROR_BELOW_BOUND = Claim(
    f"With the RLPM the tracking error stays below {RLPM_ERROR_BOUND_DEG}° (cases 3 and 4)",
    "Section 8.2, Fig. 22",
)
OBSERVER_ESTIMATES_RESISTANCE = Claim(
    "Despite the measurement noise and the parametric uncertainties the observer estimates "
    "the torque needed against the resistance",
    "Section 8.2, Figs. 21, 23",
)
