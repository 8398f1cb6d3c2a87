"""Pole placement and observers: choose where the closed-loop poles go, then hide the velocity.

## Learning goals
* **Place the poles**: about an operating angle q0 the joint is the linear system
  `ẋ = A x + B u`; the feedback `u = −K x` makes the closed loop `ẋ = (A − B K) x`, and one
  input and two states leave exactly one K for each pair of poles you ask for. Pick them as
  ωn and ζ and read the step off them: settling ≈ 4/(ζ ωn), overshoot 100·exp(−πζ/√(1 − ζ²)) %.
* **Hold the arm anywhere**, even above the horizontal where the open loop is unstable
  (a pole in the right half-plane): feedback moves it.
* **Estimate what you do not measure**: the encoder gives q only, and noisily. A Luenberger
  observer rebuilds `x̂ = [q̂, q̂̇]` from q and the torque it commanded.
* See the **separation principle**: with the observer the loop keeps the poles you placed, and
  adds the observer's own. Switching the observer off (feeding the measured state) barely
  changes the step.
* See where the **linear prediction stops being true**: the motor's torque limit, and gravity's
  `sin q` far from q0.

## What to try
1. Keep the defaults (ωn = 8 rad/s, ζ = 0.7, a 0.1 rad step at q0 = 1 rad) and compare the
   measured settling time and overshoot with the predicted ones. Sweep ζ: 0.3 rings, 1.0 is
   critically damped (a double pole: placed by Ackermann's formula, which, unlike `place`,
   accepts a repeated pole). There 4/(ζ ωn) is too optimistic: it is the envelope e^{−ζ ωn t} of
   an oscillation, and a double pole settles in about 5.8/ωn. The real-pole mode puts two poles
   on the real axis at −ωn and −k·ωn: the slow one sets the settling time, ≈ 4/ωn for large k.
2. Raise ωn: faster, until the peak torque meets the torque limit. Then the sim falls behind the
   dashed linear prediction, which knows no limit.
3. Make the step large (0.8 rad): it saturates the 10 N·m motor and the sim departs from the
   prediction. Raise the limit to 50 N·m: still the sim ends beyond the reference, because τ0 and
   N̄ are only right at q0, where the model was linearised (see below).
4. Move q0 past π/2 (above the horizontal): the open-loop poles split onto the real axis, one
   unstable; the closed loop does not care.
5. Turn the sensor noise up and vary the observer speed: a faster observer trusts the encoder
   more and passes its noise into the torque. Switch the observer off: the controller then gets
   the raw noisy q (torque noise K₁·σ) and a clean q̇ that a real arm would have to estimate; a
   2× observer is quieter than that, because it filters q.
6. Give the arm a start offset: the observer starts at q0, the arm elsewhere; watch q̂ catch up
   at the observer's rate in the estimate panel.

## The equations
The joint (`assets/joint.xml`): `I q̈ + b q̇ + m g l sin q = τ`, I = 0.26 kg·m², b = 0.1 N·m·s/rad,
m g l = 4.905 N·m; q = 0 hangs down. Linearised about rest at q0, held by τ0 = m g l sin q0,
in deviations `x = [q − q0, q̇]`, `u = τ − τ0`, `y = q − q0`:

    ẋ = A x + B u,   A = [[0, 1], [−m g l cos(q0)/I, −b/I]],   B = [[0], [1/I]],   y = C x = [1 0] x

State feedback with reference feedforward N̄ (no integrator: N̄ alone removes the steady-state
error, on the linear model):

    u = −K x + N̄ r,     eig(A − B K) = the poles you asked for,     N̄ = −(C (A − B K)⁻¹ B)⁻¹

The observer (run at the control period h = 1 ms on MuJoCo's own sampled model Φ, Γ; its poles
are `observer speed × the controller poles`, mapped to z = exp(s h)):

    x̂̇ = A x̂ + B u + L (y − C x̂)      sampled:  x̂ₖ₊₁ = Φ x̂ₖ + Γ uₖ + L (yₖ − C x̂ₖ)

The estimation error `e = x − x̂` obeys `ė = (A − L C) e`, whatever u is. So, with u = −K x̂ + N̄ r,
the loop in (x, e) is block-triangular, and its poles are `eig(A − B K)` ∪ `eig(A − L C)`:
the **separation principle**. Controller and observer are designed independently.

## Where the simulation departs from the prediction
The dashed curves are that linear loop, simulated on MuJoCo's sampled model Φ, Γ, noise-free. The
simulated arm differs where the model does not hold:

* **Torque limit**: the linear loop asks for any torque; the motor saturates, the response
  slows and overshoots differently. Keep the predicted peak torque below the limit.
* **Nonlinearity**: gravity is `m g l sin q`, not its tangent at q0. For large steps the
  response changes shape and τ0 + N̄ r no longer holds the arm exactly at r. At rest
  `τ0 + N̄ r − K₁ q = m g l sin(q0 + q)` (deviations), so the steady-state error is about
  `−m g l sin(q0) · step² / (2 I ωn²)`: it grows with the square of the step and shrinks with a
  stiffer loop, or where sin q0 is small (hanging down or upright). Through the observer it is
  larger still: the observer's model is the same tangent, so its estimate is biased too (q̂̇ stays
  off zero while the arm is at rest).
* **Noise**: the encoder noise goes through K (and L) into the torque: the prediction has none.

The "true state" the observer switch feeds is what the simulation measures: q from the noisy
encoder and q̇ without noise (a perfect tachometer the real joint does not have).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from lab.controllers.state_feedback import ObserverStateFeedback
from lab.lesson import Challenge, Lesson
from lab.sim.divergence import DivergenceLimits
from lab.sim.reference import StepReference, is_step_to
from lab.sim.simulation import Simulation, SimulationConfig
from lessons.pole_placement.model import (
    MODEL_FILE,
    STEP_TIME_S,
    Metrics,
    Params,
    controller_of,
    design,
    measure,
)
from lessons.pole_placement.report import (
    draw_report,
)

# -- simulation ------------------------------------------------------------------------------------

#: A joint a full turn away from its reference has lost control (e.g. saturated above the top).
LOST_CONTROL = DivergenceLimits(max_abs_error_rad=2 * math.pi)


def config_of(params: Params) -> SimulationConfig:
    return SimulationConfig(
        torque_limit_nm=params.torque_limit_nm,
        noise_std_rad=params.noise_std_rad,
        limits=LOST_CONTROL,
    )


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The joint at rest at q0 + start offset; the reference holds q0, then steps at STEP_TIME_S."""
    plan = design(model, params)
    q0 = np.array([params.q0_rad])
    reference = StepReference(q0, q0 + params.step_rad, STEP_TIME_S)
    return Simulation(
        model,
        controller_of(plan, params),
        reference,
        config_of(params),
        initial_q_rad=params.q0_rad + params.start_offset_rad,
    )


