"""Reproduce the paper's experiments (Section 8.2: Table IV, Figs. 11-17; Table V, Figs. 19-24).

``reproduce(out)`` runs every default run of the shipped paper scenarios, Table IV's and
Table V's (plus a few companion runs that the discussion needs: the uncertainty rows without
noise, SMC with a chattering boundary layer, SMC + TDE under the disturbance, the literal PC
against the ankle) in parallel processes, saves one run folder each under ``out/runs``, and
writes the report into ``out``:

- ``table_iv.md`` / ``table_iv.csv``: Table IV with the paper's numbers side by side and the
  relative differences, and the other rows;
- ``table_v.md`` / ``table_v.csv``: Table V's runs, case by case (``reproduce_ankle.py``);
- ``fig11_desired_trajectory.png`` ... ``fig17_disturbance.png``,
  ``fig19_ankle_resistance_loops.png`` ... ``fig24_control_efforts.png`` and a few more;
- ``report.md``: the tables, what the reproduction shows, each of the paper's claims
  checked against it, and why it differs.

Nothing here is tuned toward the paper's numbers: the scenario files hold the values of
scenarios.md, and the discussion is computed from the runs.

``main(argv)`` is the command line (``python -m rspm_drake.reports.table_iv --out DIR``; wired as
``rspm reproduce``).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import multiprocessing
import platform
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from rspm_drake.analysis.predictions import (
    error_dynamics_poles,
    model_mismatch,
    tde_spectral_radius,
)
from rspm_drake.io import check_writable, save_figure, write_text_atomic
from rspm_drake.simulation.scenario import (
    NoiseConfig,
    Scenario,
    load_scenario,
    paper_runs,
    paper_scenario_path,
    table_v_runs,
)
from rspm_drake.systems.controllers import SAMPLE_LEAD_S

# The paper's Table IV (degrees): (max ‖e_x‖, mean ‖e_x‖).
PAPER_TABLE_IV = {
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
ROW_TITLES = {
    "ideal": "ideal conditions (baseline)",
    "upper_bound": "upper-bound uncertainty + noise",
    "lower_bound": "lower-bound uncertainty + noise",
    "disturbance": "external disturbance",
    "inversion_eversion": "inversion/eversion, upper bound + noise",
    "upper_bound_no_noise": "upper-bound uncertainty, no noise",
    "lower_bound_no_noise": "lower-bound uncertainty, no noise",
}
CONTROLLER_TITLES = {
    "ctc": "CTC",
    "smc": "SMC",
    "smc_tde": "SMC + TDE",
    "pc": "PC (proof δa)",
    "pc_literal": "PC (literal δa)",
    "smc_chattering": "SMC, φ_b = 0.05",
}
PAPER_CONTROLLERS = ("ctc", "smc", "smc_tde", "pc")
COLORS = {
    "ctc": "tab:blue",
    "smc": "tab:orange",
    "smc_tde": "tab:green",
    "pc": "tab:red",
    "pc_literal": "tab:purple",
    "smc_chattering": "tab:brown",
}
DEFAULT_WORKERS = 2
# A torque whose total variation exceeds this (N·m/s, summed over motors) is not one a motor
# could follow: the smooth controllers here stay below ~10 N·m/s.
USABLE_TORQUE_VARIATION = 100.0


# -- the runs ---------------------------------------------------------------------------------
def companion_runs() -> list[Scenario]:
    """Runs the discussion needs beyond the paper's rows.

    The Table IV uncertainty rows without noise (does noise matter? where does the TDE's
    torque oscillation come from?), SMC with phi_b = 0.05 rad/s (the chattering case of
    scenarios.md), and SMC + TDE under the disturbance (absent from the paper's row).
    """
    runs = []
    for row in ("upper_bound", "lower_bound"):
        for controller in PAPER_CONTROLLERS:
            base = load_scenario(paper_scenario_path(row), controller)
            runs.append(base.replace(name=f"{row}_no_noise", noise=NoiseConfig(0.0)))
    runs.append(load_scenario(paper_scenario_path("upper_bound"), "smc_chattering"))
    runs.append(load_scenario(paper_scenario_path("disturbance"), "smc_tde"))
    return runs


def all_runs() -> list[Scenario]:
    """Table IV's runs and companions, then Table V's (the ankle) and its companions (the
    literal PC variant, which diverges within a second: last, to fill the pool's tail)."""
    from rspm_drake.reports.table_v import ankle_companion_runs

    return paper_runs() + companion_runs() + table_v_runs() + ankle_companion_runs()


def _run_one(scenario: Scenario, directory: str, duration_s, plant, overwrite) -> dict:
    # Imported in the worker: each process builds its own Drake systems.
    from threadpoolctl import threadpool_limits

    from rspm_drake.simulation.run import save_run, simulate

    with threadpool_limits(limits=1):  # two workers on two cores: no BLAS threads on top
        result = simulate(scenario, duration_s=duration_s, plant=plant, progress=False)
    save_run(result, directory, overwrite=overwrite)
    return result.summary()


def run_all(
    out: Path,
    runs: Sequence[Scenario],
    *,
    workers: int = DEFAULT_WORKERS,
    duration_s: float | None = None,
    plant: str | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> list[dict]:
    """Simulate ``runs`` in ``workers`` processes; one folder each under ``out/runs``."""
    from rspm_drake.simulation.run import run_directory

    targets = [run_directory(out / "runs", r) for r in runs]
    existing = [str(t) for t in targets if t.exists()]
    if existing and not overwrite:
        raise FileExistsError(
            f"{len(existing)} run folder(s) exist under {out / 'runs'} (e.g. {existing[0]}); "
            "choose another --out or pass --overwrite"
        )
    summaries = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(runs), unit="run", desc="reproduce", file=sys.stderr)
    jobs = list(zip(runs, targets, strict=True))
    if workers == 1:  # in this process: no start-up cost, easier to debug
        for run, target in jobs:
            summaries.append(_run_one(run, str(target), duration_s, plant, overwrite))
            if bar is not None:
                bar.set_postfix_str(run.run_name)
                bar.update()
    else:
        # spawn: fresh interpreters, no Drake or numba state inherited through fork.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {
                pool.submit(_run_one, run, str(target), duration_s, plant, overwrite): run
                for run, target in jobs
            }
            for future in as_completed(futures):
                summaries.append(future.result())
                if bar is not None:
                    bar.set_postfix_str(futures[future].run_name)
                    bar.update()
    if bar is not None:
        bar.close()
    return summaries


def load_results(out: Path) -> dict[tuple[str, str], object]:
    """Every run folder under ``out/runs`` keyed by (scenario name, controller name)."""
    from rspm_drake.simulation.run import load_run

    results = {}
    for metrics in sorted((out / "runs").glob("*/*/metrics.json")):
        result = load_run(metrics.parent)
        results[(result.scenario.name, result.scenario.controller.name)] = result
    return results


# -- explanations computed from the gains and models -----------------------------------------


def sampling_offset_ticks(result) -> float | None:
    """Where, within a tick, the controller's sample of x lies relative to the logged state.

    Uses the SMC + TDE's internal state, which stores the x it saw at its tick (the state
    logged at t_k is the one of the tick at t_k): least squares of (x_seen(k) - x(t_k)) on
    (x(t_k) - x(t_{k-1})). 0 means the controller saw the logged x(t_k); 0.5 means the
    state half a tick later.
    """
    internal = result.signals.get("internal_state")
    if internal is None or internal.shape[0] < 10:
        return None
    seen = internal[:, 6:9]
    k = np.arange(2, seen.shape[0] - 1)
    offset = seen[k] - result.x[k]
    step = result.x[k] - result.x[k - 1]
    denominator = float((step * step).sum())
    return float((offset * step).sum() / denominator) if denominator > 0 else None


def literal_threshold(results) -> float:
    """-eps (Kp + P B) / (P B): below this etâ_j the literal PC's axis-j loop loses stiffness."""
    run = next((r for (_, n), r in results.items() if n == "pc_literal"), None)
    g = (run.scenario if run else load_scenario(paper_scenario_path("ideal"), "pc_literal")).gains()
    p, b, kp = g.P[0, 0], g.backstepping[0, 0], g.kp[0, 0]
    return -g.epsilon * (kp + p * b) / (p * b)


def dominant_frequency(result, after_s: float = 2.0) -> float:
    """Frequency (Hz) of the largest spectral peak of tau_1 after ``after_s`` (mean removed)."""
    keep = result.t >= min(after_s, 0.5 * result.t[-1])
    if np.count_nonzero(keep) < 16:
        return float("nan")
    tau = result.tau[keep, 0] - result.tau[keep, 0].mean()
    spectrum = np.abs(np.fft.rfft(tau))
    frequencies = np.fft.rfftfreq(tau.size, d=float(result.t[1] - result.t[0]))
    return float(frequencies[1 + np.argmax(spectrum[1:])])


# -- tables -----------------------------------------------------------------------------------
TABLE_ROWS = ("upper_bound", "lower_bound", "disturbance")
OTHER_ROWS = (
    "ideal",
    "inversion_eversion",
    "upper_bound_no_noise",
    "lower_bound_no_noise",
)


def _relative(sim: float, paper: float) -> float:
    return (sim - paper) / paper


def table_records(results) -> list[dict]:
    """One record per run, Table IV rows first, with the paper's numbers where it has them."""
    order = list(TABLE_ROWS) + list(OTHER_ROWS)
    records = []
    for (row, name), result in sorted(
        results.items(),
        key=lambda item: (
            order.index(item[0][0]) if item[0][0] in order else len(order),
            list(CONTROLLER_TITLES).index(item[0][1]) if item[0][1] in CONTROLLER_TITLES else 99,
        ),
    ):
        m = result.metrics
        paper = PAPER_TABLE_IV.get((row, name))
        record = {
            "scenario": row,
            "controller": name,
            "stable": result.stable,
            "end_time_s": result.verdict.end_time_s,
            "max_error_deg": m.max_error_deg if m else float("nan"),
            "paper_max_error_deg": paper[0] if paper else None,
            "max_error_rel_diff": _relative(m.max_error_deg, paper[0]) if paper and m else None,
            "mean_error_deg": m.mean_error_deg if m else float("nan"),
            "paper_mean_error_deg": paper[1] if paper else None,
            "mean_error_rel_diff": _relative(m.mean_error_deg, paper[1]) if paper and m else None,
            "rms_error_deg": m.rms_error_deg if m else float("nan"),
            "time_of_max_error_s": m.time_of_max_error_s if m else float("nan"),
            "max_error_after_2s_deg": _max_after(result, 2.0),
            "peak_torque_nm": m.peak_torque_nm if m else float("nan"),
            "torque_variation_nm_per_s": m.torque_variation_nm_per_s if m else float("nan"),
            "wall_time_s": result.wall_time_s,
            "plant": result.scenario.plant.kind,
        }
        records.append(record)
    return records


def _max_after(result, t0: float) -> float:
    keep = result.t >= t0
    return float(_norm_deg(result)[keep].max()) if keep.any() else float("nan")


def write_csv(records: list[dict], path: Path) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(records[0]))
    writer.writeheader()
    for r in records:
        writer.writerow({k: ("" if v is None else v) for k, v in r.items()})
    write_text_atomic(path, buffer.getvalue())


