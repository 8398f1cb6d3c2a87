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
import math

import mujoco
import numpy as np

from lab.controllers.gravity import OperatingPointPid
from lab.controllers.pid import Pid
from lab.lesson import (
    Challenge,
    Lesson,
)
from lab.sim.reference import StepReference, is_step_to
from lab.sim.simulation import Simulation
from lessons.frequency_response.experiments import EXPERIMENTS
from lessons.frequency_response.model import (
    BANDWIDTH_GOAL_HZ,
    DT_S,
    GM_GOAL_DB,
    OVERSHOOT_AGREEMENT_PCT,
    PM_GOAL_DEG,
    STEP_TIME_S,
    Metrics,
    Params,
    gains_of,
    measure,
    options_of,
    plant_of,
)
from lessons.frequency_response.report import draw_report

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
    if not is_step_to(simulation.reference, target):
        now = simulation.time_s
        simulation.reference = StepReference(simulation.reference.position_rad(now), target, now)


def new_step(simulation: Simulation, params: Params) -> None:
    """The "new step" button: between q0 and q0 + step."""
    now = simulation.time_s
    current = simulation.reference.position_rad(now)
    q0 = np.array([params.operating_angle_rad])
    destination = q0 + params.step_rad if np.array_equal(current, q0) else q0
    simulation.reference = StepReference(current, destination, now)


# -- the challenge -------------------------------------------------------------------------------


def model_meets_specs(metrics: Metrics) -> bool:
    """Stable, PM ≥ 45°, GM ≥ 6 dB and bandwidth ≥ 5 Hz on the sampled model."""
    margins = metrics.margins
    return (
        bool(margins.stable)
        and margins.phase_margin_deg >= PM_GOAL_DEG
        and margins.gain_margin_db >= GM_GOAL_DB
        and margins.bandwidth_hz >= BANDWIDTH_GOAL_HZ
    )


def sim_confirms(metrics: Metrics) -> bool:
    """The sim settled and its overshoot agrees with the model's."""
    step = metrics.step
    return math.isfinite(step.settling_time_s) and (
        abs(step.overshoot_pct - metrics.model_overshoot_pct) <= OVERSHOOT_AGREEMENT_PCT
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
