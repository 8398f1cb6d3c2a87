"""Impedance vs admittance: the same arm, the same wall, two ways to be compliant.

## Learning goals
* Make the tip of the 2-link arm behave like a **mass–spring–damper** ``M_d ë + B_d ė + K_d e =
  F_ext`` (e = x − x_d) in two ways: **impedance control** on a torque-controlled arm (Franka,
  KUKA iiwa) and **admittance control** on a position-controlled arm with a wrist force/torque
  sensor (UR, FANUC). Measure the stiffness and damping each actually delivers.
* See the classic trade-off, measured: unmodelled **joint friction** spoils the impedance
  controller's free-motion accuracy but not the admittance controller's (its stiff inner loop
  rejects it); a **stiff wall** is easy for impedance control and makes admittance control
  chatter or go unstable.

## What to try
1. Default scenario (impedance, a 3·10⁴ N/m wall at x = 0.65 m, 0.5 N·m joint friction): the
   target moves in free space; a staircase push along −x probes the stiffness (top middle: the
   measured points against the K_d line); then the target goes through the wall and the virtual
   spring presses with the commanded contact force (top right).
2. Switch to admittance: in free space the tip sits on its target (friction is no matter), but
   at the wall the force chatters — the tip bounces off it again and again. Set M_d to 0.1 kg on
   a 3·10⁵ N/m wall and the loop goes unstable: the run is stopped and reported. Find gains that
   hold the stiff wall (challenge "Admittance on a stiff wall": try M_d = 1 kg with a softer
   inner loop, K_p = 3000 N·m/rad, K_D = 30 N·m·s/rad).
3. Raise the joint friction: impedance control's error at rest grows (the tip stops wherever
   the spring force K_d e no longer overcomes the friction felt at the tip), admittance control's
   stays below a micrometre (the joint PD is thousands of N·m/rad stiff). Friction also biases the
   stiffness and damping the push measures for impedance control (stiction looks like extra
   stiffness, Coulomb friction like extra damping): set it to 0 for challenge "As designed".
4. Switch inertia shaping on (impedance): the apparent mass becomes M_d instead of the arm's own
   Λ(q) — but it needs the force sensor, and on the stiff wall it chatters like admittance control
   does: it *is* force feedback.
5. Pick the soft spring pad: both controllers are stable, and both press less than commanded:
   the pad and the virtual spring are in series, F = F_c / (1 + K_d / K_pad).
6. Admittance: raise the inner K_D. Sampled every h = 1 ms, the joint velocity loop survives
   only while K_D·h·λ_max(M⁻¹) < 2 (the report's "inner K_D limit", at the run's last pose); a
   little above it the elbow chatters between the torque limits (on the sim: quiet at 1.05× the
   estimate, chattering at 1.2×).
7. Turn up the F/T noise and lower the force filter: admittance control (and shaping) feel it;
   plain impedance control does not use the sensor at all.
8. In the browser, drag the target gizmo and push the tip with the push buttons: the arrows are
   the commanded force (blue) and the F/T sensor's measured force (red).
9. Run **Compare impedance vs admittance**: both controllers on this scenario, on a 3·10⁵ N/m
   wall and on a 1000 N/m pad fill the table with what the sim measured, next to the textbook's
   (headless, ``robot-lab run impedance_admittance --json`` does it by default).

## The equations
Impedance (torque control, no sensor): ``τ = Jᵀ (K_d (x_d − x) + B_d (ẋ_d − ẋ)) + g(q)``. The
apparent mass is the arm's own task-space inertia Λ(q) = (J M⁻¹ Jᵀ)⁻¹, Λ_xx ≈ 0.53 kg here.
With inertia shaping, ``τ = M J⁻¹ (ẍ_d + M_d⁻¹(K_d e + B_d ė + F_ext) − J̇ q̇) + c + g − Jᵀ F_ext``
(the sensed F_ext enters) and the apparent mass is M_d.

Admittance (position control + F/T sensor): the outer loop integrates
``M_d ẍ_c + B_d ẋ_c + K_d (x_c − x_d) = F_ext`` (F_ext low-passed at the filter cutoff) to a
commanded pose x_c; IK turns it into q_ref; a stiff joint PD ``τ = K_p (q_ref − q) + K_D (q̇_ref −
q̇) + g(q)`` tracks it. Its static stiffness is K_d in series with the inner loop's own,
``1 / (1/K_d + (J Jᵀ)_xx / K_p)`` (486 N/m for K_d = 500 N/m, K_p = 5000 N·m/rad).

The damping ratio along x is ζ = B_d / (2 √(K_d M)), M = M_d (admittance, shaping) or Λ_xx
(plain impedance). The lesson measures K from the push plateaus (F = K Δx) and M, B by least
squares on ``F − K Δx = M ẍ + B ẋ`` over the push and the free response after it.

The wall is a MuJoCo soft contact tuned to a spring K_env [N/m] with a little damping (see
``lab/sim/environment.py``, which also explains why its contact impedance is set far below
MuJoCo's default); its static stiffness is measured with MuJoCo on every run. Against a stiff
wall the admittance loop closes through the wall: the stiffer it is, the higher the loop's gain,
and the lag of the inner loop, the force filter and the 1 ms sampling make it ring.

## The textbook table (the comparison fills in what the sim measured next to it)

| | impedance | admittance |
|---|---|---|
| hardware | torque-controlled | position-controlled + F/T sensor |
| free-motion accuracy with friction | poorer | accurate (stiff inner loop) |
| stiff environment | stable, good contact | chatter / unstable |
| soft environment | fine | better |

## Where the sim disagrees with the textbook
* "Impedance control is stable on any wall" holds for plain impedance; with inertia shaping it
  uses the force sensor and chatters on the stiff wall like admittance control does.
* Admittance control chatters here already on the default 3·10⁴ N/m wall; whether it does
  depends on M_d, K_p and the filter as much as on the wall (M_d = 1 kg with K_p = 3000 N·m/rad
  holds a 3·10⁵ N/m wall).
* "Admittance control renders K_d" — only up to the inner loop's compliance in series (above).
* The contact-force overshoot at impact is large for *both* on a stiff wall: the tip arrives with
  speed and the wall stops it within milliseconds, before any controller reacts. Only a slower
  approach helps (challenge "Gentle touch").
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.controllers.admittance import AdmittanceController, inner_damping_limit_nms_rad
from lab.controllers.impedance import ImpedanceController
from lab.errors import LabError
from lab.lesson import (
    PLANE_XZ,
    Experiment,
    ExperimentResult,
    ForceArrow,
    Lesson,
    LiveScope,
    ScopeSeries,
    TaskSpaceTarget,
)
from lab.pushes import PLANE_XZ_DIRECTIONS, SitePush
from lab.results import to_json
from lab.sim.disturbances import Disturbance, SiteForce
from lab.sim.environment import apply_environment
from lab.sim.reference import StepReference
from lab.sim.simulation import ProgressCallback, Simulation, SimulationConfig, SimulationResult
from lessons.impedance_admittance import scenarios as sc
from lessons.impedance_admittance.challenges import CHALLENGES
from lessons.impedance_admittance.model import (
    CONTROLLERS,
    LOST_CONTROL,
    MODEL_FILE,
    STIFF_WALL_N_M,
    TARGET_HIGH_M,
    TARGET_LOW_M,
    ComparisonRow,
    ContactOutcome,
    Metrics,
    Params,
    environment_of,
    expected_mass_kg,
    expected_stiffness_n_m,
    impedance_of,
    joint_angles_of,
    nominal_model,
    scenario_of,
    wall_stiffness_n_m,
)
from lessons.impedance_admittance.report import (
    COMPARISON_HEADER,
    comparison_rows,
    draw_comparison,
)
from lessons.impedance_admittance.report_figure import draw_report


def inner_controller(model: mujoco.MjModel, params: Params, dt_s: float) -> sc.TaskController:
    """The controller the parameters choose, its target at the scenario's start."""
    x_d = np.array([sc.START_M[0], 0.0, sc.START_M[1]])
    if params.controller == "admittance":
        return AdmittanceController(
            model,
            impedance_of(params),
            x_d,
            dt_s,
            inner_kp_nm_rad=params.inner_kp_nm_rad,
            inner_kd_nms_rad=params.inner_kd_nms_rad,
            force_filter_hz=params.force_filter_hz,
        )
    return ImpedanceController(
        model,
        impedance_of(params),
        x_d,
        dt_s,
        inertia_shaping=params.inertia_shaping,
        force_filter_hz=params.force_filter_hz,
    )


