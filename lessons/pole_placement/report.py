"""The pole-placement lesson's report: the step, the torque and the observer's estimate
beside the linear prediction, and the pole map.

Rendering is on the slider-to-plot path, so the artists are built once per figure and then only
updated (line data, limits, texts), and the figure is blitted (:class:`PanelBlitter`): axes,
ticks, legends and the pole map's grid are the background, rasterised once per view; the
curves, the pole markers and the notes are drawn over it. The layout is fixed and every view
is rounded out, so most slider changes keep the background.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass

import matplotlib as mpl
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backend_bases import RendererBase
from matplotlib.figure import Figure, SubFigure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import Bbox

from lab.controllers.state_feedback import EstimateHistory
from lab.lesson import LessonRun
from lab.plots.panel_blitter import PanelBlitter
from lab.plots.pole_map import PoleMap, rounded_out, rounded_view
from lab.plots.render import (
    figure_state,
    register_blitter,
    scaled_layout,
    text_scale,
)
from lab.plots.step_response import settled_note, settling_text
from lab.sim.trace import Trace
from lessons.pole_placement.model import (
    FloatArray,
    Metrics,
    Params,
    Prediction,
    asset_model,
    design,
    linear_prediction,
    recorded_estimate,
)

SIM_COLOR, PREDICTION_COLOR, ESTIMATE_COLOR = "#ff7f0e", "#1f77b4", "#2ca02c"
#: The angle [rad] and velocity [rad/s] views are at least this tall (a run that barely moves).
MIN_SPAN = 0.01
#: The gap between a legend's columns at text scale 1 [em] (matplotlib's default).
_COLUMN_SPACING_EM = 2.0


@dataclass
class _Report:
    """The persistent artists of one report figure."""

    left: SubFigure
    angle_axes: Axes
    torque_axes: Axes
    velocity_axes: Axes
    pole_map: PoleMap
    angle: dict[str, Line2D]
    torque: dict[str, Line2D]
    limits: tuple[Line2D, Line2D]
    velocity: dict[str, Line2D]
    notes: Text
    blitted: PanelBlitter

    def changing(self) -> list[Artist]:
        return [
            *self.angle.values(),
            self.notes,
            *self.limits,
            *self.torque.values(),
            *self.velocity.values(),
            *self.pole_map.changing,
        ]


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """Step response with its linear prediction, torque, pole map, and the velocity estimate.

    A figure drawn by this function before is updated in place (fast); any other is cleared.
    """
    params, metrics, trace = run.params, run.metrics, run.result.trace
    report = figure_state(figure).get("pole_placement_report")
    if report is None or report.left not in figure.subfigs or report.angle_axes not in figure.axes:
        report = figure_state(figure)["pole_placement_report"] = _build(figure)
    prediction = linear_prediction(design(asset_model(), params), params, trace.t_s)
    history = recorded_estimate(trace)
    time_view = _time_view(trace.t_s)
    report.angle_axes.set_xlim(*time_view)
    report.velocity_axes.set_xlim(*time_view)
    angle_view = _show_angle(report, trace, prediction, history)
    torque_view = _show_torque(report, trace, prediction, params.torque_limit_nm)
    velocity_view = _show_velocity(report, trace, history)
    report.notes.set_text("\n".join(_notes(run)))
    report.pole_map.update(
        {
            "open loop": [complex(*p) for p in metrics.open_loop_poles],
            "closed loop": [complex(*p) for p in metrics.closed_loop_poles],
            "observer": [complex(*p) for p in metrics.observer_poles],
        }
    )
    title = f"poles at q0 = {params.q0_rad:g} rad"
    report.pole_map.axes.set_title(title)
    # Each panel's own view: a ωn step moves the torque, velocity and pole map, rarely the angle.
    views: dict[Axes, Hashable] = {
        report.angle_axes: (time_view, angle_view),
        report.torque_axes: (time_view, torque_view),
        report.velocity_axes: (time_view, velocity_view),
        report.pole_map.axes: (report.pole_map.view, title),
    }
    report.blitted.views = views


def _build(figure: Figure) -> _Report:
    figure.clear()
    figure.set_layout_engine(None)  # a fixed layout: constrained layout re-measures every text
    scale = text_scale(figure)
    ratios = _column_ratios(scale)
    left, right = figure.subfigures(1, 2, squeeze=False, width_ratios=ratios)[0]
    # Each column's margins, in its own fractions, hold text that grows by the scale while the
    # column grows (or shrinks) by its share of the width.
    left_scale, right_scale = (
        scale * r / w for r, w in zip(_SCALE_1_COLUMNS, _shares(ratios), strict=True)
    )
    vertical = scaled_layout(figure, top=0.93, bottom=0.095, hspace=0.19)
    horizontal = {"left": 0.17 * left_scale, "right": 1.0 - 0.02 * left_scale}
    grid = left.add_gridspec(2, 1, **horizontal, **vertical)
    angle_axes = left.add_subplot(grid[0])
    torque_axes = left.add_subplot(grid[1], sharex=angle_axes)
    angle_axes.tick_params(labelbottom=False)
    poles_rect, velocity_rect = _right_column(right_scale, scale)
    poles_axes = right.add_axes(poles_rect)
    velocity_axes = right.add_axes(velocity_rect)
    angle, notes = _build_angle(angle_axes, scale)
    torque, limits = _build_torque(torque_axes, scale)
    velocity = _build_velocity(velocity_axes, scale)
    pole_map = PoleMap(poles_axes)
    poles_axes.set_xlabel("Re s [rad/s]")
    poles_axes.set_ylabel("Im s [rad/s]")
    # Outside the data area: the grid labels and poles stay readable.
    pole_map.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    blitted = PanelBlitter(figure, lambda renderer: _cells(report, renderer), [])
    report = _Report(
        left,
        angle_axes,
        torque_axes,
        velocity_axes,
        pole_map,
        angle,
        torque,
        limits,
        velocity,
        notes,
        blitted,
    )
    blitted.changing = report.changing()
    blitted.set_animated(True)
    register_blitter(figure, blitted)
    return report


def _cells(report: _Report, renderer: RendererBase) -> dict[Axes, Bbox]:
    """Each panel's cell (see :class:`PanelBlitter`) [display px]: the two columns split just
    right of the left one's frames and legends; the left one between the angle's ticks and the torque's legend, the
    right one between the pole map's axis label (at its lowest: the equal aspect moves the box
    within its position) and the velocity's legend. The legends do not change: their extents
    are measured once a full draw."""
    figure = report.left.get_figure(root=True)
    assert isinstance(figure, Figure)
    width, height = figure.bbox.width, figure.bbox.height
    # Right of the step's and torque's frames and legends (the pole map's y label may reach
    # into the sub-figures' gap: PanelBlitter checks it stays in its cell).
    left_column = [report.angle_axes.bbox.x1, report.torque_axes.bbox.x1]
    left_column += [
        _legend_box(axes, renderer).x1 for axes in (report.angle_axes, report.torque_axes)
    ]
    column = max(left_column) + 2.0
    # The angle's x ticks point out below it (their labels are off).
    ticks_px = float(mpl.rcParams["xtick.major.size"]) * figure.dpi / 72.0
    angle_bottom = report.angle_axes.bbox.y0 - ticks_px
    torque_top = _legend_box(report.torque_axes, renderer).y1
    poles = report.pole_map.axes
    label_bottom = poles.xaxis.get_tightbbox(renderer)
    below_box = poles.bbox.y0 - (label_bottom.y0 if label_bottom is not None else poles.bbox.y0)
    poles_bottom = poles.get_position(original=True).transformed(figure.transFigure).y0
    poles_bottom -= below_box
    velocity_top = _legend_box(report.velocity_axes, renderer).y1
    left_split = 0.5 * (angle_bottom + torque_top)
    right_split = 0.5 * (poles_bottom + velocity_top)
    return {
        report.angle_axes: Bbox.from_extents(0.0, left_split, column, height),
        report.torque_axes: Bbox.from_extents(0.0, 0.0, column, left_split),
        poles: Bbox.from_extents(column, right_split, width, height),
        report.velocity_axes: Bbox.from_extents(column, 0.0, width, right_split),
    }


def _legend_box(axes: Axes, renderer: RendererBase) -> Bbox:
    legend = axes.get_legend()
    return legend.get_window_extent(renderer) if legend else axes.bbox


Rect = tuple[float, float, float, float]


#: The two columns' width ratios (step and torque | pole map and velocity) at text scale 1.
_SCALE_1_RATIOS = (1.35, 1.0)
#: The right column's ratio grows by this per unit of text scale above 1: beside the pole map,
#: whose equal aspect ties its width to its height, sits a column of text (its legend).
_RIGHT_WIDENING = 0.6


def _column_ratios(scale: float) -> tuple[float, float]:
    return _SCALE_1_RATIOS[0], _SCALE_1_RATIOS[1] + _RIGHT_WIDENING * max(0.0, scale - 1.0)


def _shares(ratios: tuple[float, float]) -> tuple[float, float]:
    """Each column's share of the figure's width."""
    return ratios[0] / sum(ratios), ratios[1] / sum(ratios)


_SCALE_1_COLUMNS = _shares(_SCALE_1_RATIOS)


def _right_column(width_scale: float, height_scale: float) -> tuple[Rect, Rect]:
    """The pole map's and the velocity's rectangles (left, bottom, width, height) in the right
    sub-figure's fractions, its text spaces ``width_scale`` times as wide and ``height_scale``
    times as tall (in its fractions) as at text scale 1.

    At scale 1 the pole map has 0.15 of the width for its tick labels on the left, 0.38 for its
    legend on the right and 0.06 of the height for its title; 0.165 between the two axes holds
    its x tick labels, axis label and the velocity's legend; the velocity has 0.2 on the left
    and 0.095 at the bottom. The two axes share what is left of the height as at scale 1.
    """
    top, gap, bottom = (0.06 * height_scale, 0.165 * height_scale, 0.095 * height_scale)
    heights = (0.385, 0.295)
    shrink = (1.0 - top - gap - bottom) / sum(heights)
    poles_height, velocity_height = (h * shrink for h in heights)
    poles_left, legend_width = 0.15 * width_scale, 0.38 * width_scale
    velocity_left, velocity_right = 0.2 * width_scale, 0.03 * width_scale
    poles = (poles_left, 1.0 - top - poles_height, 1.0 - poles_left - legend_width, poles_height)
    velocity = (velocity_left, bottom, 1.0 - velocity_left - velocity_right, velocity_height)
    return poles, velocity


def _above_legend(axes: Axes, ncol: int, scale: float) -> None:
    """A legend above the axes: outside the data area, it stays in the background. Its column
    gaps stay as wide as at text scale 1 (``scale``), so the four columns above the step still
    end clear of the pole map's title."""
    axes.legend(
        fontsize=7,
        ncol=ncol,
        loc="lower left",
        bbox_to_anchor=(0.0, 1.0),
        frameon=False,
        columnspacing=_COLUMN_SPACING_EM / scale,
    )


