"""Bode and Nyquist charts of a loop, model curves and measured points on the same axes.

Bode: magnitude [dB] and phase [deg] against frequency [Hz] on a log axis. The margins are
marked where they are read: the gain margin as a vertical bar from |L| up to 0 dB at the phase
crossover, the phase margin as a bar from −180° to ∠L at the gain crossover. Measured points
(a chirp estimate) that are good are filled circles; the flagged ones (poor coherence, or swept
past too fast) hollow grey, so a student sees at once which ones to trust. Nyquist: L(jω) in
the complex plane with the −1 point.

Everything is drawn on given axes of a :class:`matplotlib.figure.Figure`, never through pyplot.
A :class:`BodeChart` is built once and updated in place (a report on the slider-to-plot path
blits it: it lists the artists an update changes).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Annotation, Text
from matplotlib.ticker import NullLocator

from lab.analysis.chirp import FrequencyResponseEstimate
from lab.analysis.frequency_response import LoopMargins
from lab.plots.render import figure_state, scaled_layout

__all__ = [
    "BodeChart",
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


class BodeChart:
    """A Bode chart built once on a (magnitude, phase) pair of axes and updated in place.

    The curves' styles are fixed at construction; :meth:`update` sets their data, the margin
    marks of the first curve and the measured points. Everything it changes is listed in
    :attr:`changing` (in drawing order), for a blitted report; the 0 dB and −180° lines, the
    labels and the grid are drawn once and stay.

    Args:
        magnitude, phase: The axes (sharing a log frequency axis).
        styles: One curve per entry: its label, colour and line style (data is ignored).
    """

    def __init__(self, magnitude: Axes, phase: Axes, styles: Sequence[BodeCurve]) -> None:
        self.magnitude, self.phase = magnitude, phase
        # The reference lines first: a full draw then layers everything as a blit does.
        magnitude.axhline(0.0, color="k", lw=0.7)
        phase.axhline(-180.0, color="k", lw=0.7)
        self.gain_lines = [self._line(magnitude, s) for s in styles]
        self.phase_lines = [self._line(phase, s) for s in styles]
        self.gm_bar = magnitude.vlines([], [], [], color=MARGIN_COLOR, lw=2.5)
        self.gc_line = magnitude.axvline(1.0, color=MARGIN_COLOR, lw=0.7, ls=":")
        self.pm_bar = phase.vlines([], [], [], color=MARGIN_COLOR, lw=2.5)
        self.pc_line = phase.axvline(1.0, color=MARGIN_COLOR, lw=0.7, ls=":")
        self.measured = {
            (axes, good): axes.semilogx(
                [], [], "o", ms=4, ls="none", color=color, mfc=face, label=label
            )[0]
            for axes in (magnitude, phase)
            for good, color, face, label in (
                (True, MEASURED_COLOR, MEASURED_COLOR, "chirp (good)"),
                (False, POOR_COLOR, "none", "chirp (flagged)"),
            )
        }
        self.gm_text = _margin_text(magnitude, xytext=(4, 0), ha="left")
        self.pm_text = _margin_text(phase, xytext=(-4, 0), ha="right")
        magnitude.set_ylabel("magnitude [dB]")
        phase.set_ylabel("phase [deg]")
        phase.set_xlabel("frequency [Hz]")
        for axes in (magnitude, phase):
            axes.set_xscale("log")
            # Decades only: a log axis' minor ticks are a third of its draw time.
            axes.xaxis.set_minor_locator(NullLocator())
            axes.grid(True, which="major", lw=0.4, alpha=0.6)

    @staticmethod
    def _line(axes: Axes, style: BodeCurve) -> Line2D:
        kwargs = {"color": style.color, "ls": style.linestyle, "lw": 1.4, "label": style.label}
        return axes.plot([], [], **kwargs)[0]  # type: ignore[arg-type]

    @property
    def changing(self) -> list[Artist]:
        """The artists :meth:`update` changes, in drawing order (lines, bars, then texts)."""
        return [
            *self.gain_lines,
            *self.phase_lines,
            self.gm_bar,
            self.gc_line,
            self.pm_bar,
            self.pc_line,
            *self.measured.values(),
            self.gm_text,
            self.pm_text,
        ]

    def legend_handles(self, axes: Axes) -> list[Artist]:
        """The curves and (if drawn) the measured points of ``axes``, for its legend."""
        curves = self.gain_lines if axes is self.magnitude else self.phase_lines
        points = [line for (on, _), line in self.measured.items() if on is axes]
        return [*curves, *(line for line in points if line.get_visible())]

    def update(
        self,
        curves: Sequence[BodeCurve],
        margins: LoopMargins | None = None,
        measured: FrequencyResponseEstimate | None = None,
    ) -> None:
        """Show ``curves`` (styled as at construction; the first is the reference for margins
        and phase alignment), the margins of the first curve and the measured points."""
        for curve, gain_line, phase_line in zip(
            curves, self.gain_lines, self.phase_lines, strict=True
        ):
            with np.errstate(divide="ignore"):  # |L| = 0 is −inf dB: not drawn
                gain_line.set_data(curve.frequency_hz, 20 * np.log10(np.abs(curve.response)))
            phase_line.set_data(curve.frequency_hz, unwrapped_phase_deg(curve.response))
        reference = curves[0] if curves else None
        self._show_gain_margin(margins)
        self._show_phase_margin(reference, margins)
        self._show_measured(reference, measured)

    def _show_gain_margin(self, margins: LoopMargins | None) -> None:
        """A bar from |L| up to 0 dB at the phase crossover (none without one)."""
        f_pc = margins.phase_crossover_hz if margins is not None else math.nan
        gm_db = margins.gain_margin_db if margins is not None else math.nan
        visible = math.isfinite(f_pc) and math.isfinite(gm_db)
        for artist in (self.gm_bar, self.gm_text, self.pc_line):
            artist.set_visible(visible)
        if visible:
            self.gm_bar.set_segments([[(f_pc, -gm_db), (f_pc, 0.0)]])
            self.gm_text.xy = (f_pc, -gm_db / 2)
            self.gm_text.set_text(f"GM {gm_db:.1f} dB\n@ {f_pc:.3g} Hz")
            self.pc_line.set_xdata([f_pc, f_pc])

    def _show_phase_margin(self, curve: BodeCurve | None, margins: LoopMargins | None) -> None:
        """A bar from −180° (mod 360°) up to ∠L at the gain crossover (none without one)."""
        f_gc = margins.gain_crossover_hz if margins is not None else math.nan
        pm_deg = margins.phase_margin_deg if margins is not None else math.nan
        visible = curve is not None and math.isfinite(f_gc) and math.isfinite(pm_deg)
        for artist in (self.pm_bar, self.pm_text, self.gc_line):
            artist.set_visible(visible)
        if visible and curve is not None:
            at = float(_phase_near(curve, np.array(f_gc)))
            floor = at - pm_deg  # the −180° (mod 360°) line under the curve
            self.pm_bar.set_segments([[(f_gc, floor), (f_gc, at)]])
            self.pm_text.xy = (f_gc, (floor + at) / 2)
            self.pm_text.set_text(f"PM {pm_deg:.1f}°\n@ {f_gc:.3g} Hz")
            self.gc_line.set_xdata([f_gc, f_gc])

    def _show_measured(
        self, curve: BodeCurve | None, measured: FrequencyResponseEstimate | None
    ) -> None:
        """Good points filled, flagged ones hollow, the phase put on the curve's branch."""
        for line in self.measured.values():
            line.set_visible(False)
        if measured is None or curve is None:
            return
        f = measured.frequency_hz
        inside = (f >= curve.frequency_hz[0]) & (f <= curve.frequency_hz[-1])
        gain = 20 * np.log10(np.abs(measured.open_loop))
        raw = np.degrees(np.angle(measured.open_loop))
        # Phase is only known mod 360°: show each point on the model's branch.
        reference = np.where(inside, _phase_near(curve, np.where(inside, f, 1.0)), 0.0)
        aligned = raw + 360.0 * np.round((reference - raw) / 360.0)
        for good, mask in ((True, measured.good & inside), (False, ~measured.good & inside)):
            for axes, values in ((self.magnitude, gain), (self.phase, aligned)):
                line = self.measured[(axes, good)]
                line.set_data(f[mask], values[mask])
                line.set_visible(bool(np.any(mask)))


