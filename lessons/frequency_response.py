"""Frequency response: the loop's Bode chart from the model and from a chirp on the arm.

## Learning goals
* Read the open-loop Bode chart of a PID around the joint, L(jω) = C(jω) G(jω): the **gain
  crossover** ω_gc (|L| = 1) and the **phase margin** PM = 180° + ∠L(jω_gc); the **phase
  crossover** ω_pc (∠L = −180°) and the **gain margin** GM = 1/|L(jω_pc)|.
* Shape the loop by hand: Kp lifts the whole magnitude curve, Kd lifts the phase around the
  crossover, Ki lifts the low frequencies (and costs phase there), the derivative filter, the
  actuator lag and the measurement delay take phase away at high frequencies.
* See what a phase margin means in the time domain: the closed-loop step beside the Bode chart
  overshoots more as PM falls. Here PM 23° gives about 55 % and PM 45° about 30 % — more than
  the 20–25 % of the second-order rule of thumb, because the PID's zeros (derivative and
  proportional action on the error) add overshoot of their own.
* Do the commissioning step of a real robot: inject a sine sweep (a chirp) into the loop, and
  see the measured points land on the model's curves — or depart from them.

## The loop
The joint `I q̈ + b q̇ + m g l sin q = τ` (I = 0.26 kg·m², b = 0.1 N·m·s/rad, m g l = 4.905 N·m)
is held at an operating angle q0 by τ0 = g(q0) plus the PID; about q0, with k = m g l cos q0,

    G(s) = e^{−sθ} / ((T_a s + 1)(I s² + b s + k))        C(s) = Kp + Ki/s + Kd s/(1 + s/(2π f_c))
    L = C G        T = L/(1 + L)   (reference → angle)        S = 1/(1 + L)

The **bandwidth** is the first frequency where |T| falls 3 dB below its low-frequency value.

## What to try
1. From the defaults (PM 23°: the step rings), raise **Kd**: the phase bump moves up
   and the PM grows; the overshoot falls. Raise **Kp** to push the crossover (and the
   bandwidth) up; watch the GM shrink as the crossover nears the phase crossover.
2. Lower the **derivative filter cutoff**, then add **actuator lag** or **measurement delay**:
   each removes phase at high frequency — a delay θ removes exactly ω·θ — so the phase
   crossover comes down and the GM with it.
3. The challenge: PM ≥ 45° and GM ≥ 6 dB with a closed-loop bandwidth ≥ 5 Hz, checked on the
   model and confirmed on the sim (it settles, and its overshoot agrees with the model's).
4. Press **Chirp on the arm**: a sweep of a few tenths of a N·m is added to the torque command
   while the loop holds q0, and the loop gain is estimated from what it excites. Flagged points
   are drawn hollow — poor coherence, or the sweep passed them too fast: there the measurement
   says little (see below).

## How the chirp is read
The loop is closed during the sweep, so the torque u and the angle y both carry what the loop
feeds back; the excitation d is the only signal independent of the rest, so every estimate is
a ratio of cross-spectra *with d* (an instrumental variable):
`L̂ = −S_dc / S_du` (c the PID's share of u), `T̂ = −S_dc / S_dd`. The coherence says how much
of each signal d explains linearly.

## Where theory and the sim disagree
* The sim is **sampled** (h = 1 ms): the PID and the actuator lag are difference equations,
  and the model that predicts the sim evaluates them at z = e^{jωh}, with MuJoCo's own
  one-step map for the joint (the blue curve). The textbook continuous loop (dashed grey)
  agrees within 0.3° up to 10 Hz but is about 14° off at 100 Hz.
* The textbook says a zero-order hold adds a half-period delay (h/2 = 0.5 ms). Not here:
  MuJoCo's semi-implicit Euler moves the angle by h²·q̈ in a step where an exact hold would
  move it by h²/2·q̈, which cancels the hold's delay. The sampled model has no such term and
  matches sine tests on the sim to 0.01 dB and 0.05°.
* **What limits the chirp's range.** The top end is set by the control rate: nothing above the
  500 Hz Nyquist frequency exists, and at 100 Hz a 0.2 N·m sweep moves the arm by less than
  10⁻⁶ rad — visible in a noise-free sim, buried in a real encoder's resolution. The bottom
  end is set by the sweep's length: a point is trusted only if the sweep dwelt at least one
  of its cycles within ±5 % of it. A log sweep spends the same time in every such band (about
  1 s for the default 60 s over 0.2–100 Hz), so it measures from about 1 Hz; double the
  duration to halve that. A linear sweep rushes through the low frequencies, and its points
  there are coherent *and wrong*: the loop's transients had no time to settle, which the
  coherence cannot see. And near the arm's own resonance (√(k/I) ≈ 0.65 Hz at
  0.5 rad) the loop gain is so high that the motor torque barely moves there: the coherence
  drops and the points are flagged — the loop hides the resonance from the measurement.
* **Saturation.** The model is linear; the motor is not. A large Kd with a high filter cutoff
  kicks the torque command past the motor's ±50 N·m at the step (Kd·α·Δr/h: 111 N·m for
  Kd = 10, f_c = 200 Hz and a 0.02 rad step), and the sim's overshoot leaves the model's
  (54 % against 76 %). Make the step smaller and they agree again.
* Headless, ``robot-lab run frequency_response --json`` also runs the chirp (``measure_chirp``,
  on by default there; off in the browser, where the Experiments tab runs it on demand).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lab.analysis.chirp import Chirp, FrequencyResponseEstimate, estimate_loop, log_bands_hz
from lab.analysis.chirp_experiment import run_chirp
from lab.analysis.frequency_response import (
    LoopMargins,
    LoopModel,
    PidModel,
    joint_model,
    loop_margins,
)
from lab.analysis.step_metrics import step_metrics
from lab.controllers.gravity import OperatingPointPid
from lab.controllers.pid import Pid, PidGains, PidOptions
from lab.errors import LabError
from lab.lesson import (
    Challenge,
    Experiment,
    ExperimentResult,
    Lesson,
    LessonRun,
    step_metric_fields,
)
from lab.parameters import choice, slider, toggle
from lab.plots.bode import (
    BodeCurve,
    bode_layout,
    draw_bode,
    draw_nyquist,
    heading,
    unwrapped_phase_deg,
)
from lab.sim.reference import StepReference
from lab.sim.simulation import ProgressCallback, Simulation, SimulationResult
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
class Metrics:
    """The sim's step, the model loop's margins and bandwidth, and (measured) the chirp's.

    The step fields are the sim's (true angle, from STEP_TIME_S); ``model_overshoot_pct`` the
    sampled model's. The margins and bandwidth are the sampled model's (see
    :class:`~lab.analysis.frequency_response.LoopMargins`), ``textbook_*`` the continuous
    loop's. The chirp fields stay NaN / empty unless ``measure_chirp`` is on and the model's
    closed loop is stable; ``chirp`` holds one point per REPORT_FREQUENCIES_HZ inside the sweep.
    """

    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float
    steady_state_error_rad: float
    peak_torque_nm: float
    iae: float
    model_overshoot_pct: float
    phase_margin_deg: float
    gain_margin_db: float
    gain_margin_ratio: float
    gain_crossover_hz: float
    gain_crossover_rad_s: float
    phase_crossover_hz: float
    phase_crossover_rad_s: float
    bandwidth_hz: float
    bandwidth_rad_s: float
    stability_margin: float
    closed_loop_stable: bool
    textbook_phase_margin_deg: float
    textbook_gain_margin_db: float
    chirp_bandwidth_hz: float = math.nan
    chirp_max_deviation_rad: float = math.nan
    chirp: list[dict[str, Any]] = field(default_factory=list)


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
def _margins(loop: LoopModel) -> LoopMargins:
    return loop_margins(loop)


def model_step(params: Params, n_samples: int) -> np.ndarray:
    """The sampled model's true-angle deviation [rad] after a step of ``step_rad`` at k = 0."""
    loop = loop_of(params)
    delay = loop.plant.delay_periods
    with np.errstate(over="ignore", invalid="ignore"):  # an unstable loop's step blows up
        measured = loop.step_response(n_samples + delay, params.step_rad)
    return measured[delay:]


