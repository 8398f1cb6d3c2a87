"""The 2-link regressor: Y(q, q̇, v, a) θ against MuJoCo's own inverse dynamics and its own M, C
and g, with θ read from the model (with and without a payload merged by lab.dynamics)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lab.dynamics import RigidBodyDynamics, with_payload
from lab.errors import LabError
from lab.regressor import (
    coriolis_matrix,
    mass_matrix,
    mass_matrix_rate,
    payload_parameters,
    planar_geometry,
    regressor,
    true_parameters,
)
from lab.sim.assets import load_model

RELATIVE = 1e-9
PAYLOADS_KG = (0.0, 1.3)


def _arm(payload_kg: float) -> mujoco.MjModel:
    model = load_model("arm2.xml")
    return with_payload(model, payload_kg) if payload_kg > 0 else model


def _random_arguments(seed: int, count: int = 20) -> list[tuple[np.ndarray, ...]]:
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-3.0, 3.0, 2) for _ in range(4)) for _ in range(count)]


def _close(actual: np.ndarray, expected: np.ndarray) -> bool:
    return bool(np.linalg.norm(actual - expected) <= RELATIVE * np.linalg.norm(expected))


@pytest.mark.parametrize("payload_kg", PAYLOADS_KG)
def test_y_theta_at_v_equal_qd_is_mujocos_inverse_dynamics_with_its_damping(
    payload_kg: float,
) -> None:
    model = _arm(payload_kg)
    theta, geometry = true_parameters(model), planar_geometry(model)
    data = mujoco.MjData(model)
    for q, qd, _, a in _random_arguments(1):
        data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, a
        mujoco.mj_inverse(model, data)
        predicted = regressor(geometry, q, qd, qd, a) @ theta
        assert _close(predicted, data.qfrc_inverse), (
            f"Y θ = {predicted} but mj_inverse gives {data.qfrc_inverse} at q={q}, q̇={qd}, a={a}"
        )


@pytest.mark.parametrize("payload_kg", PAYLOADS_KG)
def test_y_theta_is_m_a_plus_christoffel_c_v_plus_g_plus_b_v_from_mujoco(
    payload_kg: float,
) -> None:
    """v ≠ q̇ (Slotine–Li's q̇_r): C(q, q̇) v from MuJoCo's RNE by polarization (the Christoffel
    form), M from mj_fullM, g from RNE at rest, B the model's dof_damping."""
    model = _arm(payload_kg)
    theta, geometry = true_parameters(model), planar_geometry(model)
    dynamics = RigidBodyDynamics(model)
    for q, qd, v, a in _random_arguments(2):
        dynamics.update(q, qd)
        expected = (
            dynamics.mass_matrix @ a
            + dynamics.coriolis_nm(v)
            + dynamics.gravity_nm
            + model.dof_damping * v
        )
        predicted = regressor(geometry, q, qd, v, a) @ theta
        assert _close(predicted, expected), f"Y θ = {predicted}, MuJoCo's {expected}"
        assert np.allclose(mass_matrix(geometry, theta, q), dynamics.mass_matrix, rtol=1e-12)
        assert np.allclose(
            coriolis_matrix(geometry, theta, q, qd) @ v, dynamics.coriolis_nm(v), rtol=1e-9
        )


@pytest.mark.parametrize("payload_kg", PAYLOADS_KG)
def test_m_dot_minus_2c_is_skew_symmetric_and_m_dot_is_mujocos_rate_of_change(
    payload_kg: float,
) -> None:
    model = _arm(payload_kg)
    theta, geometry = true_parameters(model), planar_geometry(model)
    dynamics = RigidBodyDynamics(model)
    step = 1e-6
    for q, qd, _, _ in _random_arguments(3):
        m_dot = mass_matrix_rate(geometry, theta, q, qd)
        skew = m_dot - 2.0 * coriolis_matrix(geometry, theta, q, qd)
        assert np.allclose(skew, -skew.T, atol=1e-12), f"Ṁ − 2C = {skew} is not skew"
        dynamics.update(q + step * qd)
        ahead = dynamics.mass_matrix.copy()
        dynamics.update(q - step * qd)
        finite_difference = (ahead - dynamics.mass_matrix) / (2.0 * step)
        assert np.allclose(m_dot, finite_difference, atol=1e-7), (
            f"Ṁ = {m_dot}, MuJoCo's M differentiated along q̇: {finite_difference}"
        )


def test_a_payload_adds_its_mass_times_l1_squared_l2_squared_l2_and_l1() -> None:
    empty, loaded = _arm(0.0), _arm(1.3)
    geometry = planar_geometry(empty)
    added = true_parameters(loaded) - true_parameters(empty)
    assert np.allclose(added, payload_parameters(geometry, 1.3), rtol=1e-12, atol=1e-14)


def test_theta_is_read_from_the_model_and_follows_its_masses() -> None:
    model = load_model("arm2.xml")
    model.body_mass[model.body("link2").id] *= 2.0
    doubled = true_parameters(model)
    nominal = true_parameters(load_model("arm2.xml"))
    link2_mass = load_model("arm2.xml").body_mass[model.body("link2").id]
    assert doubled[2] == pytest.approx(2.0 * nominal[2]), "m2 lc2 doubles with m2"
    l1 = planar_geometry(model).l1_m
    assert doubled[3] == pytest.approx(nominal[3] + link2_mass * l1), "m2 l1 in θ4 grows"


@pytest.mark.parametrize("model_file", ["joint.xml", "arm7.xml"])
def test_a_model_that_is_not_a_planar_two_link_arm_is_refused(model_file: str) -> None:
    with pytest.raises(LabError, match="two hinges"):
        true_parameters(load_model(model_file))


def test_a_centre_of_mass_off_the_link_line_is_refused_naming_the_body() -> None:
    model = load_model("arm2.xml")
    model.body_ipos[model.body("link2").id, 0] = 0.05
    with pytest.raises(LabError, match="link2"):
        true_parameters(model)