def _build_angle(axes: Axes, scale: float) -> tuple[dict[str, Line2D], Text]:
    empty: tuple[list[float], list[float]] = ([], [])
    lines = {
        "reference": axes.plot(*empty, color="0.45", ls="--", lw=1.0, label="reference")[0],
        "sim": axes.plot(*empty, color=SIM_COLOR, lw=1.8, label="sim q")[0],
        "linear": axes.plot(*empty, color=PREDICTION_COLOR, ls="--", lw=1.2, label="linear")[0],
        "estimate": axes.plot(*empty, color=ESTIMATE_COLOR, ls=":", lw=1.2, label="q̂")[0],
    }
    axes.set_ylabel("angle [rad]")
    axes.grid(True, alpha=0.3)
    _above_legend(axes, ncol=4, scale=scale)
    notes = axes.text(
        0.99,
        0.04,
        "",
        transform=axes.transAxes,
        ha="right",
        va="bottom",
        fontsize=6,
        family="monospace",
        bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85, "edgecolor": "0.8"},
    )
    return lines, notes


def _build_torque(axes: Axes, scale: float) -> tuple[dict[str, Line2D], tuple[Line2D, Line2D]]:
    empty: tuple[list[float], list[float]] = ([], [])
    lines = {
        "sim": axes.plot(*empty, color="black", lw=1.0, label="sim τ")[0],
        "linear": axes.plot(*empty, color=PREDICTION_COLOR, ls="--", lw=1.2, label="linear")[0],
    }
    limits = (
        axes.axhline(0.0, color="0.5", ls=":", lw=1.0),
        axes.axhline(0.0, color="0.5", ls=":", lw=1.0),
    )
    axes.set_ylabel("torque [N·m]")
    axes.set_xlabel("time [s]")
    axes.grid(True, alpha=0.3)
    _above_legend(axes, ncol=2, scale=scale)
    return lines, limits


