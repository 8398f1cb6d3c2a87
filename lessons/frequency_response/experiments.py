"""The frequency-response lesson's one-button experiment: a chirp on the arm, measured against
the model's Bode and Nyquist charts."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from lab.analysis.chirp import log_bands_hz
from lab.errors import LabError
from lab.lesson import Experiment, ExperimentResult
from lab.plots.bode import bode_layout, draw_nyquist, heading
from lab.results import to_json
from lab.sim.simulation import ProgressCallback
from lessons.frequency_response.model import (
    POINTS_PER_DECADE,
    Params,
    cached_margins,
    chirp_of,
    chirp_points,
    loop_of,
    measure_chirp,
    t_at_dc_db,
)
from lessons.frequency_response.report import draw_bode_pair


def _chirp_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    if not cached_margins(loop_of(params)).stable:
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
    margins = cached_margins(loop_of(params))
    gain_error = max((abs(pt.gain_db - pt.model_gain_db) for pt in good), default=math.nan)
    phase_error = max((abs(pt.phase_deg - pt.model_phase_deg) for pt in good), default=math.nan)
    bandwidth = dense.closed_loop_bandwidth_hz(t_at_dc_db(params))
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
    draw_bode_pair(axes["magnitude"], axes["phase"], params, measured)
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
