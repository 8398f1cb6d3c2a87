"""The report and the comparison table of :mod:`lessons.impedance_admittance`."""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.text import Text

from lab.lesson import (
    ExperimentResult,
    LessonRun,
)
from lab.plots.contact import (
    ContactForcePlot,
    ForceDisplacementPlot,
    TextTable,
    TrackingPlot,
    draw_comparison_table,
)
from lab.plots.render import BlittedFigure, register_blitter
from lessons.impedance_admittance import scenarios as sc
from lessons.impedance_admittance.model import (
    STIFF_WALL_N_M,
    ComparisonRow,
    ContactOutcome,
    Metrics,
    Params,
    environment_of,
    nominal_model,
    scenario_of,
)

# -- the report ----------------------------------------------------------------------------------

TEXTBOOK = {
    "hardware": ("torque-controlled", "position-controlled + F/T"),
    "free": ("poorer (friction)", "accurate"),
    "overshoot": ("moderate", "larger"),
    "settling": ("fast", "slow, rings"),
    "stiff": ("stable", "chatter / unstable"),
    "soft": ("fine", "better (accurate)"),
}


def _cell(value: Any, fmt: str, unit: str = "") -> str:
    """A number with its unit for a table cell; "–" where it was not measured."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return value if isinstance(value, str) else format(value, fmt) + unit


def _behaviour(outcome: ContactOutcome) -> str:
    """E.g. "stable, settles 0.10 s" or "chattering"."""
    if outcome.behaviour != "stable":
        return outcome.behaviour
    return f"stable, settles {_cell(outcome.settling_time_s, '.2f', ' s')}"


def _measured_vs_claimed(measured: float, claimed: float, fmt: str) -> str:
    return f"{_cell(measured, fmt)} ({_cell(claimed, fmt)})"


def comparison_rows(params: Params, comparison: dict[str, ComparisonRow]) -> list[list[str]]:
    """The textbook table next to the sim's numbers (one row per claim)."""
    imp, adm = comparison["impedance"], comparison["admittance"]
    sides = (imp, adm)

    def settling(row: ComparisonRow) -> str:
        if row.contact_behaviour == "chattering":
            return "never (chatters)"
        return _cell(row.contact_settling_time_s, ".2f", " s")

    return [
        ["hardware", *TEXTBOOK["hardware"], "torque", "joint PD + F/T"],
        [
            "free-motion error at rest",
            *TEXTBOOK["free"],
            *(_cell(row.free_rest_error_mm, ".3g", " mm") for row in sides),
        ],
        [
            "contact-force overshoot",
            *TEXTBOOK["overshoot"],
            *(_cell(row.contact_overshoot_pct, ".0f", " %") for row in sides),
        ],
        ["contact settling (±5 %)", *TEXTBOOK["settling"], *(settling(row) for row in sides)],
        [
            f"stiff wall {STIFF_WALL_N_M:.0e} N/m",
            *TEXTBOOK["stiff"],
            *(_behaviour(row.stiff_wall) for row in sides),
        ],
        ["soft pad 1000 N/m", *TEXTBOOK["soft"], *(_behaviour(row.spring) for row in sides)],
        [
            "stiffness x [N/m] (claimed)",
            "K_d",
            "K_d ∥ inner loop",
            *(
                _measured_vs_claimed(row.measured_stiffness_n_m, row.expected_stiffness_n_m, ".0f")
                for row in sides
            ),
        ],
        [
            "damping ratio x (claimed)",
            "B_d/(2√(K_d Λ))",
            "B_d/(2√(K_d M_d))",
            *(
                _measured_vs_claimed(row.measured_damping_ratio, row.expected_damping_ratio, ".2f")
                for row in sides
            ),
        ],
    ]


COMPARISON_WIDTHS = (0.235, 0.17, 0.19, 0.2, 0.205)
COMPARISON_HEADER = (
    "",
    "textbook: impedance",
    "textbook: admittance",
    "sim: impedance",
    "sim: admittance",
)


