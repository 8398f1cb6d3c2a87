"""The controller factory and the live simulation: the four laws on one believed model, the
plant with the payload the controller does not know, and the trajectory from the parameters."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from lab.controllers import (
    ComputedTorque,
    PdFeedforward,
    PdGravity,
    RobustComputedTorque,
    RobustGains,
    TrackingGains,
)
from lab.dynamics import RigidBodyDynamics, believed_model, with_payload
from lab.errors import LabError
from lab.lesson import ScenePath
from lab.sim.reference import Reference
from lab.sim.simulation import Simulation, SimulationConfig
from lab.trajectories import TaskSpaceCircle
from lessons.computed_torque.arms import Arm, circle_path, sampled_trajectory, trajectory
from lessons.computed_torque.model import Params

Tracker = PdGravity | PdFeedforward | ComputedTorque | RobustComputedTorque


@dataclass(frozen=True, eq=False)
class LessonTrajectory:
    """The trajectory a simulation tracks, with what it was built from (so that a live change
    of another slider keeps it).

    Attributes:
        kind: ``quintic``, ``sines`` or ``circle``.
        speed: Its time scale.
        start_time_s: When it started [s].
        reference: The trajectory itself.
        table: Where q_d, q̇_d, q̈_d are read: a headless run's
            :class:`~lab.trajectories.SampledTrajectory` of ``reference`` (the same values,
            looked up at the run's control instants), or ``reference`` itself.
    """

    kind: str
    speed: float
    start_time_s: float
    reference: Reference
    table: Reference | None = None

    def __post_init__(self) -> None:
        table = self.reference if self.table is None else self.table
        object.__setattr__(self, "table", table)
        # The table's own methods, bound once: a call a period less for each of the three
        # (the simulation reads q_d and q̇_d, the controller q̈_d, 1000 times a second).
        object.__setattr__(self, "position_rad", table.position_rad)
        object.__setattr__(self, "velocity_rad_s", table.velocity_rad_s)
        object.__setattr__(self, "acceleration_rad_s2", table.acceleration_rad_s2)

    def position_rad(self, t_s: float) -> np.ndarray:
        return self.reference.position_rad(t_s)

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        return self.reference.velocity_rad_s(t_s)

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        return self.reference.acceleration_rad_s2(t_s)


def lesson_trajectory(arm: Arm, params: Params, start_time_s: float = 0.0) -> LessonTrajectory:
    """The parameters' trajectory, starting at ``start_time_s`` from the home pose."""
    reference = trajectory(arm, params.trajectory, params.speed, start_time_s)
    return LessonTrajectory(params.trajectory, params.speed, start_time_s, reference)


def run_trajectory(arm: Arm, params: Params, timestep_s: float, substeps: int) -> LessonTrajectory:
    """The parameters' trajectory from t = 0, tabulated on a headless run's control instants
    (see :func:`sampled_trajectory`)."""
    table = sampled_trajectory(arm, params.trajectory, params.speed, timestep_s, substeps)
    return LessonTrajectory(params.trajectory, params.speed, 0.0, table.trajectory, table)


def home_inertia(arm: Arm, believed: mujoco.MjModel | RigidBodyDynamics) -> np.ndarray:
    """M̂_jj(q_home) [kg·m²], shape (n,): each joint's own inertia at the home pose, in the
    believed model (or in a controller's dynamics of it, which this leaves at the home pose)."""
    dynamics = believed if isinstance(believed, RigidBodyDynamics) else RigidBodyDynamics(believed)
    dynamics.update(arm.home)
    return np.diag(dynamics.mass_matrix).copy()


def pd_torque_gains(
    arm: Arm, believed: mujoco.MjModel | RigidBodyDynamics | np.ndarray, params: Params
) -> TrackingGains:
    """The PD laws' gains: Kp·M̂_jj(home) [N·m/rad] and Kd·M̂_jj(home) [N·m·s/rad], from the
    believed model, a dynamics of it, or its :func:`home_inertia` itself."""
    inertia = believed if isinstance(believed, np.ndarray) else home_inertia(arm, believed)
    return TrackingGains(params.kp * inertia, params.kd_used * inertia)


def make_controller(
    arm: Arm, model: mujoco.MjModel, params: Params, reference: Reference, dt_s: float
) -> Tracker:
    """The chosen law on the believed model (the nominal links off by ``mass_error_pct``)."""
    believed = believed_model(model, mass_error_pct=params.mass_error_pct)
    # The fresh copy is the dynamics' own (a second copy of the model would cost 2–4 ms).
    dynamics = RigidBodyDynamics(believed, copy_model=False)
    if params.controller in ("pd_gravity", "pd_feedforward"):
        gains = pd_torque_gains(arm, dynamics, params)
        law = PdGravity if params.controller == "pd_gravity" else PdFeedforward
        return law(gains, dynamics, reference, dt_s)
    gains = TrackingGains(params.kp, params.kd_used)
    if params.controller == "computed_torque":
        return ComputedTorque(gains, dynamics, reference, dt_s)
    if params.controller == "robust":
        robust = RobustGains(params.rho, params.lambda_, params.boundary_layer)
        return RobustComputedTorque(gains, robust, dynamics, reference, dt_s)
    raise LabError(f"unknown controller {params.controller!r}")


def config_of(params: Params) -> SimulationConfig:
    return SimulationConfig(
        torque_limit_scale=params.torque_limit_scale, noise_std_rad=params.noise_std_rad
    )


def build_simulation(arm: Arm, model: mujoco.MjModel, params: Params) -> Simulation:
    """The plant (``model`` with the payload) at rest ``initial_error_rad`` behind the
    trajectory's start on every joint, the controller on the believed model."""
    config = config_of(params)
    dt_s = 1.0 / config.control_rate_hz
    timestep_s = float(model.opt.timestep)
    reference = run_trajectory(arm, params, timestep_s, max(1, round(dt_s / timestep_s)))
    controller = make_controller(arm, model, params, reference, dt_s)
    start = reference.position_rad(0.0) - params.initial_error_rad
    simulation = Simulation(model, controller, reference, config, initial_q_rad=start)
    set_plant(simulation, params, fresh=True)
    return simulation


def set_plant(simulation: Simulation, params: Params, fresh: bool = False) -> None:
    """The plant's payload and joint damping, on the simulation's own model: its
    ``nominal_model``, which the controller's believed model is made from, keeps neither.
    ``fresh``: the simulation was just built, its model a copy of the nominal one."""
    nominal = simulation.nominal_model
    if params.payload_kg or not fresh:  # a fresh plant already has the nominal inertias
        # No payload: the nominal inertias themselves (with_payload would copy the model).
        loaded = with_payload(nominal, params.payload_kg) if params.payload_kg else nominal
        simulation.set_plant_inertia(loaded)
    simulation.model.dof_damping[:] = nominal.dof_damping if params.plant_damping else 0.0


def apply_params(arm: Arm, simulation: Simulation, params: Params) -> None:
    """Change a live simulation in place: a new trajectory (starting now, from the home pose)
    if its kind or speed changed, a new controller, the plant's limit, noise and payload."""
    reference = simulation.reference
    if not (
        isinstance(reference, LessonTrajectory)
        and (reference.kind, reference.speed) == (params.trajectory, params.speed)
    ):
        reference = lesson_trajectory(arm, params, round(simulation.time_s, 3))
        simulation.reference = reference
    model = simulation.nominal_model
    simulation.controller = make_controller(arm, model, params, reference, simulation.dt_s)
    simulation.config = dataclasses.replace(
        simulation.config,
        torque_limit_scale=params.torque_limit_scale,
        noise_std_rad=params.noise_std_rad,
    )
    set_plant(simulation, params)


def restart(arm: Arm, simulation: Simulation, params: Params) -> None:
    """The "new step" button: the trajectory again from now."""
    reference = lesson_trajectory(arm, params, round(simulation.time_s, 3))
    simulation.reference = reference
    simulation.controller = make_controller(
        arm, simulation.nominal_model, params, reference, simulation.dt_s
    )


def desired_path(simulation: Simulation) -> tuple[ScenePath, ...]:
    """The circle the tool point is asked to follow, drawn in the 3D view (nothing for the
    joint-space trajectories, whose tool path is not a stated shape)."""
    followed = simulation.reference
    circle = followed.reference if isinstance(followed, LessonTrajectory) else followed
    if not isinstance(circle, TaskSpaceCircle):
        return ()
    return (
        circle_path(
            tuple(circle.centre_m.tolist()),
            float(circle.radius_m),
            tuple(circle.axis_u.tolist()),
            tuple(circle.axis_v.tolist()),
        ),
    )