def _build_velocity(axes: Axes, scale: float) -> dict[str, Line2D]:
    empty: tuple[list[float], list[float]] = ([], [])
    lines = {
        "sim": axes.plot(*empty, color=SIM_COLOR, lw=1.4, label="true q̇")[0],
        "estimate": axes.plot(*empty, color=ESTIMATE_COLOR, lw=0.9, label="estimate q̂̇")[0],
    }
    axes.set_xlabel("time [s]")
    axes.set_ylabel("velocity [rad/s]")
    axes.grid(True, alpha=0.3)
    _above_legend(axes, ncol=2, scale=scale)
    return lines


def _show_angle(
    report: _Report, trace: Trace, prediction: Prediction, history: EstimateHistory
) -> tuple[float, float]:
    lines = report.angle
    lines["reference"].set_data(trace.t_s, trace.q_ref[:, 0])
    lines["sim"].set_data(trace.t_s, trace.q[:, 0])
    lines["linear"].set_data(prediction.t_s, prediction.q)
    lines["estimate"].set_data(history.t_s, history.x_hat[:, 0])
    shown = np.concatenate([trace.q[:, 0], trace.q_ref[:, 0], prediction.q, history.x_hat[:, 0]])
    view = rounded_view(shown, pad_fraction=0.04, min_span=MIN_SPAN)
    report.angle_axes.set_ylim(*view)
    return view


