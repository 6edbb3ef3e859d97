"""The figures of the Table IV runs: Figs. 11-17 of the paper and a few beyond it.

Each figure is one function of the runs (``{(scenario name, controller name): RunResult}``)
and the output folder that saves it and returns its file name; :func:`make_figures` draws
them all. A missing run leaves its curve out.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from rspm_drake.control.laws import PC_STATE
from rspm_drake.paper import CONTROLLERS
from rspm_drake.reports.formatting import legend, pyplot, save_png
from rspm_drake.reports.measures import error_norm_deg
from rspm_drake.reports.table_iv import CONTROLLER_TITLES, ROW_TITLES
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

__all__ = [
    "COLORS",
    "make_figures",
    "plot_error_norms",
]

COLORS = {
    "ctc": "tab:blue",
    "smc": "tab:orange",
    "smc_tde": "tab:green",
    "pc": "tab:red",
    "pc_literal": "tab:purple",
    "smc_chattering": "tab:brown",
}


def plot_error_norms(ax, results: Mapping, row: str, controllers, title: str, log=False) -> None:
    """‖e_x‖ over time of the runs of ``row`` with ``controllers``, one curve each.

    Parameters
    ----------
    ax : matplotlib Axes
        Drawn into.
    results : Mapping
        The runs (RunResult) by (scenario name, controller name).
    row : str
        The scenario name (Table IV row).
    controllers : sequence of str
        Controller names, one curve each; a run missing from ``results`` is skipped.
    title : str
        The axes' title.
    log : bool
        A logarithmic error axis (from 1e-4°).
    """
    for name in controllers:
        result = results.get((row, name))
        if result is None:
            continue
        label = CONTROLLER_TITLES[name] + ("" if result.stable else " (unstable)")
        ax.plot(result.t, error_norm_deg(result), color=COLORS.get(name), lw=0.9, label=label)
    ax.set_title(title)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("‖e_x‖ (°)")
    if log:
        ax.set_yscale("log")
        ax.set_ylim(bottom=1e-4)  # the error starts at 0; below 1e-4° is nothing to see
    ax.grid(alpha=0.3)
    legend(ax, fontsize=8)


def desired_trajectory_figure(results: Mapping, out: Path) -> list[str]:
    """Fig. 11: the desired trajectories (plantar/dorsiflexion, inversion/eversion)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for ax, row in zip(axes, ("upper_bound", "inversion_eversion"), strict=True):
        trajectory = load_scenario(paper_scenario_path(row), "pc").desired_trajectory()
        t = np.linspace(0.0, 12.0, 2401)
        x, xd, _ = trajectory.evaluate(t)
        for j, label in enumerate(("φ_d", "θ_d", "ψ_d")):
            ax.plot(t, np.degrees(x[:, j]), label=f"{label} (°)")
        ax.plot(t, np.degrees(xd[:, trajectory.axis]), "k--", lw=0.8, label="rate (°/s)")
        ax.set_title(
            "plantar/dorsiflexion (Fig. 11)" if row == "upper_bound" else "inversion/eversion"
        )
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        legend(ax, fontsize=8)
    return [save_png(fig, out / "fig11_desired_trajectory.png")]


def uncertainty_error_norms_figure(results: Mapping, out: Path) -> list[str]:
    """Fig. 12: error norms under lower (a) and upper (b) bound uncertainty."""
    fig, axes = pyplot().subplots(1, 2, figsize=(12, 4))
    plot_error_norms(axes[0], results, "lower_bound", CONTROLLERS, "(a) lower bound + noise")
    plot_error_norms(axes[1], results, "upper_bound", CONTROLLERS, "(b) upper bound + noise")
    return [save_png(fig, out / "fig12_error_norms_uncertainty.png")]


def axis_error_figures(results: Mapping, out: Path) -> list[str]:
    """Figs. 13-14: the per-axis tracking errors, upper and lower bound."""
    names = []
    for number, row in ((13, "upper_bound"), (14, "lower_bound")):
        fig, axes = pyplot().subplots(3, 1, figsize=(10, 7.5), sharex=True)
        for j, (ax, axis) in enumerate(zip(axes, ("φ", "θ", "ψ"), strict=True)):
            for name in CONTROLLERS:
                result = results.get((row, name))
                if result is None:
                    continue
                e = np.degrees(result.x_d[:, j] - result.x[:, j])
                ax.plot(result.t, e, color=COLORS[name], lw=0.8, label=CONTROLLER_TITLES[name])
            ax.set_ylabel(f"e_{axis} (°)")
            ax.grid(alpha=0.3)
        legend(axes[0], fontsize=8, ncol=4)
        axes[0].set_title(f"per-axis tracking errors, {ROW_TITLES[row]} (Fig. {number})")
        axes[-1].set_xlabel("t (s)")
        names.append(save_png(fig, out / f"fig{number}_axis_errors_{row}.png"))
    return names


def torque_figures(results: Mapping, out: Path) -> list[str]:
    """Figs. 15-16: the actuator torques with noise, one panel per controller."""
    names = []
    for number, row in ((15, "lower_bound"), (16, "upper_bound")):
        fig, axes = pyplot().subplots(2, 2, figsize=(12, 6.5), sharex=True)
        for ax, name in zip(axes.ravel(), CONTROLLERS, strict=True):
            result = results.get((row, name))
            if result is None:
                continue
            for i in range(3):
                ax.plot(result.t, result.tau[:, i], lw=0.6, label=f"τ{i + 1}")
            ax.set_title(f"{CONTROLLER_TITLES[name]}: {ROW_TITLES[row]}")
            ax.set_ylabel("τ (N·m)")
            ax.grid(alpha=0.3)
            legend(ax, fontsize=7, ncol=3)
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        names.append(save_png(fig, out / f"fig{number}_torques_{row}.png"))
    return names


