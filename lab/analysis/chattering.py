"""How much a torque chatters: the power of its content above a frequency.

A sliding-mode term switching at the control rate puts power at high frequencies that a smooth
tracking torque (the trajectory, gravity) does not have. With the samples' spectrum X_k
(Hann-windowed, mean removed) the measure is the one-sided power above ``above_hz``::

    P = Σ_{f_k > above_hz} 2 |X_k|² / (N² · mean(w²))      [N²·m²]

the part of the signal's mean square (its variance, by Parseval) carried above ``above_hz``: a
sine of amplitude A at a frequency above the cutoff gives A²/2; its RMS is √P. The Hann window
keeps a large slow torque from leaking into the high bins.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from lab.errors import LabError

__all__ = ["chattering"]


def chattering(tau: ArrayLike, dt_s: float, above_hz: float) -> np.ndarray:
    """Power of ``tau`` above ``above_hz`` [N²·m² for a torque in N·m], per column.

    Args:
        tau: Samples, shape (N,) or (N, n) (one column per joint), taken every ``dt_s``.
        dt_s: Sample period [s], > 0.
        above_hz: Cutoff [Hz], ≥ 0 and below the Nyquist frequency 1/(2 dt_s).

    Returns:
        The power above the cutoff, shape () for (N,) samples, (n,) for (N, n).

    Raises:
        LabError: If there are fewer than 4 samples, or ``dt_s`` or ``above_hz`` is out of range.
    """
    samples = np.asarray(tau, dtype=float)
    if samples.ndim not in (1, 2) or samples.shape[0] < 4:
        raise LabError(f"tau must have shape (N,) or (N, n) with N >= 4, got {samples.shape}")
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise LabError(f"dt_s must be > 0 s, got {dt_s}")
    nyquist_hz = 0.5 / dt_s
    if not (math.isfinite(above_hz) and 0 <= above_hz < nyquist_hz):
        raise LabError(f"above_hz must lie in [0, {nyquist_hz:g}) Hz, got {above_hz}")
    count = samples.shape[0]
    window = np.hanning(count)
    window_shape = (count,) + (1,) * (samples.ndim - 1)
    centred = (samples - samples.mean(axis=0)) * window.reshape(window_shape)
    spectrum = np.fft.rfft(centred, axis=0)
    frequencies_hz = np.fft.rfftfreq(count, dt_s)
    power = np.abs(spectrum) ** 2 / (count**2 * float(np.mean(window**2)))
    power[1 : (count + 1) // 2] *= 2.0  # one-sided: the negative frequencies' half
    return np.asarray(power[frequencies_hz > above_hz].sum(axis=0))