# -- the live arm --------------------------------------------------------------------------------


def _controller(params: Params, tau0_nm: float) -> OperatingPointPid:
    return OperatingPointPid(Pid(gains_of(params), DT_S, options_of(params)), tau0_nm)


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The joint at rest at q0, the motor already carrying g(q0), a step at STEP_TIME_S."""
    plant = plant_of(params)
    q0 = params.operating_angle_rad
    tau0 = plant.gravity_torque_nm(model)
    reference = StepReference(np.array([q0]), np.array([q0 + params.step_rad]), STEP_TIME_S)
    simulation = plant.simulation(_controller(params, tau0), reference, model=model)
    simulation.initial_tau_nm = np.array([tau0])
    simulation.reset()
    return simulation


def apply_params(simulation: Simulation, params: Params) -> None:
    """New gains, filter, τ0, lag and delay at once (bumpless); a new q0 or step is a new step."""
    controller = simulation.controller
    tau0 = plant_of(params).gravity_torque_nm(simulation.nominal_model)
    if isinstance(controller, OperatingPointPid):
        controller.pid.gains = gains_of(params)
        controller.pid.options = options_of(params)
        controller.feedforward = np.array([tau0])
    else:
        simulation.controller = _controller(params, tau0)
    simulation.config = dataclasses.replace(
        simulation.config,
        actuator_lag_s=params.actuator_lag_s,
        measurement_delay_s=params.measurement_delay_s,
    )
    target = np.array([params.operating_angle_rad + params.step_rad])
    if not np.array_equal(simulation.reference.final_rad, target):
        now = simulation.time_s
        simulation.reference = StepReference(simulation.reference.position_rad(now), target, now)


def new_step(simulation: Simulation, params: Params) -> None:
    """The "new step" button: between q0 and q0 + step."""
    now = simulation.time_s
    current = simulation.reference.position_rad(now)
    q0 = np.array([params.operating_angle_rad])
    destination = q0 + params.step_rad if np.array_equal(current, q0) else q0
    simulation.reference = StepReference(current, destination, now)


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


def _t_at_dc_db(params: Params) -> float | None:
    """|T(0)| [dB] the measured bandwidth is taken against: 0 dB with integral action (T(0) = 1
    whatever the plant); without it, the chirp's lowest good point."""
    return 0.0 if params.ki > 0 else None


