"""Tracking metrics of Table IV and scenarios.md, from logged arrays (numpy only).

e_x(t) = x_d - x. Table IV's two columns are max_t ‖e_x‖ and mean_t ‖e_x‖ in degrees; the
project adds RMS ‖e_x‖, per-axis maxima, peak and RMS torque and the torque's total variation
per second (the oscillation of Figs. 15-16). Samples are uniform in time (the control period),
so time averages are sample averages.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from rspm_drake.model.trajectory import AXIS_NAMES


@dataclass(frozen=True)
class StabilityVerdict:
    """Whether a run reached its end; if not, when and why it stopped."""

    stable: bool
    end_time_s: float  # the last simulated time (the stop time of an unstable run), s
    reason: str = ""  # empty for a stable run


@dataclass(frozen=True)
class TrackingMetrics:
    """Table IV metrics of one run (degrees, N·m, N·m/s)."""

    max_error_deg: float  # max_t ‖e_x‖
    mean_error_deg: float  # mean_t ‖e_x‖
    rms_error_deg: float  # sqrt(mean_t ‖e_x‖²)
    time_of_max_error_s: float  # argmax_t ‖e_x‖, s
    max_axis_error_deg: tuple[float, float, float]  # max_t |e_x,j| for phi, theta, psi
    peak_torque_nm: float  # max_t max_i |tau_i|
    rms_torque_nm: tuple[float, float, float]  # sqrt(mean_t tau_i²) per motor
    torque_variation_nm_per_s: float  # sum_k sum_i |tau_i(k+1) - tau_i(k)| / duration
    samples: int
    duration_s: float

    def as_dict(self) -> dict:
        data = asdict(self)
        for key in ("max_axis_error_deg", "rms_torque_nm"):
            data[key] = list(data[key])
        return data


def error_norm_deg(x, x_d) -> np.ndarray:
    """‖x_d - x‖ per sample (N,), degrees."""
    return np.degrees(np.linalg.norm(np.asarray(x_d) - np.asarray(x), axis=1))


def tracking_metrics(t, x, x_d, tau) -> TrackingMetrics:
    """Metrics of a run sampled at times ``t`` (N,), with x, x_d, tau each (N, 3).

    Parameters
    ----------
    t : (N,) array
        Sample times, s (uniform: time averages are sample averages).
    x, x_d : (N, 3) array
        The orientation and the desired one, rad.
    tau : (N, 3) array
        Motor torques, N·m.

    Raises
    ------
    ValueError
        Mismatched shapes, fewer than two samples, or non-finite data.
    """
    t = np.asarray(t, dtype=float)
    arrays = {"x": x, "x_d": x_d, "tau": tau}
    arrays = {k: np.asarray(v, dtype=float) for k, v in arrays.items()}
    n = t.size
    if n < 2:
        raise ValueError(f"a run needs at least 2 samples to be measured; got {n}")
    for name, array in arrays.items():
        if array.shape != (n, 3):
            raise ValueError(f"{name} has shape {array.shape}; expected ({n}, 3)")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} contains NaN or inf; measure only the finite part")
    error = np.degrees(arrays["x_d"] - arrays["x"])
    norm = np.linalg.norm(error, axis=1)
    tau = arrays["tau"]
    duration = float(t[-1] - t[0])
    variation = float(np.abs(np.diff(tau, axis=0)).sum())
    return TrackingMetrics(
        max_error_deg=float(norm.max()),
        mean_error_deg=float(norm.mean()),
        rms_error_deg=float(np.sqrt(np.mean(norm**2))),
        time_of_max_error_s=float(t[int(np.argmax(norm))]),
        max_axis_error_deg=tuple(float(v) for v in np.abs(error).max(axis=0)),
        peak_torque_nm=float(np.abs(tau).max()),
        rms_torque_nm=tuple(float(v) for v in np.sqrt(np.mean(tau**2, axis=0))),
        torque_variation_nm_per_s=variation / duration if duration > 0 else 0.0,
        samples=n,
        duration_s=duration,
    )


def first_violation(
    t, x, x_d, operating_box_deg: float, max_error_deg: float
) -> tuple[int, str] | None:
    """The first sample that is non-finite, outside the operating box or past the error limit.

    Returns (index, reason) or None when every sample is within the limits.

    Parameters
    ----------
    t : (N,) array
        Sample times, s (for the reason's words).
    x, x_d : (N, 3) array
        The orientation and the desired one, rad.
    operating_box_deg : float
        The box: a sample with some ``|x_j|`` above it is outside, deg.
    max_error_deg : float
        The divergence limit on ‖x_d - x‖, deg.
    """
    x = np.asarray(x, dtype=float)
    x_d = np.asarray(x_d, dtype=float)
    finite = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(x_d), axis=1)
    with np.errstate(invalid="ignore"):
        outside = np.any(np.degrees(np.abs(x)) > operating_box_deg, axis=1)
        diverged = error_norm_deg(x, x_d) > max_error_deg
    bad = ~finite | outside | diverged
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    time = float(np.asarray(t)[k])
    if not finite[k]:
        return k, f"non-finite state at t = {time:.3f} s"
    if outside[k]:
        j = int(np.argmax(np.abs(x[k])))
        return k, (
            f"left the operating box at t = {time:.3f} s: |{AXIS_NAMES[j]}| = "
            f"{np.degrees(abs(x[k, j])):.2f}° > {operating_box_deg:g}°"
        )
    norm = error_norm_deg(x[k : k + 1], x_d[k : k + 1])[0]
    return k, f"diverged at t = {time:.3f} s: ‖e_x‖ = {norm:.2f}° > {max_error_deg:g}°"
