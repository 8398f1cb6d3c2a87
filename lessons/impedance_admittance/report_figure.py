"""The report of :mod:`lessons.impedance_admittance`, built once per figure and blitted.

On a figure's first call :func:`draw_report` builds the three plots and the table (the persistent
artists of :mod:`lab.plots.contact`) and registers a :class:`~lab.plots.render.BlittedFigure`;
every later call only puts the new run's data, limits and texts into them. The background (axes,
labels, static legends, the table's frame and row labels) is redrawn only when an axis' rounded
limits or the table's shape change.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.text import Text

from lab.lesson import LessonRun
from lab.plots.contact import ContactForcePlot, ForceDisplacementPlot, TextTable, TrackingPlot
from lab.plots.render import BlittedFigure, figure_state, register_blitter, scaled_layout
from lessons.impedance_admittance import scenarios as sc
from lessons.impedance_admittance.model import Metrics, Params, nominal_model, scenario_of
from lessons.impedance_admittance.report import (
    COMPARISON_HEADER,
    COMPARISON_WIDTHS,
    cell,
    comparison_rows,
    run_rows,
    table_axes,
)


@dataclass(frozen=True)
class _Report:
    """The report's artists on one figure, built once (see :func:`draw_report`)."""

    structure: tuple[object, ...]
    tracking: TrackingPlot
    stiffness: ForceDisplacementPlot
    force: ContactForcePlot
    table: TextTable
    suptitle: Text
    blitted: BlittedFigure

    def is_on(self, figure: Figure) -> bool:
        """Whether the figure still shows these artists (not cleared or drawn over since)."""
        axes = (self.tracking.axes, self.stiffness.axes, self.force.axes)
        return len(figure.axes) == 4 and all(a in figure.axes for a in axes)


def _build(
    figure: Figure, header: tuple[str, ...], n_rows: int, widths: tuple[float, ...]
) -> _Report:
    figure.clear()
    # A fixed layout: constrained layout re-measures every text and took half the draw time.
    figure.set_layout_engine(None)
    grid = figure.add_gridspec(
        2,
        3,
        height_ratios=(1.0, 1.0),
        **scaled_layout(
            figure, left=0.075, right=0.985, top=0.94, bottom=0.02, wspace=0.38, hspace=0.42
        ),
    )
    tracking_axes, stiffness_axes, force_axes = (figure.add_subplot(grid[0, k]) for k in range(3))
    tracking = TrackingPlot(tracking_axes)
    tracking_axes.axvspan(sc.PUSH_START_S, sc.RELEASE_S, color="0.85", alpha=0.6, linewidth=0)
    push = tracking_axes.text(
        sc.PUSH_START_S + 0.02,
        0.02,
        "push",
        fontsize=6,
        transform=tracking_axes.get_xaxis_transform(),
    )
    _legend_above(tracking_axes, push)
    stiffness = ForceDisplacementPlot(stiffness_axes)
    force = ContactForcePlot(force_axes)
    table = TextTable(table_axes(figure, grid[1, :]), header, n_rows, column_widths=widths)
    # A diverged run's banner, over the middle plot (the figure's top holds the three panels'
    # titles; draw_report wraps it to the plot's width): boxed, so that it reads over the curves
    # it covers.
    middle = stiffness_axes.get_position()
    suptitle = figure.text(
        (middle.x0 + middle.x1) / 2,
        middle.y0 + 0.4 * middle.height,  # below its legend
        "",
        ha="center",
        va="center",
        fontsize=9,
        color="#d62728",
        bbox={"facecolor": "white", "alpha": 0.92, "edgecolor": "#d62728", "boxstyle": "round"},
    )
    changing = [
        *tracking.changing,
        *stiffness.changing,
        *force.changing,
        *table.changing,
        suptitle,
    ]
    blitted = BlittedFigure(figure, changing)
    register_blitter(figure, blitted)
    return _Report((header, n_rows, widths), tracking, stiffness, force, table, suptitle, blitted)


def _legend_above(axes: Axes, label: Text) -> None:
    """Lift the axes' legend (in the lower right, across the push's span) to just above
    ``label`` (the span's, at its foot): the two stay clear of each other at any text scale."""
    legend = axes.get_legend()
    if legend is None:
        return
    renderer = axes.get_figure(root=True).canvas.get_renderer()  # type: ignore[union-attr]
    top = float(axes.transAxes.inverted().transform((0.0, label.get_window_extent(renderer).y1))[1])
    legend.set_bbox_to_anchor((0.0, top, 1.0, 1.0 - top), transform=axes.transAxes)


def _report_on(
    figure: Figure, header: tuple[str, ...], n_rows: int, widths: tuple[float, ...]
) -> _Report:
    """The figure's report artists, built on the first call (or when the table's shape or the
    figure changed)."""
    report = figure_state(figure).get("impedance_admittance_report")
    if report is None or report.structure != (header, n_rows, widths) or not report.is_on(figure):
        report = figure_state(figure)["impedance_admittance_report"] = _build(
            figure, header, n_rows, widths
        )
    return report


