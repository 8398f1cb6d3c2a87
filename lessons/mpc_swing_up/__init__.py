"""Nonlinear MPC: swinging the joint up with a motor too weak to lift it.

## Learning goals
* See a problem linear control cannot solve: the motor's limit τ_max is below the largest
  gravity torque m g l, so no constant push lifts the link past the horizontal. The energy
  must be **pumped in by swinging**, and the controller has to plan that itself.
* Read **nonlinear MPC**: at every MPC period solve, over the full nonlinear dynamics, for the
  torque sequence that best brings the link upright within the horizon; apply the first torque,
  measure again, solve again (receding horizon).
* See how the **horizon** and the **torque limit** set the number of swings, and that a horizon
  too short to see a way up leaves the controller stuck pushing against gravity.
* Be honest about **real time**: each solve takes wall time, measured here against the MPC
  period.

## The plant
The joint of `assets/joint.xml`: `I q̈ + b q̇ + m g l sin q = τ`, q = 0 hanging, q = ±π upright.
The MPC's model reads I (MuJoCo's mass matrix), b (the joint damping) and m g l (the subtree's
mass and centre of mass) from the MuJoCo model, so it is the model the physics runs. With the
default τ_max = 2.5 N·m and m g l = 4.905 N·m, a constant τ_max from hanging at rest lifts the
link only to the first root of `τ q = m g l (1 − cos q)`: about 65°.

## The optimal control problem (solved with CasADi and IPOPT)
Every MPC period h = 1/`mpc_rate_hz` (20 Hz: 50 ms), from the measured state x0 = [q, q̇]:

    min  Σ_{k<N} (1 + cos q_k) + 0.01 q̇_k² + 0.001 τ_k²  +  20 (1 + cos q_N) + 0.5 q̇_N²
    s.t. x_0 = x0,   x_{k+1} = RK4(x_k, τ_k, h),   |τ_k| ≤ τ_max

**Multiple shooting**: the states at every node are decision variables next to the torques,
and the dynamics (one Runge–Kutta step of h, torque held) are equality constraints between
nodes. IPOPT (bundled with CasADi) solves it, **warm-started** from the previous solution
moved one node on. The first torque is held for h (a zero-order hold) while the physics runs
at 1 kHz. `1 + cos q` is zero upright either way round and 2 hanging, so the plan may go up on
either side. A cold start from rest is a stationary point of this problem (every gradient is
zero hanging still), so the first guess is the angle drawn from hanging to upright.

The NMPC runs all the way: it also holds the link upright (no hand-over to an LQR).

**Swings** are counted as reversals of the angular velocity before the link reaches upright
for good (within 0.1 rad of upright to the end of the run, at least 0.5 s).

**Real time.** The simulation calls the controller synchronously: when a solve takes longer
than its period h, the simulation waits for it, so the run stays correct but is no longer
real time. The report plots every solve's wall time against h and the JSON gives the median,
p99 and maximum, and how many solves overran. A failed solve (IPOPT does not converge or
raises) falls back to the previous plan's next torque (zero if it has none) and is counted
(`fallbacks`).

## What to try
1. Run the defaults: one swing back, then up in about 2 s with τ_max = 2.5 N·m.
2. Lower the torque limit to 2 N·m: two swings, and upright later.
3. Lower it to 1.5 N·m: the 2 s horizon no longer sees a way up and the controller gets stuck
   pushing against gravity. The dotted predictions show why: every plan starts with the same
   push and swings later, and the next solve puts the swing off again. Lengthen the horizon
   to 60 steps (3 s): it swings up, with three swings.
4. Raise the torque limit above m g l = 4.9 N·m: the link goes straight up, no swing.
5. Shorten the horizon step by step and find where the swing-up fails; lengthen it and watch
   the solve times against the period (the dashed line).
6. Raise the MPC rate: the period shrinks (20 ms at 50 Hz) and the same N looks less far
   ahead; watch the solves against the shorter period.

## Libraries
CasADi builds the problem symbolically (exact derivatives by automatic differentiation) and
hands it to IPOPT, an interior-point NLP solver; ACADOS generates much faster real-time
iterations (SQP-RTI) for embedded use; Crocoddyl solves the same kind of problem by DDP on
rigid-body dynamics; OSQP (the linear `mpc` lesson) only solves QPs, the linearised problem.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.controllers.nmpc import SwingUpMpc, SwingUpProblem, pendulum_parameters
from lab.lesson import Challenge, Lesson, LiveScope, ScopeSeries, joint_step_keys
from lab.parameters import slider
from lab.results import flattened
from lab.sim.assets import load_model
from lab.sim.reference import StepReference
from lab.sim.simulation import Simulation, SimulationConfig, SimulationResult
from lessons.mpc_swing_up.analysis import (
    SolveTimes,
    arrival,
    direct_lift_angle_rad,
    solve_times,
    swing_count,
)
from lessons.mpc_swing_up.report import draw_report

NARRATIVE = __doc__ or ""
MODEL_FILE = "joint.xml"
#: The physics' rate, at which the controller is called and holds its torque [Hz].
PHYSICS_RATE_HZ = 1000.0
DURATION_S = 6.0


@dataclass(frozen=True)
class Params:
    """The swing-up lesson's parameters (the public headless interface)."""

    torque_limit_nm: float = slider(
        2.5,
        low=0.5,
        high=8.0,
        step=0.1,
        unit="N·m",
        label="torque limit τ_max",
        help="Motor saturation, known to the MPC; below m g l = 4.9 N·m it cannot lift directly",
        group="Plant",
    )
    horizon_steps: float = slider(
        40.0,
        low=5.0,
        high=100.0,
        step=1.0,
        unit="steps",
        label="horizon N",
        help="Nodes in the MPC's horizon, one MPC period apart (40 at 20 Hz is 2 s)",
        group="MPC",
        whole=True,
    )
    mpc_rate_hz: float = slider(
        20.0,
        low=10.0,
        high=50.0,
        step=5.0,
        unit="Hz",
        label="MPC rate",
        help="How often the MPC solves; the torque is held in between (period rounded to 1 ms)",
        group="MPC",
    )


