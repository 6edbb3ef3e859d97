"""The figures of ``rspm verify``: fig_vc.png, fig_radius.png, fig_bounds.png, fig_runs.png
and fig_eigenvalues.png, one function each, from the results of
:mod:`~rspm_drake.analysis.verification_results`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rspm_drake.analysis import lyapunov
from rspm_drake.analysis.families import family_title
from rspm_drake.analysis.verification_results import (
    RUN_CONTROLLERS,
    VerificationResults,
    box_text,
    has_noise,
)

DPI = 110


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (imported when figures are drawn)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)


def _vc_case(results: VerificationResults) -> tuple[str, bool]:
    """(scenario key, noisy) of the explicit-plant PC runs to plot: the upper-bound runs
    without noise if there, else the first real runs logged."""
    logged = [key for key, rep in results.explicit.decrease.items() if rep is not None]
    case = (
        ("upper_bound", False)
        if ("upper_bound", "pc", False) in logged
        else (logged or [("", "")])[0]
    )
    return case[0], case[-1]


def vc_figure(results: VerificationResults, path: Path) -> None:
    """V_C along the PC runs of the explicit model, and the terms of V̇_C of the proof
    variant (intervals where V_C increases shaded)."""
    fig, axes = _pyplot().subplots(2, 1, figsize=(9, 6), sharex=True)
    case = _vc_case(results)
    for key, rep in results.explicit.decrease.items():
        if rep is None or (key[0], key[2]) != case:
            continue
        axes[0].semilogy(rep.t, np.maximum(rep.V, 1e-16), label=f"V_C, {key[1]}")
        if key[1] == "pc":
            for name in lyapunov.VDOT_TERMS:
                if np.any(rep.terms[name]):
                    axes[1].plot(rep.t, rep.terms[name], label=name, lw=0.8)
            for t0, t1, _ in rep.intervals:
                axes[0].axvspan(t0, t1, color="tab:red", alpha=0.15, lw=0)
    axes[0].set_ylabel("V_C")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend()
    noise = "noise" if case[1] else "no noise"
    axes[0].set_title(f"PC on the explicit model, {case[0]}, {noise} (red: V_C increasing, proof)")
    axes[1].set_ylabel("terms of V̇_C (proof)")
    axes[1].set_xlabel("t (s)")
    axes[1].set_yscale("symlog", linthresh=1e-3)
    if axes[1].get_legend_handles_labels()[0]:
        axes[1].legend(fontsize=8)
    _save(fig, path)


def radius_figure(results: VerificationResults, path: Path) -> None:
    """Certified and destabilizing radius of each family against the paper's box."""
    radii = results.robustness.radii
    fig, ax = _pyplot().subplots(figsize=(9, 0.5 + 0.5 * max(len(radii), 1)))
    names = list(radii)
    y = np.arange(len(names))
    ax.barh(y, [radii[n].radius for n in names], color="tab:green", label="certified")
    upper = [radii[n].destabilizing["radius"] if radii[n].destabilizing else np.nan for n in names]
    ax.plot(upper, y, "kx", ms=9, label="destabilizing (frozen)")
    ax.axvline(1.0, color="tab:red", ls="--", label="paper's box")
    ax.set_yticks(y, [family_title(n) for n in names], fontsize=8)
    ax.set_xlabel(f"uncertainty radius r (1 = the paper's box: {box_text()})")
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3)
    _save(fig, path)


def bounds_figure(results: VerificationResults, path: Path) -> None:
    """Each invariant-ellipsoid bound against the simulated max ‖e‖ of each case."""
    comparisons = results.bounds.comparisons
    fig, ax = _pyplot().subplots(figsize=(10, 4))
    keys = list(comparisons)
    x = np.arange(len(keys))
    bounds = [np.degrees(comparisons[k].ellipsoid.bound) for k in keys]
    ax.bar(x, bounds, color="lightgray", label="ellipsoid bound")
    markers = {"along trajectory": "o", "worst frozen": "v", "switching": "s"}
    for case, marker in markers.items():
        values = [np.degrees(comparisons[k].simulated.get(case, np.nan)) for k in keys]
        ax.plot(x, values, marker, ls="", label=f"simulated: {case}")
    ax.set_xticks(x, [f"{s}\n{f}" for s, f in keys], fontsize=7)
    ax.set_ylabel("max ‖e‖ (deg)")
    ax.legend(fontsize=8)
    _save(fig, path)