def _margin_text(axes: Axes, xytext: tuple[float, float], ha: str) -> Annotation:
    return axes.annotate(
        "",
        (1.0, 0.0),
        xytext=xytext,
        textcoords="offset points",
        color=MARGIN_COLOR,
        fontsize=7,
        va="center",
        ha=ha,
    )


def draw_bode(
    magnitude: Axes,
    phase: Axes,
    curves: Sequence[BodeCurve],
    margins: LoopMargins | None = None,
    measured: FrequencyResponseEstimate | None = None,
) -> BodeChart:
    """Draw ``curves`` (the first is the reference for margins and phase alignment), the
    margins of the first curve and the measured points, with a legend, on autoscaled axes;
    returns the chart (to update in place)."""
    chart = BodeChart(magnitude, phase, curves)
    chart.update(curves, margins, measured)
    for axes in (magnitude, phase):
        axes.relim(visible_only=True)
        axes.autoscale_view()
    magnitude.legend(handles=chart.legend_handles(magnitude), loc="lower left", fontsize=7)
    return chart


def _phase_near(curve: BodeCurve, frequency_hz: np.ndarray) -> np.ndarray:
    """The reference curve's unwrapped phase at ``frequency_hz`` [deg]."""
    phase = unwrapped_phase_deg(curve.response)
    return np.interp(np.log(frequency_hz), np.log(curve.frequency_hz), phase)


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