def chirp_points(params: Params, estimate: FrequencyResponseEstimate) -> list[dict[str, Any]]:
    """Each estimated point with the model's value at the same frequency, JSON-ready; the
    measured phase is put on the model's branch (it is known mod 360° only)."""
    loop = loop_of(params)
    model = loop.open_loop(2 * np.pi * estimate.frequency_hz)
    model_phase = _model_phase_deg(loop, estimate.frequency_hz)
    raw = np.degrees(np.angle(estimate.open_loop))
    aligned = raw + 360.0 * np.round((model_phase - raw) / 360.0)
    return [
        {
            "frequency_hz": float(f),
            "gain_db": float(g),
            "phase_deg": float(p),
            "coherence": float(c),
            "good": bool(ok),
            "model_gain_db": float(mg),
            "model_phase_deg": float(mp),
        }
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
    ]


def _model_phase_deg(loop: LoopModel, frequency_hz: np.ndarray) -> np.ndarray:
    """∠L [deg] on the branch of the chart's curve (unwrapped from the chart's first frequency)."""
    grid = _chart_grid()
    phase = unwrapped_phase_deg(loop.open_loop(2 * np.pi * grid))
    return np.interp(np.log(frequency_hz), np.log(grid), phase)


def _chart_grid() -> np.ndarray:
    return np.geomspace(*CHART_RANGE_HZ, 400)


