"""Parameters, metrics and the objects they describe, for :mod:`lessons.impedance_admittance`."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lab.analysis.step_metrics import StepMetrics
from lab.controllers.impedance import CartesianImpedance
from lab.kinematics import TaskSpace
from lab.lesson import joint_step_keys
from lab.parameters import choice, slider, toggle
from lab.results import flattened
from lab.sim.assets import load_model
from lab.sim.divergence import DivergenceLimits
from lab.sim.environment import (
    Environment,
    damping_for_ratio,
    joint_angles_at,
    measure_stiffness,
)
from lessons.impedance_admittance import scenarios as sc

MODEL_FILE = "arm2.xml"
CONTROLLERS = ("impedance", "admittance")
#: The "very stiff wall" of the comparison and of the claims [N/m].
STIFF_WALL_N_M = 3.0e5
#: Damping ratio of the surfaces for the tip's mass on them (a wall rings a little; a spring
#: pad barely dampens).
WALL_DAMPING_RATIO, SPRING_DAMPING_RATIO, TIP_MASS_KG = 0.1, 0.02, 0.5
#: The tip radius [m]: x_touch = surface − radius. The contact target is kept within reach.
TIP_RADIUS_M, MAX_TARGET_X_M = 0.03, 0.8
#: A joint faster than this has lost control [rad/s]: stable runs stay below 1.1 rad/s, chatter
#: below 4, an unstable admittance loop on a stiff wall passes 12 within a second.
LOST_CONTROL = DivergenceLimits(max_abs_qd_rad_s=12.0)
#: The box the browser's target gizmo may move in [m]: every corner within reach, the elbow
#: bent (away from the stretched-out singularity).
TARGET_LOW_M, TARGET_HIGH_M = (0.3, 0.0, 0.75), (0.75, 0.0, 1.05)


@dataclass(frozen=True)
class Params:
    """The impedance/admittance lesson's parameters (the public headless interface)."""

    controller: str = choice(
        "impedance",
        CONTROLLERS,
        label="controller",
        help="Impedance (torque control) or admittance (position control + F/T sensor)",
        group="Controller",
    )
    stiffness_x_n_m: float = slider(
        500.0,
        low=50.0,
        high=3000.0,
        step=10.0,
        unit="N/m",
        label="K_d x",
        help="Desired stiffness along world x (towards the wall)",
        group="Impedance",
    )
    stiffness_z_n_m: float = slider(
        500.0,
        low=50.0,
        high=3000.0,
        step=10.0,
        unit="N/m",
        label="K_d z",
        help="Desired stiffness along world z (vertical)",
        group="Impedance",
    )
    damping_x_n_s_m: float = slider(
        17.0,
        low=0.0,
        high=200.0,
        step=0.5,
        unit="N·s/m",
        label="B_d x",
        help="Desired damping along x",
        group="Impedance",
    )
    damping_z_n_s_m: float = slider(
        17.0,
        low=0.0,
        high=200.0,
        step=0.5,
        unit="N·s/m",
        label="B_d z",
        help="Desired damping along z",
        group="Impedance",
    )
    mass_x_kg: float = slider(
        0.3,
        low=0.05,
        high=5.0,
        step=0.05,
        unit="kg",
        label="M_d x",
        help="Desired apparent mass along x (admittance, or impedance with inertia shaping)",
        group="Impedance",
    )
    mass_z_kg: float = slider(
        0.3,
        low=0.05,
        high=5.0,
        step=0.05,
        unit="kg",
        label="M_d z",
        help="Desired apparent mass along z",
        group="Impedance",
    )
    inertia_shaping: bool = toggle(
        False,
        label="inertia shaping",
        help="Impedance only: make the apparent mass M_d (uses the force sensor)",
        group="Impedance",
    )
    inner_kp_nm_rad: float = slider(
        5000.0,
        low=100.0,
        high=10000.0,
        step=50.0,
        unit="N·m/rad",
        label="inner K_p",
        help="Admittance: stiffness of the joint position loop",
        group="Admittance inner loop",
    )
    inner_kd_nms_rad: float = slider(
        50.0,
        low=0.0,
        high=200.0,
        step=1.0,
        unit="N·m·s/rad",
        label="inner K_D",
        help=(
            "Admittance: damping of the joint position loop. Sampled every h = 1 ms it "
            "chatters above 2/(h·λ_max(M⁻¹)), which falls as the arm straightens"
        ),
        group="Admittance inner loop",
    )
    environment: str = choice(
        "wall",
        ("free", "wall", "spring"),
        label="environment",
        help="Free space, a wall of the stiffness below, or a soft spring pad",
        group="Environment",
    )
    wall_stiffness_n_m: float = slider(
        3.0e4,
        low=1.0e3,
        high=3.0e5,
        step=1.0e3,
        unit="N/m",
        label="wall stiffness",
        help="Static stiffness of the wall (MuJoCo contact softness; measured each run)",
        group="Environment",
    )
    spring_stiffness_n_m: float = slider(
        1000.0,
        low=100.0,
        high=5000.0,
        step=50.0,
        unit="N/m",
        label="spring stiffness",
        help="Stiffness of the soft spring pad",
        group="Environment",
    )
    surface_x_m: float = slider(
        0.65,
        low=0.6,
        high=0.8,
        step=0.01,
        unit="m",
        label="wall position",
        help="World x of the wall's (or pad's) face",
        group="Environment",
    )
    contact_force_n: float = slider(
        10.0,
        low=0.0,
        high=30.0,
        step=0.5,
        unit="N",
        label="contact force",
        help="The target goes F/K_d beyond the surface, so the virtual spring presses with F "
        "(the target stays within reach, x ≤ 0.8 m)",
        group="Scenario",
    )
    approach_time_s: float = slider(
        0.6,
        low=0.2,
        high=1.2,
        step=0.05,
        unit="s",
        label="approach time",
        help="Duration of the move into contact (slower: a softer impact)",
        group="Scenario",
    )
    push_force_n: float = slider(
        10.0,
        low=0.0,
        high=30.0,
        step=0.5,
        unit="N",
        label="push force",
        help="Staircase push along −x at 1.2–2.2 s that measures the stiffness (0 = none)",
        group="Scenario",
    )
    sensor_noise_n: float = slider(
        0.0,
        low=0.0,
        high=2.0,
        step=0.05,
        unit="N",
        label="F/T noise σ",
        help="Gaussian noise on the wrist force/torque sensor",
        group="Plant",
    )
    force_filter_hz: float = slider(
        50.0,
        low=1.0,
        high=500.0,
        step=1.0,
        unit="Hz",
        label="force filter",
        help="Cutoff of the low-pass on the sensed force",
        group="Plant",
    )
    joint_friction_nm: float = slider(
        0.5,
        low=0.0,
        high=3.0,
        step=0.05,
        unit="N·m",
        label="joint friction",
        help="Coulomb friction in both joints, unknown to the controllers",
        group="Plant",
    )
    compare_on_sim: bool = toggle(
        False,
        label="compare on the sim (headless)",
        help="Also run both controllers here and on a 3·10⁵ N/m wall (slower)",
        group="Experiments",
    )


