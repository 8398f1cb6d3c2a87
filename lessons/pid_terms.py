"""PID terms: what P, I and D each do to a joint that gravity pulls on.

## Learning goals
* See the proportional term leave a **gravity sag**: at rest, `Kp·e = m g l sin(q)`, so the
  error only shrinks as Kp grows.
* Remove the sag two ways: the **integral** term (slowly, with overshoot) or **gravity
  compensation** `g(q)` taken from the model (instantly, while the model is right).
* Damp the swing with the **derivative** term, and see its price: noise amplification, tamed by
  the derivative filter, and the *derivative kick* at a step, removed by differentiating the
  measurement instead of the error.
* See **integrator windup** when the torque saturates, and anti-windup curing it.

## What to try
1. Start with Ki = 0, the torque limit at 50 N·m, and raise Kp: the rise time shortens, the
   overshoot grows, the sag shrinks but never vanishes. Now lower the torque limit to 10 N·m
   and sweep Kp again: past Kp ≈ 30 the rise time stops improving, because the motor is
   saturated: more gain cannot buy more torque.
2. Add Ki: the sag is gone after a while. Lower the torque limit until the motor saturates and
   watch the overshoot grow; switch anti-windup on.
3. Add Kd: the overshoot falls. Turn the sensor noise up: the D term chatters. Lower the
   derivative filter's cutoff; switch the derivative to act on the measurement and the spike
   at the step disappears.
4. Run the **sweep** to measure the gain-effects table below on the simulated joint.
5. Push Ki far up (e.g. 400 with Kp = 20, Kd = 1): the loop loses control and the arm swings
   over the top. Linearised at the target q0 the closed loop is
   `I s³ + (b + Kd) s² + (Kp + m g l cos q0) s + Ki`, stable (Routh–Hurwitz) only while
   `(b + Kd)(Kp + m g l cos q0) > I·Ki`. The lab stops a run whose joint ends a full turn away
   from its reference, resets the arm and tells you.

## The plant and the controller
The joint (`assets/joint.xml`): `I q̈ + b q̇ + m g l sin q = τ` with I = 0.26 kg·m²,
b = 0.1 N·m·s/rad, m g l = 4.905 N·m; q = 0 hangs straight down.

The discrete PID, once per control period h = 1 ms:

    e_k = r_k − y_k
    u_k = sat( Kp e_k + Ki h Σ e_j + Kd d_k + g(y_k) )
    d_k = d_{k−1} + α ((x_k − x_{k−1})/h − d_{k−1}),  α = h/(h + 1/(2π f_c)),  x = e or −y

## The gain-effects table (the textbook's; the sweep measures it)

| raise | rise time | overshoot | settling time | steady-state error |
|-------|-----------|-----------|---------------|--------------------|
| Kp    | shorter   | larger    | small change  | smaller            |
| Ki    | shorter   | larger    | longer        | removed            |
| Kd    | small change | smaller | shorter      | no effect          |
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from matplotlib.figure import Figure

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.controllers.gravity import GravityCompensatedPid, GravityModel
from lab.controllers.pid import Pid, PidGains, PidOptions
from lab.lesson import Challenge, Lesson, LessonRun, SweepRange, joint_step_keys
from lab.parameters import slider, toggle
from lab.plots.step_response import draw_step_response
from lab.sim.disturbances import Disturbance, PayloadChange, Push, TorqueStep
from lab.sim.divergence import DivergenceLimits
from lab.sim.reference import StepReference, is_step_to
from lab.sim.simulation import Simulation, SimulationConfig, SimulationResult

#: The reference steps from the start angle to the target at this time [s], so that the
#: controller has seen the old reference first (otherwise no derivative kick could show).
STEP_TIME_S = 0.1
#: Start angle [rad]: hanging straight down, at rest, where no torque is needed.
START_RAD = 0.0
#: Length of one push [s].
PUSH_DURATION_S = 0.05


@dataclass(frozen=True)
class Params:
    """The PID-terms lesson's parameters (the public headless interface)."""

    kp: float = slider(
        20.0,
        low=0.0,
        high=200.0,
        step=0.5,
        unit="N·m/rad",
        label="Kp",
        help="Proportional gain: torque per radian of error",
        group="Controller",
    )
    ki: float = slider(
        0.0,
        low=0.0,
        high=400.0,
        step=1.0,
        unit="N·m/(rad·s)",
        label="Ki",
        help="Integral gain: torque per radian-second of accumulated error",
        group="Controller",
    )
    kd: float = slider(
        1.0,
        low=0.0,
        high=10.0,
        step=0.05,
        unit="N·m·s/rad",
        label="Kd",
        help="Derivative gain: torque per rad/s of error rate",
        group="Controller",
    )
    target_rad: float = slider(
        1.0,
        low=-2.5,
        high=2.5,
        step=0.05,
        unit="rad",
        label="target",
        help="Step target angle (0 hangs straight down)",
        group="Controller",
    )
    gravity_compensation: bool = toggle(
        False,
        label="gravity compensation",
        help="Add g(q) from the MuJoCo model to the torque",
        group="Controller options",
    )
    derivative_on_measurement: bool = toggle(
        False,
        label="D on measurement",
        help="Differentiate −q instead of the error: no kick at a step",
        group="Controller options",
    )
    derivative_cutoff_hz: float = slider(
        100.0,
        low=1.0,
        high=500.0,
        step=1.0,
        unit="Hz",
        label="D filter cutoff",
        help="Cutoff of the first-order derivative low-pass filter",
        group="Controller options",
    )
    anti_windup: bool = toggle(
        False,
        label="anti-windup",
        help="Clamp the integrator while the torque is saturated",
        group="Controller options",
    )
    torque_limit_nm: float = slider(
        10.0,
        low=0.5,
        high=50.0,
        step=0.5,
        unit="N·m",
        label="torque limit",
        help="Motor saturation",
        group="Plant",
    )
    noise_std_rad: float = slider(
        0.0,
        low=0.0,
        high=0.05,
        step=0.0005,
        unit="rad",
        label="sensor noise σ",
        help="Standard deviation of the angle noise",
        group="Plant",
    )
    push_torque_nm: float = slider(
        0.0,
        low=-20.0,
        high=20.0,
        step=0.5,
        unit="N·m",
        label="push torque",
        help=f"A {PUSH_DURATION_S * 1000:.0f} ms push at the disturbance time (0 = none)",
        group="Disturbances",
    )
    load_torque_nm: float = slider(
        0.0,
        low=-10.0,
        high=10.0,
        step=0.25,
        unit="N·m",
        label="load torque",
        help="A constant load from the disturbance time (0 = none)",
        group="Disturbances",
    )
    payload_kg: float = slider(
        0.0,
        low=0.0,
        high=2.0,
        step=0.05,
        unit="kg",
        label="payload",
        help="Mass picked up at the tip at the disturbance time (unknown to g(q))",
        group="Disturbances",
    )
    disturbance_time_s: float = slider(
        1.5,
        low=0.2,
        high=10.0,
        step=0.1,
        unit="s",
        label="disturbance time",
        help="When the push, load or payload arrives",
        group="Disturbances",
    )


