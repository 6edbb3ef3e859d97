"""Signals of the tracking experiments as plain numpy: seeded measurement noise and the
joint-space disturbance profile of scenarios.md. Their LeafSystems are in
``rspm_drake.systems.signals``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rspm_drake.errors import ParameterError
from rspm_drake.model.trajectory import SmoothSinusoid

# -- measurement noise ------------------------------------------------------------------
# Noise samples are a pure function of (seed, sample index): block b of NOISE_BLOCK samples is
# drawn by np.random.default_rng([seed, b]). Re-running a simulation, or evaluating the port
# any number of times, gives the same noise.
NOISE_BLOCK = 4096


class UniformNoiseSequence:
    """Seeded i.i.d. uniform noise in [-amplitude, amplitude] per component and sample."""

    def __init__(self, amplitude, seed: int):
        self.amplitude = np.asarray(amplitude, dtype=float)
        if self.amplitude.ndim != 1 or not np.all(np.isfinite(self.amplitude)):
            raise ParameterError(
                f"noise amplitude = {amplitude!r} is not valid; expected a finite vector"
            )
        if np.any(self.amplitude < 0.0):
            raise ParameterError(f"noise amplitude = {amplitude!r} has negative entries")
        self.seed = int(seed)
        self._blocks: dict[int, np.ndarray] = {}

    def sample(self, index: int) -> np.ndarray:
        """The noise vector of sample ``index`` (>= 0)."""
        block, offset = divmod(int(index), NOISE_BLOCK)
        return self._block(block)[offset]

    def samples(self, count: int) -> np.ndarray:
        """The noise vectors of samples 0 .. count - 1, (count, n): ``sample(k)`` for each k,
        from the same blocks."""
        blocks = -(-int(count) // NOISE_BLOCK)
        stacked = np.concatenate([self._block(b) for b in range(blocks)]) if blocks else None
        return np.zeros((0, self.amplitude.size)) if stacked is None else stacked[:count]

    def _block(self, block: int) -> np.ndarray:
        values = self._blocks.get(block)
        if values is None:
            rng = np.random.default_rng([self.seed, block])
            values = rng.uniform(-1.0, 1.0, size=(NOISE_BLOCK, self.amplitude.size))
            values *= self.amplitude
            self._blocks[block] = values
        return values


def noise_amplitudes(trajectory: SmoothSinusoid, percent_of_peak: float) -> np.ndarray:
    """(6,) amplitudes on (x, xdot): ``percent_of_peak`` % of max ‖x_d‖ and of max ‖xdot_d‖
    along the nominal desired trajectory, the same for all three components (scenarios.md).
    The peaks are the trajectory's own (``peak_norms()``), whatever the run's length.
    """
    peak_x, peak_xdot = trajectory.peak_norms()
    fraction = percent_of_peak / 100.0
    return np.concatenate([np.full(3, fraction * peak_x), np.full(3, fraction * peak_xdot)])


# -- joint-space disturbance ------------------------------------------------------------------
@dataclass(frozen=True)
class DisturbanceProfile:
    """The joint-space disturbance of scenarios.md (Fig. 17(a) stand-in), N·m:

    d_i(t) = a_s sin(2π f_s t + 2π (i-1)/3) + sum_k a_p p(t - t_ik),

    p a raised-cosine pulse of width w centred on t_ik: p(τ) = (1 + cos(2π τ / w)) / 2 for
    ``|τ|`` <= w / 2, else 0 (peak 1 at τ = 0).
    """

    sine_amplitude_nm: float = 0.6
    sine_frequency_hz: float = 0.5
    pulse_amplitude_nm: float = 2.0
    pulse_width_s: float = 0.2
    pulse_times_s: tuple[tuple[float, ...], ...] = field(
        default_factory=lambda: ((3.0, 7.5), (4.5, 9.0), (6.0, 10.5))
    )

    def __post_init__(self):
        if len(self.pulse_times_s) != 3:
            raise ParameterError(
                f"pulse_times_s has {len(self.pulse_times_s)} rows; expected one per joint (3)"
            )
        if not self.pulse_width_s > 0.0:
            raise ParameterError(f"pulse_width_s = {self.pulse_width_s} s; expected > 0")
        object.__setattr__(
            self, "pulse_times_s", tuple(tuple(float(t) for t in row) for row in self.pulse_times_s)
        )

    def evaluate(self, t) -> np.ndarray:
        """d(t): (3,) for a scalar t, (N, 3) for N times."""
        t = np.asarray(t, dtype=float)
        phases = 2.0 * np.pi * np.arange(3) / 3.0
        d = self.sine_amplitude_nm * np.sin(
            2.0 * np.pi * self.sine_frequency_hz * t[..., None] + phases
        )
        half = 0.5 * self.pulse_width_s
        for i, times in enumerate(self.pulse_times_s):
            for t_pulse in times:
                tau = t - t_pulse
                pulse = np.where(np.abs(tau) <= half, 0.5 * (1.0 + np.cos(np.pi * tau / half)), 0.0)
                d[..., i] += self.pulse_amplitude_nm * pulse
        return d
