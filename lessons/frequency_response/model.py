"""The frequency-response lesson's parameters, metrics, loop model and chirp measurement
(the narrative is in :mod:`lessons.frequency_response`)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from lab.analysis.chirp import Chirp, FrequencyResponseEstimate, estimate_loop, log_bands_hz
from lab.analysis.chirp_experiment import run_chirp
from lab.analysis.frequency_response import (
    LoopMargins,
    LoopModel,
    PidModel,
    joint_model,
    loop_margins,
)
from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.controllers.pid import PidGains, PidOptions
from lab.lesson import joint_step_keys
from lab.parameters import choice, slider, toggle
from lab.plots.bode import (
    BodeCurve,
    unwrapped_phase_deg,
)
from lab.results import flattened
from lab.sim.simulation import ProgressCallback, SimulationResult
from lab.tuning import JointPlant

#: Control period h [s].

DT_S = 0.001
#: The reference steps at this time [s] of a run.
STEP_TIME_S = 0.2
#: The challenge: PM [deg], GM [dB], closed-loop bandwidth [Hz].
PM_GOAL_DEG = 45.0
GM_GOAL_DB = 6.0
BANDWIDTH_GOAL_HZ = 5.0
#: The sim's overshoot must agree with the model's within this [percentage points].
OVERSHOOT_AGREEMENT_PCT = 5.0
#: Frequencies at which ``--json`` reports the chirp estimate [Hz].
REPORT_FREQUENCIES_HZ = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
#: Chirp points per decade in the experiment's chart, and for the bandwidth estimate.
POINTS_PER_DECADE = 10
BANDWIDTH_POINTS_PER_DECADE = 30
#: The Bode chart's frequency range [Hz].
CHART_RANGE_HZ = (0.05, 200.0)


@dataclass(frozen=True)
class Params:
    """The frequency-response lesson's parameters."""

    kp: float = slider(
        40.0, low=0.0, high=300.0, step=1.0, unit="N·m/rad", label="Kp",
        help="Proportional gain: lifts the whole magnitude curve", group="Controller",
    )  # fmt: skip
    ki: float = slider(
        20.0, low=0.0, high=500.0, step=1.0, unit="N·m/(rad·s)", label="Ki",
        help="Integral gain: lifts the low frequencies, costs phase there", group="Controller",
    )  # fmt: skip
    kd: float = slider(
        2.0, low=0.0, high=10.0, step=0.05, unit="N·m·s/rad", label="Kd",
        help="Derivative gain: adds phase (lead) around the crossover", group="Controller",
    )  # fmt: skip
    derivative_cutoff_hz: float = slider(
        50.0, low=2.0, high=200.0, step=1.0, unit="Hz", label="derivative filter cutoff",
        help="First-order filter on the D term: lower = smoother, but less phase lead",
        group="Controller",
    )  # fmt: skip
    operating_angle_rad: float = slider(
        0.5, low=0.0, high=1.57, step=0.01, unit="rad", label="operating angle",
        help="Angle q0 the joint is held about (0 hangs down, 1.57 horizontal)", group="Plant",
    )  # fmt: skip
    actuator_lag_s: float = slider(
        0.01, low=0.0, high=0.05, step=0.001, unit="s", label="actuator lag",
        help="Time constant T_a of the motor's first-order lag", group="Plant",
    )  # fmt: skip
    measurement_delay_s: float = slider(
        0.005, low=0.0, high=0.03, step=0.001, unit="s", label="measurement delay",
        help="The angle is measured this late (whole 1 ms periods)", group="Plant",
    )  # fmt: skip
    step_rad: float = slider(
        0.02, low=0.005, high=0.2, step=0.005, unit="rad", label="step",
        help="Closed-loop step about q0 shown beside the Bode chart", group="Plant",
    )  # fmt: skip
    chirp_amplitude_nm: float = slider(
        0.2, low=0.01, high=2.0, step=0.01, unit="N·m", label="chirp amplitude",
        help="Amplitude of the sweep added to the torque command", group="Chirp",
    )  # fmt: skip
    chirp_start_hz: float = slider(
        0.2, low=0.1, high=10.0, step=0.1, unit="Hz", label="chirp start",
        help="Lowest frequency of the sweep", group="Chirp",
    )  # fmt: skip
    chirp_stop_hz: float = slider(
        100.0, low=1.0, high=200.0, step=1.0, unit="Hz", label="chirp stop",
        help="Highest frequency of the sweep (the control rate is 1 kHz)", group="Chirp",
    )  # fmt: skip
    chirp_duration_s: float = slider(
        60.0, low=5.0, high=120.0, step=1.0, unit="s", label="chirp duration",
        help="Length of the sweep: longer resolves lower frequencies", group="Chirp",
    )  # fmt: skip
    chirp_sweep: str = choice(
        "logarithmic", ("logarithmic", "linear"), label="chirp sweep",
        help="Logarithmic: equal time per decade; linear: equal time per hertz", group="Chirp",
    )  # fmt: skip
    measure_chirp: bool = toggle(
        False, label="chirp on the sim (headless)",
        help="Headless runs also run the chirp and report its estimate (slower)", group="Chirp",
    )  # fmt: skip