def config_of(params: Params, live_pushes: tuple[Disturbance, ...] = ()) -> SimulationConfig:
    """F/T noise, the staircase push (plus the browser's ``live_pushes``), the speed limit."""
    return SimulationConfig(
        sensor_noise_std=params.sensor_noise_n,
        disturbances=sc.push_forces(params.push_force_n) + live_pushes,
        limits=LOST_CONTROL,
    )


def _apply_plant(simulation: Simulation, params: Params) -> None:
    """The environment and the joint friction, on the simulation's own model (unknown to the
    controllers, which hold the nominal model)."""
    apply_environment(simulation.model, environment_of(params))
    simulation.model.dof_frictionloss[:] = params.joint_friction_nm
    mujoco.mj_forward(simulation.model, simulation.data)


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The arm at rest at the start target; the scenario drives x_d."""
    config = config_of(params)
    dt_s = 1.0 / config.control_rate_hz
    q0 = np.array(joint_angles_of(model, *sc.START_M))
    controller = sc.ScenarioController(inner_controller(model, params, dt_s), scenario_of(params))
    simulation = Simulation(model, controller, StepReference.constant(q0), config, initial_q_rad=q0)
    _apply_plant(simulation, params)
    return simulation


def _scenario_controller(simulation: Simulation) -> sc.ScenarioController:
    controller = simulation.controller
    if not isinstance(controller, sc.ScenarioController):
        raise LabError(
            f"not an impedance/admittance simulation: its controller is {type(controller).__name__}"
        )
    return controller


def apply_params(simulation: Simulation, params: Params) -> None:
    """Change a live simulation in place: gains, controller, environment, friction, noise.

    A new controller type starts from the current target; the browser's pushes are kept.
    """
    wrapper = _scenario_controller(simulation)
    inner = wrapper.inner
    wanted = AdmittanceController if params.controller == "admittance" else ImpedanceController
    if not isinstance(inner, wanted):
        fresh = inner_controller(simulation.nominal_model, params, simulation.dt_s)
        fresh.x_d_m = inner.x_d_m.copy()
        fresh.reset()
        wrapper.inner = inner = fresh
    inner.impedance = impedance_of(params)
    inner.force_filter_hz = params.force_filter_hz
    if isinstance(inner, AdmittanceController):
        inner.inner_kp_nm_rad = params.inner_kp_nm_rad
        inner.inner_kd_nms_rad = params.inner_kd_nms_rad
    else:
        inner.inertia_shaping = params.inertia_shaping
    wrapper.scenario = scenario_of(params)
    live = tuple(
        d
        for d in simulation.config.disturbances
        if not (isinstance(d, SiteForce) and d.source == sc.PROBE_SOURCE)
    )
    simulation.config = config_of(params, live)
    _apply_plant(simulation, params)


def _get_target(simulation: Simulation) -> np.ndarray:
    return np.array(_scenario_controller(simulation).inner.x_d_m, dtype=float)


def _set_target(simulation: Simulation, x_d_m: np.ndarray) -> None:
    _scenario_controller(simulation).manual_target(x_d_m)


TARGET = TaskSpaceTarget(_get_target, _set_target, TARGET_LOW_M, TARGET_HIGH_M, axes=PLANE_XZ)


def divergence_hint(params: Params) -> str:
    """What to try when the loop with ``params`` went unstable: advice for the controller in use."""
    if params.controller == "admittance":
        return (
            "Admittance on a stiff wall: raise M_d, lower the inner K_p or the wall stiffness — "
            "the contact mode rings at about √(K_wall / M_d)."
        )
    if params.inertia_shaping:
        return (
            "Inertia-shaped impedance on a stiff wall: raise M_d or lower the wall stiffness — "
            "the F/T feedback rings at about √(K_wall / M_d)."
        )
    return "Impedance: lower K_d or raise B_d, or soften the wall."


def commanded_force_world_n(controller: sc.TaskController) -> np.ndarray:
    """The force the controller asks the tip to exert now [N], world (3,)."""
    if isinstance(controller, AdmittanceController):
        k = np.asarray(controller.impedance.stiffness_n_m)
        force = np.zeros(3)
        force[[0, 2]] = k * (controller.x_d_m - controller.x_c_m)[[0, 2]]
        return force
    return np.array(controller.force_command_n, dtype=float)


def measured_force_world_n(simulation: Simulation) -> np.ndarray:
    """The external force on the tip the F/T sensor measures now [N], world (3,): minus its
    reading, rotated from the sensor frame."""
    data = simulation.data
    rotation = data.site("ee_sensor").xmat.reshape(3, 3)
    return -(rotation @ data.sensor("ee_force").data)


def force_arrows(simulation: Simulation) -> list[ForceArrow]:
    """The commanded force (blue) and the F/T sensor's measured force on the tip (red)."""
    origin = simulation.data.site("ee").xpos.copy()
    measured = measured_force_world_n(simulation)
    commanded = commanded_force_world_n(_scenario_controller(simulation).inner)
    return [
        ForceArrow("commanded", origin, commanded, (31, 119, 180)),
        ForceArrow("measured", origin, measured, (214, 39, 40)),
    ]