def _fmt(value, digits=3) -> str:
    if value is None:
        return "—"
    if isinstance(value, float) and not np.isfinite(value):
        return "—"
    return f"{value:.{digits}f}"


def _pct(value) -> str:
    return "—" if value is None else f"{100 * value:+.0f} %"


def markdown_table(records: list[dict], rows: Sequence[str], with_paper: bool) -> str:
    if with_paper:
        header = (
            "| scenario | controller | max ‖e‖ ° (sim) | max ‖e‖ ° (paper) | diff | "
            "mean ‖e‖ ° (sim) | mean ‖e‖ ° (paper) | diff | peak τ N·m | TV N·m/s | stable |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|\n"
        )
    else:
        header = (
            "| scenario | controller | max ‖e‖ ° | at t s | max ‖e‖ ° after 2 s | mean ‖e‖ ° | "
            "RMS ‖e‖ ° | peak τ N·m | TV N·m/s | stable |\n"
            "|---|---|---|---|---|---|---|---|---|---|\n"
        )
    lines = []
    for r in records:
        if r["scenario"] not in rows:
            continue
        stable = "yes" if r["stable"] else f"**no** (t = {r['end_time_s']:.2f} s)"
        name = CONTROLLER_TITLES.get(r["controller"], r["controller"])
        row = ROW_TITLES.get(r["scenario"], r["scenario"])
        if with_paper:
            lines.append(
                f"| {row} | {name} | {_fmt(r['max_error_deg'])} | "
                f"{_fmt(r['paper_max_error_deg'])} | {_pct(r['max_error_rel_diff'])} | "
                f"{_fmt(r['mean_error_deg'])} | {_fmt(r['paper_mean_error_deg'])} | "
                f"{_pct(r['mean_error_rel_diff'])} | {_fmt(r['peak_torque_nm'], 2)} | "
                f"{_fmt(r['torque_variation_nm_per_s'], 1)} | {stable} |"
            )
        else:
            lines.append(
                f"| {row} | {name} | {_fmt(r['max_error_deg'], 4)} | "
                f"{_fmt(r['time_of_max_error_s'], 2)} | {_fmt(r['max_error_after_2s_deg'], 4)} | "
                f"{_fmt(r['mean_error_deg'], 4)} | {_fmt(r['rms_error_deg'], 4)} | "
                f"{_fmt(r['peak_torque_nm'], 2)} | {_fmt(r['torque_variation_nm_per_s'], 1)} | "
                f"{stable} |"
            )
    return header + "\n".join(lines) + "\n"