def disturbance_figure(results: Mapping, out: Path) -> list[str]:
    """Fig. 17: the disturbance (a) and the error norms under it (b)."""
    fig, axes = pyplot().subplots(1, 2, figsize=(12, 4))
    any_run = next((r for (row, _), r in results.items() if row == "disturbance"), None)
    if any_run is not None:
        d = any_run.scenario.disturbance.build().evaluate(any_run.t)
        for i in range(3):
            axes[0].plot(any_run.t, d[:, i], lw=0.9, label=f"d{i + 1}")
    axes[0].set_title("(a) joint-space disturbance (scenarios.md)")
    axes[0].set_xlabel("t (s)")
    axes[0].set_ylabel("d (N·m)")
    axes[0].grid(alpha=0.3)
    legend(axes[0], fontsize=8)
    plot_error_norms(axes[1], results, "disturbance", ("ctc", "smc", "pc"), "(b) ‖e_x‖")
    return [save_png(fig, out / "fig17_disturbance.png")]


def ideal_and_inversion_figure(results: Mapping, out: Path) -> list[str]:
    """Beyond the paper: the ideal baseline (log scale) and the inversion/eversion motion."""
    fig, axes = pyplot().subplots(1, 2, figsize=(12, 4))
    plot_error_norms(
        axes[0], results, "ideal", [*CONTROLLERS, "pc_literal"], "ideal (log scale)", True
    )
    plot_error_norms(axes[1], results, "inversion_eversion", CONTROLLERS, "inversion/eversion")
    return [save_png(fig, out / "fig_ideal_and_inversion_eversion.png")]


def pc_variants_figure(results: Mapping, out: Path) -> list[str]:
    """Beyond the paper: the proof and literal PC, error norms (top) and etâ (bottom)."""
    rows = ("ideal", "upper_bound", "lower_bound", "disturbance")
    fig, axes = pyplot().subplots(2, 4, figsize=(16, 6.5))
    for k, row in enumerate(rows):
        plot_error_norms(axes[0, k], results, row, ("pc", "pc_literal"), ROW_TITLES[row], True)
        for name, style in (("pc", "-"), ("pc_literal", "--")):
            result = results.get((row, name))
            if result is None or "internal_state" not in result.signals:
                continue
            eta = result.signals["internal_state"][:, PC_STATE.slice("eta_hat")]
            for i in range(3):
                axes[1, k].plot(
                    result.t, eta[:, i], style, lw=0.8, label=f"{CONTROLLER_TITLES[name]} η̂{i + 1}"
                )
        axes[1, k].set_xlabel("t (s)")
        axes[1, k].set_ylabel("η̂ (rad/s²)")
        axes[1, k].grid(alpha=0.3)
        legend(axes[1, k], fontsize=6, ncol=2)
    return [save_png(fig, out / "fig_pc_variants.png")]


def _torque_zoom(ax, results: Mapping, row: str, name: str) -> None:
    """0.2 s of the torques of (row, name), with tau_1 of its noise-free twin dotted."""
    result = results.get((row, name))
    if result is None:
        return
    start = min(6.0, max(float(result.t[-1]) - 0.2, 0.0))
    window = (start, start + 0.2)
    keep = (result.t >= window[0]) & (result.t <= window[1])
    for i in range(3):
        ax.step(result.t[keep], result.tau[keep, i], where="post", lw=0.8, label=f"τ{i + 1}")
    quiet = results.get((f"{row}_no_noise", name))
    if quiet is not None:
        keep_quiet = (quiet.t >= window[0]) & (quiet.t <= window[1])
        ax.step(
            quiet.t[keep_quiet],
            quiet.tau[keep_quiet, 0],
            "k:",
            where="post",
            lw=0.8,
            label="τ1 without noise",
        )
    ax.set_title(f"{CONTROLLER_TITLES[name]}, upper bound + noise (zoom)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("τ (N·m)")
    ax.grid(alpha=0.3)
    legend(ax, fontsize=7)


def torque_zoom_figure(results: Mapping, out: Path) -> list[str]:
    """Beyond the paper: the torques of SMC, chattering SMC and SMC + TDE, zoomed in."""
    fig, axes = pyplot().subplots(1, 3, figsize=(15, 3.8))
    for ax, name in zip(axes, ("smc", "smc_chattering", "smc_tde"), strict=True):
        _torque_zoom(ax, results, "upper_bound", name)
    return [save_png(fig, out / "fig_torque_zoom_chattering_tde.png")]


FIGURES = (
    desired_trajectory_figure,
    uncertainty_error_norms_figure,
    axis_error_figures,
    torque_figures,
    disturbance_figure,
    ideal_and_inversion_figure,
    pc_variants_figure,
    torque_zoom_figure,
)


def make_figures(results: Mapping, out: Path) -> list[str]:
    """Draw every Table IV figure into ``out``; returns their file names in report order."""
    return [name for figure in FIGURES for name in figure(results, out)]
