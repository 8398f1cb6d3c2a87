"""The report: q against the model's q_m, the tracking error, every adaptive gain against its
matching value (from the true plant), and V(t).

The axes and lines are built once per figure (kept in :func:`~lab.plots.render.figure_state`);
a new run only sets their data, limits and titles, and the figure is blitted
(:class:`~lab.plots.render.BlittedFigure`): the axes, ticks and legends are drawn once per view
(the limits, rounded out to nice numbers), the curves and titles over them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text

from lab.controllers.mrac import GAIN_NAMES
from lab.lesson import LessonRun
from lab.plots.contact import rounded_away_from_zero, rounded_out
from lab.plots.render import BlittedFigure, figure_state, register_blitter, scaled_layout
from lessons.mrac.metrics import Adaptation, Metrics, adaptation
from lessons.mrac.model import Params

GAIN_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")
#: At most this many samples per line: a 20 s run has 20 000, a report 800 px wide shows fewer.
MAX_POINTS = 2000
#: The smallest V drawn (the log axis needs V > 0).
V_FLOOR = 1e-12
STATE_KEY = "mrac_report"
#: Where a title too wide for its axes is broken onto a second line, by preference: after the
#: latest clause that fits (a larger text scale or a longer number makes a title wider), else
#: before "and", else at a space.
TITLE_BREAKS = (("; ", ", ", ": "), (" and ",), (" ",))


def thinned(adapted: Adaptation) -> Adaptation:
    """Every k-th sample (k so that at most MAX_POINTS remain; the last sample kept)."""
    stride = max(1, -(-len(adapted.t_s) // MAX_POINTS))
    index = np.unique(np.append(np.arange(0, len(adapted.t_s), stride), len(adapted.t_s) - 1))
    return Adaptation(
        adapted.t_s[index],
        adapted.error[index],
        adapted.gains[index],
        adapted.matching[index],
        adapted.lyapunov[index],
        adapted.q_model[index],
    )


@dataclass
class _Report:
    """The persistent artists of one report figure."""

    angle_axes: Axes
    error_axes: Axes
    gain_axes: Axes
    lyapunov_axes: Axes
    reference: Line2D
    model: Line2D
    angle: Line2D
    error: Line2D
    gains: list[Line2D]
    matching: list[Line2D]
    lyapunov: Line2D
    payload: Line2D
    titles: list[Text]
    headline: Text
    blitted: BlittedFigure

    def is_on(self, figure: Figure) -> bool:
        return self.angle_axes in figure.axes


def fit_title(title: Text, content: str, width_px: float) -> None:
    """Set ``title`` to ``content``, broken into lines (:data:`TITLE_BREAKS`) no wider than
    ``width_px`` [px] where it can be."""
    renderer = title.get_figure(root=True).canvas.get_renderer()  # type: ignore[union-attr]
    font = title.get_fontproperties()

    def width(text: str) -> float:
        return float(renderer.get_text_width_height_descent(text, font, ismath=False)[0])

    lines, rest = [], content
    while width(rest) > width_px and (split := _split(rest, width, width_px)) is not None:
        lines.append(split[0])
        rest = split[1]
    title.set_text("\n".join([*lines, rest]))


def _split(content: str, width: Callable[[str], float], width_px: float) -> tuple[str, str] | None:
    """(the longest head that fits, the rest), broken at the most preferred break; None if no
    head fits."""
    for separators in TITLE_BREAKS:
        ends = sorted(
            (at + len(sep.rstrip()), at + len(sep))
            for sep in separators
            for at in range(len(content))
            if content.startswith(sep, at)
        )
        for head_end, tail_start in reversed(ends):
            if width(content[:head_end]) <= width_px:
                return content[:head_end], content[tail_start:]
    return None


def _axes(figure: Figure) -> list[Axes]:
    figure.clear()
    # Placed by hand: a layout engine costs more than the drawing.
    figure.set_layout_engine("none")
    grid = figure.add_gridspec(
        2,
        2,
        **scaled_layout(
            figure, left=0.075, right=0.985, top=0.94, bottom=0.09, hspace=0.32, wspace=0.2
        ),
    )
    first = figure.add_subplot(grid[0, 0])
    axes = [first] + [figure.add_subplot(grid[k], sharex=first) for k in ((0, 1), (1, 0), (1, 1))]
    for each, label in zip(
        axes, ("angle [deg]", "e [mrad]", "gain (SI units)", "V(t)"), strict=True
    ):
        each.set_ylabel(label, fontsize=7)
        each.tick_params(which="both", labelsize=6)
    for each in axes[2:]:
        each.set_xlabel("time [s]", fontsize=7)
    axes[3].set_yscale("log")
    return axes


def _build(figure: Figure) -> _Report:
    angle_axes, error_axes, gain_axes, lyapunov_axes = _axes(figure)
    reference = angle_axes.plot([], [], color="0.6", linewidth=0.8, label="r")[0]
    model = angle_axes.plot([], [], "--", color="0.2", linewidth=1.0, label="model q_m")[0]
    angle = angle_axes.plot([], [], color="#ff7f0e", linewidth=1.2, label="q")[0]
    angle_axes.legend(loc="upper left", fontsize=6, frameon=False, ncol=3)
    error = error_axes.plot([], [], color="#9467bd", linewidth=1.0)[0]
    error_axes.axhline(0.0, color="0.5", linewidth=0.5)
    gains = [gain_axes.plot([], [], color=c, linewidth=1.1, label=n)[0] for c, n in
             zip(GAIN_COLORS, GAIN_NAMES, strict=True)]  # fmt: skip
    matching = [gain_axes.plot([], [], "--", color=c, linewidth=0.9)[0] for c in GAIN_COLORS]
    gain_axes.legend(loc="upper left", fontsize=6, frameon=False, ncol=4)
    lyapunov = lyapunov_axes.plot([], [], color="#111111", linewidth=1.1)[0]
    payload = lyapunov_axes.plot([], [], ":", color="#d62728", linewidth=0.8)[0]
    titles = [axes.set_title("", fontsize=7, loc="left") for axes in
              (angle_axes, error_axes, gain_axes, lyapunov_axes)]  # fmt: skip
    # A diverged run's banner, over the middle of the first panel (the figure's top holds the
    # panels' titles): boxed, so that it reads over the curves it covers.
    headline = angle_axes.text(
        0.5,
        0.5,
        "",
        transform=angle_axes.transAxes,
        ha="center",
        va="center",
        fontsize=8,
        color="#d62728",
        bbox={"facecolor": "white", "alpha": 0.92, "edgecolor": "#d62728", "boxstyle": "round"},
    )
    # What a run changes, in the order a full draw draws it (each axes' lines, then its texts).
    changing = [reference, model, angle, titles[0], headline, error, titles[1], *gains, *matching,
                titles[2], lyapunov, payload, titles[3]]  # fmt: skip
    blitted = BlittedFigure(figure, changing)
    register_blitter(figure, blitted)
    return _Report(angle_axes, error_axes, gain_axes, lyapunov_axes, reference, model, angle,
                   error, gains, matching, lyapunov, payload, titles, headline,
                   blitted)  # fmt: skip


def _span(values: np.ndarray, room_above: float = 0.0) -> tuple[float, float]:
    """The finite ``values``' range rounded out to nice numbers (most slider changes keep it,
    and with it the blitted background), then ``room_above`` of it added on top (for a
    legend); (0, 1) if none."""
    low, high = rounded_out(values)
    return low, high + room_above * (high - low)


def _decades(low: float, high: float) -> tuple[float, float]:
    """A log axis' view from ``low`` to ``high`` (> 0), out to whole powers of ten."""
    return 10.0 ** math.floor(math.log10(low)), 10.0 ** math.ceil(math.log10(high) + 1e-12)