# -- figures ----------------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    _pyplot().close(fig)
    return path.name


def _legend(ax, **kwargs) -> None:
    if ax.get_legend_handles_labels()[0]:  # only when something was drawn
        ax.legend(**kwargs)


def _norm_deg(result) -> np.ndarray:
    return np.degrees(np.linalg.norm(result.x_d - result.x, axis=1))


def _plot_error_norms(ax, results, row, controllers, title, log=False):
    for name in controllers:
        result = results.get((row, name))
        if result is None:
            continue
        label = CONTROLLER_TITLES[name] + ("" if result.stable else " (unstable)")
        ax.plot(result.t, _norm_deg(result), color=COLORS.get(name), lw=0.9, label=label)
    ax.set_title(title)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("‖e_x‖ (°)")
    if log:
        ax.set_yscale("log")
        ax.set_ylim(bottom=1e-4)  # the error starts at 0; below 1e-4° is nothing to see
    ax.grid(alpha=0.3)
    _legend(ax, fontsize=8)


def make_figures(results, out: Path) -> list[str]:
    plt = _pyplot()
    names = []
    # Fig. 11: the desired trajectories.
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
        _legend(ax, fontsize=8)
    names.append(_save(fig, out / "fig11_desired_trajectory.png"))

    # Fig. 12: error norms under lower (a) and upper (b) bound uncertainty.
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    _plot_error_norms(axes[0], results, "lower_bound", PAPER_CONTROLLERS, "(a) lower bound + noise")
    _plot_error_norms(axes[1], results, "upper_bound", PAPER_CONTROLLERS, "(b) upper bound + noise")
    names.append(_save(fig, out / "fig12_error_norms_uncertainty.png"))

    # Figs. 13-14: per-axis errors.
    for number, row in ((13, "upper_bound"), (14, "lower_bound")):
        fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
        for j, (ax, axis) in enumerate(zip(axes, ("φ", "θ", "ψ"), strict=True)):
            for name in PAPER_CONTROLLERS:
                result = results.get((row, name))
                if result is None:
                    continue
                e = np.degrees(result.x_d[:, j] - result.x[:, j])
                ax.plot(result.t, e, color=COLORS[name], lw=0.8, label=CONTROLLER_TITLES[name])
            ax.set_ylabel(f"e_{axis} (°)")
            ax.grid(alpha=0.3)
        _legend(axes[0], fontsize=8, ncol=4)
        axes[0].set_title(f"per-axis tracking errors, {ROW_TITLES[row]} (Fig. {number})")
        axes[-1].set_xlabel("t (s)")
        names.append(_save(fig, out / f"fig{number}_axis_errors_{row}.png"))

    # Figs. 15-16: actuator torques with noise.
    for number, row in ((15, "lower_bound"), (16, "upper_bound")):
        fig, axes = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True)
        for ax, name in zip(axes.ravel(), PAPER_CONTROLLERS, strict=True):
            result = results.get((row, name))
            if result is None:
                continue
            for i in range(3):
                ax.plot(result.t, result.tau[:, i], lw=0.6, label=f"τ{i + 1}")
            ax.set_title(f"{CONTROLLER_TITLES[name]}: {ROW_TITLES[row]}")
            ax.set_ylabel("τ (N·m)")
            ax.grid(alpha=0.3)
            _legend(ax, fontsize=7, ncol=3)
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        names.append(_save(fig, out / f"fig{number}_torques_{row}.png"))

    # Fig. 17: disturbance (a) and error norms under it (b).
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    any_run = next((r for (row, _), r in results.items() if row == "disturbance"), None)
    if any_run is not None:
        d = any_run.scenario.disturbance.build().evaluate(any_run.t)
        for i in range(3):
            axes[0].plot(any_run.t, d[:, i], lw=0.9, label=f"d{i + 1}")
    axes[0].set_title("(a) joint-space disturbance (scenarios.md)")
    axes[0].set_xlabel("t (s)")
    axes[0].set_ylabel("d (N·m)")
    axes[0].grid(alpha=0.3)
    _legend(axes[0], fontsize=8)
    _plot_error_norms(axes[1], results, "disturbance", ("ctc", "smc", "pc"), "(b) ‖e_x‖")
    names.append(_save(fig, out / "fig17_disturbance.png"))

    # Beyond the paper: baseline, inversion/eversion, PC variants, chattering, TDE zoom.
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    _plot_error_norms(
        axes[0], results, "ideal", [*PAPER_CONTROLLERS, "pc_literal"], "ideal (log scale)", True
    )
    _plot_error_norms(
        axes[1], results, "inversion_eversion", PAPER_CONTROLLERS, "inversion/eversion"
    )
    names.append(_save(fig, out / "fig_ideal_and_inversion_eversion.png"))

    rows = ("ideal", "upper_bound", "lower_bound", "disturbance")
    fig, axes = plt.subplots(2, 4, figsize=(16, 6.5))
    for k, row in enumerate(rows):
        _plot_error_norms(axes[0, k], results, row, ("pc", "pc_literal"), ROW_TITLES[row], True)
        for name, style in (("pc", "-"), ("pc_literal", "--")):
            result = results.get((row, name))
            if result is None or "internal_state" not in result.signals:
                continue
            eta = result.signals["internal_state"]
            for i in range(3):
                axes[1, k].plot(
                    result.t, eta[:, i], style, lw=0.8, label=f"{CONTROLLER_TITLES[name]} η̂{i + 1}"
                )
        axes[1, k].set_xlabel("t (s)")
        axes[1, k].set_ylabel("η̂ (rad/s²)")
        axes[1, k].grid(alpha=0.3)
        _legend(axes[1, k], fontsize=6, ncol=2)
    names.append(_save(fig, out / "fig_pc_variants.png"))

    fig, axes = plt.subplots(1, 3, figsize=(15, 3.8))
    for ax, (row, name) in zip(
        axes,
        (("upper_bound", "smc"), ("upper_bound", "smc_chattering"), ("upper_bound", "smc_tde")),
        strict=True,
    ):
        result = results.get((row, name))
        if result is None:
            continue
        start = min(6.0, max(float(result.t[-1]) - 0.2, 0.0))  # a 0.2 s window
        window = (start, start + 0.2)
        keep = (result.t >= window[0]) & (result.t <= window[1])
        for i in range(3):
            ax.step(result.t[keep], result.tau[keep, i], where="post", lw=0.8, label=f"τ{i + 1}")
        quiet = results.get((f"{row}_no_noise", name))
        if quiet is not None:
            keep_q = (quiet.t >= window[0]) & (quiet.t <= window[1])
            ax.step(
                quiet.t[keep_q],
                quiet.tau[keep_q, 0],
                "k:",
                where="post",
                lw=0.8,
                label="τ1 without noise",
            )
        ax.set_title(f"{CONTROLLER_TITLES[name]}, upper bound + noise (zoom)")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("τ (N·m)")
        ax.grid(alpha=0.3)
        _legend(ax, fontsize=7)
    names.append(_save(fig, out / "fig_torque_zoom_chattering_tde.png"))
    return names


