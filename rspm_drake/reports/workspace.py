"""Workspace figure: reachability and conditioning of the RSPM over orientation grids.

Writes ``workspace.png`` and ``workspace.md`` (a summary table) into --out:

- cond(J_sigma) over (phi, theta) at psi = 0 and over (phi, psi) at theta = 0, with the
  unreachable region and the default ±30° operating box drawn;
- cond(J_sigma) along single-axis rotations, which reach much further than combined ones;
- the worst conditioning in growing cubes ``|phi|``, ``|theta|``, ``|psi|`` <= a (rspm-model.md §2).

Usage: python -m rspm_drake.reports.workspace --out results/workspace [--overwrite]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rspm_drake.io import prepare_out_dir, save_figure, write_text_atomic
from rspm_drake.model.kinematics import DEFAULT_BOX_DEG, workspace_map
from rspm_drake.model.params import RobotParams
from rspm_drake.tables import format_number, markdown_table

# The columns of workspace.md's table.
CUBE_HEADER = ("cube half width (deg)", "reachable fraction", "worst cond(J_sigma)")


def cube_conditioning(params: RobotParams, half_widths_deg, points: int = 13):
    """(half width, fraction reachable, worst cond) for cubes ``|x_i|`` <= a.

    Parameters
    ----------
    params : RobotParams
        The robot.
    half_widths_deg : sequence of float
        The cubes' half widths a, deg.
    points : int
        Grid values per axis (a cube's grid: points × points × points orientations).

    Returns
    -------
    list of (float, float, float)
        Per cube: a (deg), the share of its grid reachable in the working mode and the
        largest cond(J_sigma) over the reachable points.
    """
    rows = []
    for a in half_widths_deg:
        grid = np.linspace(-a, a, points)
        wmap = workspace_map(params, grid, grid, grid)
        rows.append((a, float(wmap.reachable.mean()), float(wmap.cond[wmap.reachable].max())))
    return rows


def simulate(params: RobotParams, resolution: int = 121) -> dict:
    """Compute the maps: planar slices, single-axis conditioning and the cube table."""
    planar = np.linspace(-60.0, 60.0, resolution)
    axis_range = np.linspace(-89.0, 89.0, 357)
    return {
        "planar": planar,
        "phi_theta": workspace_map(params, planar, planar, [0.0]),
        "phi_psi": workspace_map(params, planar, [0.0], planar),
        "axis_range": axis_range,
        "single": {
            "phi": workspace_map(params, axis_range, [0.0], [0.0]).cond.ravel(),
            "theta": workspace_map(params, [0.0], axis_range, [0.0]).cond.ravel(),
            "psi": workspace_map(params, [0.0], [0.0], axis_range).cond.ravel(),
        },
        "cubes": cube_conditioning(params, [10, 20, 25, 30, 35, 40, 45]),
    }


def write_outputs(data: dict, out: Path) -> None:
    """workspace.png and workspace.md into ``out`` (each written atomically)."""
    fig = workspace_figure(data)
    save_figure(fig, out / "workspace.png", dpi=110)
    plt.close(fig)
    write_text_atomic(out / "workspace.md", cube_table(data["cubes"]))


def workspace_figure(data: dict):
    """The two planar conditioning maps (with the operating box) and the single-axis curves."""
    planar, phi_theta, phi_psi = data["planar"], data["phi_theta"], data["phi_psi"]
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    for ax, (xlabel, ylabel), image in (
        (axes[0], ("phi (deg)", "theta (deg)"), phi_theta.cond[:, :, 0]),
        (axes[1], ("phi (deg)", "psi (deg)"), phi_psi.cond[:, 0, :]),
    ):
        shown = np.where(np.isfinite(image), np.log10(image), np.nan)
        mesh = ax.pcolormesh(planar, planar, shown.T, shading="auto", cmap="viridis", vmax=2.0)
        box = DEFAULT_BOX_DEG
        ax.plot([-box, box, box, -box, -box], [-box, -box, box, box, -box], "w--", lw=1.2)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title("log10 cond(J_sigma); blank = unreachable/singular")
        fig.colorbar(mesh, ax=ax)
    for name, cond in data["single"].items():
        axes[2].semilogy(data["axis_range"], cond, label=f"{name} only")
    axes[2].set_xlabel("angle (deg)")
    axes[2].set_ylabel("cond(J_sigma)")
    axes[2].set_title("single-axis rotations")
    axes[2].legend()
    axes[2].grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def cube_table(cubes) -> str:
    """workspace.md: reachable fraction and worst conditioning of each cube."""
    rows = [[f"{a:g}", format_number(frac, 3), format_number(cond, 2)] for a, frac, cond in cubes]
    lines = [
        "# Workspace of the RSPM (working mode)",
        "",
        markdown_table(CUBE_HEADER, rows),
        "",
        "Grid: 13 points per axis. The default operating box is ±30° on each angle.",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """``rspm workspace --out DIR``: writes the figure and the table, prints the cubes."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/workspace"))
    parser.add_argument("--robot", type=Path, default=None, help="robot YAML (default: paper)")
    parser.add_argument("--overwrite", action="store_true", help="write into a non-empty --out")
    args = parser.parse_args(argv)
    params = RobotParams.from_yaml(args.robot) if args.robot else RobotParams.paper()
    out = prepare_out_dir(args.out, args.overwrite)
    summary = simulate(params)
    write_outputs(summary, out)
    for a, frac, cond in summary["cubes"]:
        print(f"cube ±{a:g}°: reachable {frac:.3f}, worst cond(J_sigma) {cond:.2f}")
    print(f"wrote {out / 'workspace.png'} and {out / 'workspace.md'}")
    return 0
