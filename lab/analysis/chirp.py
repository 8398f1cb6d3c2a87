"""A chirp (sine sweep) and the frequency response estimated from what it excited.

The commissioning step: add a small sweep d(t) to the motor's torque command while the loop
runs about its operating point, record d, the total command u = c + d and the PID's share c,
and estimate the loop with cross-spectra (``scipy.signal.csd``). With the loop closed, the
input u and the output are both correlated with everything the loop feeds back, so the naive
``S_uy / S_uu`` of an open-loop test would be biased; the excitation d is the *instrument*
(it is independent of everything else), and every ratio is taken against it::

    S = S_du / S_dd         T = −S_dc / S_dd         L = −S_dc / S_du = T / S

(u = d/(1 + L), c = −L u). Spectra are Welch averages over Hann segments (``scipy.signal``
``welch`` and ``csd``), then summed over a narrow band (±5 %) around each requested
frequency. The coherence of a band, ``|S_dx|² / (S_dd S_xx)`` (what ``scipy.signal.coherence``
computes, band-summed the same way), says how much of the signal the excitation explains
linearly: near 1 for a good point, low where the sweep had little energy there, where the
loop suppressed the signal (u at a resonance the loop gain is high at) or where the arm left
its linear regime. A point is *good* when its coherence reaches GOOD_COHERENCE (0.95), it is resolved
(MIN_BINS) and the sweep dwelt near it for at least MIN_DWELL_CYCLES cycles. The last test is
the one coherence cannot make: a sweep that passes a frequency too fast for the loop's
transients to settle leaves a *linear* but biased trace, coherent and wrong (on the joint, a
linear 10 s sweep from 2 Hz puts 4 Hz more than 10° off with a coherence above 0.95).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.signal import chirp as scipy_chirp
from scipy.signal import csd, welch

from lab.errors import LabError

__all__ = [
    "Chirp",
    "ChirpRecord",
    "FrequencyResponseEstimate",
    "dwell_cycles",
    "estimate_loop",
    "log_bands_hz",
]

Sweep = Literal["logarithmic", "linear"]
#: Coherence below which an estimated point is flagged as unreliable.
GOOD_COHERENCE = 0.95
#: Half-width of an estimation band relative to its centre frequency.
BAND_FRACTION = 0.05
#: A point is resolved once its frequency spans this many Welch bins (below, its band is wide
#: and holds the sweep's start transient: its coherence is no longer a fair guide).
MIN_BINS = 8
#: A point is trusted once the sweep spent this many of its cycles within ±BAND_FRACTION of it.
MIN_DWELL_CYCLES = 1.0


@dataclass(frozen=True)
class Chirp:
    """A sine sweep d(t) = a · w(t) · sin φ(t) from ``start_hz`` to ``stop_hz``.

    The instantaneous frequency goes as ``f0 (f1/f0)^(t/T)`` (logarithmic: equal time per
    decade) or ``f0 + (f1 − f0) t/T`` (linear: equal time per hertz); w(t) ramps the amplitude
    up over the first and down over the last ``taper_s`` (a half cosine), so that the sweep
    starts and ends without a kick.

    Attributes:
        start_hz: f0 [Hz], > 0.
        stop_hz: f1 [Hz], > f0.
        duration_s: T [s].
        amplitude_nm: a [N·m].
        sweep: ``"logarithmic"`` or ``"linear"``.
        taper_s: Length of each amplitude ramp [s].
    """

    start_hz: float
    stop_hz: float
    duration_s: float
    amplitude_nm: float
    sweep: Sweep = "logarithmic"
    taper_s: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_hz) and self.start_hz > 0):
            raise LabError(f"start_hz must be a frequency > 0 Hz, got {self.start_hz}")
        if not (math.isfinite(self.stop_hz) and self.stop_hz > self.start_hz):
            raise LabError(f"stop_hz = {self.stop_hz} must be above start_hz = {self.start_hz} Hz")
        if not (math.isfinite(self.duration_s) and self.duration_s > 2 * self.taper_s):
            raise LabError(
                f"duration_s = {self.duration_s} s must exceed twice the taper {self.taper_s} s"
            )
        if not (math.isfinite(self.amplitude_nm) and self.amplitude_nm > 0):
            raise LabError(f"amplitude_nm must be > 0 N·m, got {self.amplitude_nm}")
        if self.sweep not in ("logarithmic", "linear"):
            raise LabError(f"sweep must be 'logarithmic' or 'linear', got {self.sweep!r}")

    def frequency_hz(self, t_s: np.ndarray) -> np.ndarray:
        """Instantaneous frequency [Hz] at ``t_s`` (0 ≤ t ≤ T)."""
        fraction = np.asarray(t_s, dtype=float) / self.duration_s
        if self.sweep == "linear":
            return self.start_hz + (self.stop_hz - self.start_hz) * fraction
        return self.start_hz * (self.stop_hz / self.start_hz) ** fraction

    def dwell_cycles(self, frequency_hz: np.ndarray, band_fraction: float = 0.05) -> np.ndarray:
        """Cycles the sweep spends within ±``band_fraction`` of each frequency: f times the time
        it takes to sweep from f(1 − b) to f(1 + b), clipped to the swept range."""
        return dwell_cycles(
            frequency_hz, self.start_hz, self.stop_hz, self.duration_s, self.sweep, band_fraction
        )

    def samples(self, dt_s: float) -> np.ndarray:
        """d at t = 0, h, 2h, … up to T [N·m] (zero phase at t = 0: it starts at zero)."""
        t = np.arange(int(round(self.duration_s / dt_s))) * dt_s
        wave = scipy_chirp(
            t, self.start_hz, self.duration_s, self.stop_hz, method=self.sweep, phi=-90
        )
        return self.amplitude_nm * self._taper(t) * wave

    def _taper(self, t_s: np.ndarray) -> np.ndarray:
        if self.taper_s == 0:
            return np.ones_like(t_s)
        ramp_up = np.clip(t_s / self.taper_s, 0, 1)
        ramp_down = np.clip((self.duration_s - t_s) / self.taper_s, 0, 1)
        return 0.5 - 0.5 * np.cos(np.pi * np.minimum(ramp_up, ramp_down))


def dwell_cycles(
    frequency_hz: np.ndarray,
    start_hz: float,
    stop_hz: float,
    duration_s: float,
    sweep: Sweep,
    band_fraction: float = 0.05,
) -> np.ndarray:
    """See :meth:`Chirp.dwell_cycles`; shape of ``frequency_hz``."""
    f = np.asarray(frequency_hz, dtype=float)
    low = np.clip(f * (1 - band_fraction), start_hz, stop_hz)
    high = np.clip(f * (1 + band_fraction), start_hz, stop_hz)
    if sweep == "linear":
        seconds = duration_s * (high - low) / (stop_hz - start_hz)
    else:
        seconds = duration_s * np.log(high / low) / math.log(stop_hz / start_hz)
    return f * seconds


@dataclass(frozen=True)
class ChirpRecord:
    """What a chirp run recorded, one sample per control period h (N samples).

    Attributes:
        dt_s: Sample period h [s].
        excitation_nm: d, the injected sweep [N·m], shape (N,).
        command_nm: u − u0, the total torque command minus the operating torque [N·m], (N,).
        controller_nm: c = u − u0 − d, the PID's share [N·m], shape (N,).
        output_rad: y − q0, the measured angle's deviation [rad], shape (N,).
        start_hz: Lowest frequency swept [Hz].
        stop_hz: Highest frequency swept [Hz].
        sweep: How the frequency went from start to stop over the record.
    """

    dt_s: float
    excitation_nm: np.ndarray
    command_nm: np.ndarray
    controller_nm: np.ndarray
    output_rad: np.ndarray
    start_hz: float
    stop_hz: float
    sweep: Sweep = "logarithmic"


@dataclass(frozen=True)
class FrequencyResponseEstimate:
    """Estimated responses at M band centres.

    Attributes:
        frequency_hz: Each band's excitation centroid [Hz], shape (M,).
        open_loop: L̂ (complex, dimensionless), shape (M,).
        closed_loop: T̂ = −S_dc/S_dd, excitation to minus the PID's share (= reference to
            measured angle for derivative on error), shape (M,).
        sensitivity: Ŝ = S_du/S_dd, shape (M,).
        plant: Ĝ = S_dy/S_du, torque command to measured angle [rad/(N·m)], shape (M,).
        coherence: min of the band coherences of u and c with d, 0–1, shape (M,).
        resolved: The frequency spans at least MIN_BINS Welch bins, shape (M,) bool.
        good_coherence: The threshold ``good`` uses.
        dwell_cycles: Cycles the sweep spent near each point (see :func:`dwell_cycles`),
            shape (M,); None = not known (not checked).
    """

    frequency_hz: np.ndarray
    open_loop: np.ndarray
    closed_loop: np.ndarray
    sensitivity: np.ndarray
    plant: np.ndarray
    coherence: np.ndarray
    resolved: np.ndarray
    good_coherence: float = GOOD_COHERENCE
    dwell_cycles: np.ndarray | None = None

    @property
    def good(self) -> np.ndarray:
        """Resolved points whose coherence reaches ``good_coherence`` and near which the sweep
        dwelt MIN_DWELL_CYCLES cycles, shape (M,) bool."""
        good = (self.coherence >= self.good_coherence) & self.resolved
        if self.dwell_cycles is not None:
            good &= self.dwell_cycles >= MIN_DWELL_CYCLES
        return good

    @property
    def gain_db(self) -> np.ndarray:
        """|L̂| [dB]."""
        return 20 * np.log10(np.abs(self.open_loop))

    @property
    def phase_deg(self) -> np.ndarray:
        """∠L̂ [deg], unwrapped along frequency, starting in (−360°, 0°]."""
        return _unwrapped_deg(self.open_loop)

    def closed_loop_bandwidth_hz(self, reference_db: float | None = None) -> float:
        """First frequency [Hz] where |T̂| (good points) falls 3 dB below ``reference_db``,
        interpolated in log frequency; NaN if it never does.

        Args:
            reference_db: |T(0)| [dB]: 0 dB for a loop with integral action (T(0) = 1);
                default |T̂| at the lowest good point (a short sweep may not reach down to
                where |T| has flattened out: then say what T(0) is).
        """
        good = self.good
        f, gain = self.frequency_hz[good], 20 * np.log10(np.abs(self.closed_loop[good]))
        if len(f) < 2:
            return math.nan
        level = (gain[0] if reference_db is None else reference_db) - 3.0
        below = np.flatnonzero(gain < level)
        if len(below) == 0 or below[0] == 0:
            return math.nan
        i = int(below[0])
        fraction = (gain[i - 1] - level) / (gain[i - 1] - gain[i])
        return float(10 ** (np.log10(f[i - 1]) + fraction * np.log10(f[i] / f[i - 1])))


def _unwrapped_deg(values: np.ndarray) -> np.ndarray:
    if len(values) == 0:
        return np.zeros(0)
    phase = np.unwrap(np.angle(values))
    phase -= 2 * math.pi * math.ceil(phase[0] / (2 * math.pi))
    return np.degrees(phase)


def log_bands_hz(start_hz: float, stop_hz: float, per_decade: int = 10) -> np.ndarray:
    """Band centres from ``start_hz`` to ``stop_hz``, ``per_decade`` per decade [Hz]."""
    decades = math.log10(stop_hz / start_hz)
    return np.geomspace(start_hz, stop_hz, max(2, int(round(decades * per_decade)) + 1))


def estimate_loop(
    record: ChirpRecord,
    frequencies_hz: np.ndarray,
    segment_s: float | None = None,
    band_fraction: float = BAND_FRACTION,
    good_coherence: float = GOOD_COHERENCE,
) -> FrequencyResponseEstimate:
    """Estimate L, T, S and G near ``frequencies_hz`` from a closed-loop chirp record.

    Each point sums the Welch spectra over a narrow band, ``±band_fraction`` of its centre
    (at least ±2 Welch bins) and clipped to the swept range, and is reported at the band's
    excitation-energy centroid: a log sweep puts more energy per hertz at the low end of a
    band, and a wide band would otherwise show the response of a lower frequency than its
    centre (a phase *lead*, large at high frequencies where the delay turns the phase fast).

    Args:
        record: The recorded signals.
        frequencies_hz: Requested band centres [Hz], inside the swept range.
        segment_s: Welch segment length [s] (50 % overlap, Hann); default half the record,
            which resolves frequencies above MIN_BINS / segment_s (0.27 Hz for a 60 s sweep).
        band_fraction: Half-width of a band relative to its centre.
        good_coherence: Threshold for the ``good`` flag.
    """
    fs = 1.0 / record.dt_s
    n = len(record.excitation_nm)
    length_s = segment_s if segment_s is not None else n * record.dt_s / 2
    nperseg = min(n, int(round(length_s * fs)))
    if nperseg < 16:
        raise LabError(f"a record of {n} samples is too short for a frequency-response estimate")
    d, u, c, y = record.excitation_nm, record.command_nm, record.controller_nm, record.output_rad
    options = {"fs": fs, "window": "hann", "nperseg": nperseg, "detrend": "constant"}
    bins, s_dd = welch(d, **options)  # type: ignore[arg-type]
    s_du, s_dc, s_dy = (csd(d, x, **options)[1] for x in (u, c, y))  # type: ignore[arg-type]
    s_uu, s_cc = (welch(x, **options)[1] for x in (u, c))  # type: ignore[arg-type]
    resolution = bins[1] - bins[0]
    rows = []
    for centre in np.asarray(frequencies_hz, dtype=float):
        half = max(band_fraction * centre, 2.0 * resolution)
        low = max(centre - half, record.start_hz)
        high = min(centre + half, record.stop_hz)
        band = (bins >= low) & (bins <= high)
        if not np.any(band):
            band = np.abs(bins - centre) == np.min(np.abs(bins - centre))
        dd, du, dc, dy = (np.sum(s[band]) for s in (s_dd, s_du, s_dc, s_dy))
        uu, cc = np.sum(s_uu[band]), np.sum(s_cc[band])
        with np.errstate(divide="ignore", invalid="ignore"):  # c ≡ 0 without gains: NaN
            coherence = min(abs(du) ** 2 / (dd * uu), abs(dc) ** 2 / (dd * cc))
        centroid = float(np.sum(bins[band] * s_dd[band]) / dd)
        resolved = centre >= MIN_BINS * resolution
        rows.append(
            (centroid, -dc / du, -dc / dd, du / dd, dy / du, float(np.real(coherence)), resolved)
        )
    columns = list(zip(*rows, strict=True)) if rows else [()] * 7
    return FrequencyResponseEstimate(
        frequency_hz=np.array(columns[0], dtype=float),
        open_loop=np.array(columns[1], dtype=complex),
        closed_loop=np.array(columns[2], dtype=complex),
        sensitivity=np.array(columns[3], dtype=complex),
        plant=np.array(columns[4], dtype=complex),
        coherence=np.array(columns[5], dtype=float),
        resolved=np.array(columns[6], dtype=bool),
        good_coherence=good_coherence,
        dwell_cycles=dwell_cycles(
            np.array(columns[0], dtype=float),
            record.start_hz,
            record.stop_hz,
            n * record.dt_s,
            record.sweep,
            BAND_FRACTION,
        ),
    )
