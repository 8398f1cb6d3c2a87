"""The report: q against the model's q_m, the tracking error, every adaptive gain against its
matching value (from the true plant), and V(t)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lab.controllers.mrac import GAIN_NAMES
from lab.lesson import LessonRun
from lessons.mrac.metrics import Adaptation, Metrics, adaptation
from lessons.mrac.model import Params

GAIN_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")


def _small(axes: Axes, ylabel: str) -> None:
    axes.set_ylabel(ylabel, fontsize=7)
    axes.tick_params(labelsize=6)


def _draw_angles(axes: Axes, run: LessonRun[Params, Metrics], adapted: Adaptation) -> None:
    trace = run.result.trace
    index = np.searchsorted(trace.t_s, adapted.t_s)
    t_s, r, q = adapted.t_s, trace.q_ref[index, 0], trace.q[index, 0]
    axes.plot(t_s, np.degrees(r), color="0.6", linewidth=0.8, label="r")
    axes.plot(t_s, np.degrees(adapted.q_model), "--", color="0.2", linewidth=1.0, label="model q_m")
    axes.plot(t_s, np.degrees(q), color="#ff7f0e", linewidth=1.2, label="q")
    _small(axes, "angle [deg]")
    axes.legend(loc="lower right", fontsize=6, frameon=False, ncol=3)
    axes.set_title(f"MRAC, γ = {run.params.gamma:.3g}, reference: {run.params.reference}",
                   fontsize=8, loc="left")  # fmt: skip


def _draw_error(axes: Axes, run: LessonRun[Params, Metrics], adapted: Adaptation) -> None:
    axes.plot(adapted.t_s, 1e3 * adapted.error[:, 0], color="#9467bd", linewidth=1.0)
    axes.axhline(0.0, color="0.5", linewidth=0.5)
    metrics = run.metrics
    axes.set_title(
        f"e = q − q_m: RMS (2nd half) {1e3 * metrics.rms_error_rad:.2f} mrad, "
        f"max {1e3 * metrics.max_error_rad:.1f} mrad",
        fontsize=7, loc="left",
    )  # fmt: skip
    _small(axes, "e [mrad]")


def _draw_gains(axes: Axes, adapted: Adaptation) -> None:
    for k, name in enumerate(GAIN_NAMES):
        color = GAIN_COLORS[k]
        axes.plot(adapted.t_s, adapted.gains[:, k], color=color, linewidth=1.1, label=name)
        axes.plot(adapted.t_s, adapted.matching[:, k], "--", color=color, linewidth=0.9)
    axes.set_title("adaptive gains k̂ (solid) and matching k* of the true plant (dashed)",
                   fontsize=7, loc="left")  # fmt: skip
    axes.legend(loc="upper left", fontsize=6, frameon=False, ncol=4, bbox_to_anchor=(0.0, 1.0))
    low, high = axes.get_ylim()
    axes.set_ylim(low, high + 0.25 * (high - low))  # room for the legend above the lines
    _small(axes, "gain")
    axes.set_xlabel("time [s]", fontsize=7)


def _draw_lyapunov(axes: Axes, run: LessonRun[Params, Metrics], adapted: Adaptation) -> None:
    values = np.maximum(adapted.lyapunov, 1e-12)
    axes.semilogy(adapted.t_s, values, color="#111111", linewidth=1.1)
    params = run.params
    if params.payload_kg > 0 and params.payload_at_s <= adapted.t_s[-1]:
        axes.axvline(params.payload_at_s, color="#d62728", linewidth=0.8, linestyle=":")
    metrics = run.metrics
    axes.set_title(
        f"V(t): largest rise {100 * metrics.lyapunov_rise:.2g} % of V(0); "
        f"ρ = {metrics.discrete_margin:.2g} (< 1)",
        fontsize=7, loc="left",
    )  # fmt: skip
    _small(axes, "V")
    axes.tick_params(which="both", labelsize=6)
    axes.set_xlabel("time [s]", fontsize=7)


#: At most this many samples per line: a 20 s run has 20 000, a report 800 px wide shows fewer.
MAX_POINTS = 2000


def thinned(adapted: Adaptation) -> Adaptation:
    """Every k-th sample (k so that at most MAX_POINTS remain; the last sample kept)."""
    stride = max(1, -(-len(adapted.t_s) // MAX_POINTS))
    index = np.unique(np.append(np.arange(0, len(adapted.t_s), stride), len(adapted.t_s) - 1))
    return Adaptation(
        adapted.t_s[index],
        adapted.error[index],
        adapted.gains[index],
        adapted.matching[index],
        adapted.lyapunov[index],
        adapted.q_model[index],
    )


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """Four panels: q and q_m, the error, the gains against k*, V(t)."""
    figure.clear()  # the server reuses one figure per lesson
    # Placed by hand: a layout engine costs more than the drawing.
    figure.set_layout_engine("none")
    grid = figure.add_gridspec(
        2, 2, left=0.075, right=0.985, top=0.94, bottom=0.09, hspace=0.32, wspace=0.2
    )
    angle_axes = figure.add_subplot(grid[0, 0])
    error_axes = figure.add_subplot(grid[0, 1], sharex=angle_axes)
    gain_axes = figure.add_subplot(grid[1, 0], sharex=angle_axes)
    lyapunov_axes = figure.add_subplot(grid[1, 1], sharex=angle_axes)
    trace = run.result.trace
    if len(trace) < 4 or "gains" not in trace.signals:
        angle_axes.set_title("not measured (too short)", fontsize=8, loc="left")
        return
    adapted = thinned(adaptation(run.params, trace))
    _draw_angles(angle_axes, run, adapted)
    _draw_error(error_axes, run, adapted)
    _draw_gains(gain_axes, adapted)
    _draw_lyapunov(lyapunov_axes, run, adapted)
    if run.diverged and run.result.divergence is not None:
        figure.suptitle(f"diverged: {run.result.divergence.reason}", fontsize=8, color="#d62728")
