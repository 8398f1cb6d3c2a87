"""The step-response report: joint angle against reference, and torque split into its terms.

Rendering is on the slider-to-plot path, so the artists are built once per figure and then only
updated (new line data, limits and texts), and the figure is blitted: axes, ticks, labels and
legends are rasterised once per view and restored from a copy; only the curves and texts are
drawn again. The view is rounded out (10°, 2.5 N·m) so most slider changes keep it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.text import Text

from lab.analysis.step_metrics import StepMetrics
from lab.plots.render import (
    BlittedFigure,
    figure_state,
    register_blitter,
    scaled_layout,
    text_scale,
)
from lab.sim.trace import Trace

#: Colours of the controller terms (P, I, D, gravity feedforward).
TERM_COLORS = {"p": "#1f77b4", "i": "#2ca02c", "d": "#d62728", "gravity": "#9467bd"}
TERM_LABELS = {"p": "P term", "i": "I term", "d": "D term", "gravity": "gravity comp."}
ANGLE_COLOR = "#ff7f0e"
#: What a report says next to a value read from a run that had not settled
#: (:attr:`StepMetrics.settled`): a longer run would change it.
NOT_SETTLED = "not settled"
#: What a report shows for the settling time of a run that had not settled.
NOT_REACHED = "not reached"


@dataclass
class _Artists:
    """The persistent artists of one step-response figure, and their blitter."""

    angle_axes: Axes
    torque_axes: Axes
    q: Line2D
    q_ref: Line2D
    band: Rectangle
    settle: Line2D
    box: Text
    tau: Line2D
    terms: dict[str, Line2D]
    limits: tuple[Line2D, Line2D]
    blitted: BlittedFigure = field(init=False)

    def changing(self) -> list[Artist]:
        """Everything a new run changes (the rest — axes, ticks, legends — is the background)."""
        return [
            self.band,
            self.settle,
            self.q_ref,
            self.q,
            self.box,
            self.angle_axes.title,
            *self.limits,
            *self.terms.values(),
            self.tau,
        ]


def _build(figure: Figure, term_names: Sequence[str]) -> _Artists:
    figure.clear()
    figure.set_layout_engine(None)  # a fixed layout: constrained layout re-measures every text
    angle_axes, torque_axes = figure.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    figure.subplots_adjust(
        **scaled_layout(figure, left=0.085, right=0.985, top=0.92, bottom=0.09, hspace=0.14)
    )
    empty: tuple[list[float], list[float]] = ([], [])
    q_ref = angle_axes.plot(
        *empty, color="0.45", linestyle="--", linewidth=1.2, label="reference q_ref"
    )[0]
    q = angle_axes.plot(*empty, color=ANGLE_COLOR, linewidth=1.8, label="joint angle q")[0]
    band = Rectangle(
        (0, 0),
        1,
        0,
        transform=angle_axes.get_yaxis_transform(),
        color=ANGLE_COLOR,
        alpha=0.12,
        linewidth=0,
    )
    angle_axes.add_patch(band)
    settle = angle_axes.axvline(0.0, color=ANGLE_COLOR, alpha=0.5, linewidth=0.8)
    angle_axes.set_ylabel("angle [deg]")
    # Legends sit outside the data area, so the curves never cross them and they can stay in
    # the blitted background. The angle legend shares its row with the title: at a larger text
    # scale both no longer fit side by side, so it stacks its two entries (the top margin,
    # scaled, holds two rows).
    angle_axes.legend(
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        ncol=2 if text_scale(figure) <= 1.0 else 1,
        fontsize=8,
        frameon=False,
        borderaxespad=0.1,
    )
    angle_axes.grid(True, alpha=0.3)
    box = angle_axes.text(
        0.99,
        0.04,
        "",
        transform=angle_axes.transAxes,
        va="bottom",
        ha="right",
        multialignment="left",
        fontsize=8,
        family="monospace",
        bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85, "edgecolor": "0.8"},
    )
    tau = torque_axes.plot(*empty, color="black", linewidth=1.6, label="motor torque")[0]
    terms = {
        name: torque_axes.plot(
            *empty,
            color=TERM_COLORS.get(name),
            linewidth=1.0,
            alpha=0.85,
            label=TERM_LABELS.get(name, name),
        )[0]
        for name in term_names
    }
    limits = (
        torque_axes.axhline(0.0, color="0.5", linestyle=":", linewidth=1.0),
        torque_axes.axhline(0.0, color="0.5", linestyle=":", linewidth=1.0),
    )
    torque_axes.set_ylabel("torque [N·m]")
    torque_axes.set_xlabel("time [s]")
    torque_axes.grid(True, alpha=0.3)
    torque_axes.legend(
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        ncol=5,
        fontsize=7,
        frameon=False,
        borderaxespad=0.1,
    )
    artists = _Artists(angle_axes, torque_axes, q, q_ref, band, settle, box, tau, terms, limits)
    artists.blitted = BlittedFigure(figure, artists.changing())
    register_blitter(figure, artists.blitted)
    return artists


def draw_step_response(
    figure: Figure,
    trace: Trace,
    metrics: StepMetrics,
    *,
    step_time_s: float,
    joint: int = 0,
    torque_limit_nm: float | None = None,
    title: str = "",
    notes: Sequence[str] = (),
) -> None:
    """Draw q vs q_ref (metrics annotated) above the torque and its P/I/D/gravity contributions.

    A figure drawn by this function before is updated in place (fast); any other is cleared.

    Args:
        figure: Drawn into.
        trace: The run.
        metrics: Its step metrics (times relative to ``step_time_s``).
        step_time_s: When the reference stepped [s].
        joint: Which joint to show.
        torque_limit_nm: Drawn as dotted limits if given.
        title: Figure title.
        notes: Extra lines shown in the metrics box (e.g. challenge results).
    """
    names = tuple(trace.terms)
    state = figure_state(figure)
    artists: _Artists | None = state.get("step_response")
    if (
        artists is None
        or tuple(artists.terms) != names
        or artists.angle_axes.figure is not figure
        or artists.angle_axes not in figure.axes
    ):
        artists = state["step_response"] = _build(figure, names)
    t = trace.t_s
    q_deg = np.degrees(trace.q[:, joint])
    ref_deg = np.degrees(trace.q_ref[:, joint])
    artists.q.set_data(t, q_deg)
    artists.q_ref.set_data(t, ref_deg)
    _show_band(artists, metrics, step_time_s)
    artists.box.set_text("\n".join([*metric_lines(metrics), *notes]))
    artists.angle_axes.set_title(title, fontsize=9, loc="left")
    artists.tau.set_data(t, trace.tau[:, joint])
    for name, line in artists.terms.items():
        line.set_data(t, trace.terms[name][:, joint])
    for sign, line in zip((1, -1), artists.limits, strict=True):
        line.set_visible(torque_limit_nm is not None)
        if torque_limit_nm is not None:
            line.set_ydata([sign * torque_limit_nm] * 2)
    start = float(t[0]) if len(t) else 0.0
    end = max(float(t[-1]) if len(t) else 1.0, start + 1e-3)
    angle_range = _padded_range(np.concatenate([q_deg, ref_deg]))
    torque_range = _torque_range(trace, joint, torque_limit_nm)
    artists.angle_axes.set_xlim(start, end)
    artists.angle_axes.set_ylim(*angle_range)
    artists.torque_axes.set_ylim(*torque_range)
    artists.blitted.view = (start, end, *angle_range, *torque_range)


def _show_band(artists: _Artists, metrics: StepMetrics, step_time_s: float) -> None:
    """The ±2 % settling band around the final value and the settling instant."""
    final_deg = math.degrees(metrics.final_value)
    band_deg = abs(math.degrees(metrics.step_size)) * 0.02
    visible = math.isfinite(band_deg) and band_deg > 0
    artists.band.set_visible(visible)
    if visible:
        artists.band.set_y(final_deg - band_deg)
        artists.band.set_height(2 * band_deg)
    artists.settle.set_visible(metrics.settled)
    if metrics.settled:
        artists.settle.set_xdata([step_time_s + metrics.settling_time_s] * 2)


def _padded_range(values_deg: np.ndarray) -> tuple[float, float]:
    """Data range plus a margin, rounded out to 10° so that most slider changes keep the view
    (and the blitted background) unchanged."""
    finite = values_deg[np.isfinite(values_deg)]
    if finite.size == 0:
        return -10.0, 10.0
    low, high = float(finite.min()), float(finite.max())
    pad = max(0.05 * (high - low), 2.0)
    return 10.0 * math.floor((low - pad) / 10.0), 10.0 * math.ceil((high + pad) / 10.0)


def _torque_range(trace: Trace, joint: int, torque_limit_nm: float | None) -> tuple[float, float]:
    """Symmetric, wide enough for the motor torque and its limit; a derivative kick (a spike of
    Kd·Δr/h in the D term) is allowed to leave the view rather than squash every other curve."""
    span = float(np.max(np.abs(trace.tau[:, joint]), initial=1.0))
    if torque_limit_nm is not None:
        span = max(span, torque_limit_nm)
    span = 2.5 * math.ceil(1.25 * span / 2.5)  # rounded out to 2.5 N·m: a stable view
    return -span, span


def settling_text(metrics: StepMetrics, spec: str = ".3g") -> str:
    """The settling time as a report shows it: e.g. "0.42 s"; "not reached" if the run had not
    settled (its settling time, if any, is not final); "—" if nothing was measured."""
    if not math.isfinite(metrics.steady_state_error):
        return "—"
    return f"{metrics.settling_time_s:{spec}} s" if metrics.settled else NOT_REACHED


def value_text(value: float, spec: str, unit: str) -> str:
    """A measured value with its unit ("12.5 %"), or "—" if it was not measured (NaN)."""
    return f"{value:{spec}} {unit}" if math.isfinite(value) else "—"


def settled_note(metrics: StepMetrics) -> str:
    """Put after a value read from the run's end (the steady-state error): "  (not settled)"
    if the run had not settled, else nothing."""
    measured = math.isfinite(metrics.steady_state_error)
    return f"  ({NOT_SETTLED})" if measured and not metrics.settled else ""


def metric_lines(metrics: StepMetrics) -> list[str]:
    """The step metrics as short lines with units ("not settled" after the steady-state error
    of a run that had not)."""

    def fmt(value: float, unit: str, scale: float = 1.0, digits: int = 3) -> str:
        return value_text(value * scale, f".{digits}g", unit)

    error = fmt(metrics.steady_state_error, "deg", 180 / math.pi)
    return [
        f"rise time   {fmt(metrics.rise_time_s, 's')}",
        f"overshoot   {fmt(metrics.overshoot_pct, '%')}",
        f"settling    {settling_text(metrics)}",
        f"ss error    {error}{settled_note(metrics)}",
        f"peak torque {fmt(metrics.peak_abs_input, 'N·m')}",
    ]
