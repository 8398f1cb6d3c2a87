"""The MPC lesson's parameters, plants, design and simulation (no drawing, no measuring)."""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from lab.controllers.base import Controller
from lab.controllers.mpc import ClippedLqr, ModelPredictiveController, MpcDesign, mpc_design
from lab.errors import LabError
from lab.linearization import linearize
from lab.parameters import choice, slider, toggle
from lab.sim.assets import load_model
from lab.sim.disturbances import TorqueStep
from lab.sim.divergence import DivergenceLimits
from lab.sim.reference import Reference, StepReference
from lab.sim.simulation import Simulation, SimulationConfig
from lab.trajectories import Quintic

#: The reference of the first joint steps from its start to ``target_rad`` at this time [s].
STEP_TIME_S = 0.1
#: The constant torque disturbance (``disturbance_nm`` on the first joint) starts here [s].
DISTURBANCE_TIME_S = 1.5
#: A headless run lasts this long [s].
DURATION_S = 3.0
#: The simulation's control period: physics and the controller's calls at 1 kHz; the MPC solves
#: every round(1000 / mpc_rate_hz) of them and holds its torque in between.
CONTROL_RATE_HZ = 1000.0
#: A joint a full turn away from its reference has lost control.
LOST_CONTROL = DivergenceLimits(max_abs_error_rad=2 * math.pi)
CONTROLLERS = ("mpc", "lqr_clipped")
PLANTS = ("joint", "arm2")
REFERENCES = ("step", "quintic")
#: The quintic reference moves from the start to the target in this long [s].
QUINTIC_DURATION_S = 0.6


@dataclass(frozen=True)
class Plant:
    """One of the lesson's arms.

    Attributes:
        name: ``joint`` or ``arm2``.
        model_file: Its MJCF in ``assets/``.
        start_rad: Where every joint starts at rest (the first joint steps from there).
        tool_site: The site whose predicted path is drawn.
    """

    name: str
    model_file: str
    start_rad: tuple[float, ...]
    tool_site: str


JOINT = Plant("joint", "joint.xml", (0.0,), "tip")
#: The 2-link arm starts hanging straight; the shoulder steps, the elbow is held straight.
ARM2 = Plant("arm2", "arm2.xml", (0.0, 0.0), "ee")
PLANT_BY_NAME = {plant.name: plant for plant in (JOINT, ARM2)}


@dataclass(frozen=True)
class Params:
    """The MPC lesson's parameters (the public headless interface)."""

    plant: str = choice(
        "joint",
        PLANTS,
        label="plant",
        help="The single joint or the 2-link arm (its shoulder steps); live, the tab is rebuilt "
        "on the arm chosen, with the other values kept",
        group="Plant",
    )
    controller: str = choice(
        "mpc",
        CONTROLLERS,
        label="controller",
        help="MPC, which knows the limits, or the discrete LQR on the same model with its "
        "torque clipped (the report always shows both)",
        group="Controller",
    )
    horizon_steps: float = slider(
        30,
        low=1,
        high=100,
        step=1,
        unit="steps",
        label="horizon N",
        help="How many MPC periods the QP predicts; N × period is how far ahead MPC looks",
        group="Controller",
        whole=True,
    )
    mpc_rate_hz: float = slider(
        100.0,
        low=50.0,
        high=200.0,
        step=50.0,
        unit="Hz",
        label="MPC rate",
        help="How often the QP is solved (every round(1000 / rate) ms of the 1 kHz physics; "
        "the torque is held in between)",
        group="Controller",
    )
    q_angle: float = slider(
        3.0,
        low=-1.0,
        high=5.0,
        step=0.1,
        unit="log10(1/rad²)",
        label="log10 Q_angle",
        help="Price of angle error: Q_angle = 10^value per rad²",
        group="Weights",
    )
    q_velocity: float = slider(
        -2.0,
        low=-3.0,
        high=3.0,
        step=0.1,
        unit="log10(s²/rad²)",
        label="log10 Q_velocity",
        help="Price of speed: Q_velocity = 10^value s²/rad² (damping)",
        group="Weights",
    )
    r_torque: float = slider(
        -3.0,
        low=-4.0,
        high=2.0,
        step=0.1,
        unit="log10(1/(N·m)²)",
        label="log10 R_torque",
        help="Price of torque: R_torque = 10^value per (N·m)²",
        group="Weights",
    )
    torque_limit_nm: float = slider(
        20.0,
        low=1.0,
        high=40.0,
        step=0.5,
        unit="N·m",
        label="torque limit",
        help="|τ| of each motor: the motor saturates there; MPC plans with it",
        group="Limits",
    )
    angle_max_rad: float = slider(
        1.22,
        low=0.2,
        high=3.0,
        step=0.01,
        unit="rad",
        label="angle limit",
        help="|q| of the stepping joint must stay below this (a soft bound for MPC)",
        group="Limits",
    )
    rate_limit: float = slider(
        0.0,
        low=0.0,
        high=2000.0,
        step=10.0,
        unit="N·m/s",
        label="torque-rate limit",
        help="|dτ/dt| each motor may change at (0 = none): a hard bound for MPC, a clip for LQR",
        group="Limits",
    )
    reference: str = choice(
        "step",
        REFERENCES,
        label="reference",
        help=f"A step at {STEP_TIME_S:g} s, or a quintic from {STEP_TIME_S:g} s lasting "
        f"{QUINTIC_DURATION_S:g} s, which MPC previews over its horizon (the clipped LQR sees "
        "only its current value)",
        group="Scenario",
    )
    target_rad: float = slider(
        1.2,
        low=-1.5,
        high=1.5,
        step=0.05,
        unit="rad",
        label="target",
        help=f"The stepping joint's reference steps from 0 to this at {STEP_TIME_S:g} s",
        group="Scenario",
    )
    disturbance_nm: float = slider(
        1.0,
        low=-5.0,
        high=5.0,
        step=0.1,
        unit="N·m",
        label="disturbance",
        help=f"A constant torque on the stepping joint from {DISTURBANCE_TIME_S:g} s on",
        group="Scenario",
    )
    noise_std_rad: float = slider(
        0.0,
        low=0.0,
        high=0.01,
        step=0.0005,
        unit="rad",
        label="sensor noise σ",
        help="Standard deviation of the noise on each measured angle",
        group="Plant",
    )
    horizon_sweep: bool = toggle(
        False,
        label="horizon sweep",
        help="Also run MPC for several horizons N and plot cost and violation against N "
        "(on by default headless)",
        group="Report",
    )