# -- claims and discussion ------------------------------------------------------------------
def _max(results, row, name):
    r = results.get((row, name))
    return None if r is None or r.metrics is None else r.metrics.max_error_deg


def _mean(results, row, name):
    r = results.get((row, name))
    return None if r is None or r.metrics is None else r.metrics.mean_error_deg


def _stable(results, row, name) -> bool:
    r = results.get((row, name))
    return r is not None and r.stable


def _reduction_claim(results, row, better, worse, claimed, text, source) -> dict:
    a, b = _max(results, row, better), _max(results, row, worse)
    paper_a, paper_b = PAPER_TABLE_IV[(row, better)][0], PAPER_TABLE_IV[(row, worse)][0]
    table_value = 1 - paper_a / paper_b
    if not (_stable(results, row, better) and _stable(results, row, worse)):
        verdict = "cannot be checked: a run was unstable"
        measured = None
    else:
        measured = 1 - a / b
        if measured >= 0.8 * claimed:
            verdict = "holds" if measured <= 1.5 * claimed + 0.05 else "holds, by a wider margin"
        elif measured > 0:
            verdict = "holds only qualitatively (smaller reduction)"
        else:
            verdict = "does not hold"
    if measured is None:
        change = "not comparable"
    elif measured >= 0:
        change = f"{100 * measured:.1f} % less"
    else:
        change = f"{-100 * measured:.1f} % more"
    evidence = (
        f"{CONTROLLER_TITLES[better]} {_fmt(a)}° vs {CONTROLLER_TITLES[worse]} {_fmt(b)}° "
        f"max ‖e‖: {change} (claimed {100 * claimed:.1f} % less; the paper's Table IV gives "
        f"{100 * table_value:.1f} %)"
    )
    return {"claim": text, "source": source, "verdict": verdict, "evidence": evidence}


def claims(results) -> list[dict]:
    out = [
        _reduction_claim(
            results,
            "disturbance",
            "pc",
            "smc",
            0.375,
            "Under the external disturbance the PC's max tracking-error norm is 37.5 % less "
            "than the SMC's",
            "abstract",
        ),
        _reduction_claim(
            results,
            "upper_bound",
            "smc",
            "ctc",
            0.12,
            "Upper-bound uncertainty: SMC reduces the max error norm by 12 % vs CTC",
            "conclusion",
        ),
        _reduction_claim(
            results,
            "upper_bound",
            "pc",
            "ctc",
            0.34,
            "Upper-bound uncertainty: the PC reduces the max error norm by 34 % vs CTC",
            "conclusion",
        ),
        _reduction_claim(
            results,
            "disturbance",
            "smc",
            "ctc",
            0.12,
            "Disturbance: SMC reduces the max error norm by 12 % vs CTC",
            "conclusion",
        ),
        _reduction_claim(
            results,
            "disturbance",
            "pc",
            "ctc",
            0.42,
            "Disturbance: the PC reduces the max error norm by 42 % vs CTC",
            "conclusion",
        ),
    ]
    # The PC has the lowest max and mean error in every Table IV row (bold in Table IV).
    lines, ok = [], True
    for row in TABLE_ROWS:
        names = [n for n in PAPER_CONTROLLERS if (row, n) in PAPER_TABLE_IV]
        maxima = {n: _max(results, row, n) for n in names}
        means = {n: _mean(results, row, n) for n in names}
        if any(v is None for v in maxima.values()):
            ok = False
            continue
        best_max = min(maxima, key=maxima.get)
        best_mean = min(means, key=means.get)
        ok &= best_max == "pc" and best_mean == "pc"
        lines.append(
            f"{ROW_TITLES[row]}: lowest max {CONTROLLER_TITLES[best_max]} "
            f"({_fmt(maxima[best_max])}°), lowest mean {CONTROLLER_TITLES[best_mean]} "
            f"({_fmt(means[best_mean])}°)"
        )
    out.append(
        {
            "claim": "The PC gives the lowest max and mean error norm in every Table IV row",
            "source": "Table IV (bold), Section 8.2",
            "verdict": "holds" if ok else "does not hold in every row",
            "evidence": "; ".join(lines),
        }
    )
    # TDE torque oscillation under noise (Figs. 15-16), judged row by row.
    parts, row_verdicts = [], []
    for row in ("upper_bound", "lower_bound"):
        tde = results.get((row, "smc_tde"))
        quiet = results.get((f"{row}_no_noise", "smc_tde"))
        others = [results.get((row, n)) for n in ("ctc", "smc", "pc")]
        if tde is None or quiet is None or any(o is None for o in others):
            continue
        unstable = [r for r in (tde, quiet, *others) if not r.stable]
        if unstable:
            row_verdicts.append(
                f"{ROW_TITLES[row]}: cannot be checked: "
                + "; ".join(
                    f"{r.scenario.name}/{r.scenario.controller.name} unstable "
                    f"(t = {r.verdict.end_time_s:.2f} s, {r.verdict.reason})"
                    for r in unstable
                )
            )
            continue
        tv = tde.metrics.torque_variation_nm_per_s
        tv_other = max(o.metrics.torque_variation_nm_per_s for o in others)
        tv_quiet = quiet.metrics.torque_variation_nm_per_s
        oscillatory = tv > 5 * tv_other
        from_noise = tv > 2 * tv_quiet
        if oscillatory and from_noise:
            row_verdict = "holds"
        elif oscillatory:
            row_verdict = (
                f"the torque oscillates (×{tv / tv_other:.0f} the others' variation) but as "
                "much without noise: not the noise's doing"
            )
        elif from_noise:
            row_verdict = (
                f"holds qualitatively: noise raises the TDE torque variation ×{tv / tv_quiet:.1f}"
                f" (to ×{tv / tv_other:.1f} the others'), a visible but small oscillation"
            )
        else:
            row_verdict = "does not hold"
        row_verdicts.append(f"{ROW_TITLES[row]}: {row_verdict}")
        parts.append(
            f"{ROW_TITLES[row]}: TDE torque variation {tv:.1f} N·m/s (without noise "
            f"{tv_quiet:.1f}) vs at most {tv_other:.1f} for CTC/SMC/PC, peak "
            f"{tde.metrics.peak_torque_nm:.2f} N·m"
        )
    out.append(
        {
            "claim": "With measurement noise the SMC + TDE torques are very oscillatory, "
            "because TDE differentiates the measured rate (Figs. 15-16)",
            "source": "Section 8.2",
            "verdict": " — ".join(row_verdicts) or "not run",
            "evidence": "; ".join(parts),
        }
    )
    # Noise hardly increases the tracking error.
    parts, ok = [], True
    for row in ("upper_bound", "lower_bound"):
        for name in PAPER_CONTROLLERS:
            noisy, quiet = _max(results, row, name), _max(results, f"{row}_no_noise", name)
            if noisy is None or quiet is None:
                continue
            ratio = noisy / quiet
            ok &= ratio <= 1.2
            parts.append(f"{row} {CONTROLLER_TITLES[name]} ×{ratio:.3f}")
    out.append(
        {
            "claim": "The tracking error is not much increased by the noise",
            "source": "Section 8.2",
            "verdict": "holds" if ok else "does not hold for every controller",
            "evidence": "max ‖e‖ with noise / without: " + ", ".join(parts),
        }
    )
    # Ideal conditions: all controllers tuned to the same level.
    ideal = {n: _max(results, "ideal", n) for n in PAPER_CONTROLLERS}
    if all(v is not None for v in ideal.values()):
        worst = max(ideal.values())
        out.append(
            {
                "claim": "In ideal conditions the controllers track at the same level",
                "source": "Section 8.2",
                "verdict": "holds (every error negligible)" if worst < 0.05 else "does not hold",
                "evidence": ", ".join(f"{CONTROLLER_TITLES[n]} {v:.4f}°" for n, v in ideal.items())
                + f" max ‖e‖ (spread ×{worst / min(ideal.values()):.1f}; the amplitude is 20°)",
            }
        )
    return out