def _show(report: _Report, run: LessonRun[Params, Metrics], adapted: Adaptation) -> None:
    params, metrics, trace = run.params, run.metrics, run.result.trace
    t = adapted.t_s
    index = np.searchsorted(trace.t_s, t)
    r_deg, q_deg = np.degrees(trace.q_ref[index, 0]), np.degrees(trace.q[index, 0])
    model_deg = np.degrees(adapted.q_model)
    report.reference.set_data(t, r_deg)
    report.model.set_data(t, model_deg)
    report.angle.set_data(t, q_deg)
    report.angle_axes.set_xlim(float(t[0]), max(float(t[-1]), float(t[0]) + 1e-3))
    report.angle_axes.set_ylim(*_span(np.concatenate([r_deg, q_deg, model_deg]), 0.15))
    error_mrad = 1e3 * adapted.error[:, 0]
    report.error.set_data(t, error_mrad)
    report.error_axes.set_ylim(*rounded_away_from_zero(error_mrad))
    for k in range(len(GAIN_NAMES)):
        report.gains[k].set_data(t, adapted.gains[:, k])
        report.matching[k].set_data(t, adapted.matching[:, k])
    both = np.concatenate([adapted.gains.ravel(), adapted.matching.ravel()])
    report.gain_axes.set_ylim(*_span(both, 0.25))  # room for the legend above the lines
    values = np.maximum(adapted.lyapunov, V_FLOOR)
    report.lyapunov.set_data(t, values)
    low, high = float(np.nanmin(values)), float(np.nanmax(values))
    report.lyapunov_axes.set_ylim(*_decades(low, high))
    picked_up = params.payload_kg > 0 and params.payload_at_s <= t[-1]
    at = [params.payload_at_s] * 2 if picked_up else []
    report.payload.set_data(at, [low / 1.2, high * 1.2] if picked_up else [])
    titles = (
        f"MRAC, γ = {params.gamma:.3g}, reference: {params.reference}",
        f"e = q − q_m: RMS (2nd half) {1e3 * metrics.rms_error_rad:.2f} mrad, "
        f"max {1e3 * metrics.max_error_rad:.1f} mrad",
        "adaptive gains k̂ (solid) and matching k* of the true plant (dashed)",
        f"V(t): largest rise {100 * metrics.lyapunov_rise:.2g} % of V(0); "
        f"ρ = {metrics.discrete_margin:.2g} (< 1)",
    )
    for title, content in zip(report.titles, titles, strict=True):
        axes = title.axes
        assert axes is not None
        fit_title(title, content, axes.bbox.width)
    report.blitted.view = tuple(
        (axes.get_xlim(), axes.get_ylim())
        for axes in (report.angle_axes, report.error_axes, report.gain_axes, report.lyapunov_axes)
    )


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """Four panels: q and q_m, the error, the gains against k*, V(t)."""
    report = figure_state(figure).get(STATE_KEY)
    if report is None or not report.is_on(figure):
        report = figure_state(figure)[STATE_KEY] = _build(figure)
    trace = run.result.trace
    divergence = run.result.divergence
    fit_title(
        report.headline,
        "" if divergence is None else f"diverged: {divergence.reason}",
        0.85 * report.angle_axes.bbox.width,
    )
    if len(trace) < 4 or "gains" not in trace.signals:
        report.titles[0].set_text("not measured (too short)")
        return
    _show(report, run, thinned(adaptation(run.params, trace)))