def _table_of(
    run: LessonRun[Params, Metrics],
) -> tuple[tuple[str, ...], list[list[str]], str, tuple[float, ...]]:
    """(header, rows, title, column widths) of the report's table."""
    params, metrics = run.params, run.metrics
    if metrics.comparison:
        title = (
            f"textbook vs measured: same scenario, friction {params.joint_friction_nm:g} N·m; "
            "stiff wall 3·10⁵ N/m"
        )
        return (
            COMPARISON_HEADER,
            comparison_rows(params, metrics.comparison),
            title,
            COMPARISON_WIDTHS,
        )
    title = (
        f"{params.controller}: measured on this run · "
        f"{sum(c.passed for c in run.challenges)}/{len(run.challenges)} challenges"
    )
    return ("this run", "measured", "designed / set"), run_rows(run), title, (0.3, 0.22, 0.48)


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """Tracking, force vs displacement, contact force over time, and the table.

    Built on the figure's first call and then updated in place and blitted (the background —
    axes, labels, static legends — is redrawn only when an axis' rounded limits change).
    """
    header, rows, title, widths = _table_of(run)
    report = _report_on(figure, header, len(rows), widths)
    report.table.update(rows, title=title)
    view = _show_run(report, run)
    divergence = run.result.divergence if run.diverged else None
    banner = (
        "" if divergence is None else f"DIVERGED at {divergence.time_s:.2f} s: {divergence.reason}"
    )
    report.suptitle.set_text(_wrapped(report.suptitle, banner, report.stiffness.axes.bbox.width))
    report.blitted.view = (view, report.table.row_labels)


def _wrapped(text: Text, content: str, width_px: float) -> str:
    """``content`` broken at spaces into lines about ``width_px`` [px] wide in ``text``'s font
    (from its mean character width there)."""
    if not content:
        return content
    renderer = text.get_figure(root=True).canvas.get_renderer()  # type: ignore[union-attr]
    line_px = renderer.get_text_width_height_descent(content, text.get_fontproperties(), False)[0]
    characters = max(10, int(len(content) * 0.8 * width_px / max(line_px, 1.0)))
    return "\n".join(textwrap.wrap(content, characters))


def _show_run(report: _Report, run: LessonRun[Params, Metrics]) -> tuple[object, ...]:
    """Put the run's curves and titles on the three plots; return their limits (the view)."""
    params, metrics, trace = run.params, run.metrics, run.result.trace
    if len(trace) < 10:  # too short to measure: empty plots
        empty, empty_2 = np.zeros(0), np.zeros((0, 2))
        return (
            report.tracking.update(empty, empty_2, empty_2),
            report.stiffness.update(empty, empty, params.stiffness_x_n_m),
            report.force.update(empty, empty, empty),
        )
    model, scenario = nominal_model(), scenario_of(params)
    tip = sc.nominal_tip_trace(model, trace)
    free = trace.t_s < sc.APPROACH_START_S
    tracking_view = report.tracking.update(
        trace.t_s[free],
        tip.position_m[free],
        scenario.targets(trace.t_s[free]),
        title=f"free motion: {cell(metrics.free_rest_error_mm, '.3g')} mm at rest",
    )
    identified = sc.identify(
        trace.t_s, tip, params.push_force_n, float(trace.t_s[1] - trace.t_s[0])
    )
    stiffness_view = report.stiffness.update(
        identified.displacement_m,
        identified.force_n,
        params.stiffness_x_n_m,
        measured_stiffness_n_m=identified.stiffness_n_m,
        title=f"push: K = {cell(metrics.measured_stiffness_n_m, '.0f')} N/m, "
        f"ζ = {cell(metrics.measured_damping_ratio, '.2f')}",
    )
    contact = trace.t_s >= sc.APPROACH_START_S - 0.1
    commanded = sc.commanded_force_x_n(
        params.controller,
        (params.stiffness_x_n_m, params.stiffness_z_n_m),
        (params.damping_x_n_s_m, params.damping_z_n_s_m),
        trace.t_s[contact],
        sc.TipTrace(
            tip.position_m[contact], tip.velocity_m_s[contact], tip.external_force_n[contact]
        ),
        scenario,
        trace.terms["p"][contact] if "p" in trace.terms else None,
        params.inner_kp_nm_rad,
        model,
        trace.q[contact],
    )
    force_view = report.force.update(
        trace.t_s[contact],
        commanded,
        -tip.external_force_n[contact, 0],
        title=f"contact ({params.environment}): {metrics.contact_behaviour}",
    )
    return tracking_view, stiffness_view, force_view