def scope_sample(simulation: Simulation) -> tuple[float, ...]:
    """The live scope: the tip's x and x_d [mm], and the force the tip exerts along x [N] as
    the F/T sensor measures it and as the controller commands it (one sign for both: in a
    steady contact the two lines meet) — position tracking and contact force as they happen."""
    tip_x_m = float(simulation.data.site("ee").xpos[0])
    target_x_m = float(_get_target(simulation)[0])
    measured = measured_force_world_n(simulation)
    commanded = commanded_force_world_n(_scenario_controller(simulation).inner)
    # measured_force_world_n is the force on the tip; the tip exerts its opposite.
    return (1000 * tip_x_m, 1000 * target_x_m, -float(measured[0]), float(commanded[0]))


SCOPE = LiveScope(
    series=(
        ScopeSeries("tip x [mm]", "left", "#1f77b4"),
        ScopeSeries("x_d [mm]", "left", "#777777", dashed=True),
        ScopeSeries("F_x by the tip, measured [N]", "right", "#d62728"),
        ScopeSeries("F_x commanded [N]", "right", "#9467bd", dashed=True),
    ),
    sample=scope_sample,
    left_label="x [mm]",
    right_label="tip's force along x [N]",
)


def measure(
    params: Params, result: SimulationResult, progress: ProgressCallback | None = None
) -> Metrics:
    """Measured stiffness and damping, free-motion errors, contact behaviour, and with
    ``compare_on_sim`` the comparison (six more runs; ``progress`` reports them, 0–1)."""
    metrics = measure_run(params, result)
    if params.compare_on_sim:
        metrics = dataclasses.replace(metrics, comparison=compare(params, progress))
    return metrics