@dataclass(frozen=True)
class ChirpPoint:
    """One estimated point of the loop beside the model's value at the same frequency.

    Attributes:
        frequency_hz: The band's centre [Hz].
        gain_db: |L̂| [dB].
        phase_deg: ∠L̂ [deg], put on the model's branch (it is known mod 360° only).
        coherence: 0–1.
        good: Coherent, resolved and dwelt on (see ``FrequencyResponseEstimate.good``).
        model_gain_db, model_phase_deg: The sampled model's |L| [dB] and ∠L [deg].
    """

    frequency_hz: float
    gain_db: float
    phase_deg: float
    coherence: float
    good: bool
    model_gain_db: float
    model_phase_deg: float


@dataclass(frozen=True)
class ChirpMeasurement:
    """The chirp on the sim (all NaN / empty when it was not run).

    Attributes:
        estimate: The loop estimated at REPORT_FREQUENCIES_HZ inside the sweep (None if not run).
        points: The same points beside the model's (in the JSON: ``chirp``).
        bandwidth_hz: The measured closed-loop bandwidth, from a dense estimate [Hz].
        max_deviation_rad: The largest deviation of the arm from q0 during the sweep [rad].
    """

    estimate: FrequencyResponseEstimate | None = field(compare=False)  # arrays: compare points
    points: tuple[ChirpPoint, ...]
    bandwidth_hz: float
    max_deviation_rad: float

    @classmethod
    def not_measured(cls) -> ChirpMeasurement:
        return cls(None, (), math.nan, math.nan)


#: The sampled model's margins under the keys ``--json`` prints (JSON key → LoopMargins field).
MARGIN_KEYS = MappingProxyType(
    {
        "phase_margin_deg": "phase_margin_deg",
        "gain_margin_db": "gain_margin_db",
        "gain_margin_ratio": "gain_margin_ratio",
        "gain_crossover_hz": "gain_crossover_hz",
        "gain_crossover_rad_s": "gain_crossover_rad_s",
        "phase_crossover_hz": "phase_crossover_hz",
        "phase_crossover_rad_s": "phase_crossover_rad_s",
        "bandwidth_hz": "bandwidth_hz",
        "bandwidth_rad_s": "bandwidth_rad_s",
        "stability_margin": "stability_margin",
        "closed_loop_stable": "stable",
    }
)
#: The continuous (textbook) loop's margins that ``--json`` prints.
TEXTBOOK_MARGIN_KEYS = MappingProxyType(
    {
        "textbook_phase_margin_deg": "phase_margin_deg",
        "textbook_gain_margin_db": "gain_margin_db",
    }
)
#: The chirp's keys in ``--json`` (JSON key → ChirpMeasurement field).
CHIRP_KEYS = MappingProxyType(
    {
        "chirp_bandwidth_hz": "bandwidth_hz",
        "chirp_max_deviation_rad": "max_deviation_rad",
        "chirp": "points",
    }
)


