"""A force at a site (a hand on the end effector) and the sensor readings a controller sees."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lab.controllers import Command, Observation
from lab.sim import Simulation, SimulationConfig, SiteForce, StepReference, load_model

H = 0.001


@dataclass
class Hold:
    """Constant joint torques; remembers what it saw."""

    tau: np.ndarray
    dt_s: float = H
    seen: list[Observation] = field(default_factory=list)

    def reset(self) -> None:
        self.seen.clear()

    def compute(self, observation: Observation) -> Command:
        self.seen.append(observation)
        return Command(self.tau.copy())


def _arm2(force: SiteForce | None, *, config: SimulationConfig | None = None) -> Simulation:
    model = load_model("arm2.xml")
    q0 = np.array([0.6, 0.9])
    data = mujoco.MjData(model)
    data.qpos[:] = q0
    mujoco.mj_forward(model, data)
    gravity = data.qfrc_bias.copy()  # at rest: the gravity torque g(q0)
    base = config if config is not None else SimulationConfig()
    disturbances = () if force is None else (force,)
    config = SimulationConfig(
        sensor_noise_std=base.sensor_noise_std, seed=base.seed, disturbances=disturbances
    )
    return Simulation(model, Hold(gravity), StepReference.constant(q0), config, initial_q_rad=q0)


def test_a_site_force_acts_on_the_joints_as_the_jacobian_transpose_of_the_force() -> None:
    force = np.array([3.0, 0.0, -2.0])
    simulation = _arm2(SiteForce(0.0, tuple(force)))
    model, data = simulation.model, simulation.data
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, None, model.site("ee").id)
    simulation.step()
    trace = simulation.recorder.trace()
    np.testing.assert_allclose(trace.tau_external[0], jacp.T @ force, rtol=1e-9)
    # Independent check: MuJoCo's own mj_applyFT at the site point gives the same joint torques.
    qfrc = np.zeros(model.nv)
    mujoco.mj_applyFT(
        model,
        data,
        force,
        np.zeros(3),
        data.site_xpos[model.site("ee").id],
        model.site_bodyid[model.site("ee").id],
        qfrc,
    )
    np.testing.assert_allclose(trace.tau_external[0], qfrc, rtol=1e-9)


def test_the_wrist_sensor_the_controller_sees_reads_minus_the_pushing_force() -> None:
    force = np.array([4.0, 0.0, 1.5])
    simulation = _arm2(SiteForce(0.0, tuple(force)))
    for _ in range(3):
        simulation.step()
    controller = simulation.controller
    assert isinstance(controller, Hold)
    sensed = controller.seen[-1].sensors
    model = simulation.model
    address = model.sensor("ee_force").adr[0]
    rotation = simulation.data.site_xmat[model.site("ee_sensor").id].reshape(3, 3)
    world = rotation @ sensed[address : address + 3]
    np.testing.assert_allclose(world, -force, atol=0.05, err_msg="F/T sensor in the world frame")


def test_a_timed_site_force_stops_and_leaves_no_force_behind() -> None:
    simulation = _arm2(SiteForce(0.0, (5.0, 0.0, 0.0), duration_s=0.002))
    for _ in range(5):
        simulation.step()
    trace = simulation.recorder.trace()
    assert np.any(trace.tau_external[:2] != 0)
    np.testing.assert_array_equal(trace.tau_external[3:], 0.0)
    np.testing.assert_array_equal(simulation.data.xfrc_applied, 0.0)


def test_removing_a_site_force_from_a_live_simulation_clears_it() -> None:
    simulation = _arm2(SiteForce(0.0, (5.0, 0.0, 0.0)))
    simulation.step()
    assert np.any(simulation.data.xfrc_applied != 0)
    simulation.config = SimulationConfig()
    np.testing.assert_array_equal(simulation.data.xfrc_applied, 0.0)


def test_sensor_noise_has_the_configured_spread_and_the_trace_keeps_the_true_reading() -> None:
    simulation = _arm2(None, config=SimulationConfig(sensor_noise_std=0.5, seed=3))
    result = simulation.run(0.5)
    controller = simulation.controller
    assert isinstance(controller, Hold)
    seen = np.array([o.sensors for o in controller.seen])
    noise = seen - result.trace.sensors
    assert result.trace.sensors.shape == (len(result.trace), simulation.model.nsensordata)
    assert math.isclose(float(np.std(noise)), 0.5, rel_tol=0.05)
    assert "sensor[0]" in result.trace.to_csv().splitlines()[0]


def test_an_unknown_site_is_a_clear_error() -> None:
    import pytest

    from lab.errors import LabError

    simulation = _arm2(SiteForce(0.0, (1.0, 0.0, 0.0), site="hand"))
    with pytest.raises(LabError, match="no site 'hand'"):
        simulation.step()


def test_a_site_force_on_the_live_channel_moves_the_tip_as_one_in_the_config_does() -> None:
    force = SiteForce(0.002, (6.0, 0.0, -3.0), duration_s=0.01, source="hand")
    configured = _arm2(force)
    live = _arm2(None)
    live.live_disturbances = (force,)
    for simulation in (configured, live):
        simulation.run(0.03)
    np.testing.assert_array_equal(
        live.recorder.trace().tau_external, configured.recorder.trace().tau_external
    )
    np.testing.assert_array_equal(live.q_rad, configured.q_rad, "the tip is pushed alike")
    at_rest = _arm2(None)
    at_rest.run(0.03)
    assert np.linalg.norm(live.q_rad - at_rest.q_rad) > 1e-4, "and it is pushed at all"
    assert live.config.disturbances == (), "while the config holds no force"