def _ranking(results, row, names) -> list[tuple[str, float]]:
    values = [(n, _max(results, row, n)) for n in names if _stable(results, row, n)]
    return sorted((v for v in values if v[1] is not None), key=lambda v: v[1])


def discussion(results) -> str:
    """Plain-words findings computed from the runs."""
    paragraphs = []
    # Winners.
    lines = []
    for row in ("ideal", *TABLE_ROWS, "inversion_eversion"):
        names = [n for n in PAPER_CONTROLLERS if (row, n) in results]
        ranking = _ranking(results, row, names)
        unstable = [n for n in names if not _stable(results, row, n)]
        if not ranking:
            continue
        best, value = ranking[0]
        when = results[(row, best)].metrics.time_of_max_error_s
        text = (
            f"- **{ROW_TITLES[row]}**: lowest max ‖e‖ {CONTROLLER_TITLES[best]} ({value:.3g}° "
            f"at t = {when:.2f} s)"
        )
        if len(ranking) > 1:
            second, value2 = ranking[1]
            text += (
                f", {100 * (1 - value / value2):.0f} % below the next, "
                f"{CONTROLLER_TITLES[second]} ({value2:.3g}°)"
            )
        text += "; order " + " < ".join(CONTROLLER_TITLES[n] for n, _ in ranking)
        if unstable:
            text += "; unstable: " + ", ".join(CONTROLLER_TITLES[n] for n in unstable)
        paper_rank = sorted(
            (n for n in names if (row, n) in PAPER_TABLE_IV), key=lambda n: PAPER_TABLE_IV[(row, n)]
        )
        if paper_rank:
            text += " (paper: " + " < ".join(CONTROLLER_TITLES[n] for n in paper_rank) + ")"
        lines.append(text + ".")
    usable = []
    for row in (*TABLE_ROWS, "inversion_eversion"):
        names = [
            n
            for n in PAPER_CONTROLLERS
            if _stable(results, row, n)
            and results[(row, n)].metrics.torque_variation_nm_per_s < USABLE_TORQUE_VARIATION
        ]
        ranking = _ranking(results, row, names)
        excluded = sorted(set(PAPER_CONTROLLERS) - set(names) & {n for r, n in results if r == row})
        if ranking:
            usable.append(
                f"- {ROW_TITLES[row]}: "
                + " < ".join(
                    f"{CONTROLLER_TITLES[n]} {v:.3g}° (t = "
                    f"{results[(row, n)].metrics.time_of_max_error_s:.2f} s)"
                    for n, v in ranking
                )
                + (
                    f"; set aside: {', '.join(CONTROLLER_TITLES[n] for n in excluded)}"
                    if excluded
                    else ""
                )
            )
    paragraphs.append(
        "Who wins, by the max error norm:\n\n"
        + "\n".join(lines)
        + f"\n\nThe same among the controllers whose torque is usable (total variation below "
        f"{USABLE_TORQUE_VARIATION:g} N·m/s; the time is when the max error occurs):\n\n"
        + "\n".join(usable)
    )

    # Why the errors are larger than the paper's under uncertainty.
    mismatch_lines = []
    for row in ("upper_bound", "lower_bound"):
        run = results.get((row, "ctc"))
        if run is None:
            continue
        mm = model_mismatch(run.scenario)
        mismatch_lines.append(
            f"- {ROW_TITLES[row]}: the controllers' gravity term is off by up to "
            f"{mm.gravity_error_nm:.2f} N·m per motor at home (the true G is 0.63 N·m per "
            f"motor), and max |eig(H⁻¹Ĥ)| = {mm.max_eig_ratio:.2f} along the trajectory"
        )
    ctc_upper, paper_ctc = (
        _max(results, "upper_bound", "ctc"),
        PAPER_TABLE_IV[("upper_bound", "ctc")][0],
    )
    if mismatch_lines and ctc_upper is not None:
        paragraphs.append(
            "Why the errors under uncertainty differ from Table IV. The uncertainty of "
            "scenarios.md scales eta_2 and eta_3 by 1.15 or 0.85 as well as alpha1, alpha2 "
            "and gamma: limb 3 is placed at 276° (or 204°) instead of 240° in the controllers' "
            "model, so the model is not just heavier or lighter but geometrically different "
            "and no longer 3-fold symmetric:\n\n"
            + "\n".join(mismatch_lines)
            + f"\n\nWith CTC the error follows this mismatch almost unattenuated: CTC's max "
            f"error is {ctc_upper:.2f}° here against the paper's {paper_ctc}° "
            f"(×{ctc_upper / paper_ctc:.1f}). The paper does not say how its Simscape model "
            "was perturbed; a smaller effective mismatch there would explain its smaller "
            "errors for the model-based laws."
        )

    # Closed-loop poles: why CTC/SMC are slow and the PC is not.
    ideal_runs = {n: results.get(("ideal", n)) for n in ("ctc", "smc", "pc")}
    if all(ideal_runs.values()):
        poles = {n: error_dynamics_poles(r.scenario) for n, r in ideal_runs.items()}

        def slowest(p):
            return float(np.min(np.abs(p.real)))

        smc_gains = ideal_runs["smc"].scenario.gains()
        ctc_gains = ideal_runs["ctc"].scenario.gains()
        layer_gain = smc_gains.switching[0, 0] / smc_gains.boundary_layer
        smc_factor = (smc_gains.kp[0, 0] + layer_gain * smc_gains.surface[0, 0]) / ctc_gains.kp[
            0, 0
        ]
        pc_poles = ", ".join(f"{p:.1f}" for p in np.sort_complex(poles["pc"]["poles"]))
        pc_best = all(
            (ranking := _ranking(results, row, PAPER_CONTROLLERS)) and ranking[0][0] == "pc"
            for row in TABLE_ROWS
            if any((row, n) in results for n in PAPER_CONTROLLERS)
        )
        paragraphs.append(
            "What the gains predict. With Kp = Kd (Table III) the CTC error dynamics "
            f"s² + Kd s + Kp have a slow pole at {slowest(poles['ctc']['poles']):.3f} rad/s: a "
            "model-error acceleration eta at 0.25 Hz reaches e almost unattenuated "
            "(e ≈ eta / (Kp (1 + jω))). Inside its boundary layer SMC adds gamma/phi_b = "
            f"{layer_gain:.0f} to both gains (slow pole {slowest(poles['smc']['poles']):.3f} "
            f"rad/s), which divides that error by about {smc_factor:.1f} but keeps the same slow "
            "structure. The PC's δa = -h - etâ, with etâ integrating 2 G_a h, is a PID on the "
            f"error: poles {pc_poles} rad/s, and the integral action removes the slowly varying "
            "part of eta. "
            + (
                "Accordingly the PC has the lowest max error in every Table IV row here, as in "
                "the paper."
                if pc_best
                else "Even so, the PC does not have the lowest max error in every Table IV row "
                "here: "
                + "; ".join(
                    f"{ROW_TITLES[row]}: "
                    + ", ".join(
                        f"{CONTROLLER_TITLES[n]} {v:.3g}°"
                        for n, v in _ranking(results, row, PAPER_CONTROLLERS)
                        if v < (_max(results, row, "pc") or np.inf)
                    )
                    + f" below the PC's {_max(results, row, 'pc'):.3g}°"
                    for row in TABLE_ROWS
                    if _stable(results, row, "pc")
                    and _ranking(results, row, PAPER_CONTROLLERS)[0][0] != "pc"
                )
                + "."
            )
        )

    # TDE.
    tde = results.get(("upper_bound", "smc_tde"))
    quiet = results.get(("upper_bound_no_noise", "smc_tde"))
    pc = results.get(("upper_bound", "pc"))
    if tde is not None and not tde.stable:
        paragraphs.append(
            f"SMC + TDE under the upper bound is unstable here (t = {tde.verdict.end_time_s:.2f}"
            f" s, {tde.verdict.reason}); its errors and torques are not measurements."
        )
    elif tde is not None and pc is not None:
        text = (
            "SMC + TDE. Its tracking error under uncertainty is "
            f"{tde.metrics.max_error_deg:.3f}° max (upper bound), with a torque of peak "
            f"{tde.metrics.peak_torque_nm:.1f} N·m and total variation "
            f"{tde.metrics.torque_variation_nm_per_s:.0f} N·m/s (dominant frequency "
            f"{dominant_frequency(tde):.0f} Hz), against {pc.metrics.peak_torque_nm:.2f} N·m "
            f"and {pc.metrics.torque_variation_nm_per_s:.1f} N·m/s for the PC."
        )
        if quiet is not None:
            text += f" Without noise: {quiet.metrics.torque_variation_nm_per_s:.0f} N·m/s."
        text += (
            " The sampled loop explains it. The TDE's one-step map of the torque error is "
            "I - ĤH⁻¹; with the SMC feedback, the spectral radius of the 1 kHz loop for each "
            "eigenvalue lam of I - ĤH⁻¹ at home (scalar modal model, explicit plant, ZOH) is:\n\n"
        )
        for row in ("upper_bound", "lower_bound"):
            run = results.get((row, "smc_tde"))
            if run is None:
                continue
            mm = model_mismatch(run.scenario)
            g = run.scenario.gains()
            k = g.switching[0, 0] / g.boundary_layer
            period = run.scenario.controller.period_s
            inside = [
                tde_spectral_radius(lam, g.kd[0, 0] + k, g.kp[0, 0] + k, period)
                for lam in mm.tde_eigs
            ]
            outside = [
                tde_spectral_radius(lam, g.kd[0, 0], g.kp[0, 0], period) for lam in mm.tde_eigs
            ]
            verdict = "unstable" if max(inside) > 1.0 else "stable"
            text += (
                f"- {ROW_TITLES[row]}: lam = "
                + ", ".join(f"{lam:.2f}" for lam in mm.tde_eigs)
                + "; inside the boundary layer (Kd + gamma/phi_b) "
                + ", ".join(f"{r:.4f}" for r in inside)
                + f" ({verdict}); outside it (Kd alone) "
                + ", ".join(f"{r:.4f}" for r in outside)
                + f". Torque variation {run.metrics.torque_variation_nm_per_s:.1f} N·m/s.\n"
            )
        text += (
            "\nWhere the layer loop is unstable the torque grows until the switching term "
            "saturates, and stays in a bounded high-frequency oscillation "
            "(fig_torque_zoom_chattering_tde.png). The paper attributes the TDE's oscillatory "
            "torque to the noise; compare the with/without-noise numbers above."
        )
        paragraphs.append(text)

    # PC variants.
    lines, literal_unstable, proof_unstable, rows_seen = [], [], [], 0
    for row in ("ideal", *TABLE_ROWS, "inversion_eversion"):
        proof, literal = results.get((row, "pc")), results.get((row, "pc_literal"))
        if proof is None or literal is None:
            continue
        rows_seen += 1
        if not literal.stable:
            literal_unstable.append(ROW_TITLES[row])
        if not proof.stable:
            proof_unstable.append(ROW_TITLES[row])

        def describe(run):
            if run.stable:
                return f"{run.metrics.max_error_deg:.3g}°"
            return f"unstable at t = {run.verdict.end_time_s:.2f} s ({run.verdict.reason})"

        lines.append(f"- {ROW_TITLES[row]}: proof {describe(proof)}, literal {describe(literal)}")
    if lines:
        summary = (
            f"Here the literal variant is unstable in {len(literal_unstable)} of {rows_seen} "
            "rows"
            + (f" ({', '.join(literal_unstable)})" if literal_unstable else "")
            + f", the proof variant in {len(proof_unstable)}."
        )
        paragraphs.append(
            "The two PC variants (max ‖e‖). The literal Eq. (53) multiplies etâ by "
            "s(h) = h / max(‖h‖, eps) elementwise: near convergence s(h) → 0, so etâ "
            "compensates less and less while it keeps integrating 2 G_a h, and the cross term "
            "2 Σ etâ_j h_j (1 - s_j(h)) left in V̇_C has no sign; the proof's V̇_C bound does not "
            "apply to it. Worse, inside ‖h‖ <= eps the term is a feedback on each axis: with "
            "the exact model, ë_j = -Kd ė_j - Kp e_j - P (1 + etâ_j / eps)(ė_j + B e_j), whose "
            f"stiffness turns negative as soon as etâ_j < -eps (Kp + P B) / (P B) = "
            f"{literal_threshold(results):.3g} rad/s², and etâ_j integrates h_j, whose sign "
            "nothing controls. "
            + summary
            + "\n\n"
            + "\n".join(lines)
            + "\n\nfig_pc_variants.png shows the error norms and etâ of both."
        )

    # Chattering.
    smc, chat = results.get(("upper_bound", "smc")), results.get(("upper_bound", "smc_chattering"))
    if smc is not None and chat is not None:
        mm = model_mismatch(smc.scenario)
        period = smc.scenario.controller.period_s
        gamma = smc.scenario.gains().switching[0, 0]
        ratio = lambda phi: gamma * period * mm.max_eig_ratio / phi  # noqa: E731
        paragraphs.append(
            "SMC's boundary layer (not in the paper). With phi_b = 0.2 rad/s the chattering "
            "ratio gamma T max|eig(H⁻¹Ĥ)| / phi_b is "
            f"{ratio(smc.scenario.gains().boundary_layer):.2f} and the torque is smooth "
            f"({smc.metrics.torque_variation_nm_per_s:.1f} N·m/s); with "
            f"phi_b = 0.05 rad/s it is {ratio(chat.scenario.gains().boundary_layer):.2f} and the "
            f"torque chatters ({chat.metrics.torque_variation_nm_per_s:.0f} N·m/s, peak "
            f"{chat.metrics.peak_torque_nm:.1f} N·m) for a max error of "
            f"{chat.metrics.max_error_deg:.3f}° instead of {smc.metrics.max_error_deg:.3f}°."
        )
    # Sampling on the plant: what the ideal-row residual is made of.
    tde_ideal = results.get(("ideal", "smc_tde"))
    if tde_ideal is not None:
        fraction = sampling_offset_ticks(tde_ideal)
        if fraction is not None:
            period = tde_ideal.scenario.controller.period_s
            peak_rate = tde_ideal.scenario.desired_trajectory().peak_norms()[1]
            lag_deg = np.degrees(peak_rate * abs(fraction) * period)
            worst = max((_max(results, "ideal", n) or 0.0) for n in PAPER_CONTROLLERS)
            text = (
                f"Sampling ({tde_ideal.scenario.plant.kind} plant). The x the controllers "
                f"sample at tick t_k lies {fraction:+.3f} of a tick from the logged state "
                "x(t_k) (measured from the states SMC + TDE stores at its ticks; the ticks run "
                f"{1e6 * SAMPLE_LEAD_S:g} us before t_k, and x_d is sampled at the same instant)"
            )
            if abs(fraction) < 0.05:
                text += (
                    f": the controllers see the state of their tick, not a stale one (at the "
                    f"trajectory's peak rate the offset is {lag_deg:.5f}°). The ideal-row errors "
                    f"(at most {worst:.4f}°) are therefore not a sampling mismatch: what is left "
                    "in ideal conditions is the zero-order hold of the torque over each period "
                    "(first order in T: tests/test_scenarios.py) and each law's own transient."
                )
            else:
                text += (
                    f", a mismatch of up to {lag_deg:.4f}° at the trajectory's peak rate; the "
                    f"ideal-row errors are at most {worst:.4f}°."
                )
            paragraphs.append(text)
    return "\n\n".join(paragraphs)


