"""Bode and Nyquist charts of a loop, model curves and measured points on the same axes.

Bode: magnitude [dB] and phase [deg] against frequency [Hz] on a log axis. The margins are
marked where they are read: the gain margin as a vertical bar from |L| up to 0 dB at the phase
crossover, the phase margin as a bar from −180° to ∠L at the gain crossover. Measured points
(a chirp estimate) that are good are filled circles; the flagged ones (poor coherence, or swept
past too fast) hollow grey, so a student sees at once which ones to trust. Nyquist: L(jω) in
the complex plane with the −1 point.

Everything is drawn on given axes of a :class:`matplotlib.figure.Figure`, never through pyplot.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from lab.analysis.chirp import FrequencyResponseEstimate
from lab.analysis.frequency_response import LoopMargins

__all__ = [
    "BodeCurve",
    "bode_axes",
    "bode_layout",
    "draw_bode",
    "draw_bode_figure",
    "draw_nyquist",
    "heading",
    "unwrapped_phase_deg",
]

MARGIN_COLOR = "#d62728"
MEASURED_COLOR = "#ff7f0e"
POOR_COLOR = "0.6"


@dataclass(frozen=True)
class BodeCurve:
    """One model curve.

    Attributes:
        frequency_hz: Frequencies [Hz], shape (N,), increasing.
        response: The complex response there, shape (N,).
        label: Legend text.
        color: Matplotlib colour.
        linestyle: Matplotlib line style.
    """

    frequency_hz: np.ndarray
    response: np.ndarray
    label: str
    color: str = "#1f77b4"
    linestyle: str = "-"


def unwrapped_phase_deg(response: np.ndarray) -> np.ndarray:
    """∠response [deg], unwrapped along the array and started in (−360°, 0°]."""
    if len(response) == 0:
        return np.zeros(0)
    phase = np.unwrap(np.angle(response))
    phase -= 2 * math.pi * math.ceil(phase[0] / (2 * math.pi))
    return np.degrees(phase)


def bode_axes(figure: Figure) -> tuple[Axes, Axes]:
    """A magnitude axes over a phase axes, sharing a log frequency axis, filling ``figure``."""
    magnitude, phase = figure.subplots(2, 1, sharex=True)
    return magnitude, phase


def draw_bode(
    magnitude: Axes,
    phase: Axes,
    curves: Sequence[BodeCurve],
    margins: LoopMargins | None = None,
    measured: FrequencyResponseEstimate | None = None,
) -> None:
    """Draw ``curves`` (the first is the reference for margins and phase alignment), the
    margins of the first curve and the measured points."""
    for curve in curves:
        kwargs = {"color": curve.color, "ls": curve.linestyle, "lw": 1.4, "label": curve.label}
        with np.errstate(divide="ignore"):  # |L| = 0 is −inf dB: not drawn
            gain_db = 20 * np.log10(np.abs(curve.response))
        magnitude.semilogx(curve.frequency_hz, gain_db, **kwargs)
        phase.semilogx(curve.frequency_hz, unwrapped_phase_deg(curve.response), **kwargs)
    magnitude.axhline(0.0, color="k", lw=0.7)
    phase.axhline(-180.0, color="k", lw=0.7)
    if margins is not None and curves:
        _mark_margins(magnitude, phase, curves[0], margins)
    if measured is not None and curves:
        _draw_measured(magnitude, phase, curves[0], measured)
    magnitude.set_ylabel("magnitude [dB]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [Hz]")
    for axes in (magnitude, phase):
        # Decades only: a log axis' minor ticks are a third of its draw time.
        axes.xaxis.set_minor_locator(NullLocator())
        axes.grid(True, which="major", lw=0.4, alpha=0.6)
    magnitude.legend(loc="lower left", fontsize=7)


def _phase_near(curve: BodeCurve, frequency_hz: float) -> float:
    """The reference curve's unwrapped phase at ``frequency_hz`` [deg]."""
    return float(np.interp(np.log(frequency_hz), np.log(curve.frequency_hz), _phase(curve)))


def _phase(curve: BodeCurve) -> np.ndarray:
    return unwrapped_phase_deg(curve.response)


def _mark_margins(magnitude: Axes, phase: Axes, curve: BodeCurve, margins: LoopMargins) -> None:
    f_pc, f_gc = margins.phase_crossover_hz, margins.gain_crossover_hz
    if math.isfinite(f_pc) and math.isfinite(margins.gain_margin_db):
        magnitude.vlines(f_pc, -margins.gain_margin_db, 0.0, color=MARGIN_COLOR, lw=2.5)
        magnitude.annotate(
            f"GM {margins.gain_margin_db:.1f} dB\n@ {f_pc:.3g} Hz",
            (f_pc, -margins.gain_margin_db / 2),
            xytext=(4, 0),
            textcoords="offset points",
            color=MARGIN_COLOR,
            fontsize=7,
            va="center",
        )
        phase.axvline(f_pc, color=MARGIN_COLOR, lw=0.7, ls=":")
    if math.isfinite(f_gc) and math.isfinite(margins.phase_margin_deg):
        at = _phase_near(curve, f_gc)
        floor = at - margins.phase_margin_deg  # the −180° (mod 360°) line under the curve
        phase.vlines(f_gc, floor, at, color=MARGIN_COLOR, lw=2.5)
        phase.annotate(
            f"PM {margins.phase_margin_deg:.1f}°\n@ {f_gc:.3g} Hz",
            (f_gc, (floor + at) / 2),
            xytext=(-4, 0),
            textcoords="offset points",
            color=MARGIN_COLOR,
            fontsize=7,
            va="center",
            ha="right",
        )
        magnitude.axvline(f_gc, color=MARGIN_COLOR, lw=0.7, ls=":")


