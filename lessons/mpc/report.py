"""The report: angle and torque with the limits, LQR-clipped against MPC on the same step, the
predictions against what happened, the solve times against the period, and the horizon sweep."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lab.lesson import LessonRun
from lessons.mpc.metrics import Metrics, solve_times_s
from lessons.mpc.model import DISTURBANCE_TIME_S, STEP_TIME_S, Params

COLORS = {"mpc": "#1f77b4", "lqr_clipped": "#ff7f0e"}
LIMIT_COLOR = "#d62728"
PREDICTION_COLOR = "#2ca02c"


def _small(axes: Axes) -> None:
    axes.tick_params(labelsize=7)
    axes.grid(True, alpha=0.3)


def _draw_angles(axes: Axes, run: LessonRun[Params, Metrics]) -> None:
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
        f"{name} {1e3 * outcome.max_angle_violation_rad:.0f}"
        for name, outcome in comparison.items()
        if math.isfinite(outcome.max_angle_violation_rad)
    )
    axes.set_title(
        f"angle (dotted: ±{params.angle_max_rad:g} rad limit); past it [mrad]: {violations}",
        fontsize=8,
        loc="left",
    )
    _small(axes)


def _draw_torques(axes: Axes, run: LessonRun[Params, Metrics]) -> None:
    params, metrics = run.params, run.metrics
    for name, trace in metrics.comparison_traces.items():
        width = 1.4 if name == params.controller else 0.9
        axes.plot(trace.t_s, trace.tau[:, 0], color=COLORS[name], linewidth=width, label=name)
    for sign in (1, -1):
        axes.axhline(sign * params.torque_limit_nm, color=LIMIT_COLOR, linestyle=":", linewidth=1.0)
    axes.axvline(DISTURBANCE_TIME_S, color="#777777", linewidth=0.8, alpha=0.6)
    axes.set_ylabel("τ₁ [N·m]", fontsize=8)
    axes.set_xlabel("time [s]", fontsize=8)
    axes.set_title(
        f"torque (dotted: ±{params.torque_limit_nm:g} N·m); grey: {params.disturbance_nm:g} N·m "
        f"disturbance from {DISTURBANCE_TIME_S:g} s",
        fontsize=8,
        loc="left",
    )
    _small(axes)


def _draw_solve_times(axes: Axes, run: LessonRun[Params, Metrics]) -> None:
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
        axes.set_ylim(max(1e-3, 0.5 * float(times.min())) if times.size else 1e-2, 3 * period_ms)
    axes.set_title(
        f"MPC solve time per step [ms] against the {period_ms:g} ms period (dotted)\n"
        f"median {outcome.solve_time_median_ms:.2f}, p99 {outcome.solve_time_p99_ms:.2f}, "
        f"max {outcome.solve_time_max_ms:.1f}; fallbacks {outcome.fallbacks}",
        fontsize=7,
        loc="left",
    )
    _small(axes)


def _draw_sweep(axes: Axes, run: LessonRun[Params, Metrics]) -> None:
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
        return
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
    axes.set_title(
        "horizon sweep: cost (blue), past the limit (red); grey: this N", fontsize=7, loc="left"
    )
    _small(axes)


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """The four panels (the figure is cleared: the server reuses one figure per lesson)."""
    figure.clear()
    figure.set_layout_engine("none")
    grid = figure.add_gridspec(
        2,
        2,
        width_ratios=(1.35, 1.0),
        left=0.07,
        right=0.93,
        top=0.9,
        bottom=0.09,
        hspace=0.32,
        wspace=0.28,
    )
    angle_axes = figure.add_subplot(grid[0, 0])
    torque_axes = figure.add_subplot(grid[1, 0], sharex=angle_axes)
    solve_axes = figure.add_subplot(grid[0, 1])
    sweep_axes = figure.add_subplot(grid[1, 1])
    if run.metrics.comparison_traces:
        _draw_angles(angle_axes, run)
        _draw_torques(torque_axes, run)
        _draw_solve_times(solve_axes, run)
    _draw_sweep(sweep_axes, run)
    params, metrics = run.params, run.metrics
    passed = sum(c.passed for c in run.challenges)
    diverged = "  DIVERGED" if run.diverged else ""
    figure.suptitle(
        f"{params.controller} on the {params.plant}: N = {params.horizon_steps:g} × "
        f"{metrics.control_period_ms:g} ms, step at {STEP_TIME_S:g} s to {params.target_rad:g} "
        f"rad · challenges {passed}/{len(run.challenges)}{diverged}",
        fontsize=8,
        x=0.01,
        ha="left",
    )
