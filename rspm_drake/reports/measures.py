"""What the reports measure on a run beyond its metrics (``RunResult.metrics``).

Each function takes one ``RunResult`` and returns plain numbers; the records, findings and
discussions of the Table IV and Table V reports are built from these.
"""

from __future__ import annotations

import numpy as np

from rspm_drake.control.laws import TDE_STATE

__all__ = [
    "TRANSIENT_S",
    "dominant_frequency",
    "error_norm_deg",
    "max_error_after",
    "observer_gaps",
    "rms",
    "sampling_offset_ticks",
]

# The first seconds of a run hold its start transient (the robot starts at rest at x = 0,
# where the ankle already resists; the PC's etâ starts at 0): the records also give the max
# error after it, s.
TRANSIENT_S = 2.0


def error_norm_deg(result) -> np.ndarray:
    """‖x_d − x‖ of a run at every logged sample, degrees."""
    return np.degrees(np.linalg.norm(result.x_d - result.x, axis=1))


def max_error_after(result, start_s: float) -> float:
    """The largest ‖x_d − x‖ (degrees) from ``start_s`` on; NaN if the run ended before."""
    keep = result.t >= start_s
    return float(error_norm_deg(result)[keep].max()) if keep.any() else float("nan")


def rms(values) -> float:
    """Root mean square over every element of ``values``."""
    return float(np.sqrt(np.mean(np.asarray(values) ** 2)))


def dominant_frequency(result, after_s: float = 2.0) -> float:
    """Frequency (Hz) of the largest spectral peak of tau_1 after ``after_s`` (mean removed).

    Runs shorter than ``2 after_s`` are read from their second half; NaN when fewer than 16
    samples are left.
    """
    keep = result.t >= min(after_s, 0.5 * result.t[-1])
    if np.count_nonzero(keep) < 16:
        return float("nan")
    tau = result.tau[keep, 0] - result.tau[keep, 0].mean()
    spectrum = np.abs(np.fft.rfft(tau))
    frequencies = np.fft.rfftfreq(tau.size, d=float(result.t[1] - result.t[0]))
    return float(frequencies[1 + np.argmax(spectrum[1:])])


def sampling_offset_ticks(result) -> float | None:
    """Where, within a tick, the controller's sample of x lies relative to the logged state.

    Reads the SMC + TDE's internal state, whose field ``x_prev`` holds the x it saw at its
    tick (``TDE_STATE`` of ``rspm_drake.control.laws``; the state logged at t_k is the one of
    the tick at t_k). Least squares of (x_seen(k) − x(t_k)) on
    (x(t_k) − x(t_{k−1})): 0 means the controller saw the logged x(t_k); 0.5 means the state
    half a tick later.

    Returns
    -------
    float or None
        The offset in ticks; None when the run logs no internal state (or fewer than 10
        samples of it) or the state did not move.
    """
    internal = result.signals.get("internal_state")
    if internal is None or internal.shape[0] < 10:
        return None
    seen = internal[:, TDE_STATE.slice("x_prev")]  # x(t - L): the x of its last tick
    k = np.arange(2, seen.shape[0] - 1)
    offset = seen[k] - result.x[k]
    step = result.x[k] - result.x[k - 1]
    denominator = float((step * step).sum())
    return float((offset * step).sum() / denominator) if denominator > 0 else None


def observer_gaps(result) -> tuple[float, float]:
    """RMS over joints and time (after 10/K) of xi_e − tau_e and of xi_e − target, N·m.

    The observer's target is tau_e − d (Eq. (60) sees the model's mismatch d as well).
    NaN where the run logs no observer (no RLPM) or ends before 10/K.
    """
    signals = result.signals
    keep = result.t >= 10.0 / result.scenario.ankle.observer_gain
    if "observer_xi" not in signals or not keep.any():
        return float("nan"), float("nan")
    xi = signals["observer_xi"][keep]

    def rms_gap(name):
        if name not in signals:
            return float("nan")
        return rms(xi - signals[name][keep])

    return rms_gap("ankle_tau_e"), rms_gap("observer_target")
