"""The report: angle and torque with the limits, LQR-clipped against MPC on the same step, the
predictions against what happened, the solve times against the period, and the horizon sweep."""

from __future__ import annotations

import math

import numpy as np
from matplotlib import rcParams
from matplotlib.axes import Axes
from matplotlib.backend_bases import RendererBase
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.gridspec import GridSpec
from matplotlib.text import Text

from lab.lesson import LessonRun
from lab.plots.render import scaled_layout
from lessons.mpc.metrics import Metrics, solve_times_s
from lessons.mpc.model import DISTURBANCE_TIME_S, STEP_TIME_S, Params

COLORS = {"mpc": "#1f77b4", "lqr_clipped": "#ff7f0e"}
LIMIT_COLOR = "#d62728"
PREDICTION_COLOR = "#2ca02c"
#: The four panels' grid at text scale 1 [figure fractions; the gaps: of the mean axes' size].
LAYOUT = {"left": 0.07, "right": 0.93, "top": 0.9, "bottom": 0.09, "hspace": 0.32, "wspace": 0.28}
WIDTH_RATIOS = (1.35, 1.0)
#: The panels' titles [pt]: a left panel's, a right panel's; the figure's title.
TITLE_PT = (8.0, 7.0)
SUPTITLE_PT = 8.0
#: The tick labels [pt] (:func:`_small`).
TICK_PT = 7.0
#: Between a value and its unit (or a name and its value) in a title: where it never wraps.
NBSP = "\u00a0"


def _small(axes: Axes) -> None:
    axes.tick_params(labelsize=TICK_PT)
    axes.grid(True, alpha=0.3)


def _draw_angles(axes: Axes, run: LessonRun[Params, Metrics], title_px: float) -> Text:
    params, metrics = run.params, run.metrics
    for name, trace in metrics.comparison_traces.items():
        width = 1.6 if name == params.controller else 1.0
        axes.plot(trace.t_s, trace.q[:, 0], color=COLORS[name], linewidth=width, label=name)
    trace = run.result.trace
    axes.plot(trace.t_s, trace.q_ref[:, 0], color="#777777", linestyle="--", linewidth=0.8)
    for sign in (1, -1):
        axes.axhline(sign * params.angle_max_rad, color=LIMIT_COLOR, linestyle=":", linewidth=1.0)
    for k, prediction in enumerate(metrics.predictions):
        axes.plot(
            prediction.t_s,
            prediction.predicted_rad,
            color=PREDICTION_COLOR,
            linestyle="--",
            linewidth=1.0,
            marker=".",
            markersize=2,
            label="MPC predicted" if k == 0 else None,
        )
    q_all = [trace.q[:, 0] for trace in metrics.comparison_traces.values()] or [trace.q[:, 0]]
    values = np.concatenate([*q_all, [params.angle_max_rad, params.target_rad, 0.0]])
    finite = values[np.isfinite(values)]
    low, high = float(finite.min()), float(finite.max())
    pad = 0.08 * max(high - low, 0.1)
    axes.set_ylim(low - pad, high + pad)
    axes.set_ylabel("q₁ [rad]", fontsize=8)
    axes.legend(loc="lower right", fontsize=6, frameon=False)
    comparison = metrics.comparison
    violations = ", ".join(
        f"{name}{NBSP}{1e3 * outcome.max_angle_violation_rad:.0f}"
        for name, outcome in comparison.items()
        if math.isfinite(outcome.max_angle_violation_rad)
    )
    title = (
        f"angle (dotted: ±{params.angle_max_rad:g}{NBSP}rad limit); past it [mrad]: {violations}"
    )
    _small(axes)
    return _title(axes, title, TITLE_PT[0], title_px)


def _draw_torques(axes: Axes, run: LessonRun[Params, Metrics], title_px: float) -> Text:
    params, metrics = run.params, run.metrics
    for name, trace in metrics.comparison_traces.items():
        width = 1.4 if name == params.controller else 0.9
        axes.plot(trace.t_s, trace.tau[:, 0], color=COLORS[name], linewidth=width, label=name)
    for sign in (1, -1):
        axes.axhline(sign * params.torque_limit_nm, color=LIMIT_COLOR, linestyle=":", linewidth=1.0)
    axes.axvline(DISTURBANCE_TIME_S, color="#777777", linewidth=0.8, alpha=0.6)
    axes.set_ylabel("τ₁ [N·m]", fontsize=8)
    axes.set_xlabel("time [s]", fontsize=8)
    title = (
        f"torque (dotted: ±{params.torque_limit_nm:g}{NBSP}N·m); grey: "
        f"{params.disturbance_nm:g}{NBSP}N·m disturbance from {DISTURBANCE_TIME_S:g}{NBSP}s"
    )
    _small(axes)
    return _title(axes, title, TITLE_PT[0], title_px)