def plant_of(params: Params) -> Plant:
    return PLANT_BY_NAME[params.plant]


def model_file_of(params: Params) -> str:
    """The MJCF of the chosen plant (the lesson's ``model_for``)."""
    return plant_of(params).model_file


def horizon_of(params: Params) -> int:
    """N as a whole number; a fraction is refused."""
    value = params.horizon_steps
    if not (math.isfinite(value) and value == round(value) and value >= 1):
        raise LabError(f"horizon_steps must be a whole number >= 1, got {value}")
    return int(round(value))


def period_of(params: Params) -> float:
    """The MPC period [s]: 1000 / mpc_rate_hz rounded to whole milliseconds."""
    if not (math.isfinite(params.mpc_rate_hz) and params.mpc_rate_hz > 0):
        raise LabError(f"mpc_rate_hz must be > 0, got {params.mpc_rate_hz}")
    return max(1, round(CONTROL_RATE_HZ / params.mpc_rate_hz)) / CONTROL_RATE_HZ


@functools.cache
def asset_model(file_name: str) -> mujoco.MjModel:
    """A shipped model, compiled once (read only: linearising and simulating copy it)."""
    return load_model(file_name)


def targets(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(start, stepped) joint angles [rad]: the first joint steps to ``target_rad``."""
    start = np.array(plant_of(params).start_rad)
    stepped = start.copy()
    stepped[0] = params.target_rad
    return start, stepped


def design_of(params: Params, horizon_steps: int | None = None) -> MpcDesign:
    """The sampled design about the target (cached: a run, its measure and its report share
    it)."""
    _, stepped = targets(params)
    horizon = horizon_of(params) if horizon_steps is None else horizon_steps
    rate = params.rate_limit if params.rate_limit > 0 else None
    return _design(
        params.plant,
        tuple(stepped.tolist()),
        period_of(params),
        params.q_angle,
        params.q_velocity,
        params.r_torque,
        horizon,
        params.torque_limit_nm,
        params.angle_max_rad,
        rate,
    )


@functools.lru_cache(maxsize=32)
def _design(
    plant_name: str,
    q0_rad: tuple[float, ...],
    period_s: float,
    q_angle: float,
    q_velocity: float,
    r_torque: float,
    horizon_steps: int,
    torque_limit_nm: float,
    angle_max_rad: float,
    rate_limit_nm_s: float | None,
) -> MpcDesign:
    sampled = _sampled_design(
        plant_name,
        q0_rad,
        period_s,
        q_angle,
        q_velocity,
        r_torque,
        torque_limit_nm,
        angle_max_rad,
        rate_limit_nm_s,
    )
    return dataclasses.replace(sampled, horizon_steps=horizon_steps)


@functools.lru_cache(maxsize=32)
def _sampled_design(
    plant_name: str,
    q0_rad: tuple[float, ...],
    period_s: float,
    q_angle: float,
    q_velocity: float,
    r_torque: float,
    torque_limit_nm: float,
    angle_max_rad: float,
    rate_limit_nm_s: float | None,
) -> MpcDesign:
    """The design with what does not depend on the horizon (the linearisation, the sampled
    model and the discrete LQR; horizon_steps is 1): a new horizon reuses it, which saves the
    ~10 ms linearisation and the Riccati solve (~2-35 ms: its scipy triangular solves)."""
    model = asset_model(PLANT_BY_NAME[plant_name].model_file)
    plant = linearize(model, list(q0_rad) if len(q0_rad) > 1 else q0_rad[0])
    n = len(q0_rad)
    Q = np.diag([10.0**q_angle] * n + [10.0**q_velocity] * n)
    R = 10.0**r_torque * np.eye(n)
    return mpc_design(
        plant,
        period_s,
        Q,
        R,
        1,
        torque_limit_nm,
        angle_max_rad,
        rate_limit_nm_s,
    )


def controller_of(
    params: Params, horizon_steps: int | None = None, **osqp_settings: Any
) -> ModelPredictiveController | ClippedLqr:
    """The chosen controller on the design, called every 1 ms."""
    design = design_of(params, horizon_steps)
    dt_s = 1.0 / CONTROL_RATE_HZ
    if params.controller == "mpc":
        return ModelPredictiveController(design, dt_s, **osqp_settings)
    return ClippedLqr(design, dt_s)


def config_of(params: Params) -> SimulationConfig:
    disturbance = TorqueStep(DISTURBANCE_TIME_S, params.disturbance_nm, joint=0)
    return SimulationConfig(
        control_rate_hz=CONTROL_RATE_HZ,
        torque_limit_nm=params.torque_limit_nm,
        noise_std_rad=params.noise_std_rad,
        disturbances=(disturbance,) if params.disturbance_nm != 0 else (),
        limits=LOST_CONTROL,
    )


def reference_between(
    params: Params, start: np.ndarray, end: np.ndarray, time_s: float
) -> StepReference | Quintic:
    """The reference from ``start`` to ``end`` beginning at ``time_s``: a step or a quintic."""
    if params.reference == "quintic":
        return Quintic(start, end, QUINTIC_DURATION_S, time_s)
    return StepReference(start, end, time_s)


def with_reference(controller: Controller, reference: Reference) -> Controller:
    """MPC previews a quintic over its horizon (a step it takes as the set-point it is)."""
    if isinstance(controller, ModelPredictiveController) and isinstance(reference, Quintic):
        controller.preview = reference
    return controller


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The plant at rest at its start; the first joint's reference steps (or starts its
    quintic) at STEP_TIME_S.

    ``model`` is the lesson's (the joint); the arm's own model is used for ``plant="arm2"``.
    """
    plant = plant_of(params)
    if model.nu != len(plant.start_rad):
        model = asset_model(plant.model_file)
    start, stepped = targets(params)
    reference = reference_between(params, start, stepped, STEP_TIME_S)
    controller = with_reference(controller_of(params), reference)
    return Simulation(model, controller, reference, config_of(params), start)


def live_params(simulation: Simulation, params: Params) -> Params:
    """``params`` for the plant the live simulation runs (a live arm keeps its MuJoCo model)."""
    plant = next(p for p in PLANT_BY_NAME.values() if len(p.start_rad) == simulation.n_joints)
    return dataclasses.replace(params, plant=plant.name)


def apply_params(simulation: Simulation, params: Params) -> None:
    """Change a live simulation in place: a new controller and plant config; the reference
    moves to the new target if it was stepped (the estimate restarts, the arm carries on)."""
    params = live_params(simulation, params)
    start, stepped = targets(params)
    reference = simulation.reference
    now = simulation.time_s
    if not np.allclose(reference.position_rad(now + 10.0), start):
        reference = reference_between(params, reference.position_rad(now), stepped, now)
    simulation.reference = reference
    simulation.controller = with_reference(controller_of(params), reference)
    simulation.config = config_of(params)
    simulation.initial_q_rad = start.copy()


def new_step(simulation: Simulation, params: Params) -> None:
    """The "new step" button: step the first joint between its start and the target."""
    params = live_params(simulation, params)
    start, stepped = targets(params)
    now = simulation.time_s
    current = simulation.reference.position_rad(now)
    destination = start if np.allclose(current, stepped) else stepped
    simulation.reference = reference_between(params, current, destination, now)
    with_reference(simulation.controller, simulation.reference)