# -- the report -------------------------------------------------------------------------------
def _git_revision() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _table_iv_section(results, out: Path) -> tuple[list[str], list[str], list[dict], list]:
    """Table IV's tables, figures, claims and discussion: (lines, figures, records, claims)."""
    records = table_records(results)
    write_csv(records, out / "table_iv.csv")
    table = markdown_table(records, TABLE_ROWS, with_paper=True)
    others = markdown_table(records, (*OTHER_ROWS, *TABLE_ROWS), with_paper=False)
    write_text_atomic(
        out / "table_iv.md",
        "# Table IV: reproduction vs paper\n\n" + table + "\n## All runs\n\n" + others,
    )
    figures = make_figures(results, out)
    checked = claims(results)
    claim_lines = "\n".join(
        f"| {c['claim']} | {c['source']} | **{c['verdict']}** | {c['evidence']} |" for c in checked
    )
    lines = [
        "## Table IV, side by side (max and mean ‖e_x‖ in degrees; diff = (sim - paper) / paper)",
        "",
        table,
        "## The paper's claims, checked",
        "",
        "| claim | where | verdict | evidence (this reproduction) |",
        "|---|---|---|---|",
        claim_lines,
        "",
        "Note: the abstract's 37.5 % and Table IV disagree with each other: Table IV gives "
        f"{100 * (1 - 1.261 / 1.92):.1f} % (1.261° vs 1.92°).",
        "",
        "## What the reproduction shows",
        "",
        discussion(results),
        "",
        "## All runs",
        "",
        "Companion rows beyond the paper: the ideal baseline, the inversion/eversion motion "
        "(upper bound + noise), the uncertainty rows without noise, the literal PC variant, "
        "SMC with phi_b = 0.05 rad/s and SMC + TDE under the disturbance. TV = the torque's "
        "total variation per second, sum over motors.",
        "",
        others,
    ]
    return lines, figures, records, checked


