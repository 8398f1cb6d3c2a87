"""The pole-placement lesson's report: the step, the torque and the observer's estimate
beside the linear prediction."""

from __future__ import annotations

import math
from typing import cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lab.controllers.state_feedback import EstimateHistory
from lab.lesson import LessonRun
from lab.plots.pole_map import draw_pole_map
from lab.plots.render import register_blitter
from lab.plots.step_response import settled_note, settling_text
from lab.sim.assets import load_model
from lab.sim.trace import Trace
from lessons.pole_placement.model import (
    MODEL_FILE,
    FloatArray,
    Metrics,
    Params,
    Prediction,
    design,
    linear_prediction,
    recorded_estimate,
)

# -- report ----------------------------------------------------------------------------------------

SIM_COLOR, PREDICTION_COLOR, ESTIMATE_COLOR = "#ff7f0e", "#1f77b4", "#2ca02c"


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """Step response with its linear prediction, torque, pole map, and the velocity estimate."""
    register_blitter(figure, None)  # drawn in full: no blitted background applies
    figure.clear()
    params, metrics, trace = run.params, run.metrics, run.result.trace
    plan = design(load_model(MODEL_FILE), params)
    prediction = linear_prediction(plan, params, trace.t_s)
    history = recorded_estimate(trace)
    left, right = figure.subfigures(1, 2, squeeze=False, width_ratios=(1.35, 1.0))[0]
    angle_axes, torque_axes = left.subplots(2, 1, sharex=True)
    _draw_angle(angle_axes, trace, prediction, history)
    _draw_torque(torque_axes, trace, prediction, params.torque_limit_nm)
    angle_axes.text(
        0.99,
        0.04,
        "\n".join(_notes(run)),
        transform=angle_axes.transAxes,
        ha="right",
        va="bottom",
        fontsize=6,
        family="monospace",
        bbox={"boxstyle": "round", "facecolor": "white", "alpha": 0.85, "edgecolor": "0.8"},
    )
    poles_figure, estimate_figure = right.subfigures(2, 1, squeeze=False, height_ratios=(1.2, 1.0))[
        :, 0
    ]
    draw_pole_map(
        cast(Figure, poles_figure),  # a SubFigure draws like a Figure
        [complex(*p) for p in metrics.open_loop_poles],
        [complex(*p) for p in metrics.closed_loop_poles],
        [complex(*p) for p in metrics.observer_poles],
        title=f"poles at q0 = {params.q0_rad:g} rad",
    )
    _draw_velocity(estimate_figure.subplots(), trace, history)


def _draw_angle(axes: Axes, trace: Trace, prediction: Prediction, history: EstimateHistory) -> None:
    axes.plot(trace.t_s, trace.q_ref[:, 0], color="0.45", ls="--", lw=1.0, label="reference")
    axes.plot(trace.t_s, trace.q[:, 0], color=SIM_COLOR, lw=1.8, label="sim q")
    axes.plot(prediction.t_s, prediction.q, color=PREDICTION_COLOR, ls="--", lw=1.2, label="linear")
    axes.plot(history.t_s, history.x_hat[:, 0], color=ESTIMATE_COLOR, ls=":", lw=1.2, label="q̂")
    shown = np.concatenate([trace.q[:, 0], trace.q_ref[:, 0], prediction.q, history.x_hat[:, 0]])
    if shown.size:  # explicit limits: autoscaled ticks can outgrow the constrained layout's margin
        low, high = float(np.min(shown)), float(np.max(shown))
        pad = 0.08 * (high - low) + 1e-3
        axes.set_ylim(low - pad, high + pad)
    axes.set_ylabel("angle [rad]")
    axes.grid(True, alpha=0.3)
    axes.legend(fontsize=7, ncol=4, loc="lower left", bbox_to_anchor=(0.0, 1.0), frameon=False)


def _draw_torque(axes: Axes, trace: Trace, prediction: Prediction, torque_limit_nm: float) -> None:
    axes.plot(trace.t_s, trace.tau[:, 0], color="black", lw=1.0, label="sim τ")
    axes.plot(
        prediction.t_s, prediction.tau, color=PREDICTION_COLOR, ls="--", lw=1.2, label="linear"
    )
    low, high = _torque_view(trace.tau[:, 0], prediction.tau, torque_limit_nm)
    for limit in (torque_limit_nm, -torque_limit_nm):
        if low <= limit <= high:
            axes.axhline(limit, color="0.5", ls=":", lw=1.0)
    axes.set_ylim(low, high)
    axes.set_ylabel("torque [N·m]")
    axes.set_xlabel("time [s]")
    axes.grid(True, alpha=0.3)
    axes.legend(fontsize=7, ncol=2, loc="lower left", bbox_to_anchor=(0.0, 1.0), frameon=False)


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


def _draw_velocity(axes: Axes, trace: Trace, history: EstimateHistory) -> None:
    axes.plot(trace.t_s, trace.qd[:, 0], color=SIM_COLOR, lw=1.4, label="true q̇")
    axes.plot(history.t_s, history.x_hat[:, 1], color=ESTIMATE_COLOR, lw=0.9, label="estimate q̂̇")
    axes.set_xlabel("time [s]")
    axes.set_ylabel("velocity [rad/s]")
    axes.grid(True, alpha=0.3)
    axes.legend(fontsize=7, ncol=2, loc="lower left", bbox_to_anchor=(0.0, 1.0), frameon=False)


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