def runs_figure(results: VerificationResults, path: Path) -> None:
    """‖e‖ of every controller per scenario: error model (solid), explicit model (dotted)."""
    scenarios = list(dict.fromkeys(key[0] for key in results.error_model.runs))
    fig, axes = _pyplot().subplots(
        max(len(scenarios), 1), 1, figsize=(9, 7), sharex=True, squeeze=False
    )
    for ax, scenario in zip(axes[:, 0], scenarios, strict=False):
        noisy = has_noise(scenario)
        for index, name in enumerate(RUN_CONTROLLERS):
            color = f"C{index}"
            run = results.error_model.runs.get((scenario, name, noisy))
            if run is not None:
                error = np.degrees(np.linalg.norm(run.e, axis=1)) + 1e-9
                ax.semilogy(run.t, error, lw=0.8, color=color, label=name)
            full = results.explicit.runs.get((scenario, name, noisy))
            if full is not None and len(full.t):
                error = np.degrees(np.linalg.norm(full.x_d - full.x, axis=1)) + 1e-9
                ax.semilogy(full.t, error, lw=0.8, ls=":", color=color)
        ax.set_ylabel(f"{scenario}\n‖e‖ (deg)")
        ax.set_ylim(1e-4, 1e2)
    axes[0, 0].legend(
        fontsize=7, ncol=3, loc="lower right", title="solid: error model, dotted: explicit model"
    )
    axes[-1, 0].set_xlabel("t (s)")
    _save(fig, path)


def eigenvalue_figure(results: VerificationResults, path: Path) -> None:
    """Closed-loop eigenvalues at every margin point and model: continuous (s), sampled (z)."""
    rows = results.margins.rows
    fig, (ax_s, ax_z) = _pyplot().subplots(1, 2, figsize=(12, 5))
    for index, name in enumerate(dict.fromkeys(row.controller for row in rows)):
        own = [row for row in rows if row.controller == name]
        continuous = [row.continuous.eigenvalues for row in own if row.continuous is not None]
        if continuous:
            eigs = np.concatenate(continuous)
            ax_s.plot(eigs.real, eigs.imag, "o", ms=3, ls="", color=f"C{index}", label=name)
        eigs = np.concatenate([row.sampled.eigenvalues for row in own])
        ax_z.plot(eigs.real, eigs.imag, "o", ms=3, ls="", color=f"C{index}", label=name)
    ax_s.axvline(0.0, color="k", lw=0.8)
    ax_s.set_xscale("symlog", linthresh=1.0)
    ax_s.set_yscale("symlog", linthresh=1.0)
    ax_s.set_xlabel("Re λ (1/s)")
    ax_s.set_ylabel("Im λ (1/s)")
    ax_s.set_title("continuous loops")
    circle = np.exp(1j * np.linspace(0.0, 2.0 * np.pi, 361))
    ax_z.plot(circle.real, circle.imag, "k", lw=0.8)
    ax_z.set_aspect("equal")
    ax_z.set_xlim(-1.3, 1.3)
    ax_z.set_ylim(-1.3, 1.3)
    ax_z.set_xlabel("Re z")
    ax_z.set_ylabel("Im z")
    ax_z.set_title("sampled loops (1 kHz ZOH)")
    ax_z.legend(fontsize=8)
    _save(fig, path)


FIGURES = {
    "fig_vc.png": vc_figure,
    "fig_radius.png": radius_figure,
    "fig_bounds.png": bounds_figure,
    "fig_runs.png": runs_figure,
    "fig_eigenvalues.png": eigenvalue_figure,
}


def make_figures(results: VerificationResults, directory: Path) -> None:
    """Draw every figure of ``FIGURES`` into ``directory``.

    Parameters
    ----------
    results : VerificationResults
        What ``verification.run_verification`` returned.
    directory : Path
        An existing directory.
    """
    for name, draw in FIGURES.items():
        draw(results, Path(directory) / name)