@dataclass(frozen=True)
class Metrics:
    """What the lesson measures on the step (times from the step, at STEP_TIME_S).

    Attributes:
        step: The joint's step (in the JSON: the step keys and ``final_angle_rad``).
        peak_derivative_term_nm: Largest |D term| from the step on (the kick) [N·m].
        torque_rms_nm: RMS torque from the step on [N·m].
        derivative_rms_nm: RMS of the D term after the transient (its noise) [N·m].
    """

    step: StepMetrics = field(metadata=joint_step_keys(final_angle_rad="final_value"))
    peak_derivative_term_nm: float
    torque_rms_nm: float
    derivative_rms_nm: float


#: The D term's noise is measured from this long after the step on [s] (the transient is over).
NOISE_WINDOW_START_S = 0.5


def disturbances(params: Params) -> tuple[Disturbance, ...]:
    """The disturbances the parameters ask for (a zero size means none)."""
    t = params.disturbance_time_s
    chosen: list[Disturbance] = []
    if params.push_torque_nm != 0:
        chosen.append(Push(t, params.push_torque_nm, PUSH_DURATION_S))
    if params.load_torque_nm != 0:
        chosen.append(TorqueStep(t, params.load_torque_nm))
    if params.payload_kg != 0:
        chosen.append(PayloadChange(t, params.payload_kg))
    return tuple(chosen)