@dataclass(frozen=True)
class Metrics:
    """The sim's step, the model loop's margins and bandwidth, and (measured) the chirp's.

    Attributes:
        step: The sim's step (true angle, from STEP_TIME_S; in the JSON: the step keys).
        model_overshoot_pct: The sampled model's overshoot on the same step [%].
        margins: The sampled model's margins and bandwidth (see
            :class:`~lab.analysis.frequency_response.LoopMargins`; in the JSON: MARGIN_KEYS).
        textbook: The continuous loop's (in the JSON: TEXTBOOK_MARGIN_KEYS).
        chirp: Stays NaN / empty unless ``measure_chirp`` is on and the model's closed loop is
            stable; one point per REPORT_FREQUENCIES_HZ inside the sweep (in the JSON:
            CHIRP_KEYS).
    """

    step: StepMetrics = field(metadata=joint_step_keys())
    model_overshoot_pct: float
    margins: LoopMargins = field(metadata=flattened(MARGIN_KEYS))
    textbook: LoopMargins = field(metadata=flattened(TEXTBOOK_MARGIN_KEYS))
    chirp: ChirpMeasurement = field(
        default_factory=ChirpMeasurement.not_measured, metadata=flattened(CHIRP_KEYS)
    )


# -- the model -----------------------------------------------------------------------------------


def plant_of(params: Params) -> JointPlant:
    return JointPlant(params.operating_angle_rad, params.actuator_lag_s, params.measurement_delay_s)


def gains_of(params: Params) -> PidGains:
    return PidGains(params.kp, params.ki, params.kd)


def options_of(params: Params) -> PidOptions:
    return PidOptions(derivative_cutoff_hz=params.derivative_cutoff_hz)


@functools.lru_cache(maxsize=64)  # bounded: a live session sends a new plant per slider move
def _joint_model(plant: JointPlant) -> Any:
    return joint_model(plant, DT_S)


def loop_of(params: Params, sampled: bool = True) -> LoopModel:
    """The loop the sim closes (sampled) or its textbook continuous analogue."""
    controller = PidModel(gains_of(params), params.derivative_cutoff_hz, DT_S)
    return LoopModel(_joint_model(plant_of(params)), controller, sampled)


@functools.lru_cache(maxsize=256)
def cached_margins(loop: LoopModel) -> LoopMargins:
    return loop_margins(loop)


def model_step(params: Params, n_samples: int) -> np.ndarray:
    """The sampled model's true-angle deviation [rad] after a step of ``step_rad`` at k = 0
    (read only: cached, since the run's metrics and its report both ask for it)."""
    return _model_step(loop_of(params), params.step_rad, n_samples)


@functools.lru_cache(maxsize=16)
def _model_step(loop: LoopModel, step_rad: float, n_samples: int) -> np.ndarray:
    delay = loop.plant.delay_periods
    with np.errstate(over="ignore", invalid="ignore"):  # an unstable loop's step blows up
        measured = loop.step_response(n_samples + delay, step_rad)
    deviation = measured[delay:]
    deviation.flags.writeable = False
    return deviation


# -- measuring -----------------------------------------------------------------------------------


def chirp_of(params: Params) -> Chirp:
    return Chirp(
        params.chirp_start_hz,
        max(params.chirp_stop_hz, 1.5 * params.chirp_start_hz),
        params.chirp_duration_s,
        params.chirp_amplitude_nm,
        params.chirp_sweep,  # type: ignore[arg-type]
    )


def measure_chirp(
    params: Params, frequencies_hz: np.ndarray, progress: ProgressCallback | None = None
) -> tuple[FrequencyResponseEstimate, FrequencyResponseEstimate, float]:
    """The chirp on the sim: its estimate at ``frequencies_hz``, a dense one (for the
    bandwidth), and the largest deviation from q0 [rad]."""
    chirp = chirp_of(params)
    run = run_chirp(
        plant_of(params), gains_of(params), options_of(params), chirp, DT_S, progress=progress
    )
    dense = log_bands_hz(chirp.start_hz, chirp.stop_hz, BANDWIDTH_POINTS_PER_DECADE)
    return (
        estimate_loop(run.record, frequencies_hz),
        estimate_loop(run.record, dense),
        run.max_deviation_rad,
    )


def t_at_dc_db(params: Params) -> float | None:
    """|T(0)| [dB] the measured bandwidth is taken against: 0 dB with integral action (T(0) = 1
    whatever the plant); without it, the chirp's lowest good point."""
    return 0.0 if params.ki > 0 else None


