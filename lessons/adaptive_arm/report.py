"""The report: the tracking error, every estimate against MuJoCo's truth, ‖s‖, and a table of
the estimates and of both controllers' errors on the same run."""

from __future__ import annotations

import math
import textwrap

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from lab.lesson import LessonRun
from lab.plots.parameter_estimates import draw_parameter_estimates
from lab.plots.render import scaled_layout
from lab.regressor import PARAMETER_LABELS
from lessons.adaptive_arm.metrics import Metrics
from lessons.adaptive_arm.model import CONTROLLERS, Params

JOINT_COLORS = ("#1f77b4", "#ff7f0e")


#: Short names for the table.
SHORT_NAMES = {"slotine_li": "slotine_li", "computed_torque_wrong_model": "CT wrong model"}


def metrics_text(run: LessonRun[Params, Metrics]) -> str:
    """Both controllers' errors on the same run and every estimate against its truth."""
    params, metrics = run.params, run.metrics
    lines = ["2nd half [mrad]   rms e1  rms e2   max e"]
    for law in CONTROLLERS:
        mark = ">" if law == params.controller else " "
        if law not in metrics.comparison:
            lines.append(f"{mark} {SHORT_NAMES[law]:14s} (comparison off)")
            continue
        tracking = metrics.comparison[law]
        e1, e2 = (1e3 * value for value in tracking.rms_error_per_joint_rad)
        lines.append(
            f"{mark} {SHORT_NAMES[law]:14s} {e1:7.3f} {e2:7.3f} {1e3 * tracking.max_error_rad:7.3f}"
        )
    if metrics.estimates:
        lines += ["", "end of run       estimate    true  error"]
        for estimate, label in zip(metrics.estimates, PARAMETER_LABELS, strict=True):
            name, unit = label.split(" ")[0], label.split("[")[-1].rstrip("]")
            lines.append(
                f"  {name:2s} {unit:11s} {estimate.estimate:8.4f} {estimate.true:7.4f} "
                f"{estimate.error_pct:5.1f}%"
            )
        lines += [
            f"payload from θ3 est.: {metrics.payload_estimate_kg:.3f} kg",
            f"  (true {metrics.payload_true_kg:.3f} kg)",
            f"rms ‖s‖ {metrics.rms_s_rad_s:.2g} rad/s",
        ]
    if params.trajectory == "not_exciting":
        lines += ["not exciting: e → 0 while the", "estimates need not converge (no PE)"]
    passed = sum(challenge.passed for challenge in run.challenges)
    lines.append(f"challenges {passed}/{len(run.challenges)}")
    return "\n".join(lines)


#: The table column's left edge and the plots' right edge [figure fraction], as at text scale 1;
#: the column moves left only if its (monospace) table is wider than it at the figure's scale.
TABLE_LEFT = 0.62865
PLOTS_RIGHT = 0.60621
#: The table's text: its lines are at most TABLE_CHARACTERS long (a longer divergence reason is
#: wrapped), and it starts this far into its column and 2 % of the plots' height below their
#: top [figure fraction].
TABLE_FONT_PT = 6.5
TABLE_CHARACTERS = 40
TABLE_INSET = 0.00733
#: ‖s‖'s log axis spans at least this many decades, labelled at its powers of ten only (over
#: less, matplotlib labels the minor ticks, 5×10⁻¹, 6×10⁻¹, …: too wide for the margin).
MIN_DECADES = 2.0


def table_text(run: LessonRun[Params, Metrics]) -> str:
    """:func:`metrics_text`, after the divergence reason (wrapped to the table's width)."""
    text = metrics_text(run)
    if run.diverged and run.result.divergence is not None:
        reason = textwrap.wrap(f"diverged: {run.result.divergence.reason}", TABLE_CHARACTERS)
        text = "\n".join([*reason, text])
    return text


def at_least_decades(low: float, high: float, decades: float = MIN_DECADES) -> tuple[float, float]:
    """(low, high) of a log axis, widened about their geometric middle to span ``decades``."""
    missing = decades - math.log10(high / low)
    if missing <= 0:
        return low, high
    return low / 10 ** (missing / 2), high * 10 ** (missing / 2)


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    figure.clear()
    figure.set_layout_engine("none")
    layout = scaled_layout(figure, left=0.075, right=0.995, top=0.96, bottom=0.08)
    table_top = layout["top"] - 0.02 * (layout["top"] - layout["bottom"])
    table = figure.text(
        0.0,
        table_top,
        table_text(run),
        va="top",
        ha="left",
        fontsize=TABLE_FONT_PT,
        family="monospace",
    )
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    table_width = table.get_window_extent(renderer).width / figure.bbox.width
    table_left = min(TABLE_LEFT, layout["right"] - table_width - 2 * TABLE_INSET)
    table.set_x(table_left + TABLE_INSET)
    grid = figure.add_gridspec(
        3,
        1,
        hspace=scaled_layout(figure, hspace=0.12)["hspace"],
        left=layout["left"],
        right=table_left - (TABLE_LEFT - PLOTS_RIGHT),
        top=layout["top"],
        bottom=layout["bottom"],
    )
    error_axes = figure.add_subplot(grid[0, 0])
    estimate_axes = figure.add_subplot(grid[1, 0], sharex=error_axes)
    s_axes = figure.add_subplot(grid[2, 0], sharex=error_axes)
    trace = run.result.trace
    if len(trace) > 1:
        error = trace.q - trace.q_ref
        for j in range(2):
            error_axes.plot(
                trace.t_s,
                1e3 * error[:, j],
                color=JOINT_COLORS[j],
                linewidth=1.0,
                label=f"joint {j + 1}",
            )
        bound = 1e3 * max(float(np.max(np.abs(error[len(error) // 4 :]))), 1e-4)
        error_axes.set_ylim(-1.5 * bound, 1.5 * bound)
        error_axes.set_ylabel("e = q − q_d [mrad]", fontsize=8)
        error_axes.legend(loc="upper right", fontsize=6, frameon=False, ncol=2)
        error_axes.set_title(
            f"{run.params.controller} on the {run.params.trajectory} trajectory",
            fontsize=8,
            loc="left",
        )
        theta_hat = trace.signals.get("theta_hat")
        history = run.metrics.theta_true_history
        if theta_hat is not None and len(history) == len(trace):
            draw_parameter_estimates(
                estimate_axes,
                trace.t_s,
                theta_hat,
                history,
                [label.split(" ")[0] for label in PARAMETER_LABELS],
            )
            s = trace.signals["s"]
            s_axes.semilogy(
                trace.t_s,
                np.maximum(np.linalg.norm(s, axis=1), 1e-9),
                color="#111111",
                linewidth=1.0,
            )
            s_axes.set_ylim(*at_least_decades(*s_axes.get_ylim()))
            s_axes.yaxis.set_minor_formatter(NullFormatter())
        s_axes.set_ylabel("‖s‖ [rad/s]", fontsize=8)
        s_axes.set_xlabel("time [s]", fontsize=8, labelpad=1)
        for axes in (error_axes, estimate_axes, s_axes):
            axes.tick_params(which="both", labelsize=7)
        for axes in (error_axes, estimate_axes):
            axes.tick_params(labelbottom=False)
    if not math.isfinite(run.metrics.tracking.rms_error_rad):
        # Under the table, in its column.
        figure.text(
            table_left + TABLE_INSET,
            table.get_window_extent(renderer).y0 / figure.bbox.height - 0.02,
            "not measured (diverged or too short)",
            va="top",
            ha="left",
            fontsize=7,
        )
