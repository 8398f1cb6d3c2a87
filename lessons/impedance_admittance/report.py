"""The report and the comparison table of :mod:`lessons.impedance_admittance`."""

from __future__ import annotations

import math
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.gridspec import SubplotSpec

from lab.lesson import (
    ExperimentResult,
    LessonRun,
)
from lab.plots.contact import (
    draw_comparison_table,
)
from lab.plots.render import scaled_layout
from lessons.impedance_admittance.model import (
    STIFF_WALL_N_M,
    ComparisonRow,
    ContactOutcome,
    Metrics,
    Params,
    environment_of,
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


def cell(value: Any, fmt: str, unit: str = "") -> str:
    """A number with its unit for a table cell; "–" where it was not measured."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return value if isinstance(value, str) else format(value, fmt) + unit


def _behaviour(outcome: ContactOutcome) -> str:
    """E.g. "stable, settles 0.10 s" or "chattering"."""
    if outcome.behaviour != "stable":
        return outcome.behaviour
    return f"stable, settles {cell(outcome.settling_time_s, '.2f', ' s')}"


def _measured_vs_claimed(measured: float, claimed: float, fmt: str) -> str:
    return f"{cell(measured, fmt)} ({cell(claimed, fmt)})"


def comparison_rows(params: Params, comparison: dict[str, ComparisonRow]) -> list[list[str]]:
    """The textbook table next to the sim's numbers (one row per claim)."""
    imp, adm = comparison["impedance"], comparison["admittance"]
    sides = (imp, adm)

    def settling(row: ComparisonRow) -> str:
        if row.contact_behaviour == "chattering":
            return "never (chatters)"
        return cell(row.contact_settling_time_s, ".2f", " s")

    return [
        ["hardware", *TEXTBOOK["hardware"], "torque", "joint PD + F/T"],
        [
            "free-motion error at rest",
            *TEXTBOOK["free"],
            *(cell(row.free_rest_error_mm, ".3g", " mm") for row in sides),
        ],
        [
            "contact-force overshoot",
            *TEXTBOOK["overshoot"],
            *(cell(row.contact_overshoot_pct, ".0f", " %") for row in sides),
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


#: Each column's width [fraction of the table's], in proportion to its widest text at text scale
#: 1.25 (the projector's: where they are full), with the rest shared out.
COMPARISON_WIDTHS = (0.227, 0.199, 0.211, 0.181, 0.182)
#: The tables' left and right edges [figure fraction]: the plots' at text scale 1, at any scale
#: (the table needs no margin for tick labels; its columns need the width).
TABLE_LEFT, TABLE_RIGHT = 0.075, 0.985


def table_axes(figure: Figure, cell: SubplotSpec) -> Axes:
    """The axes of a table in ``cell`` of the layout, :data:`TABLE_LEFT` to :data:`TABLE_RIGHT`."""
    axes = figure.add_subplot(cell)
    below = axes.get_position()
    axes.set_position((TABLE_LEFT, below.y0, TABLE_RIGHT - TABLE_LEFT, below.height))
    return axes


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
            cell(m.measured_wall_stiffness_n_m, ".3g", " N/m"),
            f"slider {environment_of(p).stiffness_n_m:.3g} N/m",
        ],
        [
            "stiffness x",
            cell(m.measured_stiffness_n_m, ".0f", " N/m"),
            f"claimed {m.expected_stiffness_n_m:.0f} N/m (K_d {p.stiffness_x_n_m:g})",
        ],
        [
            "damping x",
            cell(m.measured_damping_n_s_m, ".1f", " N·s/m"),
            f"B_d {p.damping_x_n_s_m:g} N·s/m",
        ],
        [
            "apparent mass x",
            cell(m.measured_mass_kg, ".2f", " kg"),
            f"claimed {m.expected_mass_kg:.2f} kg",
        ],
        [
            "damping ratio x",
            cell(m.measured_damping_ratio, ".2f"),
            f"claimed {m.expected_damping_ratio:.2f}",
        ],
        *(
            [
                [
                    "inner K_D limit (≈ chatter onset)",
                    cell(m.inner_kd_limit_nms_rad, ".0f", " N·m·s/rad"),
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
            cell(m.free_rest_error_mm, ".3g", " mm"),
            f"friction {p.joint_friction_nm:g} N·m",
        ],
        [
            "contact",
            m.contact_behaviour,
            f"overshoot {cell(m.contact_overshoot_pct, '.0f', ' %')}, settles "
            f"{cell(m.contact_settling_time_s, '.2f', ' s')}, contact lost {m.contact_losses}×",
        ],
    ]


def draw_comparison(figure: Figure, result: ExperimentResult) -> None:
    """The contact force of both controllers on this wall and on the stiff wall, and the table."""
    figure.clear()
    figure.set_layout_engine(None)
    grid = figure.add_gridspec(
        2,
        2,
        height_ratios=(1.0, 1.1),
        **scaled_layout(
            figure, left=0.075, right=0.985, top=0.94, bottom=0.02, wspace=0.25, hspace=0.42
        ),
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
        table_axes(figure, grid[1, :]),
        COMPARISON_HEADER,
        result.data["rows"],
        title="textbook vs measured",
        column_widths=COMPARISON_WIDTHS,
    )