def apply_params(simulation: Simulation, params: Params) -> None:
    """Change a live simulation in place.

    New poles or observer speed give new gains in the running controller (its estimate is kept);
    the observer switch changes what it feeds back (the observer keeps running, so its estimate
    is ready); a new q0 means a new linearisation and a new controller, whose estimate starts at
    the new q0. A new q0 or step is a new step from where the reference is now. Noise and torque
    limit act at once; pushes under way are kept; the start offset applies at the next Reset.
    """
    controller = simulation.controller
    assert isinstance(controller, ObserverStateFeedback)
    plan = design(simulation.nominal_model, params)
    if not np.array_equal(controller.q0, plan.plant.q0):
        simulation.controller = controller_of(plan, params)
    else:
        controller.K, controller.L = plan.K, plan.L
        controller.reference_gain = plan.reference_gain
        controller.use_true_state = not params.use_observer
    pushes = simulation.config.disturbances
    simulation.config = dataclasses.replace(config_of(params), disturbances=pushes)
    simulation.initial_q_rad = np.array([params.q0_rad + params.start_offset_rad])
    ends = (np.array([params.q0_rad]), np.array([params.q0_rad + params.step_rad]))
    reference = simulation.reference
    if not any(is_step_to(reference, end) for end in ends):
        now = simulation.time_s
        simulation.reference = StepReference(reference.position_rad(now), ends[1], now)


