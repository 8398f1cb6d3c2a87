"""Slotine and Li's adaptive law: one period against its formula, Lyapunov's V on the real arm,
the sampling floor with the true parameters, and projection against noise-driven drift."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.controllers import Observation
from lab.controllers.slotine_li import SlotineLi, SlotineLiGains
from lab.dynamics import RigidBodyDynamics, with_payload
from lab.errors import LabError
from lab.regressor import INERTIAL, planar_geometry, regressor, true_parameters
from lab.sim import Simulation, SimulationConfig, load_model
from lessons.adaptive_arm.model import reference

H = 0.001
SCALE_DAMPING = 0.3


def _law(
    theta0: np.ndarray, gamma: float, projection: bool = False, floor: np.ndarray | None = None
) -> SlotineLi:
    model = load_model("arm2.xml")
    scale = np.where(INERTIAL, np.abs(theta0), SCALE_DAMPING)
    return SlotineLi(
        planar_geometry(model),
        theta0,
        SlotineLiGains(10.0, 10.0, gamma, projection),
        reference("exciting"),
        H,
        np.zeros(6) if floor is None else floor,
        scale,
    )


def _guess() -> np.ndarray:
    """The unloaded arm's inertial parameters 30 % high, no damping (the lesson's default)."""
    return np.where(INERTIAL, 1.3 * true_parameters(load_model("arm2.xml")), 0.0)


def test_one_period_is_tau_y_theta_minus_kd_s_and_theta_moves_by_minus_h_gamma_y_transpose_s() -> (
    None
):
    law = _law(_guess(), gamma=30.0)
    trajectory = reference("exciting")
    t = 0.7
    q_d, qd_d = trajectory.position_rad(t), trajectory.velocity_rad_s(t)
    q, qd = q_d + np.array([0.01, -0.02]), qd_d + np.array([0.1, 0.05])
    command = law.compute(Observation(t, q, qd, q_d, qd_d))
    e, ed = q - q_d, qd - qd_d
    s = ed + 10.0 * e
    y = regressor(
        law.geometry, q, qd, qd_d - 10.0 * e, trajectory.acceleration_rad_s2(t) - 10.0 * ed
    )
    assert np.allclose(command.tau, y @ _guess() - 10.0 * s, rtol=1e-12)
    gamma = 30.0 * np.where(INERTIAL, _guess(), SCALE_DAMPING) ** 2
    assert np.allclose(law.theta_hat, _guess() - H * gamma * (y.T @ s), rtol=1e-12)
    assert np.allclose(command.signals["error"], e), "Slotine and Li's sign: e = q − q_d"


@pytest.mark.parametrize("projection", [False, True])
def test_lyapunovs_v_falls_and_never_rises_beyond_the_sampling_on_the_real_arm(
    projection: bool,
) -> None:
    """V = ½ sᵀ M s + ½ θ̃ᵀ Γ⁻¹ θ̃ with M from MuJoCo and θ from the loaded model: V̇ ≤ 0 in
    continuous time; sampled at 1 ms it may rise by a trace (here ≤ 0.2 % of V a period). With
    projection too (the damping starts on its floor, 0): the truth is inside the box."""
    model = load_model("arm2.xml")
    plant = with_payload(model, 1.0)
    theta = true_parameters(plant)
    floor = np.where(INERTIAL, 0.1 * _guess(), 0.0)
    law = _law(_guess(), gamma=30.0, projection=projection, floor=floor)
    trajectory = reference("exciting")
    simulation = Simulation(
        model, law, trajectory, initial_q_rad=trajectory.position_rad(0.0) - 0.02
    )
    simulation.set_plant_inertia(plant)
    trace = simulation.run(4.0).trace
    assert np.all(np.abs(trace.tau_command) < 40.0), "the check needs an unsaturated run"
    dynamics = RigidBodyDynamics(plant)
    s, theta_hat = trace.signals["s"], trace.signals["theta_hat"]
    gamma = 30.0 * law.scale**2
    lyapunov = np.empty(len(trace))
    for k in range(len(trace)):
        dynamics.update(trace.q[k])
        lyapunov[k] = 0.5 * s[k] @ dynamics.mass_matrix @ s[k]
        lyapunov[k] += 0.5 * np.sum((theta_hat[k] - theta) ** 2 / gamma)
    rise = np.max(np.diff(lyapunov) / lyapunov[:-1])
    assert rise < 2e-3, f"V rose by {100 * rise:.2g} % in one period"
    assert lyapunov[-1] < lyapunov[0] / 20, f"V should fall: {lyapunov[0]:.3g} → {lyapunov[-1]:.3g}"


def test_with_the_true_parameters_and_no_adaptation_the_error_is_the_sampling_floor() -> None:
    """What is left of the adaptive law's error is the 1 ms sample-and-hold of τ: about
    h/2 · τ̇ / (K_D Λ) ≈ 0.5 mrad on the exciting trajectory."""
    model = load_model("arm2.xml")
    law = _law(true_parameters(model), gamma=0.0)
    trajectory = reference("exciting")
    simulation = Simulation(model, law, trajectory, initial_q_rad=trajectory.position_rad(0.0))
    trace = simulation.run(6.0).trace
    error = np.abs(trace.q - trace.q_ref).max()
    assert 1e-5 < error < 1e-3, f"the sampled loop's error should be a fraction of a mrad: {error}"
    assert np.allclose(trace.signals["theta_hat"], true_parameters(model)), "γ = 0 adapts nothing"


def test_projection_keeps_every_estimate_above_its_floor_where_noise_drives_them_negative() -> None:
    model = load_model("arm2.xml")
    floor = np.where(INERTIAL, 0.1 * _guess(), 0.0)
    lowest = {}
    for projection in (True, False):
        trajectory = reference("exciting")
        law = _law(_guess(), gamma=1000.0, projection=projection, floor=floor)
        config = SimulationConfig(noise_std_rad=0.002)
        simulation = Simulation(
            model, law, trajectory, config, initial_q_rad=trajectory.position_rad(0.0)
        )
        simulation.set_plant_inertia(with_payload(model, 1.0))
        lowest[projection] = simulation.run(8.0).trace.signals["theta_hat"].min(axis=0)
    assert np.all(lowest[True] >= floor), f"projected θ̂ fell below its floor: {lowest[True]}"
    assert np.any(lowest[False][INERTIAL] < 0.0), (
        f"without projection noise and γ = 1000 should drive a mass or inertia negative: "
        f"{lowest[False]}"
    )


@pytest.mark.parametrize(
    ("field", "value"), [("lambda_", 0.0), ("kd", -1.0), ("gamma", -1.0), ("kd", math.nan)]
)
def test_a_bad_gain_is_refused_naming_it(field: str, value: float) -> None:
    gains = {"lambda_": 10.0, "kd": 10.0, "gamma": 1.0, field: value}
    with pytest.raises(LabError, match=field):
        SlotineLiGains(**gains)