def chirp_points(params: Params, estimate: FrequencyResponseEstimate) -> tuple[ChirpPoint, ...]:
    """Each estimated point with the model's value at the same frequency; the measured phase
    is put on the model's branch (it is known mod 360° only)."""
    loop = loop_of(params)
    model = loop.open_loop(2 * np.pi * estimate.frequency_hz)
    model_phase = _model_phase_deg(loop, estimate.frequency_hz)
    raw = np.degrees(np.angle(estimate.open_loop))
    aligned = raw + 360.0 * np.round((model_phase - raw) / 360.0)
    return tuple(
        ChirpPoint(float(f), float(g), float(p), float(c), bool(ok), float(mg), float(mp))
        for f, g, p, c, ok, mg, mp in zip(
            estimate.frequency_hz,
            estimate.gain_db,
            aligned,
            estimate.coherence,
            estimate.good,
            20 * np.log10(np.abs(model)),
            model_phase,
            strict=True,
        )
    )


def _model_phase_deg(loop: LoopModel, frequency_hz: np.ndarray) -> np.ndarray:
    """∠L [deg] on the branch of the chart's curve (unwrapped from the chart's first frequency)."""
    grid = chart_grid_hz()
    phase = unwrapped_phase_deg(loop.open_loop(2 * np.pi * grid))
    return np.interp(np.log(frequency_hz), np.log(grid), phase)


def chart_grid_hz() -> np.ndarray:
    return np.geomspace(*CHART_RANGE_HZ, 400)


@functools.lru_cache(maxsize=16)  # the chart of a loop a slider other than the loop's moved
def chart_curves(sampled: LoopModel, textbook: LoopModel) -> tuple[BodeCurve, BodeCurve, BodeCurve]:
    """The chart's curves (read only): L of the sampled and of the textbook loop, and the
    sampled loop's T, on :func:`chart_grid_hz`."""
    grid = chart_grid_hz()
    omega = 2 * np.pi * grid
    curves = (
        BodeCurve(grid, sampled.open_loop(omega), "L, sampled model"),
        BodeCurve(grid, textbook.open_loop(omega), "L, textbook", "0.45", "--"),
        BodeCurve(grid, sampled.closed_loop(omega), "T (closed loop)", "#2ca02c", ":"),
    )
    for curve in curves:
        curve.response.flags.writeable = False
    return curves


def measure(
    params: Params, result: SimulationResult, progress: ProgressCallback | None = None
) -> Metrics:
    """The sim's step metrics, the model's margins; with ``measure_chirp`` also the chirp
    (reporting its progress, 0–1, through ``progress``)."""
    margins = cached_margins(loop_of(params))
    textbook = cached_margins(loop_of(params, sampled=False))
    q0 = params.operating_angle_rad
    trace = result.trace
    after = trace.t_s >= STEP_TIME_S
    if result.diverged or np.count_nonzero(after) < 10:
        step = StepMetrics.not_measured()
    else:
        step = step_metrics(trace.t_s, trace.q[:, 0], q0 + params.step_rad, u=trace.tau[:, 0],
                            step_time_s=STEP_TIME_S, y_initial=q0)  # fmt: skip
    n = max(int(np.count_nonzero(after)), 10)
    model = model_step(params, n)
    model_metrics = step_metrics(
        np.arange(n) * DT_S, q0 + model, q0 + params.step_rad, y_initial=q0
    )
    chirp = ChirpMeasurement.not_measured()
    if params.measure_chirp and margins.stable:  # an unstable loop's response is not measurable
        frequencies = [
            f for f in REPORT_FREQUENCIES_HZ if params.chirp_start_hz <= f <= params.chirp_stop_hz
        ]
        estimate, dense, deviation = measure_chirp(params, np.array(frequencies), progress)
        chirp = ChirpMeasurement(
            estimate,
            chirp_points(params, estimate),
            dense.closed_loop_bandwidth_hz(t_at_dc_db(params)),
            deviation,
        )
    return Metrics(step, model_metrics.overshoot_pct, margins, textbook, chirp)