def _draw_solve_times(axes: Axes, run: LessonRun[Params, Metrics], title_px: float) -> Text:
    metrics = run.metrics
    trace = metrics.comparison_traces.get("mpc")
    period_ms = metrics.control_period_ms
    axes.axhline(period_ms, color=LIMIT_COLOR, linestyle=":", linewidth=1.0)
    outcome = metrics.comparison["mpc"]
    if trace is not None:
        times = 1e3 * solve_times_s(trace)
        t = trace.t_s[np.isfinite(trace.signals["solve_time"][:, 0])]
        axes.plot(t, times, color=COLORS["mpc"], linestyle="none", marker=".", markersize=2)
        axes.set_yscale("log")
        low, high = max(1e-3, 0.5 * float(times.min())) if times.size else 1e-2, 3 * period_ms
        # Two powers of ten in view: with one, the log axis labels its minor ticks too, at the
        # default size and over each other.
        axes.set_ylim(min(low, 10.0 ** (math.floor(math.log10(high)) - 1)), high)
    # Not "against the …": at text scale 1 that line reached the image's edge.
    title = (
        f"MPC solve time per step [ms] vs. the {period_ms:g}{NBSP}ms period (dotted)\n"
        f"median {outcome.solve_time_median_ms:.2f}, p99 {outcome.solve_time_p99_ms:.2f}, "
        f"max {outcome.solve_time_max_ms:.1f}; fallbacks {outcome.fallbacks}"
    )
    _small(axes)
    return _title(axes, title, TITLE_PT[1], title_px)


def _draw_sweep(axes: Axes, run: LessonRun[Params, Metrics], title_px: float) -> Text | None:
    sweep = run.metrics.horizon_sweep
    axes.set_xlabel("horizon N [steps]", fontsize=8)
    if not sweep:
        axes.text(
            0.5,
            0.5,
            "turn on 'horizon sweep' (Report)\nto run MPC for N = 2 … 40",
            ha="center",
            va="center",
            fontsize=8,
            transform=axes.transAxes,
        )
        axes.set_xticks([])
        axes.set_yticks([])
        return None
    horizons = [point.horizon_steps for point in sweep]
    cost = [point.closed_loop_cost for point in sweep]
    violation = [1e3 * point.max_angle_violation_rad for point in sweep]
    axes.plot(horizons, cost, color=COLORS["mpc"], marker="o", markersize=3, label="cost")
    axes.set_xscale("log")
    axes.set_xticks(horizons, [str(n) for n in horizons])
    axes.minorticks_off()
    axes.set_ylabel("closed-loop cost", fontsize=8, color=COLORS["mpc"])
    twin = axes.twinx()
    twin.plot(horizons, violation, color=LIMIT_COLOR, marker="s", markersize=3)
    twin.set_ylabel("past the limit [mrad]", fontsize=8, color=LIMIT_COLOR)
    twin.tick_params(labelsize=7)
    axes.axvline(run.params.horizon_steps, color="#777777", linewidth=0.8)
    title = "horizon sweep: cost (blue), past the limit (red); grey: this N"
    _small(axes)
    return _title(axes, title, TITLE_PT[1], title_px)


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """The four panels (the figure is cleared: the server reuses one figure per lesson)."""
    figure.clear()
    figure.set_layout_engine("none")
    grid = figure.add_gridspec(2, 2, width_ratios=WIDTH_RATIOS, **scaled_layout(figure, **LAYOUT))
    angle_axes = figure.add_subplot(grid[0, 0])
    torque_axes = figure.add_subplot(grid[1, 0], sharex=angle_axes)
    solve_axes = figure.add_subplot(grid[0, 1])
    sweep_axes = figure.add_subplot(grid[1, 1])
    rooms = _title_rooms_px(figure, grid)
    titles: list[tuple[int, int, Text | None]] = []  # (row, column, title)
    if run.metrics.comparison_traces:
        titles.append((0, 0, _draw_angles(angle_axes, run, rooms[0])))
        titles.append((1, 0, _draw_torques(torque_axes, run, rooms[0])))
        titles.append((0, 1, _draw_solve_times(solve_axes, run, rooms[1])))
    titles.append((1, 1, _draw_sweep(sweep_axes, run, rooms[1])))
    params, metrics = run.params, run.metrics
    passed = sum(c.passed for c in run.challenges)
    diverged = "  DIVERGED" if run.diverged else ""
    suptitle = (
        f"{params.controller} on the {params.plant}: N = {params.horizon_steps:g} × "
        f"{metrics.control_period_ms:g} ms, step at {STEP_TIME_S:g} s to {params.target_rad:g} "
        f"rad · challenges {passed}/{len(run.challenges)}{diverged}"
    )
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    heading = figure.suptitle(
        _wrap(suptitle, SUPTITLE_PT, 0.98 * figure.bbox.width, renderer),
        fontsize=SUPTITLE_PT,
        x=0.01,
        ha="left",
    )
    _make_room_for_titles(figure, grid, heading, titles)


def _title(axes: Axes, text: str, fontsize: float, room_px: float) -> Text:
    return axes.set_title(
        _wrap(text, fontsize, room_px, axes.figure.canvas.get_renderer()),  # type: ignore[attr-defined]
        fontsize=fontsize,
        loc="left",
    )


