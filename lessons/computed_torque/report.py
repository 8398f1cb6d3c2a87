"""The report: each joint's tracking error (with the linear prediction for computed torque), the
scope joint's torque split into its terms, and the metrics (and the comparison) as a table.

The axes, lines and legends are built once per figure and shape of report (the arm's joints, the
law's terms, the prediction or not; kept in :func:`~lab.plots.render.figure_state`): a new run
of the same shape only sets their data, limits and texts. Each trace is drawn as its min–max
envelope over the shown window (every peak kept, a few points per pixel column)."""

from __future__ import annotations

import cmath
import math
import textwrap
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import offset_copy

from lab.lesson import LessonRun
from lab.plots.contact import rounded_away_from_zero
from lab.plots.envelope import min_max_envelope
from lab.plots.render import (
    BlittedFigure,
    figure_state,
    register_blitter,
    scaled_layout,
    text_scale,
)
from lessons.computed_torque.arms import Arm, motion_end_s
from lessons.computed_torque.controllers import lesson_trajectory
from lessons.computed_torque.model import (
    CHATTER_ABOVE_HZ,
    CONTROLLERS,
    Metrics,
    Params,
    Tracking,
    scope_joint_index,
)

JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2")
TERM_STYLES = {
    "feedback": ("#1f77b4", "feedback"),
    "feedforward": ("#2ca02c", "feed-forward M̂q̈_d"),
    "robust": ("#d62728", "robust M̂u_r"),
    "coriolis": ("#9467bd", "Ĉq̇"),
    "gravity": ("#8c564b", "gravity ĝ"),
}


def predicted_error(
    t_s: np.ndarray, kp: float, kd: float, e0_rad: float, ed0_rad_s: float
) -> np.ndarray:
    """e(t) of ë + Kd ė + Kp e = 0 from e(t₀) = e0, ė(t₀) = ė0 (t₀ = t_s[0]), in closed form.

    With the roots r₁,₂ = (−Kd ± √(Kd² − 4Kp)) / 2 (complex when under-damped)::

        e(t) = c₁ e^(r₁ t) + c₂ e^(r₂ t),   c₁ = (ė0 − r₂ e0) / (r₁ − r₂),   c₂ = e0 − c₁
        e(t) = (e0 + (ė0 − r e0) t) e^(r t)          (critically damped, r₁ = r₂ = r = −Kd/2)
    """
    elapsed = np.asarray(t_s, dtype=float) - float(t_s[0])
    discriminant = kd * kd - 4.0 * kp
    if abs(discriminant) <= 1e-9 * kd * kd:
        r = -kd / 2.0
        return np.asarray((e0_rad + (ed0_rad_s - r * e0_rad) * elapsed) * np.exp(r * elapsed))
    root = cmath.sqrt(discriminant)
    r1, r2 = (-kd + root) / 2.0, (-kd - root) / 2.0
    c1 = (ed0_rad_s - r2 * e0_rad) / (r1 - r2)
    c2 = e0_rad - c1
    return np.asarray((c1 * np.exp(r1 * elapsed) + c2 * np.exp(r2 * elapsed)).real)


def initial_error_rate(arm: Arm, params: Params, trace_qd0: np.ndarray) -> np.ndarray:
    """ė(0) = q̇_d(0) − q̇(0) [rad/s] (the arm starts at rest, a sine's q̇_d(0) is not 0)."""
    return np.asarray(lesson_trajectory(arm, params).velocity_rad_s(0.0) - trace_qd0)


def _row(name: str, tracking: Tracking) -> str:
    return (
        f"{name[:15]:15s} {1e3 * tracking.rms_error_rad:7.2f} {1e3 * tracking.max_tool_error_m:7.2f} "
        f"{tracking.rms_torque_nm:6.1f} {tracking.chattering:8.3g} {tracking.time_at_limit_s:5.2f}"
    )


def metrics_text(run: LessonRun[Params, Metrics]) -> str:
    """The metrics (and the comparison, if run) as a small fixed-width table."""
    params, metrics = run.params, run.metrics
    lines = [
        f"Kp {params.kp:g} 1/s², Kd {params.kd_used:.3g} 1/s; PD Kp·M̂jj "
        + ", ".join(f"{k:.3g}" for k in metrics.pd_kp_nm_rad)
        + " N·m/rad",
        f"{'law':15s} {'rms e':>7s} {'tool':>7s} {'rms τ':>6s} {'chatter':>8s} {'limit':>5s}",
        f"{'':15s} {'[mrad]':>7s} {'[mm]':>7s} {'[N·m]':>6s} {'[N²m²]':>8s} {'[s]':>5s}",
        _row(f"> {params.controller}", metrics.tracking),
    ]
    lines += [
        _row(name, metrics.comparison[name]) for name in CONTROLLERS if name in metrics.comparison
    ]
    passed = sum(challenge.passed for challenge in run.challenges)
    lines.append(
        f"chatter: τ power above {CHATTER_ABOVE_HZ:g} Hz; challenges {passed}/{len(run.challenges)}"
    )
    return "\n".join(lines)


