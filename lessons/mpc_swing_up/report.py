"""The swing-up's report: the angle with a few of the MPC's predictions, the torque against its
limit, and every solve's wall time against the MPC period."""

from __future__ import annotations

import math
import textwrap
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lab.lesson import LessonRun
from lab.plots.render import text_scale
from lab.sim.trace import Trace

#: Predictions drawn on the angle panel (evenly spread over the swing-up).
PREDICTIONS_SHOWN = 4
PREDICTION_COLOR = "#1f77b4"
ANGLE_COLOR = "#ff7f0e"
#: The angle panel's title wraps at this many characters at text scale 1 (fewer at a larger
#: one: the same width of larger text).
TITLE_CHARACTERS = 120


def draw_report(figure: Figure, run: LessonRun[Any, Any]) -> None:
    """Angle and predictions, torque with its limit, solve times against the period."""
    figure.clear()
    grid = figure.add_gridspec(2, 2, height_ratios=(1.2, 1.0))
    angle_axes = figure.add_subplot(grid[0, :])
    torque_axes = figure.add_subplot(grid[1, 0])
    solve_axes = figure.add_subplot(grid[1, 1])
    trace, metrics = run.result.trace, run.metrics
    _angle_panel(angle_axes, trace, metrics)
    _torque_panel(torque_axes, trace, run.params.torque_limit_nm, metrics.gravity_torque_nm)
    _solve_panel(solve_axes, trace, metrics.solve)
    passed = sum(challenge.passed for challenge in run.challenges)
    title = f"{metrics.message} · challenges {passed}/{len(run.challenges)}"
    title += " · diverged" if run.diverged else ""
    angle_axes.set_title(
        "\n".join(textwrap.wrap(title, int(TITLE_CHARACTERS / text_scale(figure)))),
        fontsize=8,
        loc="left",
    )


def _angle_panel(axes: Axes, trace: Trace, metrics: Any) -> None:
    t, q = trace.t_s, trace.q[:, 0]
    for upright in (-180.0, 180.0):
        axes.axhline(upright, color="0.6", linestyle="--", linewidth=0.9)
    axes.plot(t, np.degrees(q), color=ANGLE_COLOR, linewidth=1.6, label="joint angle")
    solved = np.flatnonzero(trace.signals["solved"][:, 0] > 0) if len(t) else np.zeros(0, int)
    end = metrics.time_to_upright_s if metrics.reached_upright else t[-1] if len(t) else 0.0
    shown = [k for k in solved if t[k] <= end]
    period_s = metrics.solve.period_ms / 1000.0
    for n, k in enumerate(shown[:: max(1, len(shown) // PREDICTIONS_SHOWN)][:PREDICTIONS_SHOWN]):
        predicted = trace.signals["predicted_q"][k]
        times = t[k] + period_s * np.arange(predicted.size)
        axes.plot(
            times,
            np.degrees(predicted),
            color=PREDICTION_COLOR,
            linewidth=1.0,
            alpha=0.75,
            linestyle=":",
            label="MPC prediction at a solve" if n == 0 else None,
        )
        axes.plot(times[0], np.degrees(predicted[0]), "o", color=PREDICTION_COLOR, markersize=3)
    if metrics.reached_upright:
        axes.axvline(metrics.time_to_upright_s, color="#2ca02c", linewidth=1.0)
    axes.set_xlim(0.0, max(float(t[-1]) if len(t) else 1.0, 0.1))
    axes.set_xlabel("time [s]", fontsize=8)
    axes.set_ylabel("angle [deg] (±180 upright)", fontsize=8)
    axes.legend(loc="lower right", fontsize=7, frameon=False)
    axes.tick_params(labelsize=7)


def _torque_panel(axes: Axes, trace: Trace, limit_nm: float, gravity_torque_nm: float) -> None:
    axes.plot(trace.t_s, trace.tau[:, 0], color="#111111", linewidth=1.2, label="τ")
    for sign in (1, -1):
        axes.axhline(sign * limit_nm, color="#d62728", linestyle=":", linewidth=1.0)
        axes.axhline(sign * gravity_torque_nm, color="0.5", linestyle="--", linewidth=0.8)
    axes.set_title(
        f"torque: dotted ±τ_max = {limit_nm:g} N·m,\ndashed ±m g l = {gravity_torque_nm:.2f} N·m",
        fontsize=8,
        loc="left",
    )
    axes.set_xlabel("time [s]", fontsize=8)
    axes.set_ylabel("τ [N·m]", fontsize=8)
    axes.tick_params(labelsize=7)


def _solve_panel(axes: Axes, trace: Trace, solve: Any) -> None:
    solved = trace.signals["solved"][:, 0] > 0 if len(trace) else np.zeros(0, bool)
    times_ms = trace.signals["solve_time_s"][solved, 0] * 1000.0
    failed = trace.signals["fallback"][solved, 0] > 0
    t = trace.t_s[solved]
    axes.plot(t, times_ms, marker="o", markersize=2.5, linestyle="none", color=PREDICTION_COLOR)
    if np.any(failed):
        axes.plot(t[failed], times_ms[failed], "x", color="#d62728", label="fell back")
        axes.legend(loc="upper right", fontsize=7, frameon=False)
    axes.axhline(solve.period_ms, color="#d62728", linestyle="--", linewidth=1.0)
    top = max(solve.period_ms, float(np.max(times_ms)) if times_ms.size else 0.0)
    axes.set_ylim(0.0, 1.15 * top)
    median = "n/a" if math.isnan(solve.median_ms) else f"{solve.median_ms:.1f}"
    axes.set_title(
        # Two lines of even length: the times are measured, so their digits vary with the
        # machine's load; one line of all three passed the image's edge at the projector's scale.
        f"solve time [ms]: median {median}, p99 {solve.p99_ms:.1f},\n"
        f"max {solve.max_ms:.1f}; period {solve.period_ms:g} (dashed): {solve.overruns} overran",
        fontsize=8,
        loc="left",
    )
    axes.set_xlabel("time [s]", fontsize=8)
    axes.set_ylabel("solve [ms]", fontsize=8)
    axes.tick_params(labelsize=7)