def solve_every(params: Params) -> int:
    """Physics steps per MPC period: 1 kHz / rate, rounded to whole milliseconds."""
    return max(1, int(round(PHYSICS_RATE_HZ / params.mpc_rate_hz)))


def period_s(params: Params) -> float:
    """The MPC period h [s] (a whole number of 1 ms physics steps)."""
    return solve_every(params) / PHYSICS_RATE_HZ


def horizon_steps(params: Params) -> int:
    return int(round(params.horizon_steps))


def build_controller(model: mujoco.MjModel, params: Params) -> SwingUpMpc:
    """The NMPC for the parameters, on the dynamics MuJoCo's ``model`` has."""
    problem = SwingUpProblem(
        pendulum_parameters(model), params.torque_limit_nm, horizon_steps(params), period_s(params)
    )
    return SwingUpMpc(problem, 1.0 / PHYSICS_RATE_HZ, solve_every(params))


def config_of(params: Params) -> SimulationConfig:
    return SimulationConfig(control_rate_hz=PHYSICS_RATE_HZ, torque_limit_nm=params.torque_limit_nm)


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The joint hanging at rest; the reference shown is upright (π)."""
    reference = StepReference.constant(math.pi)
    return Simulation(model, build_controller(model, params), reference, config_of(params), 0.0)


def apply_params(simulation: Simulation, params: Params) -> None:
    """A new NMPC (cold-started from where the link is) and torque limit; pushes are kept."""
    pushes = simulation.config.disturbances
    simulation.config = dataclasses.replace(config_of(params), disturbances=pushes)
    simulation.controller = build_controller(simulation.nominal_model, params)


@dataclass(frozen=True)
class Metrics:
    """What the swing-up did (times from the start, hanging at rest).

    Attributes:
        step: The step from hanging (0) to the upright the link ended at (+π if it did not get
            there) (in the JSON: the step keys).
        reached_upright: Whether it stayed within 0.1 rad of upright to the end, ≥ 0.5 s.
        time_to_upright_s: When that final stay began [s]; NaN (null) if never.
        swings: Reversals of q̇ before then (all of them if never reached).
        message: What happened, in a sentence for the student.
        solve: The solves' wall times against the period (in the JSON: ``solve_time_*_ms``,
            ``mpc_period_ms``, ``solves``, ``overruns``, ``fallbacks``).
        max_abs_torque_nm: The largest |τ| applied [N·m].
        gravity_torque_nm: m g l from the MuJoCo model [N·m].
        direct_lift_angle_rad: How far a constant τ_max alone lifts the undamped link from
            hanging [rad] (null: it goes over the top).
        horizon_s: N · h, how far ahead the MPC looks [s].
    """

    step: StepMetrics = field(metadata=joint_step_keys())
    reached_upright: bool
    time_to_upright_s: float
    swings: int
    message: str
    solve: SolveTimes = field(
        metadata=flattened(
            {
                "solve_time_median_ms": "median_ms",
                "solve_time_p99_ms": "p99_ms",
                "solve_time_max_ms": "max_ms",
                "mpc_period_ms": "period_ms",
                "solves": "solves",
                "overruns": "overruns",
                "fallbacks": "fallbacks",
            }
        )
    )
    max_abs_torque_nm: float
    gravity_torque_nm: float
    direct_lift_angle_rad: float
    horizon_s: float


def upright_target_rad(final_q_rad: float) -> float:
    """The upright angle (an odd multiple of π) nearest to ``final_q_rad``."""
    return math.pi * (2 * round((final_q_rad - math.pi) / (2 * math.pi)) + 1)


def outcome_message(params: Params, metrics_so_far: dict[str, float | bool | int]) -> str:
    """The run's outcome in a sentence: how it went up, or why it did not."""
    limit, horizon = params.torque_limit_nm, horizon_steps(params) * period_s(params)
    if metrics_so_far["reached"]:
        return (
            f"upright after {metrics_so_far['time_s']:.2f} s and {metrics_so_far['swings']} "
            f"swing(s) with τ_max = {limit:g} N·m"
        )
    return (
        f"did not reach upright: with τ_max = {limit:g} N·m the {horizon:g} s horizon "
        f"({horizon_steps(params)} steps) found no way up (highest: "
        f"{math.degrees(metrics_so_far['highest_rad']):.0f}°); lengthen the horizon or raise "
        "the torque limit"
    )


