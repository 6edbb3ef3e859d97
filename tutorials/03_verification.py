# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 3. Verification: Lyapunov functions, margins, and "proved on the continuum"
#
# With the controllers' model wrong by Δ = H⁻¹Ĥ (tutorial 1), the tracking error of a law
# whose feedback at zero error is linear obeys ξ̇ = A(Δ) ξ + B ν, ξ = (e, ė, ...): an
# *uncertain linear error system*, one A per model and orientation. `rspm verify` asks of
# it: is there one quadratic Lyapunov function V = ξᵀPξ for every A of the set (a common
# quadratic Lyapunov function, CQLF)? how far can the set be scaled before none exists? what
# do the margins of the digital loop say? and does the answer hold for *every* orientation
# and model of the set, not only the sampled ones?

# %%
import numpy as np

from rspm_drake.analysis import continuum, cqlf, error_model, margins, setups
from rspm_drake.model.params import RobotParams

robot = RobotParams.paper()
trajectory = setups.paper_scenario("ideal").desired_trajectory()
box = setups.paper_box()  # the paper's uniform box: inertia ±30 %, angles ±15 %
print("the paper's box (inertia, kinematic half-widths):", box)

# %% [markdown]
# ## A common Lyapunov function on samples
# Δ at 24 seeded orientations of the ±25° box and along the trajectory, for the models of
# the box's 3 × 3 grid and two random ones; CTC's error family over them; one SDP
# (Clarabel) with cutting planes, and its solution re-checked in numpy on every matrix.

# %%
ops = error_model.operating_set(n_box=24, n_trajectory=12, n_tube=1, duration_s=12.0)
mismatch = error_model.MismatchModel(robot, ops)
models = error_model.uncertainty_points(1.0, n_random=2)
family = error_model.error_family("ctc", mismatch.delta(models).delta)
common = cqlf.common_lyapunov(family)
print(f"{family.A.shape[0]} matrices; certified: {common.certified}; "
      f"worst re-check λ_max(AᵀP + PA)/‖·‖ = {common.worst_recheck:.2e}")  # fmt: skip
lmi = np.swapaxes(family.A, 1, 2) @ common.P + common.P @ family.A
assert np.linalg.eigvalsh(lmi).max() < 0.0  # the same check, written out

# %% [markdown]
# ## How far it holds
# The largest radius r for which the box scaled by r about the nominal model is certified,
# and the smallest r at which a frozen model is found unstable (bisection between them):

# %%
radius = cqlf.robustness_margin("ctc", mismatch, r_max=2.0, tolerance=0.05, n_random=2)
print(f"certified up to r = {radius.radius:.3f}")
if radius.destabilizing:
    print("frozen counterexample:", radius.destabilizing)

# %% [markdown]
# ## Margins of the digital loop
# The loop linearized at a point of the trajectory, with the 1 kHz zero-order hold: its
# stability, the loop-at-a-time disk margins and the multiloop one (every channel's gain
# and phase perturbed at once, which the loop-at-a-time margins overstate).

# %%
rows = margins.margin_study(robot, {"nominal": robot}, trajectory, times=(3.0,),
                            controllers=("ctc", "pc"))  # fmt: skip
for row in rows:
    loop = row.sampled
    multiloop = "—" if loop.multiloop is None else f"{loop.multiloop.disk_margin:.3f}"
    print(f"{row.controller}: stable {loop.stable}, spectral radius {loop.spectral_radius:.5f}, "
          f"loop-at-a-time α {loop.min_disk_margin():.3f}, multiloop α {multiloop}")  # fmt: skip

# %% [markdown]
# ## Proved on the continuum
# A sampled certificate says nothing between the samples. The covering makes it hold on
# the continuum: the tube of orientations ±3° about the trajectory × every model of the
# box is cut into cells; on each cell rigorous enclosures of Δ (interval Taylor models
# through the compiled kinematics, with rigorous sines and cosines) give a matrix polytope
# that holds every A of the cell, and one P must make every vertex's LMI negative definite.
# A cell that fails is split (branch and bound) until every cell is proved, a frozen
# counterexample is found, or the budget runs out.

# %%
config = continuum.ContinuumConfig(max_depth=2)
covering = continuum.cover_tube(robot, trajectory, "ctc", box, config, tube_deg=3.0, quiet=True)
print(f"{covering.region}: proved {covering.proved} ({covering.n_proved} cells proved, "
      f"{covering.n_open} open, {covering.time_s:.0f} s)")  # fmt: skip

# %% [markdown]
# A proved covering's P holds at points the covering never evaluated: random orientations
# of the tube and random models of the box, with Δ computed independently of the
# enclosures:

# %%
if covering.proved:
    region = continuum.tube_region(trajectory, 3.0, 1.5)
    rng = np.random.default_rng(4)
    bounds = np.radians(np.asarray(region.bounds_deg))
    x = rng.uniform(bounds[:, 0], bounds[:, 1], (40, 3))
    scales = 1.0 + np.asarray(box) * rng.uniform(-1.0, 1.0, (40, 2))
    points = error_model.operating_set(n_box=1, n_trajectory=1, n_tube=0, duration_s=4.0)
    points = error_model.OperatingSet(**{**points.__dict__, "X": x})
    fresh = error_model.error_family(
        "ctc", error_model.MismatchModel(robot, points).delta(scales).delta
    )
    lmi = np.swapaxes(fresh.A, 1, 2) @ covering.P + covering.P @ fresh.A
    print(
        "largest eigenvalue at 1600 fresh (orientation, model) pairs:",
        np.linalg.eigvalsh(lmi).max(),
    )
    assert np.linalg.eigvalsh(lmi).max() < 0.0
