"""Ziegler–Nichols: tuning a PID from one experiment on the loop.

## Learning goals
* Find the **ultimate gain** Ku and **period** Tu of a joint under P-only control — by hand,
  by a gain search, and by Åström–Hägglund's **relay** — and see that they agree with the
  phase crossover of the joint's linear model.
* Turn Ku, Tu (or an open-loop FOPDT fit K, L, T) into PID gains with the **tuning tables**, and
  compare what each rule does to a step: overshoot, settling, decay ratio, peak torque.
* See where the rules' assumptions hold (a joint held horizontal, nearly a double integrator)
  and where they do not (a joint that gravity makes stiff).

## The plant
The joint of `assets/joint.xml`, `I q̈ + b q̇ + m g l sin q = τ`, held about an operating angle
q0 (default 0.5 rad, where gravity loads it with g(q0) = m g l sin q0 = 2.35 N·m) with a
fixed feedforward τ0 = g(q0). The motor has an **actuator lag** T_a = 0.05 s and the angle is
measured θ = 0.03 s **late**: without them P control never oscillates (a pendulum's phase
never reaches −180°); with them Ku ≈ 1.3 N·m/rad at 0.5 rad, inside the Kp slider's range
(python-control's ``margin`` finds the same crossover on a Padé model of the delay). About
q0, to first order,

    G(s) = e^{-sθ} / ((T_a s + 1)(I s² + b s + k)),   k = m g l cos q0,

and Ku = 1/|G(jω_pc)|, Tu = 2π/ω_pc at the phase crossover ∠G(jω_pc) = −180°. The lesson
solves that crossover (``ku_model``, ``tu_model``) and feeds it to the tables for the live arm.

## What to try
1. Rule "manual_p": raise Kp until the arm's small step rings without dying out or growing.
   That is Ku; the period of the ringing is Tu. Compare with ``ku_model`` in the report.
2. Run the **Ultimate gain search** (the same by-hand search, automated) and the **Relay test**
   (no instability needed: the relay drives the loop into a small limit cycle).
3. Run the **Open-loop step and FOPDT fit**: the open-loop joint rings, so an FOPDT model
   fits it poorly — Cohen–Coon's gains, built on that fit, are far above Ku at 0.5 rad and
   the loop rings up (watch it in the comparison).
4. Pick each rule and run **Compare the rules**. At 0.5 rad the gravity stiffness k = 4.3 N·m/rad
   is three times Ku: the rules' P term moves the arm only kp/(k + kp) of a step, and the
   integral creeps the rest. Set the operating angle to 1.57 rad (horizontal, k ≈ 0) with a
   step of 0.002–0.01 rad: now ZN PID gives its textbook decaying ring.
5. Switch **live relay** on: the live arm runs the relay test itself, u = τ0 ± d; watch the
   oscillation grow into a steady limit cycle of amplitude a and period Tu (ku = 4d/(πa)).
6. Headless, ``robot-lab run ziegler_nichols --json`` also runs the relay and the rule
   comparison on the sim (``measure_on_sim``, on by default there; off in the browser, where it
   would slow every slider change — the Experiments tab runs them on demand).

## The tables (Ku, Tu: closed loop; K, L, T: open-loop FOPDT)

| rule              | Kp                      | Ti                        | Td              |
|-------------------|-------------------------|---------------------------|-----------------|
| ZN P              | 0.5 Ku                  | –                         | –               |
| ZN PI             | 0.45 Ku                 | Tu / 1.2                  | –               |
| ZN PID            | 0.6 Ku                  | Tu / 2                    | Tu / 8          |
| Tyreus–Luyben PID | Ku / 3.2                | 2.2 Tu                    | Tu / 6.3        |
| Cohen–Coon PID    | (T/KL)(4/3 + r/4)       | L (32 + 6r)/(13 + 8r)     | 4L / (11 + 2r)  |

with r = L/T, Ki = Kp/Ti, Kd = Kp·Td. Ziegler and Nichols aimed at a **quarter decay**: each
overshoot a quarter of the one before.

## The relay
A relay ``u = τ0 ± d`` switched on the sign of the error drives the loop into a limit cycle of
amplitude a at about ω_pc. Its describing function N(a) = 4d/(πa) gives

    Ku ≈ 4d / (π a),   Tu ≈ the cycle's period.

N keeps only the first harmonic of the square wave, so the estimate is a few per cent off:
−1 % at 0.5 rad here, but −12 % held horizontal, where the phase creeps along −180°.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from lab.controllers.gravity import OperatingPointPid
from lab.controllers.pid import PidOptions
from lab.lesson import Challenge, Lesson
from lab.sim.reference import StepReference, is_step_to
from lab.sim.simulation import ProgressCallback, Simulation, SimulationResult
from lab.tuning import (
    Relay,
)
from lab.tuning.joint_plant import LawController
from lessons.ziegler_nichols.experiments import (
    EXPERIMENTS,
    compare,
    run_relay,
)
from lessons.ziegler_nichols.model import (
    STEP_TIME_S,
    Metrics,
    Params,
    RingingStep,
    fopdt_model,
    model_gains,
    operating_point_pid,
    plant_of,
    ringing_step,
    rule_gains,
    ultimate_model,
)
from lessons.ziegler_nichols.report import draw_report

# -- the live arm --------------------------------------------------------------------------------


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The joint at rest at q0, the motor already carrying g(q0), a step at STEP_TIME_S."""
    plant = plant_of(params)
    q0 = params.operating_angle_rad
    tau0 = plant.gravity_torque_nm(model)
    controller = _live_controller(params, tau0)
    reference = StepReference(np.array([q0]), np.array([q0 + params.step_rad]), STEP_TIME_S)
    simulation = plant.simulation(controller, reference, model=model)
    # As after a brake release: the lagged motor already carries τ0 (else the arm drops first),
    # also after every reset.
    simulation.initial_tau_nm = np.array([tau0])
    simulation.reset()
    return simulation