def measure(params: Params, result: SimulationResult) -> Metrics:
    """Arrival, swings, solve times and the step metrics of the run."""
    trace = result.trace
    mgl = pendulum_parameters(load_model(MODEL_FILE)).gravity_torque_nm
    solved = trace.signals["solved"][:, 0] > 0
    times = solve_times(
        trace.signals["solve_time_s"][solved, 0],
        period_s(params),
        int(np.count_nonzero(trace.signals["fallback"][solved, 0] > 0)),
    )
    t, q, qd = trace.t_s, trace.q[:, 0], trace.qd[:, 0]
    up = arrival(t, q)
    swings = swing_count(qd[: up.index])
    step = StepMetrics.not_measured()
    if not result.diverged and len(t) >= 10:
        target = upright_target_rad(float(q[-1])) if up.reached else math.pi
        step = step_metrics(t, q, target, u=trace.tau[:, 0], step_time_s=0.0, y_initial=0.0)
    highest = float(np.max(np.abs(q))) if len(q) else 0.0
    summary = {"reached": up.reached, "time_s": up.time_s, "swings": swings}
    message = outcome_message(params, {**summary, "highest_rad": min(highest, math.pi)})
    if times.fallbacks:
        message += f"; {times.fallbacks} solve(s) failed and fell back"
    return Metrics(
        step=step,
        reached_upright=up.reached,
        time_to_upright_s=up.time_s,
        swings=swings,
        message=message,
        solve=times,
        max_abs_torque_nm=float(np.max(np.abs(trace.tau))) if len(t) else math.nan,
        gravity_torque_nm=mgl,
        direct_lift_angle_rad=direct_lift_angle_rad(params.torque_limit_nm, mgl),
        horizon_s=horizon_steps(params) * period_s(params),
    )


