"""The plant that picks a payload up mid-run, and the two controllers on it.

The payload is a point mass at the tool site merged into link 2 (:func:`lab.dynamics.with_payload`)
and given to the running plant with :meth:`Simulation.set_plant_inertia` at the control period
where it is picked up (or dropped). The controllers never see the change: the adaptive one
learns it, computed torque keeps its initial model.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from lab.controllers import ComputedTorque, TrackingGains
from lab.controllers.slotine_li import SlotineLi, SlotineLiGains
from lab.dynamics import RigidBodyDynamics, believed_model, with_payload
from lab.errors import LabError
from lab.regressor import INERTIAL
from lab.sim.divergence import Divergence
from lab.sim.reference import Reference
from lab.sim.simulation import Simulation, SimulationConfig
from lessons.adaptive_arm.model import (
    DAMPING_SCALE,
    PROJECTION_FLOOR,
    Params,
    geometry,
    initial_estimate,
    reference,
    true_theta,
)


class PickUpSimulation(Simulation):
    """A simulation whose plant carries ``payload_kg`` at the tool from ``pick_up_at_s`` on,
    while ``held`` (a live session toggles it: the arm drops or picks up the payload).

    The change is applied at the start of the first control period at or after the time, on
    the plant's model only. :meth:`reset` goes back to the empty arm.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        controller: SlotineLi | ComputedTorque,
        trajectory: Reference,
        config: SimulationConfig,
        initial_q_rad: np.ndarray,
        payload_kg: float,
        pick_up_at_s: float,
        held: bool = True,
    ) -> None:
        self._empty = model
        self.carrying = False
        #: The parameters the lesson last applied (None until then).
        self.lesson_params: Params | None = None
        self.set_payload(payload_kg, pick_up_at_s, held)
        super().__init__(model, controller, trajectory, config, initial_q_rad=initial_q_rad)

    def set_payload(self, payload_kg: float, pick_up_at_s: float, held: bool) -> None:
        """The payload's mass [kg], when it is picked up [s] and whether it is held now."""
        self.payload_kg, self.pick_up_at_s, self.held = payload_kg, pick_up_at_s, held
        self._loaded = with_payload(self._empty, payload_kg)

    def should_carry(self, t_s: float) -> bool:
        """Whether the plant carries the payload at ``t_s``."""
        return self.held and self.payload_kg > 0 and t_s >= self.pick_up_at_s - 1e-9

    @property
    def true_theta(self) -> np.ndarray:
        """θ of the plant now (from MuJoCo's model, with the payload if carried), shape (6,)."""
        return true_theta(self.payload_kg if self.carrying else 0.0)

    def _carry(self, carrying: bool) -> None:
        self.set_plant_inertia(self._loaded if carrying else self._empty)
        self.carrying = carrying

    def step(self) -> Divergence | None:
        carry = self.should_carry(float(self.data.time))
        if carry != self.carrying:
            self._carry(carry)
        return super().step()

    def reset(self, initial_q_rad: np.ndarray | float | None = None) -> None:
        if self.carrying:
            self._carry(False)
        super().reset(initial_q_rad)


def slotine_li_gains(params: Params) -> SlotineLiGains:
    return SlotineLiGains(params.lambda_, params.kd, params.gamma, params.projection)


def computed_torque_gains(params: Params) -> TrackingGains:
    """Kp = Λ², Kd = 2Λ: both of the error's poles at −Λ, Slotine–Li's sliding surface."""
    return TrackingGains(params.lambda_**2, 2.0 * params.lambda_)


def make_controller(
    model: mujoco.MjModel, params: Params, trajectory: Reference, dt_s: float
) -> SlotineLi | ComputedTorque:
    """The chosen controller, starting from the initial (wrong, unloaded) model."""
    if params.controller == "computed_torque_wrong_model":
        believed = believed_model(model, mass_error_pct=params.initial_estimate_error_pct)
        dynamics = RigidBodyDynamics(believed)
        return ComputedTorque(computed_torque_gains(params), dynamics, trajectory, dt_s)
    if params.controller != "slotine_li":
        raise LabError(f"unknown controller {params.controller!r}")
    theta0 = initial_estimate(params)
    floor = np.where(INERTIAL, PROJECTION_FLOOR * theta0, 0.0)
    scale = np.where(INERTIAL, np.abs(theta0), DAMPING_SCALE)
    return SlotineLi(geometry(), theta0, slotine_li_gains(params), trajectory, dt_s, floor, scale)


def config_of(params: Params) -> SimulationConfig:
    return SimulationConfig(noise_std_rad=params.noise_std_rad)


def build_simulation(model: mujoco.MjModel, params: Params) -> PickUpSimulation:
    """The arm at rest ``initial_error_rad`` off the trajectory's start on every joint."""
    config = config_of(params)
    trajectory = reference(params.trajectory)
    controller = make_controller(model, params, trajectory, 1.0 / config.control_rate_hz)
    start = trajectory.position_rad(0.0) - params.initial_error_rad
    simulation = PickUpSimulation(
        model,
        controller,
        trajectory,
        config,
        start,
        params.payload_kg,
        params.pick_up_at_s,
        params.payload_held,
    )
    simulation.lesson_params = params
    return simulation


def apply_params(simulation: Simulation, params: Params) -> None:
    """Change a live run in place. The estimate θ̂ carries over unless the controller, its
    initial guess or the trajectory changed (new gains are set on the running law); a new
    trajectory is followed from its own value at the current time (the reference may jump);
    the payload is dropped or picked up at the next control period."""
    if not isinstance(simulation, PickUpSimulation):
        raise LabError("adaptive_arm runs on its own PickUpSimulation")
    old = simulation.lesson_params
    if old is None or old.trajectory != params.trajectory:
        simulation.reference = reference(params.trajectory)
    controller = simulation.controller
    keep = (
        old is not None
        and isinstance(controller, SlotineLi)
        and params.controller == "slotine_li"
        and old.initial_estimate_error_pct == params.initial_estimate_error_pct
        and old.trajectory == params.trajectory
    )
    if keep and isinstance(controller, SlotineLi):
        controller.gains = slotine_li_gains(params)
    else:
        simulation.controller = make_controller(
            simulation.nominal_model, params, simulation.reference, simulation.dt_s
        )
    simulation.config = dataclasses.replace(simulation.config, noise_std_rad=params.noise_std_rad)
    simulation.set_payload(params.payload_kg, params.pick_up_at_s, params.payload_held)
    simulation.lesson_params = params