def _title_rooms_px(figure: Figure, grid: GridSpec) -> tuple[float, float]:
    """How wide a left and a right panel's title may be [px]: a left one runs on over the gap
    up to a font size before the right panels' titles, a right one up to the image's edge (the
    right margin is empty at the titles' height)."""
    _, _, lefts, _ = grid.get_grid_positions(figure)
    width = figure.bbox.width
    gap_px = TITLE_PT[0] * figure.dpi / 72
    return (lefts[1] - lefts[0]) * width - gap_px, (1.0 - lefts[1]) * width - 2.0


_WIDTHS: dict[tuple[str, float, float], float] = {}
#: At most this many measured lines are kept (the titles of a few hundred runs).
_MAX_WIDTHS = 4096


def _width_px(line: str, fontsize: float, dpi: float, renderer: RendererBase) -> float:
    """How wide ``line`` is [px] at ``fontsize`` [pt] and ``dpi`` (the wrap tries many breaks
    of the same words: each is measured once)."""
    key = (line, fontsize, dpi)
    found = _WIDTHS.get(key)
    if found is None:
        if len(_WIDTHS) >= _MAX_WIDTHS:
            _WIDTHS.clear()
        font = FontProperties(size=fontsize)
        found = _WIDTHS[key] = float(
            renderer.get_text_width_height_descent(line, font, ismath=False)[0]
        )
    return found


def _wrap(text: str, fontsize: float, width_px: float, renderer: RendererBase) -> str:
    """``text`` with each line broken at spaces into as few lines as fit ``width_px`` (a
    single word wider than that stays whole): after its "; " if each part then fits, else
    into lines of about even widths. A no-break space keeps a value with its unit."""
    dpi = float(renderer.dpi)  # type: ignore[attr-defined]  # (Agg's renderer has it)

    def width(line: str) -> float:
        return _width_px(line, fontsize, dpi, renderer)

    def fits(line: str) -> bool:
        return width(line) <= width_px

    def broken(words: list[str], room_px: float) -> list[str]:
        lines = [words[0]]
        for word in words[1:]:
            longer = f"{lines[-1]} {word}"
            if width(longer) <= room_px:
                lines[-1] = longer
            else:
                lines.append(word)
        return lines

    result: list[str] = []
    for paragraph in text.split("\n"):
        words = paragraph.split(" ")
        lines = broken(words, width_px)
        clauses = broken([f"{c};" for c in paragraph.split("; ")], width_px)
        clauses[-1] = clauses[-1][:-1]
        if len(lines) > 1 and len(clauses) == len(lines) and all(map(fits, clauses)):
            lines = clauses  # broken after its "; ": each line a whole part
        elif len(lines) > 1:  # as narrow as it gets on that many lines: even lines
            low, high = 0.0, width_px
            for _ in range(8):
                middle = (low + high) / 2
                low, high = (
                    (low, middle) if len(broken(words, middle)) <= len(lines) else (middle, high)
                )
            lines = broken(words, high)
        result.extend(lines)
    return "\n".join(result)


def _make_room_for_titles(
    figure: Figure, grid: GridSpec, heading: Text, titles: list[tuple[int, int, Text | None]]
) -> None:
    """Lower the panels' top and widen the gap between the rows (never below what the scaled
    layout gives) until every title fits: above a top panel its title, and the figure's title
    if that reaches over it; between the rows the top panels' tick labels and the bottom
    panels' titles. A title that wraps onto more lines (a larger text scale, longer values)
    gets its lines' room."""
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    height, points = figure.bbox.height, figure.dpi / 72  # [px], [px/pt]
    _, _, lefts, _ = grid.get_grid_positions(figure)
    pad_px = rcParams["axes.titlepad"] * points
    box = heading.get_window_extent(renderer)
    heading_px = (1.0 - heading.get_position()[1]) * height + box.height + 2.0
    above, between = 0.0, 0.0
    for row, column, title in titles:
        if title is None:
            continue
        needed = pad_px + title.get_window_extent(renderer).height
        if row == 0:
            reaches = box.x1 > lefts[column] * figure.bbox.width
            above = max(above, needed + (heading_px if reaches else 0.0))
        else:
            between = max(between, needed)
    probe = Text(text="0123456789", figure=figure, fontsize=TICK_PT)
    tick_pt = rcParams["xtick.major.size"] + rcParams["xtick.major.pad"]
    ticks_px = probe.get_window_extent(renderer).height + tick_pt * points
    between += ticks_px + 2.0
    top, bottom, hspace = grid.top, grid.bottom, grid.hspace
    assert top is not None and bottom is not None and hspace is not None
    gap_px = hspace * (top - bottom) * height / (2 + hspace)  # as the scaled layout has it
    top = min(top, 1.0 - above / height)
    gap_px = max(gap_px, between)
    axes_px = ((top - bottom) * height - gap_px) / 2
    grid.update(top=top, hspace=gap_px / axes_px)
    for axes in figure.axes:  # GridSpec.update moves only pyplot's figures' axes
        spec = axes.get_subplotspec()
        if spec is not None:
            axes.set_position(spec.get_position(figure))