def shoulder_step(result: SimulationResult) -> StepMetrics:
    """The shoulder's step metrics for the free move (MOVE_START_S until the push)."""
    trace = result.trace
    window = trace.t_s < sc.PUSH_START_S
    if result.diverged or np.count_nonzero(window & (trace.t_s >= sc.MOVE_START_S)) < 10:
        return StepMetrics.not_measured()
    model = nominal_model()
    start = joint_angles_of(model, *sc.START_M)[0]
    target = joint_angles_of(model, *sc.FREE_END_M)[0]
    return step_metrics(
        trace.t_s[window],
        trace.q[window, 0],
        target,
        u=trace.tau[window],
        step_time_s=sc.MOVE_START_S,
        y_initial=start,
    )


def measure_run(params: Params, result: SimulationResult) -> Metrics:
    """This run's measurements (no comparison): the wall by a MuJoCo probe, the rest from the
    trace (NaN where the run ended before a phase)."""
    model, trace = nominal_model(), result.trace
    wall = wall_stiffness_n_m(environment_of(params))
    expected_mass = expected_mass_kg(params)
    ratio = params.damping_x_n_s_m / (2 * math.sqrt(params.stiffness_x_n_m * expected_mass))
    if len(trace) < 10:
        identified, free = sc.NOT_IDENTIFIED, sc.FreeMotion(math.nan, math.nan)
        touch = sc.contact(
            np.zeros(1),
            sc.TipTrace(np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2))),
            result.diverged,
        )
    else:
        tip = sc.nominal_tip_trace(model, trace)
        scenario = scenario_of(params)
        dt_s = float(trace.t_s[1] - trace.t_s[0])
        identified = sc.identify(trace.t_s, tip, params.push_force_n, dt_s)
        free = sc.free_motion(trace.t_s, tip, scenario)
        touch = sc.contact(trace.t_s, tip, result.diverged)
    return Metrics(
        step=shoulder_step(result),
        controller=params.controller,
        measured_wall_stiffness_n_m=wall,
        measured_stiffness_n_m=identified.stiffness_n_m,
        measured_damping_n_s_m=identified.damping_n_s_m,
        measured_mass_kg=identified.mass_kg,
        measured_damping_ratio=identified.damping_ratio,
        expected_stiffness_n_m=expected_stiffness_n_m(params),
        expected_mass_kg=expected_mass,
        expected_damping_ratio=ratio,
        free_tracking_rms_mm=free.tracking_rms_mm,
        free_rest_error_mm=free.rest_error_mm,
        contact_force_final_n=touch.final_force_n,
        contact_force_peak_n=touch.peak_force_n,
        contact_overshoot_pct=touch.overshoot_pct,
        contact_settling_time_s=touch.settling_time_s,
        contact_losses=touch.losses,
        force_oscillation_n=touch.oscillation_n,
        contact_behaviour=touch.behaviour,
        inner_kd_limit_nms_rad=(
            inner_kd_limit_at(model, trace.q[-1], float(trace.t_s[1] - trace.t_s[0]))
            if len(trace) >= 2
            else math.nan
        ),
    )