def pid_of(params: Params, dt_s: float) -> Pid:
    """The PID the parameters describe."""
    return Pid(gains_of(params), dt_s, options_of(params))


def gains_of(params: Params) -> PidGains:
    return PidGains(params.kp, params.ki, params.kd)


def options_of(params: Params) -> PidOptions:
    return PidOptions(
        derivative_on_measurement=params.derivative_on_measurement,
        derivative_cutoff_hz=params.derivative_cutoff_hz,
        anti_windup="clamping" if params.anti_windup else "none",
        output_limit_nm=params.torque_limit_nm,
    )


#: A joint a full turn away from its reference has lost control: with unstable gains the
#: torque-limited joint does not blow up numerically, it swings over the top and spins.
LOST_CONTROL = DivergenceLimits(max_abs_error_rad=2 * math.pi)


def config_of(params: Params) -> SimulationConfig:
    return SimulationConfig(
        torque_limit_nm=params.torque_limit_nm,
        noise_std_rad=params.noise_std_rad,
        disturbances=disturbances(params),
        limits=LOST_CONTROL,
    )


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The joint at rest hanging down, the reference stepping to the target at STEP_TIME_S."""
    config = config_of(params)
    dt_s = 1.0 / config.control_rate_hz
    pid = pid_of(params, dt_s)
    controller = (
        GravityCompensatedPid(pid, GravityModel(model)) if params.gravity_compensation else pid
    )
    reference = StepReference(np.array([START_RAD]), np.array([params.target_rad]), STEP_TIME_S)
    return Simulation(model, controller, reference, config, initial_q_rad=START_RAD)


def apply_params(simulation: Simulation, params: Params) -> None:
    """Change a live simulation in place.

    Gains and options change bumplessly (the PID keeps its state); a new target is a new step
    from where the reference is now; the load torque and payload act at once; pushes already
    under way are kept (the browser's push button adds them).
    """
    controller = simulation.controller
    pid = controller.pid if isinstance(controller, GravityCompensatedPid) else controller
    assert isinstance(pid, Pid)
    pid.gains = gains_of(params)
    pid.options = options_of(params)
    if params.gravity_compensation and not isinstance(controller, GravityCompensatedPid):
        simulation.controller = GravityCompensatedPid(pid, GravityModel(simulation.nominal_model))
    elif not params.gravity_compensation and isinstance(controller, GravityCompensatedPid):
        simulation.controller = pid
    pushes = tuple(d for d in simulation.config.disturbances if isinstance(d, Push))
    steady = (TorqueStep(0.0, params.load_torque_nm), PayloadChange(0.0, params.payload_kg))
    simulation.config = dataclasses.replace(config_of(params), disturbances=pushes + steady)
    target = np.array([params.target_rad])
    reference = simulation.reference
    if not is_step_to(reference, target):
        now = simulation.time_s
        simulation.reference = StepReference(reference.position_rad(now), target, now)


def toggle_step(simulation: Simulation, params: Params) -> None:
    """The "new step" button: step between the start angle and the target."""
    now = simulation.time_s
    current = simulation.reference.position_rad(now)
    target = np.array([params.target_rad])
    destination = np.array([START_RAD]) if np.array_equal(current, target) else target
    simulation.reference = StepReference(current, destination, now)


def measure(params: Params, result: SimulationResult) -> Metrics:
    """Step metrics of the joint over the step window (up to the disturbance, if any)."""
    trace = result.trace
    end = params.disturbance_time_s if disturbances(params) else math.inf
    window = trace.t_s < end
    if result.diverged or np.count_nonzero(window & (trace.t_s >= STEP_TIME_S)) < 10:
        return Metrics(StepMetrics.not_measured(), math.nan, math.nan, math.nan)
    t, q, tau = trace.t_s[window], trace.q[window, 0], trace.tau[window, 0]
    step = step_metrics(
        t, q, params.target_rad, u=tau, step_time_s=STEP_TIME_S, y_initial=START_RAD
    )
    after = t >= STEP_TIME_S
    d_term = trace.terms["d"][window, 0][after]
    quiet = t[after] >= STEP_TIME_S + NOISE_WINDOW_START_S
    d_late = d_term[quiet] if np.any(quiet) else d_term
    return Metrics(
        step=step,
        peak_derivative_term_nm=float(np.max(np.abs(d_term))),
        torque_rms_nm=float(np.sqrt(np.mean(tau[after] ** 2))),
        derivative_rms_nm=float(np.sqrt(np.mean(d_late**2))),
    )


def _fast_and_gentle(params: Params, metrics: Metrics) -> bool:
    step = metrics.step
    return (
        params.torque_limit_nm <= 10.0
        and step.overshoot_pct < 5.0
        and step.settling_time_s < 0.5
        and abs(step.steady_state_error) < 0.01
    )


def _no_sag(params: Params, metrics: Metrics) -> bool:
    return (
        not params.gravity_compensation
        and params.target_rad >= 0.75
        and abs(metrics.step.steady_state_error) < 0.002
        and metrics.step.settling_time_s < 1.5
    )


def _quiet_damping(params: Params, metrics: Metrics) -> bool:
    return (
        params.noise_std_rad >= 0.002
        and metrics.step.overshoot_pct < 10.0
        and metrics.derivative_rms_nm < 1.0
    )


CHALLENGES = (
    Challenge(
        "fast_and_gentle",
        "Fast and gentle",
        "overshoot < 5 %, 2 % settling < 0.5 s and |steady-state error| < 0.01 rad, torque limit ≤ 10 N·m",
        _fast_and_gentle,
    ),
    Challenge(
        "no_sag",
        "No sag without a model",
        "|steady-state error| < 0.002 rad and settling < 1.5 s to a target ≥ 0.75 rad, gravity compensation off",
        _no_sag,
    ),
    Challenge(
        "quiet_damping",
        "Damping through noise",
        "with sensor noise σ ≥ 0.002 rad: overshoot < 10 % and the D term's RMS after the transient < 1 N·m",
        _quiet_damping,
    ),
)


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    """The step response and the torque split into P, I, D (and gravity)."""
    metrics = run.metrics
    passed = [c.title for c in run.challenges if c.passed]
    notes = [
        f"challenges  {len(passed)}/{len(run.challenges)} passed",
        *(f"  PASS {title}" for title in passed),
    ]
    if run.diverged and run.result.divergence is not None:
        notes.append(f"DIVERGED at {run.result.divergence.time_s:.2f} s")
    p = run.params
    title = f"Kp = {p.kp:g} N·m/rad, Ki = {p.ki:g} N·m/(rad·s), Kd = {p.kd:g} N·m·s/rad"
    draw_step_response(
        figure,
        run.result.trace,
        metrics.step,
        step_time_s=STEP_TIME_S,
        torque_limit_nm=p.torque_limit_nm,
        title=title,
        notes=notes,
    )


LESSON: Lesson[Params, Metrics] = Lesson(
    name="pid_terms",
    title="PID terms",
    summary="What P, I and D each do to a joint under gravity: sag, overshoot, kick, windup, noise.",
    narrative=__doc__ or "",
    params_type=Params,
    model_file="joint.xml",
    duration_s=3.0,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=draw_report,
    sweep_metrics=(
        ("rise_time_s", "rise time [s]"),
        ("overshoot_pct", "overshoot [%]"),
        ("settling_time_s", "settling time [s]"),
        ("steady_state_error_rad", "steady-state error [rad]"),
    ),
    sweep_parameters=(SweepRange("kp", 5.0, 80.0), "ki", "kd"),
    new_step=toggle_step,
    divergence_hint="Try a lower Kp or Ki, or more Kd: (b + Kd)(Kp + m g l cos q0) > I·Ki keeps it stable.",
    camera_position=(0.55, -1.75, 1.2),
    camera_look_at=(0.0, 0.0, 0.75),
)
