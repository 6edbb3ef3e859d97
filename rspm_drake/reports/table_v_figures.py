"""The figures of the Table V runs: Figs. 19-24 of the paper and two beyond it.

Each figure is one function of the runs indexed by (case, model, compensation, variant)
(``table_v.index_results``) and the output folder that saves it and returns its file
name(s); :func:`make_table_v_figures` draws them all. A missing run leaves its curve out.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from rspm_drake.model.ankle import TABLE_V_CASES, elastic_sagittal
from rspm_drake.paper import RLPM_ERROR_BOUND_DEG
from rspm_drake.reports.formatting import legend, pyplot, save_png
from rspm_drake.reports.measures import error_norm_deg
from rspm_drake.reports.table_v import (
    COMPENSATION_TITLES,
    COMPENSATIONS,
    MODEL_TITLES,
    MODELS,
    index_results,
)

__all__ = ["COMPENSATION_COLORS", "make_table_v_figures"]

COMPENSATION_COLORS = {"none": "0.55", "lpm": "tab:blue", "rlpm": "tab:red"}


def _plot_error_norms(ax, table: Mapping, case: int, model: str, title: str) -> None:
    """‖e_x‖ of each compensation in one case and model (log scale), with the RLPM bound."""
    for compensation in COMPENSATIONS:
        result = table.get((case, model, compensation, "proof"))
        if result is None:
            continue
        label = COMPENSATION_TITLES[compensation]
        if not result.stable:
            label += f" (unstable at {result.verdict.end_time_s:.2f} s)"
        ax.plot(
            result.t,
            error_norm_deg(result),
            color=COMPENSATION_COLORS[compensation],
            lw=0.9,
            label=label,
        )
    ax.set_title(title)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("‖e_x‖ (°)")
    ax.set_yscale("log")
    ax.set_ylim(bottom=1e-4)
    ax.axhline(
        RLPM_ERROR_BOUND_DEG,
        color="k",
        ls=":",
        lw=0.7,
        label=f"{RLPM_ERROR_BOUND_DEG}° (paper, RLPM)",
    )
    ax.grid(alpha=0.3)
    legend(ax, fontsize=7)


def _plot_observer(axes, result, title: str) -> None:
    """tau_e (solid), xi_e (dashed) and the observer's target tau_e − d (dotted), per joint."""
    signals = result.signals
    for i, ax in enumerate(axes):
        ax.plot(result.t, signals["ankle_tau_e"][:, i], "k", lw=0.9, label="τ_e = τ_rl − τ_r")
        ax.plot(result.t, signals["observer_xi"][:, i], "r--", lw=0.9, label="ξ_e (observer)")
        if "observer_target" in signals:
            ax.plot(
                result.t,
                signals["observer_target"][:, i],
                "b:",
                lw=0.9,
                label="τ_e − d (model mismatch incl. foot)",
            )
        ax.set_ylabel(f"joint {i + 1} (N·m)")
        ax.grid(alpha=0.3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")


def resistance_loops_figure(table: Mapping, out: Path) -> list[str]:
    """Fig. 19: the actual ankle's resistance over a run against the four LPM lines."""
    fig, ax = pyplot().subplots(figsize=(7.5, 5))
    loop = table.get((1, "nominal", "rlpm", "proof")) or next(
        (r for k, r in table.items() if k[3] == "proof"), None
    )
    theta = np.linspace(-22.0, 22.0, 441)
    for case, lpm in TABLE_V_CASES.items():
        ax.plot(
            theta,
            elastic_sagittal(theta, lpm.f0_nm, lpm.k_dorsi_nm_per_deg, lpm.k_plantar_nm_per_deg),
            lw=1.2,
            ls="--",
            label=f"LPM case {case}",
        )
    if loop is not None:
        ankle = loop.scenario.ankle.ankle_params()
        ax.plot(
            theta,
            elastic_sagittal(
                theta, ankle.f0_nm, ankle.k_dorsi_nm_per_deg, ankle.k_plantar_nm_per_deg
            ),
            "k:",
            lw=0.9,
            label="actual elastic part",
        )
        ax.plot(
            np.degrees(loop.x[:, 0]),
            loop.signals["ankle_resistance"][:, 0],
            "k",
            lw=1.0,
            label=f"actual F over the run ({loop.scenario.run_name})",
        )
    ax.set_xlabel("θ_a = φ (°)")
    ax.set_ylabel("F, sagittal (N·m)")
    ax.set_title("Actual ankle resistance (hysteresis) and the four LPMs (Fig. 19)")
    ax.grid(alpha=0.3)
    legend(ax, fontsize=8)
    return [save_png(fig, out / "fig19_ankle_resistance_loops.png")]


def error_norm_figures(table: Mapping, out: Path) -> list[str]:
    """Figs. 20 and 22: the error norms with and without the observer, cases 1-2 and 3-4."""
    names = []
    for number, cases in ((20, (1, 2)), (22, (3, 4))):
        fig, axes = pyplot().subplots(2, 2, figsize=(12, 7), sharex=True)
        for row, model in enumerate(MODELS):
            for col, case in enumerate(cases):
                _plot_error_norms(
                    axes[row, col], table, case, model, f"case {case}, {MODEL_TITLES[model]}"
                )
        names.append(
            save_png(fig, out / f"fig{number}_error_norms_cases_{cases[0]}_{cases[1]}.png")
        )
    return names


def _observer_figure(table: Mapping, cases, model: str, title: str, path: Path) -> str:
    """tau_e against the observer's estimate xi_e, one column per case (RLPM runs)."""
    fig, axes = pyplot().subplots(3, len(cases), figsize=(4.25 * len(cases) + 3.5, 8), sharex=True)
    for col, case in enumerate(cases):
        result = table.get((case, model, "rlpm", "proof"))
        if result is not None:
            _plot_observer(axes[:, col], result, f"case {case}, RLPM, {title}")
    legend(axes[0, 0], fontsize=7)
    return save_png(fig, path)


def observer_figures(table: Mapping, out: Path) -> list[str]:
    """Figs. 21 and 23 (nominal model), then all four cases with the upper-bound model and
    noise (the paper's "despite the noise and the uncertainties")."""
    names = [
        _observer_figure(
            table,
            cases,
            "nominal",
            "nominal model",
            out / f"fig{number}_observer_cases_{cases[0]}_{cases[1]}.png",
        )
        for number, cases in ((21, (1, 2)), (23, (3, 4)))
    ]
    names.append(
        _observer_figure(
            table,
            tuple(TABLE_V_CASES),
            "uncertain",
            "upper bound + noise",
            out / "fig_observer_uncertain_noise.png",
        )
    )
    return names


def control_effort_figure(table: Mapping, out: Path) -> list[str]:
    """Fig. 24: the motor torques in the four cases, LPM (dashed) against RLPM (solid)."""
    fig, axes = pyplot().subplots(2, 2, figsize=(12, 7), sharex=True)
    for ax, case in zip(axes.ravel(), TABLE_V_CASES, strict=True):
        for compensation, style in (("lpm", "--"), ("rlpm", "-")):
            result = table.get((case, "nominal", compensation, "proof"))
            if result is None:
                continue
            for i in range(3):
                ax.plot(
                    result.t,
                    result.tau[:, i],
                    style,
                    color=f"C{i}",
                    lw=0.8,
                    label=f"τ{i + 1} {COMPENSATION_TITLES[compensation]}",
                )
        ax.set_title(f"case {case}: motor torques, nominal model (Fig. 24)")
        ax.set_ylabel("τ (N·m)")
        ax.grid(alpha=0.3)
        legend(ax, fontsize=6, ncol=2)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    return [save_png(fig, out / "fig24_control_efforts.png")]


def effort_split_figure(table: Mapping, out: Path) -> list[str]:
    """Who supplies the effort: the PC's own torque and the compensation, LPM vs RLPM."""
    fig, axes = pyplot().subplots(1, 4, figsize=(17, 3.8), sharey=True)
    for ax, case in zip(axes, TABLE_V_CASES, strict=True):
        for compensation, style in (("lpm", "--"), ("rlpm", "-")):
            result = table.get((case, "nominal", compensation, "proof"))
            if result is None or "controller_tau" not in result.signals:
                continue
            title = COMPENSATION_TITLES[compensation]
            ax.plot(
                result.t,
                np.linalg.norm(result.signals["controller_tau"], axis=1),
                style,
                color="tab:purple",
                lw=0.9,
                label=f"‖τ_PC‖, {title}",
            )
            ax.plot(
                result.t,
                np.linalg.norm(result.signals["compensation_tau"], axis=1),
                style,
                color="tab:olive",
                lw=0.9,
                label=f"‖compensation‖, {title}",
            )
        ax.set_title(f"case {case}, nominal model")
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        legend(ax, fontsize=6)
    axes[0].set_ylabel("N·m")
    return [save_png(fig, out / "fig24b_effort_split.png")]


FIGURES = (
    resistance_loops_figure,
    error_norm_figures,
    observer_figures,
    control_effort_figure,
    effort_split_figure,
)


def make_table_v_figures(results: Mapping, out: Path) -> list[str]:
    """Draw every Table V figure of the ankle runs in ``results`` into ``out``; returns
    their file names in report order."""
    table = index_results(results)
    return [name for figure in FIGURES for name in figure(table, out)]