def run_rows(run: LessonRun[Params, Metrics]) -> list[list[str]]:
    m, p = run.metrics, run.params
    return [
        [
            "measured wall stiffness",
            _cell(m.measured_wall_stiffness_n_m, ".3g", " N/m"),
            f"slider {environment_of(p).stiffness_n_m:.3g} N/m",
        ],
        [
            "stiffness x",
            _cell(m.measured_stiffness_n_m, ".0f", " N/m"),
            f"claimed {m.expected_stiffness_n_m:.0f} N/m (K_d {p.stiffness_x_n_m:g})",
        ],
        [
            "damping x",
            _cell(m.measured_damping_n_s_m, ".1f", " N·s/m"),
            f"B_d {p.damping_x_n_s_m:g} N·s/m",
        ],
        [
            "apparent mass x",
            _cell(m.measured_mass_kg, ".2f", " kg"),
            f"claimed {m.expected_mass_kg:.2f} kg",
        ],
        [
            "damping ratio x",
            _cell(m.measured_damping_ratio, ".2f"),
            f"claimed {m.expected_damping_ratio:.2f}",
        ],
        *(
            [
                [
                    "inner K_D limit (≈ chatter onset)",
                    _cell(m.inner_kd_limit_nms_rad, ".0f", " N·m·s/rad"),
                    f"inner K_D {p.inner_kd_nms_rad:g} N·m·s/rad"
                    + (
                        " (above the limit)"
                        if p.inner_kd_nms_rad > m.inner_kd_limit_nms_rad
                        else ""
                    ),
                ]
            ]
            if p.controller == "admittance"
            else []
        ),
        [
            "free-motion error at rest",
            _cell(m.free_rest_error_mm, ".3g", " mm"),
            f"friction {p.joint_friction_nm:g} N·m",
        ],
        [
            "contact",
            m.contact_behaviour,
            f"overshoot {_cell(m.contact_overshoot_pct, '.0f', ' %')}, settles "
            f"{_cell(m.contact_settling_time_s, '.2f', ' s')}, contact lost {m.contact_losses}×",
        ],
    ]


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


_REPORTS: weakref.WeakKeyDictionary[Figure, _Report] = weakref.WeakKeyDictionary()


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
        left=0.075,
        right=0.985,
        top=0.94,
        bottom=0.02,
        wspace=0.38,
        hspace=0.42,
    )
    tracking_axes, stiffness_axes, force_axes = (figure.add_subplot(grid[0, k]) for k in range(3))
    tracking = TrackingPlot(tracking_axes)
    tracking_axes.axvspan(sc.PUSH_START_S, sc.RELEASE_S, color="0.85", alpha=0.6, linewidth=0)
    tracking_axes.text(
        sc.PUSH_START_S + 0.02,
        0.02,
        "push",
        fontsize=6,
        transform=tracking_axes.get_xaxis_transform(),
    )
    stiffness = ForceDisplacementPlot(stiffness_axes)
    force = ContactForcePlot(force_axes)
    table = TextTable(figure.add_subplot(grid[1, :]), header, n_rows, column_widths=widths)
    suptitle = figure.suptitle("", fontsize=8, color="#d62728")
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


def _report_on(
    figure: Figure, header: tuple[str, ...], n_rows: int, widths: tuple[float, ...]
) -> _Report:
    """The figure's report artists, built on the first call (or when the table's shape or the
    figure changed)."""
    report = _REPORTS.get(figure)
    if report is None or report.structure != (header, n_rows, widths) or not report.is_on(figure):
        report = _REPORTS[figure] = _build(figure, header, n_rows, widths)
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
    report.suptitle.set_text(
        "" if divergence is None else f"DIVERGED at {divergence.time_s:.2f} s: {divergence.reason}"
    )
    report.blitted.view = (view, report.table.row_labels)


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
        title=f"free motion: {_cell(metrics.free_rest_error_mm, '.3g')} mm at rest",
    )
    identified = sc.identify(
        trace.t_s, tip, params.push_force_n, float(trace.t_s[1] - trace.t_s[0])
    )
    stiffness_view = report.stiffness.update(
        identified.displacement_m,
        identified.force_n,
        params.stiffness_x_n_m,
        measured_stiffness_n_m=identified.stiffness_n_m,
        title=f"push: K = {_cell(metrics.measured_stiffness_n_m, '.0f')} N/m, "
        f"ζ = {_cell(metrics.measured_damping_ratio, '.2f')}",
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


def draw_comparison(figure: Figure, result: ExperimentResult) -> None:
    """The contact force of both controllers on this wall and on the stiff wall, and the table."""
    figure.clear()
    figure.set_layout_engine(None)
    grid = figure.add_gridspec(
        2,
        2,
        height_ratios=(1.0, 1.1),
        left=0.075,
        right=0.985,
        top=0.94,
        bottom=0.02,
        wspace=0.25,
        hspace=0.42,
    )
    traces = result.data["traces"]
    for column, (environment, title) in enumerate(
        (("this", "this scenario"), ("stiff_wall", f"wall {STIFF_WALL_N_M:.0e} N/m"))
    ):
        axes = figure.add_subplot(grid[0, column])
        for kind, color in (("impedance", "#1f77b4"), ("admittance", "#d62728")):
            t_s, force_n = traces[kind][environment]
            axes.plot(t_s, force_n, color=color, linewidth=1.0, label=kind)
        axes.set_xlabel("time [s]", fontsize=7)
        axes.set_ylabel("force on the surface [N]", fontsize=7)
        axes.tick_params(labelsize=6)
        axes.grid(True, linewidth=0.3, alpha=0.5)
        axes.legend(fontsize=6, frameon=False, loc="upper left")
        axes.set_title(f"contact force: {title}", fontsize=7.5, loc="left")
    draw_comparison_table(
        figure.add_subplot(grid[1, :]),
        COMPARISON_HEADER,
        result.data["rows"],
        title="textbook vs measured",
        column_widths=COMPARISON_WIDTHS,
    )
