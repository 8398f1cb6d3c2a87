"""The frequency-response lesson's report: the Bode chart beside the step."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lab.analysis.chirp import FrequencyResponseEstimate
from lab.lesson import (
    LessonRun,
)
from lab.plots.bode import (
    BodeCurve,
    bode_layout,
    draw_bode,
    heading,
)
from lab.plots.step_response import settled_note, settling_text
from lessons.frequency_response.model import (
    CHART_RANGE_HZ,
    STEP_TIME_S,
    Metrics,
    Params,
    cached_margins,
    chart_grid_hz,
    loop_of,
    model_step,
)

# -- the report ----------------------------------------------------------------------------------


def _curves(params: Params) -> list[BodeCurve]:
    grid = chart_grid_hz()
    omega = 2 * np.pi * grid
    loop = loop_of(params)
    return [
        BodeCurve(grid, loop.open_loop(omega), "L, sampled model"),
        BodeCurve(
            grid, loop_of(params, sampled=False).open_loop(omega), "L, textbook", "0.45", "--"
        ),
        BodeCurve(grid, loop.closed_loop(omega), "T (closed loop)", "#2ca02c", ":"),
    ]


def draw_bode_pair(
    magnitude: Axes, phase: Axes, params: Params, measured: FrequencyResponseEstimate | None
) -> None:
    curves = _curves(params)
    margins = cached_margins(loop_of(params))
    draw_bode(magnitude, phase, curves[:2], margins, measured)
    t = curves[2]
    with np.errstate(divide="ignore"):  # |T| = 0 without gains
        t_db = 20 * np.log10(np.abs(t.response))
    magnitude.semilogx(
        t.frequency_hz,
        t_db,
        color=t.color,
        ls=t.linestyle,
        lw=1.4,
        label=t.label,
    )
    if math.isfinite(margins.bandwidth_hz):
        magnitude.plot(
            [margins.bandwidth_hz],
            [-3.0],
            "v",
            color=t.color,
            ms=6,
            label=f"bandwidth {margins.bandwidth_hz:.3g} Hz",
        )
    magnitude.set_ylim(-80, 60)
    phase.set_ylim(-450, 0)
    phase.set_yticks([-450, -360, -270, -180, -90, 0])
    magnitude.set_xlim(*CHART_RANGE_HZ)
    magnitude.legend(loc="lower left", fontsize=6.5)


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """The open-loop Bode chart with its margins, beside the step on the sim (model dashed)."""
    p, m, trace = run.params, run.metrics, run.result.trace
    axes = bode_layout(figure, "step")
    margins, step_metrics = m.margins, m.step
    draw_bode_pair(axes["magnitude"], axes["phase"], p, m.chirp.estimate)
    heading(
        axes["magnitude"],
        f"PM {margins.phase_margin_deg:.1f}° @ {margins.gain_crossover_hz:.3g} Hz, "
        f"GM {margins.gain_margin_db:.1f} dB @ {margins.phase_crossover_hz:.3g} Hz",
    )
    step = axes["step"]
    q0 = p.operating_angle_rad
    step.plot(trace.t_s, np.degrees(trace.q_ref[:, 0] - q0), "k--", lw=0.9, label="reference")
    step.plot(
        trace.t_s, np.degrees(trace.q[:, 0] - q0), color="#ff7f0e", lw=1.4, label="sim q − q0"
    )
    after = trace.t_s >= STEP_TIME_S
    if np.any(after):
        model = model_step(p, int(np.count_nonzero(after)))
        step.plot(
            trace.t_s[after], np.degrees(model), color="#1f77b4", ls=":", lw=1.4, label="model"
        )
    step.set_xlabel("time [s]")
    step.set_ylabel("angle from q0 [deg]")
    heading(step, f"step of {math.degrees(p.step_rad):.2g}° on the sim")
    step.legend(loc="lower right", fontsize=7)
    passed = all(c.passed for c in run.challenges)
    lines = [
        f"overshoot  sim {step_metrics.overshoot_pct:.1f} %  model {m.model_overshoot_pct:.1f} %",
        f"settling   {settling_text(step_metrics, '.2f')}{settled_note(step_metrics)}",
        f"bandwidth  {margins.bandwidth_hz:.2f} Hz (−3 dB of T)",
        f"crossover  {margins.gain_crossover_hz:.2f} Hz",
        f"closed loop {'stable' if margins.stable else 'UNSTABLE'}",
        f"challenge  {'PASSED' if passed else 'not yet'}",
    ]
    step.text(0.97, 0.6, "\n".join(lines), transform=step.transAxes, ha="right", va="top", ma="left",
              fontsize=7, family="monospace", bbox={"fc": "white", "ec": "0.8", "alpha": 0.85})  # fmt: skip