def measure(
    params: Params, result: SimulationResult, progress: ProgressCallback | None = None
) -> Metrics:
    """The sim's step metrics, the model's margins; with ``measure_chirp`` also the chirp
    (reporting its progress, 0–1, through ``progress``)."""
    margins = _margins(loop_of(params))
    textbook = _margins(loop_of(params, sampled=False))
    q0 = params.operating_angle_rad
    trace = result.trace
    after = trace.t_s >= STEP_TIME_S
    if result.diverged or np.count_nonzero(after) < 10:
        step = step_metric_fields(None)
    else:
        step = step_metric_fields(
            step_metrics(trace.t_s, trace.q[:, 0], q0 + params.step_rad, u=trace.tau[:, 0],
                         step_time_s=STEP_TIME_S, y_initial=q0)
        )  # fmt: skip
    n = max(int(np.count_nonzero(after)), 10)
    model = model_step(params, n)
    model_metrics = step_metrics(
        np.arange(n) * DT_S, q0 + model, q0 + params.step_rad, y_initial=q0
    )
    chirp: dict[str, Any] = {}  # the chirp's fields of Metrics, when measured
    if params.measure_chirp and margins.stable:  # an unstable loop's response is not measurable
        frequencies = [
            f for f in REPORT_FREQUENCIES_HZ if params.chirp_start_hz <= f <= params.chirp_stop_hz
        ]
        estimate, dense, deviation = measure_chirp(params, np.array(frequencies), progress)
        chirp = {
            "chirp_bandwidth_hz": dense.closed_loop_bandwidth_hz(_t_at_dc_db(params)),
            "chirp_max_deviation_rad": deviation,
            "chirp": chirp_points(params, estimate),
        }
    return Metrics(
        **step,  # type: ignore[arg-type]
        model_overshoot_pct=model_metrics.overshoot_pct,
        phase_margin_deg=margins.phase_margin_deg,
        gain_margin_db=margins.gain_margin_db,
        gain_margin_ratio=margins.gain_margin_ratio,
        gain_crossover_hz=margins.gain_crossover_hz,
        gain_crossover_rad_s=margins.gain_crossover_rad_s,
        phase_crossover_hz=margins.phase_crossover_hz,
        phase_crossover_rad_s=margins.phase_crossover_rad_s,
        bandwidth_hz=margins.bandwidth_hz,
        bandwidth_rad_s=margins.bandwidth_rad_s,
        stability_margin=margins.stability_margin,
        closed_loop_stable=bool(margins.stable),
        textbook_phase_margin_deg=textbook.phase_margin_deg,
        textbook_gain_margin_db=textbook.gain_margin_db,
        **chirp,
    )


# -- the challenge -------------------------------------------------------------------------------


def model_meets_specs(metrics: Metrics) -> bool:
    """Stable, PM ≥ 45°, GM ≥ 6 dB and bandwidth ≥ 5 Hz on the sampled model."""
    return (
        metrics.closed_loop_stable
        and metrics.phase_margin_deg >= PM_GOAL_DEG
        and metrics.gain_margin_db >= GM_GOAL_DB
        and metrics.bandwidth_hz >= BANDWIDTH_GOAL_HZ
    )


def sim_confirms(metrics: Metrics) -> bool:
    """The sim settled and its overshoot agrees with the model's."""
    return math.isfinite(metrics.settling_time_s) and (
        abs(metrics.overshoot_pct - metrics.model_overshoot_pct) <= OVERSHOOT_AGREEMENT_PCT
    )


def _loop_shaped(params: Params, metrics: Metrics) -> bool:
    return model_meets_specs(metrics) and sim_confirms(metrics)