#: The low-torque challenge's limit [N·m] and time [s].
LOW_TORQUE_NM = 1.5
QUICK_UPRIGHT_S = 3.0


def _low_torque(params: Params, metrics: Metrics) -> bool:
    return params.torque_limit_nm <= LOW_TORQUE_NM and metrics.reached_upright


def _quick_and_real_time(params: Params, metrics: Metrics) -> bool:
    return (
        params.torque_limit_nm < metrics.gravity_torque_nm
        and metrics.reached_upright
        and metrics.time_to_upright_s < QUICK_UPRIGHT_S
        and metrics.solve.overruns == 0
        and metrics.solve.fallbacks == 0
    )


CHALLENGES = (
    Challenge(
        "low_torque",
        "Up with a weak motor",
        f"reach upright with τ_max ≤ {LOW_TORQUE_NM:g} N·m (under a third of m g l)",
        _low_torque,
    ),
    Challenge(
        "quick_and_real_time",
        "Quick and in real time",
        f"with τ_max below m g l: upright within {QUICK_UPRIGHT_S:g} s, no solve longer than "
        "the MPC period and no fallback",
        _quick_and_real_time,
    ),
)


def nearest_upright_rad(q_rad: float) -> float:
    """The upright angle nearest to ``q_rad``: an odd multiple of π (the link may go up on
    either side, and round more than once) [rad]."""
    return math.pi * (2.0 * round((q_rad - math.pi) / (2.0 * math.pi)) + 1.0)


def sample_scope(simulation: Simulation) -> tuple[float, ...]:
    """The live scope: the angle, the upright it is nearest to [deg], the torque [N·m]."""
    q = float(simulation.data.qpos[simulation.qpos_index][0])
    return (math.degrees(q), math.degrees(nearest_upright_rad(q)), float(simulation.tau_nm[0]))


SCOPE = LiveScope(
    series=(
        ScopeSeries("q [deg]", "left", "#ff7f0e"),
        ScopeSeries("nearest upright [deg]", "left", "#777777", dashed=True),
        ScopeSeries("τ [N·m]", "right", "#111111"),
    ),
    sample=sample_scope,
    left_label="angle [deg]",
    right_label="torque [N·m]",
)


LESSON: Lesson[Params, Metrics] = Lesson(
    name="mpc_swing_up",
    title="Nonlinear MPC: swing-up",
    summary="Swing the joint up with a torque too small to lift it: CasADi/IPOPT NMPC, "
    "horizon vs swings, solve time vs period.",
    narrative=NARRATIVE,
    params_type=Params,
    model_file=MODEL_FILE,
    duration_s=DURATION_S,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=draw_report,
    sweep_metrics=(
        ("time_to_upright_s", "time to upright [s]"),
        ("swings", "swings"),
        ("solve_time_median_ms", "median solve time [ms]"),
        ("solve_time_p99_ms", "p99 solve time [ms]"),
    ),
    sweep_parameters=("torque_limit_nm", "horizon_steps", "mpc_rate_hz"),
    camera_position=(0.55, -2.2, 1.1),
    camera_look_at=(0.0, 0.0, 1.0),
    divergence_hint="Lengthen the horizon or raise the torque limit.",
    scope=SCOPE,
)