def _show_torque(
    report: _Report, trace: Trace, prediction: Prediction, torque_limit_nm: float
) -> tuple[float, float]:
    report.torque["sim"].set_data(trace.t_s, trace.tau[:, 0])
    report.torque["linear"].set_data(prediction.t_s, prediction.tau)
    low, high = _torque_view(trace.tau[:, 0], prediction.tau, torque_limit_nm)
    low, high = rounded_out(low, high)
    for limit, line in zip((torque_limit_nm, -torque_limit_nm), report.limits, strict=True):
        line.set_ydata([limit, limit])
        line.set_visible(low <= limit <= high)
    report.torque_axes.set_ylim(low, high)
    return low, high


def _show_velocity(report: _Report, trace: Trace, history: EstimateHistory) -> tuple[float, float]:
    report.velocity["sim"].set_data(trace.t_s, trace.qd[:, 0])
    report.velocity["estimate"].set_data(history.t_s, history.x_hat[:, 1])
    velocities = np.concatenate([trace.qd[:, 0], history.x_hat[:, 1]])
    view = rounded_view(velocities, pad_fraction=0.04, min_span=MIN_SPAN)
    report.velocity_axes.set_ylim(*view)
    return view


def _time_view(t_s: FloatArray) -> tuple[float, float]:
    """The run's time span with matplotlib's usual 5 % margins."""
    if t_s.size == 0:
        return -0.05, 1.05
    start, end = float(t_s[0]), max(float(t_s[-1]), float(t_s[0]) + 1e-3)
    margin = 0.05 * (end - start)
    return start - margin, end + margin


def _torque_view(
    simulated: FloatArray, predicted: FloatArray, torque_limit_nm: float
) -> tuple[float, float]:
    """The simulated torque, the prediction up to twice the limit, and the limit if it is near."""
    shown = np.concatenate(
        [simulated, np.clip(predicted, -2 * torque_limit_nm, 2 * torque_limit_nm)]
    )
    if shown.size == 0:
        return -1.0, 1.0
    low, high = float(np.min(shown)), float(np.max(shown))
    pad = 0.1 * (high - low) + 0.25
    near = (low - 4 * pad, high + 4 * pad)
    for limit in (torque_limit_nm, -torque_limit_nm):
        if near[0] <= limit <= near[1]:
            low, high = min(low, limit), max(high, limit)
    return low - pad, high + pad


def _notes(run: LessonRun[Params, Metrics]) -> list[str]:
    m, step = run.metrics, run.metrics.step

    def number(value: float, digits: int = 3) -> str:
        return "—" if not math.isfinite(value) else f"{value:.{digits}g}"

    lines = [
        f"K = [{m.K[0]:.3g}, {m.K[1]:.3g}]  N̄ = {m.reference_gain:.3g}",
        f"settling  {settling_text(step)}  (predicted {number(m.predicted_settling_time_s)})",
        f"overshoot {number(step.overshoot_pct)} %  (predicted {number(m.predicted_overshoot_pct)})",
        f"peak τ    {number(step.peak_abs_input)} N·m  (linear {number(m.predicted_peak_torque_nm)})",
        f"ss error  {number(step.steady_state_error)} rad{settled_note(step)}",
        f"challenges {sum(c.passed for c in run.challenges)}/{len(run.challenges)} passed",
    ]
    if run.diverged and run.result.divergence is not None:
        lines.append(f"DIVERGED at {run.result.divergence.time_s:.2f} s")
    return lines