def _verification_section(out: Path) -> list[str]:
    """A link to the stability-verification report (``rspm verify``), next to this one."""
    lines = ["## Stability verification", ""]
    if (out / "verification" / "report.md").exists():
        lines.append(
            "The paper's stability claims (Eq. (50), the Lyapunov function of Eq. (51), the "
            "robustness to the uncertainty box, margins) are checked in "
            "[verification/report.md](verification/report.md)."
        )
    else:
        lines.append(
            "The paper's stability claims (Eq. (50), the Lyapunov function of Eq. (51), the "
            "robustness to the uncertainty box, margins) are checked by "
            f"`rspm verify --out {out / 'verification'}`, whose report this section links "
            "once it exists (rebuild with `rspm reproduce --out ... --report-only`)."
        )
    return [*lines, ""]


def write_report(out: Path, results, wall_time_s: float | None = None) -> Path:
    """Tables, figures and report.md from the runs in ``results`` (Table IV and Table V)."""
    from rspm_drake.reports.table_v import is_ankle_result, table_v_section

    out.mkdir(parents=True, exist_ok=True)
    if wall_time_s is None and (out / "summary.json").exists():  # a rebuilt report keeps it
        wall_time_s = json.loads((out / "summary.json").read_text()).get("wall_time_s")
    tracking = {k: r for k, r in results.items() if not is_ankle_result(r)}
    table_iv_lines, figures, records, checked = [], [], [], []
    if tracking:
        table_iv_lines, figures, records, checked = _table_iv_section(tracking, out)
    table_v_text, table_v_figures, table_v_records, table_v_checked = table_v_section(results, out)
    plants = sorted({r.scenario.plant.kind for r in results.values()})
    durations = sorted({round(float(r.scenario.duration_s), 3) for r in results.values()})
    walls = [r.wall_time_s for r in results.values() if np.isfinite(r.wall_time_s)]
    lines = [
        "# Reproduction of the experiments of Section 8.2 (Tables IV and V, Figs. 11-24)",
        "",
        f"Plant: {', '.join(plants)}; runs of {', '.join(f'{d:g}' for d in durations)} s; "
        f"{len(results)} runs ({len(tracking)} tracking, {len(results) - len(tracking)} "
        "against the ankle); simulation wall time per run: median "
        f"{np.median(walls):.1f} s, max {np.max(walls):.1f} s"
        + (f"; whole reproduction {wall_time_s:.0f} s" if wall_time_s else "")
        + f". Code revision {_git_revision()}, Python {platform.python_version()}.",
        "",
        "Every value the paper leaves out (trajectory, boundary layer, B, Upsilon, eps, "
        "noise, disturbance, how the model is perturbed, the actual ankle) is fixed in "
        "`shared/design/scenarios.md` and held in `rspm_drake/scenarios/*.yaml`; nothing is "
        "tuned toward the paper's numbers. Controllers run at 1 kHz with a zero-order hold "
        "and see x and xdot (with noise where stated); their model is "
        "`perturbed(RobotParams.paper(), ...)`, the plant keeps the nominal robot. P of "
        "Eq. (50) is solved from the corrected equation (-B)ᵀP + P(-B) = -Υ (the printed "
        "form has no positive-definite solution): P = I for B = 10 I, Υ = 20 I.",
        "",
        *table_iv_lines,
        table_v_text,
        *_verification_section(out),
        "## Figures",
        "",
        *[f"- [{name}]({name})" for name in (*figures, *table_v_figures)],
        "",
        "Figs. 11, 17(a) and 19 of the paper are not published numerically; the trajectory, "
        "the disturbance and the actual ankle here are those of scenarios.md. Run folders "
        "(scenario, metrics, logged t, x, x_d, tau and the other signals) are under `runs/`.",
        "",
    ]
    report = out / "report.md"
    write_text_atomic(report, "\n".join(lines))
    summary = {
        "records": records,
        "claims": checked,
        "table_v_records": table_v_records,
        "table_v_claims": table_v_checked,
        "figures": [*figures, *table_v_figures],
        "wall_time_s": wall_time_s,
    }
    write_text_atomic(out / "summary.json", json.dumps(summary, indent=2, default=float) + "\n")
    return report


