"""The report: angle and torque with the limits, LQR-clipped against MPC on the same step, the
predictions against what happened, the solve times against the period, and the horizon sweep.

The axes, lines and legends are built once per figure and shape of report (the traces compared,
the predictions, the sweep; kept in :func:`~lab.plots.render.figure_state`): a new run of the
same shape only sets their data, limits and texts, and a :class:`~lab.plots.render.BlittedFigure`
draws the curves and titles over a background rasterised once per view."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib import rcParams
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import RendererAgg
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties
from matplotlib.gridspec import GridSpec
from matplotlib.lines import Line2D
from matplotlib.text import Text

from lab.lesson import LessonRun
from lab.plots.contact import padded, rounded_away_from_zero, rounded_out
from lab.plots.render import BlittedFigure, figure_state, register_blitter, scaled_layout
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


STATE_KEY = "mpc_report"


def _small(axes: Axes) -> None:
    axes.tick_params(labelsize=TICK_PT)
    axes.grid(True, alpha=0.3)


#: What decides which artists a report has: the traces compared (in order), the controller run
#: (its lines are the thicker), how many predictions, whether MPC's solve times are drawn, the
#: sweep's horizons (empty: no sweep).
Shape = tuple[tuple[str, ...], str, int, bool, tuple[int, ...]]


@dataclass
class _Report:
    """The persistent artists of one report figure, for one :data:`Shape` of report."""

    shape: Shape
    grid: GridSpec
    rooms: tuple[float, float]
    angle_axes: Axes
    torque_axes: Axes
    solve_axes: Axes
    sweep_axes: Axes
    twin: Axes | None
    angles: list[Line2D]
    reference: Line2D | None
    angle_limits: list[Line2D]
    predictions: list[Line2D]
    torques: list[Line2D]
    torque_limits: list[Line2D]
    period: Line2D | None
    solve_times: Line2D | None
    cost: Line2D | None
    violation: Line2D | None
    this_horizon: Line2D | None
    heading: Text
    blitted: BlittedFigure

    def is_on(self, figure: Figure) -> bool:
        return self.angle_axes.figure is figure and self.angle_axes in figure.axes


def _shape(run: LessonRun[Params, Metrics]) -> Shape:
    metrics = run.metrics
    traces = tuple(metrics.comparison_traces)
    return (
        traces,
        run.params.controller,
        len(metrics.predictions) if traces else 0,
        "mpc" in metrics.comparison_traces,
        tuple(point.horizon_steps for point in metrics.horizon_sweep),
    )


def _build(figure: Figure, shape: Shape) -> _Report:
    """The axes, one line per curve, the static labels and legends, without data."""
    traces, controller, n_predictions, solve_drawn, horizons = shape
    figure.clear()
    figure.set_layout_engine("none")
    grid = figure.add_gridspec(2, 2, width_ratios=WIDTH_RATIOS, **scaled_layout(figure, **LAYOUT))
    angle_axes = figure.add_subplot(grid[0, 0])
    torque_axes = figure.add_subplot(grid[1, 0], sharex=angle_axes)
    solve_axes = figure.add_subplot(grid[0, 1])
    sweep_axes = figure.add_subplot(grid[1, 1])
    angles: list[Line2D] = []
    angle_limits: list[Line2D] = []
    predictions: list[Line2D] = []
    torques: list[Line2D] = []
    torque_limits: list[Line2D] = []
    reference = period = solve_times = disturbance = None
    if traces:
        for name in traces:
            width = 1.6 if name == controller else 1.0
            angles += angle_axes.plot([], [], color=COLORS[name], linewidth=width, label=name)
        (reference,) = angle_axes.plot([], [], color="#777777", linestyle="--", linewidth=0.8)
        for _ in (1, -1):
            angle_limits.append(
                angle_axes.axhline(0.0, color=LIMIT_COLOR, linestyle=":", linewidth=1.0)
            )
        for k in range(n_predictions):
            predictions += angle_axes.plot(
                [],
                [],
                color=PREDICTION_COLOR,
                linestyle="--",
                linewidth=1.0,
                marker=".",
                markersize=2,
                label="MPC predicted" if k == 0 else None,
            )
        angle_axes.set_ylabel("q₁ [rad]", fontsize=8)
        angle_axes.legend(loc="lower right", fontsize=6, frameon=False)
        _small(angle_axes)
        for name in traces:
            width = 1.4 if name == controller else 0.9
            torques += torque_axes.plot([], [], color=COLORS[name], linewidth=width, label=name)
        for _ in (1, -1):
            torque_limits.append(
                torque_axes.axhline(0.0, color=LIMIT_COLOR, linestyle=":", linewidth=1.0)
            )
        # (changing too, only to be drawn over the torques, as a full draw has it)
        disturbance = torque_axes.axvline(
            DISTURBANCE_TIME_S, color="#777777", linewidth=0.8, alpha=0.6
        )
        torque_axes.set_ylabel("τ₁ [N·m]", fontsize=8)
        torque_axes.set_xlabel("time [s]", fontsize=8)
        _small(torque_axes)
        period = solve_axes.axhline(1.0, color=LIMIT_COLOR, linestyle=":", linewidth=1.0)
        if solve_drawn:
            (solve_times,) = solve_axes.plot(
                [], [], color=COLORS["mpc"], linestyle="none", marker=".", markersize=2
            )
            solve_axes.set_yscale("log")
        _small(solve_axes)
    twin = cost = violation = this_horizon = None
    sweep_axes.set_xlabel("horizon N [steps]", fontsize=8)
    if not horizons:
        sweep_axes.text(
            0.5,
            0.5,
            "turn on 'horizon sweep' (Report)\nto run MPC for N = 2 … 40",
            ha="center",
            va="center",
            fontsize=8,
            transform=sweep_axes.transAxes,
        )
        sweep_axes.set_xticks([])
        sweep_axes.set_yticks([])
    else:
        (cost,) = sweep_axes.plot(
            [], [], color=COLORS["mpc"], marker="o", markersize=3, label="cost"
        )
        sweep_axes.set_xscale("log")
        sweep_axes.set_xticks(horizons, [str(n) for n in horizons])
        sweep_axes.minorticks_off()
        sweep_axes.set_ylabel("closed-loop cost", fontsize=8, color=COLORS["mpc"])
        twin = sweep_axes.twinx()
        (violation,) = twin.plot([], [], color=LIMIT_COLOR, marker="s", markersize=3)
        twin.set_ylabel("past the limit [mrad]", fontsize=8, color=LIMIT_COLOR)
        twin.tick_params(labelsize=7)
        this_horizon = sweep_axes.axvline(1.0, color="#777777", linewidth=0.8)
        _small(sweep_axes)
    heading = figure.suptitle("", fontsize=SUPTITLE_PT, x=0.01, ha="left")
    changing: set[object] = {
        *angles,
        *angle_limits,
        *predictions,
        *torques,
        *torque_limits,
        *(
            line
            for line in (reference, disturbance, period, solve_times, this_horizon)
            if line is not None
        ),
    }
    titled = [angle_axes, torque_axes, solve_axes] if traces else []
    if horizons:
        titled.append(sweep_axes)
    # (``set_title(loc="left")`` sets the axes' left title, another Text than ``axes.title``)
    titles = {axes: axes.set_title("", loc="left") for axes in titled}
    # The curves, limits and titles a run changes, over a background (axes, ticks, labels,
    # legends) rasterised once per view; in the order a full draw draws them (the axes in
    # turn, each's lines then its title; the figure's title last).
    ordered: list = []
    for axes in figure.axes:
        ordered += [line for line in axes.get_lines() if line in changing]
        if axes in titles:
            ordered.append(titles[axes])
    blitted = BlittedFigure(figure, [*ordered, heading])
    register_blitter(figure, blitted)
    return _Report(
        shape,
        grid,
        _title_rooms_px(figure, grid),
        angle_axes,
        torque_axes,
        solve_axes,
        sweep_axes,
        twin,
        angles,
        reference,
        angle_limits,
        predictions,
        torques,
        torque_limits,
        period,
        solve_times,
        cost,
        violation,
        this_horizon,
        heading,
        blitted,
    )


def _show_angles(report: _Report, run: LessonRun[Params, Metrics]) -> Text:
    params, metrics = run.params, run.metrics
    axes = report.angle_axes
    for line, trace in zip(report.angles, metrics.comparison_traces.values(), strict=True):
        line.set_data(trace.t_s, trace.q[:, 0])
    trace = run.result.trace
    assert report.reference is not None
    report.reference.set_data(trace.t_s, trace.q_ref[:, 0])
    for line, sign in zip(report.angle_limits, (1, -1), strict=True):
        line.set_ydata([sign * params.angle_max_rad] * 2)
    for line, prediction in zip(report.predictions, metrics.predictions, strict=True):
        line.set_data(prediction.t_s, prediction.predicted_rad)
    q_all = [trace.q[:, 0] for trace in metrics.comparison_traces.values()] or [trace.q[:, 0]]
    values = np.concatenate([*q_all, [params.angle_max_rad, params.target_rad, 0.0]])
    # Rounded out to nice numbers: a slider change that keeps them keeps the background.
    axes.set_ylim(*rounded_out(values, margin=0.08))
    shown = [np.asarray(line.get_xdata(), dtype=float) for line in report.angles]
    shown += [np.asarray(line.get_xdata(), dtype=float) for line in report.predictions]
    shown.append(np.asarray(trace.t_s, dtype=float))
    axes.set_xlim(*padded(np.concatenate([*shown, [DISTURBANCE_TIME_S]])))
    violations = ", ".join(
        f"{name}{NBSP}{1e3 * outcome.max_angle_violation_rad:.0f}"
        for name, outcome in metrics.comparison.items()
        if math.isfinite(outcome.max_angle_violation_rad)
    )
    title = (
        f"angle (dotted: ±{params.angle_max_rad:g}{NBSP}rad limit); past it [mrad]: {violations}"
    )
    return _title(axes, title, TITLE_PT[0], report.rooms[0])


def _show_torques(report: _Report, run: LessonRun[Params, Metrics]) -> Text:
    params, metrics = run.params, run.metrics
    for line, trace in zip(report.torques, metrics.comparison_traces.values(), strict=True):
        line.set_data(trace.t_s, trace.tau[:, 0])
    for line, sign in zip(report.torque_limits, (1, -1), strict=True):
        line.set_ydata([sign * params.torque_limit_nm] * 2)
    values = np.concatenate(
        [
            *(trace.tau[:, 0] for trace in metrics.comparison_traces.values()),
            [params.torque_limit_nm],
        ]
    )
    report.torque_axes.set_ylim(*rounded_away_from_zero(np.concatenate([values, -values])))
    title = (
        f"torque (dotted: ±{params.torque_limit_nm:g}{NBSP}N·m); grey: "
        f"{params.disturbance_nm:g}{NBSP}N·m disturbance from {DISTURBANCE_TIME_S:g}{NBSP}s"
    )
    return _title(report.torque_axes, title, TITLE_PT[0], report.rooms[0])


def _show_solve_times(report: _Report, run: LessonRun[Params, Metrics]) -> Text:
    metrics = run.metrics
    trace = metrics.comparison_traces.get("mpc")
    period_ms = metrics.control_period_ms
    assert report.period is not None
    report.period.set_ydata([period_ms] * 2)
    axes = report.solve_axes
    outcome = metrics.comparison["mpc"]
    if trace is not None and report.solve_times is not None:
        times = 1e3 * solve_times_s(trace)
        t = trace.t_s[np.isfinite(trace.signals["solve_time"][:, 0])]
        report.solve_times.set_data(t, times)
        high = 3 * period_ms
        # At least two powers of ten in view (with one, the log axis labels its minor ticks
        # too, over each other), from the period alone: the solve times are wall-clock, and a
        # lower end that followed them (rounded to 1, 2 or 5 × 10^k) moved with the machine's
        # load, and the background with it. Only solves faster than half of it take the view
        # a whole decade lower.
        low = 10.0 ** (math.floor(math.log10(high)) - 2)
        fastest_ms = 0.5 * float(times.min()) if times.size else low
        if fastest_ms < low:
            low = 10.0 ** math.floor(math.log10(max(1e-3, fastest_ms)))
        axes.set_ylim(low, high)
        axes.set_xlim(*padded(np.asarray(t, dtype=float)))
    # Not "against the …": at text scale 1 that line reached the image's edge.
    title = (
        f"MPC solve time per step [ms] vs. the {period_ms:g}{NBSP}ms period (dotted)\n"
        f"median {outcome.solve_time_median_ms:.2f}, p99 {outcome.solve_time_p99_ms:.2f}, "
        f"max {outcome.solve_time_max_ms:.1f}; fallbacks {outcome.fallbacks}"
    )
    return _title(axes, title, TITLE_PT[1], report.rooms[1])


def _show_sweep(report: _Report, run: LessonRun[Params, Metrics]) -> Text | None:
    sweep = run.metrics.horizon_sweep
    if not sweep:
        return None
    assert report.cost is not None and report.violation is not None and report.twin is not None
    assert report.this_horizon is not None
    horizons = np.array([point.horizon_steps for point in sweep], dtype=float)
    cost = np.array([point.closed_loop_cost for point in sweep], dtype=float)
    violation = np.array([1e3 * point.max_angle_violation_rad for point in sweep], dtype=float)
    report.cost.set_data(horizons, cost)
    report.violation.set_data(horizons, violation)
    n = float(run.params.horizon_steps)
    report.this_horizon.set_xdata([n, n])
    # matplotlib's own margins on a log axis (a twentieth of the decades each side).
    logs = np.log10(np.concatenate([horizons, [n]]))
    low, high = float(logs.min()), float(logs.max())
    span = high - low if high > low else 1.0
    report.sweep_axes.set_xlim(10 ** (low - 0.05 * span), 10 ** (high + 0.05 * span))
    report.sweep_axes.set_ylim(*rounded_out(cost))
    report.twin.set_ylim(*rounded_out(violation))
    title = "horizon sweep: cost (blue), past the limit (red); grey: this N"
    return _title(report.sweep_axes, title, TITLE_PT[1], report.rooms[1])


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """The four panels (built once per figure and shape: the server reuses one figure per
    lesson; each run sets their data, limits and titles)."""
    shape = _shape(run)
    report = figure_state(figure).get(STATE_KEY)
    if report is None or not report.is_on(figure) or report.shape != shape:
        report = figure_state(figure)[STATE_KEY] = _build(figure, shape)
    titles: list[tuple[int, int, Text | None]] = []  # (row, column, title)
    if run.metrics.comparison_traces:
        titles.append((0, 0, _show_angles(report, run)))
        titles.append((1, 0, _show_torques(report, run)))
        titles.append((0, 1, _show_solve_times(report, run)))
    titles.append((1, 1, _show_sweep(report, run)))
    params, metrics = run.params, run.metrics
    passed = sum(c.passed for c in run.challenges)
    diverged = "  DIVERGED" if run.diverged else ""
    suptitle = (
        f"{params.controller} on the {params.plant}: N = {params.horizon_steps:g} × "
        f"{metrics.control_period_ms:g} ms, step at {STEP_TIME_S:g} s to {params.target_rad:g} "
        f"rad · challenges {passed}/{len(run.challenges)}{diverged}"
    )
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    report.heading.set_text(_wrap(suptitle, SUPTITLE_PT, 0.98 * figure.bbox.width, renderer))
    top, hspace = _room_for_titles(figure, report.grid, report.heading, titles)
    if (top, hspace) != (report.grid.top, report.grid.hspace):
        report.grid.update(top=top, hspace=hspace)
        for axes in figure.axes:  # GridSpec.update moves only pyplot's figures' axes
            spec = axes.get_subplotspec()
            if spec is not None:
                axes.set_position(spec.get_position(figure))
    report.blitted.view = (
        top,
        hspace,
        *((axes.get_xlim(), axes.get_ylim()) for axes in figure.axes),
    )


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


def _width_px(line: str, fontsize: float, dpi: float, renderer: RendererAgg) -> float:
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


def _wrap(text: str, fontsize: float, width_px: float, renderer: RendererAgg) -> str:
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


def _room_for_titles(
    figure: Figure, grid: GridSpec, heading: Text, titles: list[tuple[int, int, Text | None]]
) -> tuple[float, float]:
    """The panels' top and the gap between the rows (never below what the scaled layout gives)
    at which every title fits: above a top panel its title, and the figure's title if that
    reaches over it; between the rows the top panels' tick labels and the bottom panels'
    titles. A title that wraps onto more lines (a larger text scale, longer values) gets its
    lines' room. Returns (top, hspace) for ``grid.update``."""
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
    # Whole pixels: a title's box varies by a fraction of one with its text, which would move
    # the panels (and redraw the background) on every run.
    above, between = math.ceil(above), math.ceil(between)
    layout = scaled_layout(figure, **LAYOUT)  # from the scaled layout, not the last run's
    top, bottom, hspace = layout["top"], layout["bottom"], layout["hspace"]
    gap_px = hspace * (top - bottom) * height / (2 + hspace)  # as the scaled layout has it
    top = min(top, 1.0 - above / height)
    gap_px = max(gap_px, between)
    axes_px = ((top - bottom) * height - gap_px) / 2
    return round(top, 9), round(gap_px / axes_px, 9)