@dataclass(frozen=True)
class ContactOutcome:
    """How one controller's contact went on another surface (the comparison's wall or pad).

    Attributes:
        behaviour: "stable", "chattering", "unstable" (diverged) or "no contact".
        oscillation_n: Standard deviation of the force in the final window [N].
        overshoot_pct: Contact-force overshoot [%].
        settling_time_s: From the first touch until the force stays in its band [s].
        losses: How often contact was lost after the first touch.
        divergence: Why the run was stopped, or None.
    """

    behaviour: str
    oscillation_n: float
    overshoot_pct: float
    settling_time_s: float
    losses: int
    divergence: str | None


@dataclass(frozen=True)
class ComparisonRow:
    """One controller in the comparison: this scenario's measurements, then the same gains on
    the stiff wall (``stiff_wall_*`` in the JSON) and on the soft pad (``spring_*``)."""

    free_rest_error_mm: float
    free_tracking_rms_mm: float
    contact_overshoot_pct: float
    contact_settling_time_s: float
    contact_behaviour: str
    measured_stiffness_n_m: float
    expected_stiffness_n_m: float
    measured_damping_n_s_m: float
    measured_damping_ratio: float
    expected_damping_ratio: float
    stiff_wall: ContactOutcome = field(metadata=flattened(prefix="stiff_wall_"))
    spring: ContactOutcome = field(metadata=flattened(prefix="spring_"))