STATE_KEY = "computed_torque_report"
#: Where the status (a divergence, or that nothing was measured) starts [fraction of the table's
#: width]: right of the table's rows.
STATUS_AT = 0.56
#: The plots' foot and the height of the table's room under them [figure fraction], at text
#: scale 1 (both grow with it): the table of the four laws compared, and a divergence, fits.
PLOTS_BOTTOM = 0.318165
TABLE_HEIGHT = 0.288321


@dataclass
class _Report:
    """The persistent artists of one report figure, for one shape of report.

    Attributes:
        shape: (joints, the law's term names, whether the prediction is drawn).
    """

    shape: tuple[int, tuple[str, ...], bool]
    error_axes: Axes
    torque_axes: Axes
    errors: list[Line2D]
    predictions: list[Line2D]
    terms: list[Line2D]
    applied: Line2D
    table: Text
    status: Text
    blitted: BlittedFigure

    def is_on(self, figure: Figure) -> bool:
        return self.error_axes.figure is figure and self.error_axes in figure.axes


def set_ylabel(axes: Axes, label: str, fontsize: float = 8) -> bool:
    """``label`` on ``axes``' y axis, its unit on a second line if it is longer than the axes are
    tall (the plots are shorter and the text larger at a larger text scale), then closer to the
    tick labels; whether it was broken so."""
    text = axes.set_ylabel(label, fontsize=fontsize)
    renderer = axes.get_figure(root=True).canvas.get_renderer()  # type: ignore[union-attr]
    length_px = renderer.get_text_width_height_descent(label, text.get_fontproperties(), False)[0]
    if length_px <= axes.bbox.height or " [" not in label:
        return False
    axes.set_ylabel("\n[".join(label.rsplit(" [", 1)), fontsize=fontsize, labelpad=1)
    return True


def wrapped(text: Text, content: str, width_px: float) -> str:
    """``content``'s lines broken at spaces into lines about ``width_px`` [px] wide in ``text``'s
    font (from its mean character width there)."""
    if not content:
        return content
    renderer = text.get_figure(root=True).canvas.get_renderer()  # type: ignore[union-attr]
    font = text.get_fontproperties()
    lines = []
    for line in content.split("\n"):
        line_px = renderer.get_text_width_height_descent(line, font, False)[0]
        characters = max(10, int(len(line) * 0.95 * width_px / max(line_px, 1.0)))
        lines += textwrap.wrap(line, characters)
    return "\n".join(lines)


def _build(figure: Figure, shape: tuple[int, tuple[str, ...], bool]) -> _Report:
    """The axes, one line per trace and the legends, without data."""
    n_joints, term_names, predict = shape
    figure.clear()
    # Placed by hand (the lab's figures are constrained): the table's room below the plots holds
    # text, so it grows with the text scale (and the plots above it shrink).
    figure.set_layout_engine("none")
    scale = text_scale(figure)
    grid = figure.add_gridspec(
        2,
        1,
        **scaled_layout(figure, hspace=0.098333, left=0.075, right=0.985, top=0.955),
        bottom=PLOTS_BOTTOM * scale,
    )
    error_axes = figure.add_subplot(grid[0])
    torque_axes = figure.add_subplot(grid[1], sharex=error_axes)
    if set_ylabel(error_axes, "e = q_d − q [mrad]"):
        # The y labels take two lines (the torque's too): the left margin holds one more.
        line = 1.2 * 8 / 72 * figure.dpi / figure.bbox.width
        grid.update(left=scaled_layout(figure, left=0.075)["left"] + line)
        for axes in (error_axes, torque_axes):  # (update moves only pyplot's axes)
            axes.set_position(grid[axes is torque_axes].get_position(figure))
    plots = error_axes.get_position()
    text_axes = figure.add_axes((plots.x0, 0.0, plots.width, TABLE_HEIGHT * scale))
    errors, predictions = [], []
    for j in range(n_joints):
        color = JOINT_COLORS[j % len(JOINT_COLORS)]
        errors += error_axes.plot([], [], color=color, linewidth=1.2, label=f"joint {j + 1}")
        if predict:
            predictions += error_axes.plot(
                [], [], color=color, linewidth=1.0, linestyle="--", alpha=0.8
            )
    error_axes.axhline(0.0, color="#777777", linewidth=0.6, zorder=1)  # under the curves
    error_axes.tick_params(labelbottom=False, labelsize=7)
    error_axes.legend(loc="upper right", fontsize=6, frameon=False, ncol=min(4, n_joints))
    terms = []
    for name in term_names:
        color, label = TERM_STYLES.get(name, ("#777777", name))
        terms += torque_axes.plot([], [], color=color, linewidth=1.0, label=label)
    (applied,) = torque_axes.plot([], [], color="#111111", linewidth=1.3, label="τ applied")
    torque_axes.set_xlabel("time [s]", fontsize=8, labelpad=1)
    torque_axes.legend(loc="upper right", fontsize=6, frameon=False, ncol=3)
    torque_axes.tick_params(labelsize=7)
    text_axes.axis("off")
    # Below the torque axes' time label.
    table = text_axes.text(0.0, 0.8, "", va="top", ha="left", fontsize=6.5, family="monospace")
    # Beside the table's rows (its first line, the gains, may be long): a divergence, or that
    # nothing was measured.
    status = text_axes.text(
        STATUS_AT,
        0.8,
        "",
        va="top",
        ha="left",
        fontsize=7,
        transform=offset_copy(text_axes.transAxes, figure, y=-1.2 * 6.5, units="points"),
    )
    # The curves and the texts a run changes are drawn over a background (axes, ticks, labels,
    # legends, titles) rasterised once per view: ~3× faster than a full draw.
    # (in the order a full draw draws them: each error line, then its prediction)
    curves = [line for line in error_axes.get_lines() if line in errors or line in predictions]
    blitted = BlittedFigure(figure, [*curves, *terms, applied, table, status])
    register_blitter(figure, blitted)
    return _Report(
        shape, error_axes, torque_axes, errors, predictions, terms, applied, table, status, blitted
    )