def _live_controller(params: Params, tau0_nm: float) -> OperatingPointPid | LawController:
    """The chosen rule's PID, or (live relay on) the relay test itself."""
    if params.live_relay:
        relay = Relay(params.relay_amplitude_nm, params.relay_hysteresis_rad, bias=tau0_nm)
        return LawController(relay, 0.001)  # the same law relay_experiment uses
    gains = model_gains(params)[params.rule]
    return operating_point_pid(gains, tau0_nm, params.torque_limit_nm)


def apply_params(simulation: Simulation, params: Params) -> None:
    """New gains, τ0 and torque limit at once (bumpless); a new q0 or step is a new step now;
    switching the live relay on or off swaps the controller."""
    controller = simulation.controller
    tau0 = plant_of(params).gravity_torque_nm(simulation.nominal_model)
    if isinstance(controller, OperatingPointPid) and not params.live_relay:
        controller.pid.gains = model_gains(params)[params.rule]
        controller.pid.options = PidOptions(output_limit_nm=params.torque_limit_nm)
        controller.feedforward = np.array([tau0])
    else:
        simulation.controller = _live_controller(params, tau0)
    simulation.config = dataclasses.replace(
        simulation.config, torque_limit_nm=params.torque_limit_nm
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


def measure(
    params: Params, result: SimulationResult, progress: ProgressCallback | None = None
) -> Metrics:
    """The live step's metrics; with ``measure_on_sim`` also the relay's Ku, Tu and every rule
    (the relay is the first tenth of ``progress``, the rules the rest)."""
    plant = plant_of(params)
    ku_model, tu_model = ultimate_model(plant)
    gains = rule_gains(ku_model, tu_model, fopdt_model(plant).tangent, params.kp)
    q0 = params.operating_angle_rad
    trace = result.trace
    if result.diverged or np.count_nonzero(trace.t_s >= STEP_TIME_S) < 10:
        response = RingingStep.not_measured()
    else:
        response = ringing_step(trace, STEP_TIME_S, q0, q0 + params.step_rad)
    ku = tu = math.nan
    compared: dict[str, RingingStep] = {}
    if params.measure_on_sim:
        relay = run_relay(params)
        ku, tu = relay.ku, relay.tu
        rules_progress = None
        if progress is not None:
            report = progress
            report(0.1)
            rules_progress = lambda fraction: report(0.1 + 0.9 * fraction)  # noqa: E731
        compared = {rule: step for rule, (step, _) in compare(params, rules_progress).items()}
    return Metrics(
        response,
        ku_model=ku_model,
        tu_model=tu_model,
        ku=ku,
        tu=tu,
        gains=gains,
        rule_metrics=compared,
    )


# -- challenges ----------------------------------------------------------------------------------


def _ku_by_hand(params: Params, metrics: Metrics) -> bool:
    return (
        params.rule == "manual_p"
        and abs(params.kp / metrics.ku_model - 1.0) <= 0.10
        and 0.98 <= metrics.response.peak_ratio <= 1.02
    )


def _quarter_decay(params: Params, metrics: Metrics) -> bool:
    response = metrics.response
    reached = abs(response.step.steady_state_error) < 0.15 * params.step_rad
    return params.rule != "manual_p" and reached and 0.15 <= response.decay_ratio <= 0.35


CHALLENGES = (
    Challenge(
        "ku_by_hand",
        "Find Ku by hand",
        "rule manual_p with Kp within 10 % of the model's Ku, and the ringing sustained: peak ratio 0.98–1.02 per cycle",
        _ku_by_hand,
    ),
    Challenge(
        "quarter_decay",
        "Quarter decay",
        "with one of the tuning rules, a decay ratio (second overshoot / first) of 0.15–0.35 and |steady-state error| < 15 % of the step",
        _quarter_decay,
    ),
)


LESSON: Lesson[Params, Metrics] = Lesson(
    name="ziegler_nichols",
    title="Ziegler–Nichols tuning",
    summary="Find Ku and Tu by hand, by a gain search and by a relay; tune with the ZN, TL and Cohen–Coon tables.",
    narrative=__doc__ or "",
    params_type=Params,
    model_file="joint.xml",
    duration_s=10.0,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=draw_report,
    sweep_metrics=(
        ("overshoot_pct", "overshoot [%]"),
        ("settling_time_s", "settling time [s]"),
        ("decay_ratio", "decay ratio"),
        ("peak_ratio", "peak ratio per cycle"),
    ),
    sweep_parameters=("kp", "operating_angle_rad", "step_rad"),
    new_step=new_step,
    divergence_hint="Lower Kp below Ku (the report shows the model's Ku), or pick a tuning rule.",
    camera_position=(0.55, -1.75, 1.2),
    camera_look_at=(0.0, 0.0, 0.75),
    experiments=EXPERIMENTS,
    headless_defaults=(("measure_on_sim", True),),
)