def reproduce(
    out,
    *,
    workers: int = DEFAULT_WORKERS,
    duration_s: float | None = None,
    plant: str | None = None,
    overwrite: bool = False,
    progress: bool = True,
    runs: Sequence[Scenario] | None = None,
) -> Path:
    """Run everything and write the report; returns the path of report.md."""
    out = Path(out)
    start = time.perf_counter()
    run_all(
        out,
        all_runs() if runs is None else runs,
        workers=workers,
        duration_s=duration_s,
        plant=plant,
        overwrite=overwrite,
        progress=progress,
    )
    results = load_results(out)
    return write_report(out, results, time.perf_counter() - start)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rspm reproduce",
        description="Run the paper's experiments and write the Table IV and Table V report.",
    )
    parser.add_argument("--out", required=True, help="output directory (report + runs/)")
    parser.add_argument(
        "--workers", type=int, default=DEFAULT_WORKERS, help="parallel processes (default 2)"
    )
    parser.add_argument("--plant", choices=("prototype", "explicit"), help="override the plant")
    parser.add_argument("--duration", type=float, metavar="S", help="override every duration_s")
    parser.add_argument("--overwrite", action="store_true", help="replace existing run folders")
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="do not simulate: rebuild the report from the run folders under --out",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--no-verify",
        action="store_true",
        help="skip the stability-verification report (rspm verify) into OUT/verification",
    )
    return parser


def run_verification_into(out: Path, overwrite: bool, quiet: bool) -> Path:
    """``rspm verify`` into ``out / "verification"``, which the report then links."""
    from rspm_drake.analysis import verification as verify

    target = out / "verification"
    check_writable(target, overwrite)  # before minutes of work
    results = verify.run_verification(verify.VerifyConfig(), quiet=quiet)
    return verify.write_report(results, target, overwrite=overwrite)


def main(argv: Sequence[str] | None = None) -> int:
    """``rspm reproduce --out DIR``: 0 on success, 2 on bad input or existing runs."""
    args = build_parser().parse_args(argv)
    out = Path(args.out)
    try:
        if args.workers < 1:
            raise ValueError(f"--workers = {args.workers}; expected >= 1")
        if args.report_only:
            results = load_results(out)
            if not results:
                raise ValueError(f"no run folders under {out / 'runs'}")
            report = write_report(out, results)
        else:
            report = reproduce(
                out,
                workers=args.workers,
                duration_s=args.duration,
                plant=args.plant,
                overwrite=args.overwrite,
                progress=not args.no_progress,
            )
            if not args.no_verify:
                run_verification_into(out, args.overwrite, quiet=args.no_progress)
                report = write_report(out, load_results(out))  # now with the link
    except (ValueError, FileExistsError) as e:
        print(f"rspm reproduce: error: {e}", file=sys.stderr)
        return 2
    for table in ("table_iv.md", "table_v.md"):
        if (out / table).exists():
            print((out / table).read_text())
    print(f"report: {report}")
    return 0