def _show(line: Line2D, t_s: np.ndarray, values: np.ndarray) -> None:
    """One trace as its min–max envelope at the axes' resolution (every peak kept)."""
    line.set_data(*min_max_envelope(t_s, values))


def _show_errors(
    report: _Report, arm: Arm, run: LessonRun[Params, Metrics], shown: np.ndarray
) -> None:
    params, trace = run.params, run.result.trace
    error = trace.q_ref - trace.q
    t = trace.t_s[shown]
    for j, line in enumerate(report.errors):
        _show(line, t, 1e3 * error[shown, j])
    if report.predictions:
        rate = initial_error_rate(arm, params, trace.qd[0])
        for j, line in enumerate(report.predictions):
            e = predicted_error(t, params.kp, params.kd_used, error[0, j], rate[j])
            _show(line, t, 1e3 * e)
    note = " (dashed: ë + Kd ė + Kp e = 0 from e(0), ė(0))" if report.predictions else ""
    report.error_axes.set_title(
        f"{params.controller} on the {params.trajectory}{note}", fontsize=8, loc="left"
    )


def _show_torque(
    report: _Report, arm: Arm, run: LessonRun[Params, Metrics], shown: np.ndarray
) -> None:
    trace = run.result.trace
    joint = scope_joint_index(arm, run.params)
    t = trace.t_s[shown]
    for line, values in zip(report.terms, trace.terms.values(), strict=True):
        _show(line, t, values[shown, joint])
    _show(report.applied, t, trace.tau[shown, joint])
    set_ylabel(report.torque_axes, f"joint {joint + 1} torque [N·m]")


def draw_report(arm: Arm, figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """Errors, the scope joint's torque terms and the metrics table."""
    trace = run.result.trace
    drawn = len(trace) > 1
    predict = drawn and run.params.controller == "computed_torque"
    shape = (arm.n_joints, tuple(trace.terms) if drawn else (), predict)
    report = figure_state(figure).get(STATE_KEY)
    if report is None or not report.is_on(figure) or report.shape != shape:
        report = figure_state(figure)[STATE_KEY] = _build(figure, shape)
    if drawn:
        # The rest after the motion says little: show up to half a second after it.
        end = min(
            float(trace.t_s[-1]), motion_end_s(arm, run.params.trajectory, run.params.speed) + 0.5
        )
        shown = trace.t_s <= end
        _show_errors(report, arm, run, shown)
        _show_torque(report, arm, run, shown)
        # Limits rounded out to nice numbers: a slider change that keeps them keeps the
        # blitted background.
        report.error_axes.set_ylim(*_data_limits(report.errors + report.predictions))
        report.torque_axes.set_ylim(*_data_limits([*report.terms, report.applied]))
        report.error_axes.set_xlim(0.0, end)
    report.table.set_text(metrics_text(run))
    status = []
    if run.diverged and run.result.divergence is not None:
        status.append(f"diverged: {run.result.divergence.reason}")
    if not math.isfinite(run.metrics.tracking.rms_error_rad):
        status.append("not measured (diverged or too short)")
    width_px = (1.0 - STATUS_AT) * report.table.axes.bbox.width  # type: ignore[union-attr]
    report.status.set_text(wrapped(report.status, "\n".join(status), width_px))
    report.blitted.view = (
        report.error_axes.get_xlim(),
        report.error_axes.get_ylim(),
        report.torque_axes.get_ylim(),
        report.error_axes.get_title(loc="left"),
        report.torque_axes.get_ylabel(),
    )


def _data_limits(lines: list[Line2D]) -> tuple[float, float]:
    """The y view of ``lines``' data: it holds zero (errors and torques are read against it),
    each end rounded away from zero to a nice number."""
    values = [np.asarray(line.get_ydata(), dtype=float) for line in lines]
    return rounded_away_from_zero(np.concatenate(values) if values else np.zeros(0))