def _draw_measured(
    magnitude: Axes, phase: Axes, curve: BodeCurve, measured: FrequencyResponseEstimate
) -> None:
    f = measured.frequency_hz
    inside = (f >= curve.frequency_hz[0]) & (f <= curve.frequency_hz[-1])
    gain = 20 * np.log10(np.abs(measured.open_loop))
    raw = np.degrees(np.angle(measured.open_loop))
    # Phase is only known mod 360°: show each point on the model's branch.
    reference = np.array(
        [_phase_near(curve, x) if ok else 0.0 for x, ok in zip(f, inside, strict=True)]
    )
    aligned = raw + 360.0 * np.round((reference - raw) / 360.0)
    good = measured.good
    for mask, style in (
        (good & inside, {"color": MEASURED_COLOR, "mfc": MEASURED_COLOR, "label": "chirp (good)"}),
        (~good & inside, {"color": POOR_COLOR, "mfc": "none", "label": "chirp (flagged)"}),
    ):
        if np.any(mask):
            magnitude.semilogx(f[mask], gain[mask], "o", ms=4, ls="none", **style)  # type: ignore[arg-type]
            phase.semilogx(f[mask], aligned[mask], "o", ms=4, ls="none", **style)  # type: ignore[arg-type]


def draw_nyquist(
    axes: Axes,
    response: np.ndarray,
    measured: FrequencyResponseEstimate | None = None,
    radius: float = 3.0,
) -> None:
    """L(jω) for ω > 0 (solid) and its mirror ω < 0 (dashed), the −1 point and the unit
    circle; the view is clipped to ``radius`` around the origin, where stability is decided."""
    axes.plot(response.real, response.imag, color="#1f77b4", lw=1.4, label="model L(jω)")
    axes.plot(response.real, -response.imag, color="#1f77b4", lw=0.8, ls="--")
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
    axes.plot(circle.real, circle.imag, color="0.7", lw=0.6)
    axes.plot([-1.0], [0.0], "+", color=MARGIN_COLOR, ms=12, mew=2, label="−1")
    if measured is not None:
        good, values = measured.good, measured.open_loop
        axes.plot(
            values[good].real,
            values[good].imag,
            "o",
            ms=4,
            color=MEASURED_COLOR,
            label="chirp (good)",
        )
        poor = ~good
        if np.any(poor):
            axes.plot(
                values[poor].real,
                values[poor].imag,
                "o",
                ms=4,
                mfc="none",
                color=POOR_COLOR,
                label="chirp (flagged)",
            )
    axes.set_xlim(-radius, radius)
    axes.set_ylim(-radius, radius)
    axes.set_aspect("equal", adjustable="box")
    axes.axhline(0.0, color="k", lw=0.5)
    axes.axvline(0.0, color="k", lw=0.5)
    axes.set_xlabel("Re L")
    axes.set_ylabel("Im L")
    axes.set_title("Nyquist", fontsize=9)
    axes.legend(loc="lower left", fontsize=7)


def draw_bode_figure(
    figure: Figure,
    curves: Sequence[BodeCurve],
    margins: LoopMargins | None = None,
    measured: FrequencyResponseEstimate | None = None,
    title: str = "",
) -> tuple[Axes, Axes]:
    """A whole figure: the Bode chart (see :func:`draw_bode`); returns (magnitude, phase)."""
    magnitude, phase = bode_axes(figure)
    draw_bode(magnitude, phase, curves, margins, measured)
    if title:
        magnitude.set_title(title, fontsize=9)
    return magnitude, phase


#: The axes :func:`bode_layout` made for each figure: a figure drawn again is emptied and
#: redrawn, not rebuilt (new log axes cost ~100 ms of ticks on every redraw).
_LAYOUTS: weakref.WeakKeyDictionary[Figure, dict[str, Axes]] = weakref.WeakKeyDictionary()


def bode_layout(figure: Figure, right: str) -> dict[str, Axes]:
    """Axes ``"magnitude"`` over ``"phase"`` on the left and ``right`` (e.g. ``"step"``) beside
    them, at fixed margins (a constrained layout re-measures every tick label: ~150 ms).

    A figure given again gets the same axes back, emptied of their data, legends and texts.
    """
    axes = _LAYOUTS.get(figure)
    if axes is not None and right in axes and all(a in figure.axes for a in axes.values()):
        for each in axes.values():
            _empty(each)
        return axes
    figure.clear()
    figure.set_layout_engine("none")
    grid = figure.add_gridspec(
        2, 2, width_ratios=[1.35, 1], left=0.1, right=0.98, bottom=0.1, top=0.94,
        wspace=0.28, hspace=0.12,
    )  # fmt: skip
    magnitude = figure.add_subplot(grid[0, 0])
    phase = figure.add_subplot(grid[1, 0], sharex=magnitude)
    magnitude.tick_params(labelbottom=False)
    axes = {"magnitude": magnitude, "phase": phase, right: figure.add_subplot(grid[:, 1])}
    _LAYOUTS[figure] = axes
    return axes


def _empty(axes: Axes) -> None:
    """Remove the data artists and the legend; keep the axes, ticks and scales."""
    for artist in [*axes.lines, *axes.collections, *axes.texts, *axes.patches]:
        artist.remove()
    legend = axes.get_legend()
    if legend is not None:
        legend.remove()
    axes.relim()


def heading(axes: Axes, text: str) -> None:
    """A title drawn as plain text (``set_title`` re-measures every tick label to place itself)."""
    axes.text(0.0, 1.015, text, transform=axes.transAxes, fontsize=8.5, va="bottom")
