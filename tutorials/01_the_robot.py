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
# # 1. The robot: kinematics, workspace and dynamics
#
# The 3-RRR spherical parallel manipulator of the paper: three actuated revolute joints on
# the base, three intermediate links, and the moving platform (MP) carrying the foot, all
# axes through one centre O. Its orientation is x = (φ, θ, ψ), XYZ Euler angles;
# θ = (θ₁, θ₂, θ₃) are the actuated angles. `rspm_drake/model` holds the explicit model and
# `shared/design/rspm-model.md` every convention.
#
# This notebook: the inverse and forward kinematics and their round trip, the Jacobian
# checked against a finite difference, the workspace and its conditioning, and the
# explicit task-space dynamics H, C, G checked against Drake's multibody tree.

# %%
import matplotlib.pyplot as plt
import numpy as np

from rspm_drake.model.dynamics import task_space_dynamics, task_space_dynamics_batch
from rspm_drake.model.kinematics import (
    forward_kinematics,
    inverse_kinematics,
    jacobian_sigma,
    kinematic_state,
    workspace_map,
)
from rspm_drake.model.multibody import make_tree_model
from rspm_drake.model.params import RobotParams, perturbed

robot = RobotParams.paper()  # Tables I and II; RobotParams.from_yaml(FILE) for your own
print("link angles alpha1, alpha2 (deg):", np.degrees([robot.alpha1, robot.alpha2]))

# %% [markdown]
# ## Inverse and forward kinematics
# The inverse kinematics is closed form (the working mode of the paper); the forward
# kinematics is a Newton iteration on it. Their round trip is exact to round-off:

# %%
x = np.radians([10.0, -5.0, 3.0])
theta = inverse_kinematics(robot, x)
x_back = forward_kinematics(robot, theta)
print("theta (deg):", np.degrees(theta).round(4))
print("FK(IK(x)) - x (rad):", np.abs(x_back - x).max())
assert np.abs(x_back - x).max() < 1e-10

# %% [markdown]
# ## The Jacobian
# J_σ = ∂θ/∂x maps orientation rates to actuated rates. A central difference of the inverse
# kinematics gives the same matrix:

# %%
step = 1e-6
finite_difference = np.column_stack(
    [(inverse_kinematics(robot, x + step * e) - inverse_kinematics(robot, x - step * e))
     / (2 * step) for e in np.eye(3)]
)  # fmt: skip
error = np.abs(finite_difference - jacobian_sigma(robot, x)).max()
print("J_sigma - central difference:", error)
assert error < 1e-7

# %% [markdown]
# ## The workspace
# Where the working mode reaches, and how well conditioned J_σ is there. The controllers
# run inside the ±30° operating box; the scenarios stop a run above cond(J_σ) = 20.

# %%
grid = np.linspace(-60.0, 60.0, 61)
slice_phi_theta = workspace_map(robot, grid, grid, [0.0])
cond = slice_phi_theta.cond[:, :, 0]
fig, ax = plt.subplots(figsize=(5, 4))
mesh = ax.pcolormesh(grid, grid, np.log10(cond).T, shading="auto", vmax=2.0)
ax.plot([-30, 30, 30, -30, -30], [-30, -30, 30, 30, -30], "w--")
ax.set_xlabel("φ (deg)")
ax.set_ylabel("θ (deg)")
ax.set_title("log10 cond(J_σ) at ψ = 0")
fig.colorbar(mesh, ax=ax)
inside = (np.abs(grid) <= 30.0)[:, None] & (np.abs(grid) <= 30.0)[None, :]
print("reachable in the ±30° square:", slice_phi_theta.reachable[:, :, 0][inside].mean())

# %% [markdown]
# ## The dynamics
# Eq. (35) of the paper: H(x) ẍ + C(x, ẋ) ẋ + G(x) = τ, in the actuated torques.
# J_σᵀ H is the mass matrix in x: symmetric and positive definite.

# %%
xdot = np.radians([20.0, -10.0, 5.0])
H, C, G = task_space_dynamics(robot, x, xdot)
mass = jacobian_sigma(robot, x).T @ H
print("asymmetry of J_sigma^T H:", np.abs(mass - mass.T).max())
print("its eigenvalues (kg m^2):", np.linalg.eigvalsh(0.5 * (mass + mass.T)).round(5))

# %% [markdown]
# ### Checked against Drake
# The same robot as a Drake `MultibodyPlant` tree (every limb a serial chain, the loops
# open) projected onto the closed chain by the natural orthogonal complement gives the
# mass matrix, the Coriolis and the gravity terms independently of the explicit model.
# At 50 random states of the ±25° box:

# %%
tree = make_tree_model(robot)
rng = np.random.default_rng(0)
X = np.radians(rng.uniform(-25.0, 25.0, (50, 3)))
Xdot = rng.uniform(-1.0, 1.0, (50, 3))
h, c, g, js = task_space_dynamics_batch(robot, X, Xdot, return_jacobian=True)
worst = 0.0
for k in range(len(X)):
    m_tree, c_tree, g_tree = tree.projected_dynamics(kinematic_state(robot, X[k], Xdot[k]))
    ours = (js[k].T @ h[k], js[k].T @ c[k] @ Xdot[k], js[k].T @ g[k])
    for theirs, mine in zip((m_tree, c_tree, g_tree), ours, strict=True):
        worst = max(worst, float(np.abs(theirs - mine).max() / np.abs(theirs).max()))
print("largest relative difference, explicit vs Drake:", worst)
assert worst < 1e-8

# %% [markdown]
# ## An uncertain model
# The controllers' model of Table IV's upper bound: every inertia ×1.3, every angle ×1.15.
# What the certificates of tutorial 3 study is the mismatch Δ = H⁻¹Ĥ between the robot's
# H and the model's Ĥ: Δ = I for an exact model. `rspm_drake/uncertainty/*.yaml` describes
# such sets factor by factor.

# %%
upper = perturbed(robot, inertia_scale=1.3, kinematic_scale=1.15)
H_model, _, _ = task_space_dynamics(upper, x, np.zeros(3))
delta = np.linalg.solve(H, H_model)
print("eigenvalues of Delta at x:", np.linalg.eigvals(delta).round(3))