def bode_layout(figure: Figure, right: str) -> dict[str, Axes]:
    """Axes ``"magnitude"`` over ``"phase"`` on the left and ``right`` (e.g. ``"step"``) beside
    them, at fixed margins (a constrained layout re-measures every tick label: ~150 ms), as
    wide as the figure's text scale needs (:func:`~lab.plots.render.scaled_layout`).

    A figure given again gets the same axes back, emptied of their data, legends and texts
    (kept on the figure: new log axes cost ~100 ms of ticks on every redraw).
    """
    axes = figure_state(figure).get("bode_layout")
    if axes is not None and right in axes and all(a in figure.axes for a in axes.values()):
        for each in axes.values():
            _empty(each)
        return axes
    figure.clear()
    figure.set_layout_engine("none")
    layout = scaled_layout(
        figure, left=0.1, right=0.98, bottom=0.1, top=0.94, wspace=0.28, hspace=0.12
    )
    grid = figure.add_gridspec(2, 2, width_ratios=[1.35, 1], **layout)
    magnitude = figure.add_subplot(grid[0, 0])
    phase = figure.add_subplot(grid[1, 0], sharex=magnitude)
    magnitude.tick_params(labelbottom=False)
    axes = {"magnitude": magnitude, "phase": phase, right: figure.add_subplot(grid[:, 1])}
    figure_state(figure)["bode_layout"] = axes
    return axes


def _empty(axes: Axes) -> None:
    """Remove the data artists and the legend; keep the axes, ticks and scales."""
    for artist in [*axes.lines, *axes.collections, *axes.texts, *axes.patches]:
        artist.remove()
    legend = axes.get_legend()
    if legend is not None:
        legend.remove()
    axes.relim()


def heading(axes: Axes, text: str) -> Text:
    """A title drawn as plain text (``set_title`` re-measures every tick label to place itself)."""
    return axes.text(0.0, 1.015, text, transform=axes.transAxes, fontsize=8.5, va="bottom")
