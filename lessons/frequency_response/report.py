"""The frequency-response lesson's report (Bode chart beside the step) and its chirp
experiment."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lab.analysis.chirp import FrequencyResponseEstimate, log_bands_hz
from lab.errors import LabError
from lab.lesson import (
    Experiment,
    ExperimentResult,
    LessonRun,
)
from lab.plots.bode import (
    BodeCurve,
    bode_layout,
    draw_bode,
    draw_nyquist,
    heading,
)
from lab.results import to_json
from lab.sim.simulation import ProgressCallback

#: Control period h [s].
from lessons.frequency_response.model import (
    CHART_RANGE_HZ,
    POINTS_PER_DECADE,
    STEP_TIME_S,
    Metrics,
    Params,
    _chart_grid,
    _margins,
    _t_at_dc_db,
    chirp_of,
    chirp_points,
    loop_of,
    measure_chirp,
    model_step,
)

# -- the report ----------------------------------------------------------------------------------


def _curves(params: Params) -> list[BodeCurve]:
    grid = _chart_grid()
    omega = 2 * np.pi * grid
    loop = loop_of(params)
    return [
        BodeCurve(grid, loop.open_loop(omega), "L, sampled model"),
        BodeCurve(
            grid, loop_of(params, sampled=False).open_loop(omega), "L, textbook", "0.45", "--"
        ),
        BodeCurve(grid, loop.closed_loop(omega), "T (closed loop)", "#2ca02c", ":"),
    ]


def _draw_bode_pair(
    magnitude: Axes, phase: Axes, params: Params, measured: FrequencyResponseEstimate | None
) -> None:
    curves = _curves(params)
    margins = _margins(loop_of(params))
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
    _draw_bode_pair(axes["magnitude"], axes["phase"], p, m.chirp.estimate)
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
        f"settling   {step_metrics.settling_time_s:.2f} s"
        if math.isfinite(step_metrics.settling_time_s)
        else "settling   —",
        f"bandwidth  {margins.bandwidth_hz:.2f} Hz (−3 dB of T)",
        f"crossover  {margins.gain_crossover_hz:.2f} Hz",
        f"closed loop {'stable' if margins.stable else 'UNSTABLE'}",
        f"challenge  {'PASSED' if passed else 'not yet'}",
    ]
    step.text(0.97, 0.6, "\n".join(lines), transform=step.transAxes, ha="right", va="top", ma="left",
              fontsize=7, family="monospace", bbox={"fc": "white", "ec": "0.8", "alpha": 0.85})  # fmt: skip


# -- the experiment ------------------------------------------------------------------------------


def _chirp_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    if not _margins(loop_of(params)).stable:
        raise LabError(
            "the closed loop is unstable (see the margins in the report): a chirp cannot "
            "measure it; lower Kp or Ki, or add Kd, first"
        )
    progress(0.02)
    chirp = chirp_of(params)
    frequencies = log_bands_hz(chirp.start_hz, chirp.stop_hz, POINTS_PER_DECADE)
    estimate, dense, deviation = measure_chirp(
        params, frequencies, lambda x: progress(0.02 + 0.95 * x)
    )
    points = chirp_points(params, estimate)
    good = [pt for pt in points if pt.good]
    margins = _margins(loop_of(params))
    gain_error = max((abs(pt.gain_db - pt.model_gain_db) for pt in good), default=math.nan)
    phase_error = max((abs(pt.phase_deg - pt.model_phase_deg) for pt in good), default=math.nan)
    bandwidth = dense.closed_loop_bandwidth_hz(_t_at_dc_db(params))
    summary = {
        "points": len(points),
        "good_points": len(good),
        "max_gain_error_db": gain_error,
        "max_phase_error_deg": phase_error,
        "bandwidth_hz": bandwidth,
        "model_bandwidth_hz": margins.bandwidth_hz,
        "max_deviation_rad": deviation,
    }
    markdown = (
        f"{len(good)} of {len(points)} points have good coherence; on them the measured loop "
        f"gain is within **{gain_error:.2f} dB** and **{phase_error:.1f}°** of the model. "
        f"Measured closed-loop bandwidth **{bandwidth:.3g} Hz** (model {margins.bandwidth_hz:.3g} Hz); "
        f"the arm stayed within {math.degrees(deviation):.2g}° of q0."
    )
    progress(1.0)
    return ExperimentResult(to_json(summary), markdown, {"params": params, "estimate": estimate})


def _chirp_draw(figure: Figure, result: ExperimentResult) -> None:
    params, measured = result.data["params"], result.data["estimate"]
    axes = bode_layout(figure, "nyquist")
    _draw_bode_pair(axes["magnitude"], axes["phase"], params, measured)
    heading(axes["magnitude"], "chirp on the arm: measured L over the model")
    grid = np.geomspace(0.01, 400.0, 1500)
    draw_nyquist(axes["nyquist"], loop_of(params).open_loop(2 * np.pi * grid), measured, radius=2.5)


EXPERIMENTS = (
    Experiment(
        "chirp_on_the_arm",
        "Chirp on the arm",
        "A sine sweep added to the torque command while the PID holds q0; the loop gain L is "
        "estimated with the sweep as the instrument (L = −S_dc/S_du) and drawn over the model. "
        "Hollow points are flagged: poor coherence, or swept past too fast.",
        _chirp_run,
        _chirp_draw,
    ),
)