@dataclass(frozen=True)
class Metrics:
    """What one run measured (NaN where it does not apply), and the comparison if asked for.

    Stiffness, damping, mass and ζ are along x, identified from the push; the contact numbers
    are the force on the surface after APPROACH_START_S; errors are |x − x_d| in free motion.
    The ``expected_*`` values are what the lesson claims (see :func:`expected_stiffness_n_m`,
    :func:`expected_mass_kg`). ``step`` (in the JSON the step keys every lesson carries,
    ``rise_time_s`` … ``iae``) is the shoulder's response to the free move, before the push
    (angles in rad, the peak input over both motors). ``comparison`` holds a row per controller.
    """

    step: StepMetrics = field(metadata=joint_step_keys())
    controller: str
    measured_wall_stiffness_n_m: float
    measured_stiffness_n_m: float
    measured_damping_n_s_m: float
    measured_mass_kg: float
    measured_damping_ratio: float
    expected_stiffness_n_m: float
    expected_mass_kg: float
    expected_damping_ratio: float
    free_tracking_rms_mm: float
    free_rest_error_mm: float
    contact_force_final_n: float
    contact_force_peak_n: float
    contact_overshoot_pct: float
    contact_settling_time_s: float
    contact_losses: int
    force_oscillation_n: float
    contact_behaviour: str
    comparison: dict[str, ComparisonRow] = field(default_factory=dict)
    #: The admittance inner loop's sampling limit on K_D at the run's last pose [N·m·s/rad]:
    #: above it the sampled joint loop chatters (see lab.controllers.admittance).
    inner_kd_limit_nms_rad: float = math.nan


# -- building ------------------------------------------------------------------------------------


def impedance_of(params: Params) -> CartesianImpedance:
    return CartesianImpedance(
        (params.stiffness_x_n_m, params.stiffness_z_n_m),
        (params.damping_x_n_s_m, params.damping_z_n_s_m),
        (params.mass_x_kg, params.mass_z_kg),
    )


def environment_of(params: Params) -> Environment:
    kind = params.environment
    if kind == "spring":
        k, ratio = params.spring_stiffness_n_m, SPRING_DAMPING_RATIO
    else:
        k, ratio = params.wall_stiffness_n_m, WALL_DAMPING_RATIO
    damping = damping_for_ratio(k, TIP_MASS_KG, ratio)
    return Environment(kind, params.surface_x_m, k, damping)  # type: ignore[arg-type]


def scenario_of(params: Params) -> sc.Scenario:
    touch = params.surface_x_m - TIP_RADIUS_M
    x = min(touch + params.contact_force_n / params.stiffness_x_n_m, MAX_TARGET_X_M)
    return sc.Scenario((x, sc.FREE_END_M[1]), params.approach_time_s)


@functools.cache
def nominal_model() -> mujoco.MjModel:
    """The controllers' (nominal) arm2 model, compiled once per process (read only)."""
    return load_model(MODEL_FILE)


@functools.lru_cache(maxsize=8)
def joint_angles_of(model: mujoco.MjModel, x_m: float, z_m: float) -> tuple[float, ...]:
    """:func:`~lab.sim.environment.joint_angles_at`, once per model and point (an IK from a
    guess and a copy of the model: milliseconds each run otherwise) [rad]."""
    return tuple(float(q) for q in joint_angles_at(model, x_m, z_m))


@functools.cache
def _task_at_rest() -> tuple[float, float]:
    """At the end of the free move, where the push probes the tip: (Λ_xx [kg], (J Jᵀ)_xx [m²])
    of the nominal model."""
    model = nominal_model()
    task = TaskSpace(model)
    task.update(np.array(joint_angles_of(model, *sc.FREE_END_M)))
    jacobian = task.jacobian
    return float(task.task_inertia_kg[0, 0]), float((jacobian @ jacobian.T)[0, 0])


def expected_mass_kg(params: Params) -> float:
    """The apparent mass along x the lesson claims: M_d (admittance, shaping) or Λ_xx at the end
    of the free move (plain impedance)."""
    if params.controller == "admittance" or params.inertia_shaping:
        return params.mass_x_kg
    return _task_at_rest()[0]


def expected_stiffness_n_m(params: Params) -> float:
    """The static stiffness along x the lesson claims [N/m].

    Impedance: K_d. Admittance: K_d in series with the inner loop, whose joint stiffness K_p
    yields at the tip by the compliance J K_p⁻¹ Jᵀ: ``1 / (1/K_d + (J Jᵀ)_xx / K_p)`` (the push
    is along x; z is held by its own K_d, and the x–z coupling of J Jᵀ is second order).
    """
    if params.controller != "admittance":
        return params.stiffness_x_n_m
    compliance = 1.0 / params.stiffness_x_n_m + _task_at_rest()[1] / params.inner_kp_nm_rad
    return 1.0 / compliance


@functools.lru_cache(maxsize=64)
def wall_stiffness_n_m(environment: Environment) -> float:
    """The surface's static stiffness as MuJoCo renders it (a probe of the nominal model, once
    per environment: it steps MuJoCo for a while) [N/m]; NaN in free space."""
    if not environment.has_surface:
        return math.nan
    return measure_stiffness(nominal_model(), environment).stiffness_n_m
