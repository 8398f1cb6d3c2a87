"""The report: the tracking error, every estimate against MuJoCo's truth, ‖s‖, and a table of
the estimates and of both controllers' errors on the same run."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from lab.lesson import LessonRun
from lab.plots.parameter_estimates import draw_parameter_estimates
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


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    figure.clear()
    figure.set_layout_engine("none")
    grid = figure.add_gridspec(
        3,
        2,
        width_ratios=(1.45, 1.0),
        hspace=0.12,
        wspace=0.05,
        left=0.075,
        right=0.995,
        top=0.96,
        bottom=0.08,
    )
    error_axes = figure.add_subplot(grid[0, 0])
    estimate_axes = figure.add_subplot(grid[1, 0], sharex=error_axes)
    s_axes = figure.add_subplot(grid[2, 0], sharex=error_axes)
    text_axes = figure.add_subplot(grid[:, 1])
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
        s_axes.set_ylabel("‖s‖ [rad/s]", fontsize=8)
        s_axes.set_xlabel("time [s]", fontsize=8, labelpad=1)
        for axes in (error_axes, estimate_axes, s_axes):
            axes.tick_params(labelsize=7)
        for axes in (error_axes, estimate_axes):
            axes.tick_params(labelbottom=False)
    text_axes.axis("off")
    text = metrics_text(run)
    if run.diverged and run.result.divergence is not None:
        text = f"diverged: {run.result.divergence.reason}\n" + text
    text_axes.text(0.02, 0.98, text, va="top", ha="left", fontsize=6.5, family="monospace")
    if not math.isfinite(run.metrics.tracking.rms_error_rad):
        text_axes.set_title("not measured (diverged or too short)", fontsize=7, loc="left")