def inner_kd_limit_at(model: mujoco.MjModel, q_rad: np.ndarray, dt_s: float) -> float:
    """The inner loop's K_D sampling limit 2/(h·λ_max(M⁻¹)) at ``q_rad`` [N·m·s/rad], with M
    from MuJoCo at that pose and h = ``dt_s`` the control period."""
    # Not a TaskSpace (that would copy the model on every run) nor a new MjData (~1.3 ms).
    data = sc.scratch_data(model)
    data.qpos[:] = q_rad
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_crb(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    return inner_damping_limit_nms_rad(mass_matrix, dt_s)


def run_scenario(params: Params, duration_s: float = sc.SCENARIO_END_S) -> SimulationResult:
    """One headless run of the scenario."""
    return build_simulation(nominal_model(), params).run(duration_s)


#: The soft pad of the comparison [N/m].
SOFT_PAD_N_M = 1000.0


#: A contact-force trace for the comparison's plot: (time [s], force on the surface [N]).
ForceTrace = tuple[np.ndarray, np.ndarray]


def compare(params: Params, progress: ProgressCallback | None = None) -> dict[str, ComparisonRow]:
    """Both controllers on this scenario, on a STIFF_WALL_N_M wall and on a SOFT_PAD_N_M pad,
    with the same gains: one row of measurements per controller."""
    return compare_with_traces(params, progress)[0]


def compare_with_traces(
    params: Params, progress: ProgressCallback | None = None
) -> tuple[dict[str, ComparisonRow], dict[str, dict[str, ForceTrace]]]:
    """:func:`compare`, plus each run's contact force: traces[controller][environment]."""
    table: dict[str, ComparisonRow] = {}
    traces: dict[str, dict[str, ForceTrace]] = {}
    runs = 0

    def run(varied: Params) -> tuple[Metrics, SimulationResult]:
        nonlocal runs
        result = run_scenario(varied)
        runs += 1
        if progress is not None:
            progress(runs / (3 * len(CONTROLLERS)))
        return measure_run(varied, result), result

    for kind in CONTROLLERS:
        mine = dataclasses.replace(params, controller=kind, compare_on_sim=False)
        stiff = dataclasses.replace(mine, environment="wall", wall_stiffness_n_m=STIFF_WALL_N_M)
        soft = dataclasses.replace(mine, environment="spring", spring_stiffness_n_m=SOFT_PAD_N_M)
        this, this_result = run(mine)
        elsewhere: dict[str, ContactOutcome] = {}
        traces[kind] = {"this": _contact_force(this_result)}
        for name, varied in (("stiff_wall", stiff), ("spring", soft)):
            metrics, result = run(varied)
            traces[kind][name] = _contact_force(result)
            elsewhere[name] = _contact_outcome(metrics, result)
        table[kind] = _comparison_row(this, elsewhere["stiff_wall"], elsewhere["spring"])
    return table, traces


def _comparison_row(
    this: Metrics, stiff_wall: ContactOutcome, spring: ContactOutcome
) -> ComparisonRow:
    return ComparisonRow(
        free_rest_error_mm=this.free_rest_error_mm,
        free_tracking_rms_mm=this.free_tracking_rms_mm,
        contact_overshoot_pct=this.contact_overshoot_pct,
        contact_settling_time_s=this.contact_settling_time_s,
        contact_behaviour=this.contact_behaviour,
        measured_stiffness_n_m=this.measured_stiffness_n_m,
        expected_stiffness_n_m=this.expected_stiffness_n_m,
        measured_damping_n_s_m=this.measured_damping_n_s_m,
        measured_damping_ratio=this.measured_damping_ratio,
        expected_damping_ratio=this.expected_damping_ratio,
        stiff_wall=stiff_wall,
        spring=spring,
    )


def _contact_outcome(metrics: Metrics, result: SimulationResult) -> ContactOutcome:
    divergence = result.divergence
    return ContactOutcome(
        behaviour=metrics.contact_behaviour,
        oscillation_n=metrics.force_oscillation_n,
        overshoot_pct=metrics.contact_overshoot_pct,
        settling_time_s=metrics.contact_settling_time_s,
        losses=metrics.contact_losses,
        divergence=None if divergence is None else divergence.reason,
    )


def _contact_force(result: SimulationResult) -> ForceTrace:
    trace = result.trace
    tip = sc.nominal_tip_trace(nominal_model(), trace)
    contact = trace.t_s >= sc.APPROACH_START_S - 0.1
    return trace.t_s[contact], -tip.external_force_n[contact, 0]


# -- the experiment ------------------------------------------------------------------------------


def _compare_run(params: Params, progress: ProgressCallback) -> ExperimentResult:
    table, traces = compare_with_traces(params, progress)
    rows = comparison_rows(params, table)
    markdown = "| " + " | ".join(COMPARISON_HEADER) + " |\n|" + "---|" * len(COMPARISON_HEADER)
    markdown += "\n" + "\n".join("| " + " | ".join(row) + " |" for row in rows)
    return ExperimentResult(
        to_json(table),
        comparison_summary(params, table) + "\n\n" + markdown,
        {"rows": rows, "traces": traces},
    )


def comparison_summary(params: Params, table: dict[str, ComparisonRow]) -> str:
    """Two sentences on what the comparison measured."""
    imp, adm = table["impedance"], table["admittance"]
    return (
        f"With {params.joint_friction_nm:g} N·m of joint friction the tip stopped "
        f"{imp.free_rest_error_mm:.3g} mm from its target under impedance control "
        f"and {adm.free_rest_error_mm:.3g} mm under admittance control. On the "
        f"{STIFF_WALL_N_M:.0e} N/m wall impedance control was **{imp.stiff_wall.behaviour}** "
        f"and admittance control **{adm.stiff_wall.behaviour}**"
        + (f" ({adm.stiff_wall.divergence})" if adm.stiff_wall.divergence else "")
        + "."
    )


EXPERIMENTS = (
    Experiment(
        "compare",
        "Compare impedance vs admittance",
        "Runs both controllers on this scenario and on a 3·10⁵ N/m wall, and fills the table.",
        _compare_run,
        draw_comparison,
    ),
)


LESSON: Lesson[Params, Metrics] = Lesson(
    name="impedance_admittance",
    title="Impedance vs admittance",
    summary="Compliance two ways on the 2-link arm: a wall, pushes, a wrist F/T sensor, measured stiffness.",
    narrative=__doc__ or "",
    params_type=Params,
    model_file=MODEL_FILE,
    duration_s=sc.SCENARIO_END_S,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=draw_report,
    sweep_metrics=(
        ("measured_stiffness_n_m", "measured stiffness x [N/m]"),
        ("measured_damping_ratio", "measured damping ratio x"),
        ("free_rest_error_mm", "free-motion error at rest [mm]"),
        ("contact_overshoot_pct", "contact-force overshoot [%]"),
        ("force_oscillation_n", "contact-force oscillation [N]"),
    ),
    sweep_parameters=(
        "stiffness_x_n_m",
        "mass_x_kg",
        "wall_stiffness_n_m",
        "joint_friction_nm",
        "inner_kp_nm_rad",
        "force_filter_hz",
    ),
    # From −y and a little in front of the wall: the arm's plane and the face the tip touches.
    camera_position=(0.3, -2.1, 1.05),
    camera_look_at=(0.45, 0.0, 0.85),
    push=SitePush(site="ee", directions=PLANE_XZ_DIRECTIONS),
    target=TARGET,
    force_arrows=force_arrows,
    scope=SCOPE,
    divergence_hint=divergence_hint,
    experiments=EXPERIMENTS,
    headless_defaults=(("compare_on_sim", True),),
)