CHALLENGES = (
    Challenge(
        "loop_shaped",
        "Shape the loop",
        f"on the model PM ≥ {PM_GOAL_DEG:g}°, GM ≥ {GM_GOAL_DB:g} dB and closed-loop bandwidth "
        f"≥ {BANDWIDTH_GOAL_HZ:g} Hz; on the sim the step settles (±2 %) with an overshoot "
        f"within {OVERSHOOT_AGREEMENT_PCT:g} points of the model's",
        _loop_shaped,
    ),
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


def _estimate_from(points: list[dict[str, Any]]) -> FrequencyResponseEstimate | None:
    if not points:
        return None
    f = np.array([p["frequency_hz"] for p in points])
    value = np.array(
        [10 ** (p["gain_db"] / 20) * np.exp(1j * np.radians(p["phase_deg"])) for p in points]
    )
    good = np.array([p["good"] for p in points])
    nan = np.full(len(f), np.nan, dtype=complex)
    return FrequencyResponseEstimate(f, value, nan, nan, nan, np.where(good, 1.0, 0.0), good, 0.5)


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
    _draw_bode_pair(axes["magnitude"], axes["phase"], p, _estimate_from(m.chirp))
    heading(
        axes["magnitude"],
        f"PM {m.phase_margin_deg:.1f}° @ {m.gain_crossover_hz:.3g} Hz, GM {m.gain_margin_db:.1f} dB "
        f"@ {m.phase_crossover_hz:.3g} Hz",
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
        f"overshoot  sim {m.overshoot_pct:.1f} %  model {m.model_overshoot_pct:.1f} %",
        f"settling   {m.settling_time_s:.2f} s"
        if math.isfinite(m.settling_time_s)
        else "settling   —",
        f"bandwidth  {m.bandwidth_hz:.2f} Hz (−3 dB of T)",
        f"crossover  {m.gain_crossover_hz:.2f} Hz",
        f"closed loop {'stable' if m.closed_loop_stable else 'UNSTABLE'}",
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
    good = [pt for pt in points if pt["good"]]
    margins = _margins(loop_of(params))
    gain_error = max((abs(pt["gain_db"] - pt["model_gain_db"]) for pt in good), default=math.nan)
    phase_error = max(
        (abs(pt["phase_deg"] - pt["model_phase_deg"]) for pt in good), default=math.nan
    )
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
    summary = {key: None if _is_nan(value) else value for key, value in summary.items()}
    return ExperimentResult(summary, markdown, {"params": params, "points": points})


def _is_nan(value: object) -> bool:
    return isinstance(value, float) and not math.isfinite(value)


def _chirp_draw(figure: Figure, result: ExperimentResult) -> None:
    params, points = result.data["params"], result.data["points"]
    axes = bode_layout(figure, "nyquist")
    measured = _estimate_from(points)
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


LESSON: Lesson[Params, Metrics] = Lesson(
    name="frequency_response",
    title="Frequency response and loop shaping",
    summary="Bode charts from the model and from a chirp on the arm; gain and phase margins.",
    narrative=__doc__ or "",
    params_type=Params,
    model_file="joint.xml",
    duration_s=2.5,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=draw_report,
    sweep_metrics=(
        ("overshoot_pct", "overshoot [%]"),
        ("phase_margin_deg", "phase margin [deg]"),
        ("bandwidth_hz", "bandwidth [Hz]"),
    ),
    sweep_parameters=("kp", "ki", "kd", "derivative_cutoff_hz", "measurement_delay_s"),
    new_step=new_step,
    divergence_hint="The closed loop is unstable: lower Kp or Ki, or add Kd (see the margins).",
    camera_position=(0.55, -1.75, 1.2),
    camera_look_at=(0.0, 0.0, 0.75),
    experiments=EXPERIMENTS,
    headless_defaults=(("measure_chirp", True),),
)