def toggle_step(simulation: Simulation, params: Params) -> None:
    """The "new step" button: step between q0 and q0 + step."""
    now = simulation.time_s
    current = simulation.reference.position_rad(now)
    target = np.array([params.q0_rad + params.step_rad])
    destination = np.array([params.q0_rad]) if np.array_equal(current, target) else target
    simulation.reference = StepReference(current, destination, now)


# -- challenges ------------------------------------------------------------------------------------


def _fast_and_quiet(params: Params, metrics: Metrics) -> bool:
    step = metrics.step
    return (
        params.use_observer
        and params.noise_std_rad >= 0.005
        and params.torque_limit_nm <= 10.0
        and step.settling_time_s < 0.45
        and step.overshoot_pct < 5.0
        and step.peak_abs_input < 8.0
        and metrics.torque_noise_rms_nm < 0.05
    )


def _above_the_horizontal(params: Params, metrics: Metrics) -> bool:
    step = metrics.step
    return (
        params.use_observer
        and params.q0_rad >= 2.0
        and abs(params.step_rad) >= 0.2
        and params.noise_std_rad >= 0.001
        and params.torque_limit_nm <= 5.0
        and step.settling_time_s < 1.0
        and step.overshoot_pct < 5.0
        and abs(step.steady_state_error) < 0.01
    )


def _linear_enough(params: Params, metrics: Metrics) -> bool:
    return (
        abs(params.step_rad) >= 0.5
        and metrics.step.settling_time_s < 1.0
        and metrics.prediction_rms_error_rad < 0.02 * abs(params.step_rad)
    )


CHALLENGES = (
    Challenge(
        "fast_and_quiet",
        "Fast and quiet through the observer",
        "observer on, noise σ ≥ 0.005 rad, torque limit ≤ 10 N·m: settling < 0.45 s, overshoot < 5 %, peak torque < 8 N·m, torque noise < 0.05 N·m RMS",
        _fast_and_quiet,
    ),
    Challenge(
        "above_the_horizontal",
        "Above the horizontal",
        "observer on, q0 ≥ 2 rad, |step| ≥ 0.2 rad, noise σ ≥ 0.001 rad, torque limit ≤ 5 N·m: settling < 1 s, overshoot < 5 %, |steady-state error| < 0.01 rad",
        _above_the_horizontal,
    ),
    Challenge(
        "linear_enough",
        "As the linear model says",
        "|step| ≥ 0.5 rad: settling < 1 s and the sim within 2 % of the step (RMS) of the linear prediction",
        _linear_enough,
    ),
)


LESSON: Lesson[Params, Metrics] = Lesson(
    name="pole_placement",
    title="Pole placement and observers",
    summary="Place the closed-loop poles of a joint, estimate its velocity with an observer.",
    narrative=__doc__ or "",
    params_type=Params,
    model_file=MODEL_FILE,
    duration_s=3.0,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=draw_report,
    sweep_metrics=(
        ("settling_time_s", "settling time [s]"),
        ("overshoot_pct", "overshoot [%]"),
        ("peak_torque_nm", "peak torque [N·m]"),
        ("torque_noise_rms_nm", "torque noise [N·m RMS]"),
    ),
    sweep_parameters=("wn_rad_s", "zeta", "observer_speed", "noise_std_rad", "step_rad"),
    new_step=toggle_step,
    camera_position=(0.55, -1.75, 1.2),
    camera_look_at=(0.0, 0.0, 0.75),
)
