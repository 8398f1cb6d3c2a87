"""TaskSpace and inverse kinematics of arm2 against the closed forms of assets/arm2.xml's header."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lab.errors import LabError
from lab.kinematics import TaskSpace, inverse_kinematics
from lab.sim import load_model

# arm2.xml's header
L1, L2, Z0 = 0.5, 0.4, 1.2
M1, M2, LC1, LC2, I1, I2, G = 2.0, 1.5, 0.25, 0.20, 0.042, 0.020, 9.81

CONFIGURATIONS = [(0.6, 0.9), (-0.4, 1.7), (1.2, -0.8), (2.5, 0.3), (0.1, -2.2)]


def closed_form_position(q: np.ndarray) -> np.ndarray:
    """(x, z) of the tip [m]."""
    q1, q12 = q[0], q[0] + q[1]
    return np.array(
        [L1 * math.sin(q1) + L2 * math.sin(q12), Z0 - L1 * math.cos(q1) - L2 * math.cos(q12)]
    )


def closed_form_jacobian(q: np.ndarray) -> np.ndarray:
    """∂(x, z)/∂q by differentiating the header's FK by hand."""
    q1, q12 = q[0], q[0] + q[1]
    return np.array(
        [
            [L1 * math.cos(q1) + L2 * math.cos(q12), L2 * math.cos(q12)],
            [L1 * math.sin(q1) + L2 * math.sin(q12), L2 * math.sin(q12)],
        ]
    )


def closed_form_mass_matrix(q: np.ndarray) -> np.ndarray:
    c2 = math.cos(q[1])
    m11 = I1 + I2 + M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
    return np.array([[m11, m12], [m12, I2 + M2 * LC2**2]])


def closed_form_gravity(q: np.ndarray) -> np.ndarray:
    g2 = M2 * LC2 * G * math.sin(q[0] + q[1])
    return np.array([(M1 * LC1 + M2 * L1) * G * math.sin(q[0]) + g2, g2])


def closed_form_ik(x: float, z: float, elbow_sign: float) -> np.ndarray:
    """Both 2-link solutions (law of cosines); elbow_sign picks sign(q2)."""
    dx, dz = x, Z0 - z  # the tip relative to the shoulder, z measured downwards
    c2 = (dx * dx + dz * dz - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = elbow_sign * math.acos(c2)
    q1 = math.atan2(dx, dz) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
    return np.array([q1, q2])


@pytest.fixture(scope="module")
def task() -> TaskSpace:
    return TaskSpace(load_model("arm2.xml"))


@pytest.mark.parametrize("q", CONFIGURATIONS)
def test_forward_kinematics_matches_the_closed_form(
    task: TaskSpace, q: tuple[float, float]
) -> None:
    task.update(np.array(q))
    x, z = closed_form_position(np.array(q))
    np.testing.assert_allclose(task.position_m, [x, 0.0, z], atol=1e-12)
    np.testing.assert_allclose(task.task_position_m, [x, z], atol=1e-12)


@pytest.mark.parametrize("q", CONFIGURATIONS)
def test_jacobian_matches_the_closed_form_and_finite_differences(
    task: TaskSpace, q: tuple[float, float]
) -> None:
    q0 = np.array(q)
    task.update(q0)
    jacobian = task.jacobian.copy()
    np.testing.assert_allclose(jacobian, closed_form_jacobian(q0), atol=1e-12)
    h = 1e-6
    columns = []
    for j in range(2):
        step = np.zeros(2)
        step[j] = h
        task.update(q0 + step)
        forward = task.task_position_m
        task.update(q0 - step)
        columns.append((forward - task.task_position_m) / (2 * h))
    np.testing.assert_allclose(jacobian, np.array(columns).T, atol=1e-8)


@pytest.mark.parametrize("q", CONFIGURATIONS)
def test_mass_matrix_and_gravity_match_the_equations_of_motion(
    task: TaskSpace, q: tuple[float, float]
) -> None:
    q0 = np.array(q)
    task.update(q0)
    np.testing.assert_allclose(task.mass_matrix, closed_form_mass_matrix(q0), rtol=1e-12)
    np.testing.assert_allclose(task.gravity_nm, closed_form_gravity(q0), atol=1e-12)


@pytest.mark.parametrize("q", CONFIGURATIONS)
def test_task_inertia_is_the_inverse_of_the_tip_mobility(
    task: TaskSpace, q: tuple[float, float]
) -> None:
    q0 = np.array(q)
    task.update(q0)
    jacobian, mass = closed_form_jacobian(q0), closed_form_mass_matrix(q0)
    # For a square J, Λ = J⁻ᵀ M J⁻¹: the kinetic energy ½ q̇ᵀ M q̇ written in tip velocities.
    inverse = np.linalg.inv(jacobian)
    np.testing.assert_allclose(task.task_inertia_kg, inverse.T @ mass @ inverse, rtol=1e-9)


def test_task_inertia_at_the_singularity_is_finite_and_resists_only_across_the_arm(
    task: TaskSpace,
) -> None:
    task.update(np.zeros(2))  # hanging straight down: no tip motion along z is possible
    inertia = task.task_inertia_kg
    assert np.all(np.isfinite(inertia))
    # Along x (across the arm) the tip feels 1 / (jᵀ M⁻¹ j), j the closed-form Jacobian row.
    row = closed_form_jacobian(np.zeros(2))[0]
    expected = 1.0 / (row @ np.linalg.solve(closed_form_mass_matrix(np.zeros(2)), row))
    assert inertia[0, 0] == pytest.approx(expected, rel=1e-6)
    np.testing.assert_allclose(inertia[1], 0.0, atol=1e-9)


def test_velocity_and_jacobian_dot_match_finite_differences_of_the_motion(task: TaskSpace) -> None:
    q0, qd = np.array([0.6, 0.9]), np.array([0.7, -1.3])
    task.update(q0, qd)
    np.testing.assert_allclose(task.task_velocity_m_s, closed_form_jacobian(q0) @ qd, atol=1e-12)
    jdot_qd = task.jacobian_dot_qd()
    h = 1e-6
    derivative = (closed_form_jacobian(q0 + h * qd) - closed_form_jacobian(q0 - h * qd)) / (2 * h)
    np.testing.assert_allclose(jdot_qd, derivative @ qd, atol=1e-7)


def test_gravity_stays_exact_after_velocity_terms_were_evaluated(task: TaskSpace) -> None:
    q0, qd = np.array([0.6, 0.9]), np.array([2.0, -3.0])
    task.update(q0, qd)
    task.jacobian_dot_qd()
    task.coriolis_gravity_nm()
    task.update(q0 + 0.1)
    np.testing.assert_allclose(task.gravity_nm, closed_form_gravity(q0 + 0.1), atol=1e-12)


def test_coriolis_matches_the_closed_form(task: TaskSpace) -> None:
    q0, qd = np.array([0.6, 0.9]), np.array([0.7, -1.3])
    task.update(q0, qd)
    h = M2 * L1 * LC2 * math.sin(q0[1])
    coriolis = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    np.testing.assert_allclose(
        task.coriolis_gravity_nm(), coriolis + closed_form_gravity(q0), atol=1e-12
    )
    np.testing.assert_allclose(task.gravity_nm, closed_form_gravity(q0), atol=1e-12)


def test_the_sensor_site_rotates_with_link_two(task: TaskSpace) -> None:
    q0 = np.array([0.6, 0.9])
    task.update(q0)
    rotation = task.site_rotation("ee_sensor")
    angle = q0.sum()
    # About −y by q1 + q2: the site's z axis (along the link, tip → elbow) points back up the arm.
    np.testing.assert_allclose(rotation[:, 2], [-math.sin(angle), 0.0, math.cos(angle)], atol=1e-12)
    with pytest.raises(LabError, match="no site 'hand'"):
        task.site_rotation("hand")


@pytest.mark.parametrize("q", CONFIGURATIONS)
def test_inverse_kinematics_of_forward_kinematics_is_the_identity(
    task: TaskSpace, q: tuple[float, float]
) -> None:
    q0 = np.array(q)
    x, z = closed_form_position(q0)
    solution = inverse_kinematics(task, np.array([x, 0.0, z]), q0 + np.array([0.15, -0.2]))
    np.testing.assert_allclose(closed_form_position(solution), [x, z], atol=1e-9)
    np.testing.assert_allclose(solution, q0, atol=1e-7)


@pytest.mark.parametrize("elbow_sign", [1.0, -1.0])
def test_inverse_kinematics_finds_the_elbow_branch_of_the_guess(
    task: TaskSpace, elbow_sign: float
) -> None:
    x, z = 0.5, 0.75
    expected = closed_form_ik(x, z, elbow_sign)
    guess = expected + np.array([0.3, -0.3 * elbow_sign])
    solution = inverse_kinematics(task, np.array([x, z]), guess)
    np.testing.assert_allclose(solution, expected, atol=1e-7)


def test_an_unreachable_target_is_a_clear_error_unless_not_strict(task: TaskSpace) -> None:
    far = np.array([1.5, 0.0, 1.2])
    with pytest.raises(LabError, match="out of reach"):
        inverse_kinematics(task, far, np.array([1.5, 0.1]))
    closest = inverse_kinematics(task, far, np.array([1.5, 0.1]), strict=False)
    # The best it can do: the arm stretched towards the target.
    assert np.linalg.norm(closed_form_position(closest) - [0.0, Z0]) == pytest.approx(
        L1 + L2, abs=1e-3
    )


def test_bad_arguments_are_clear_errors() -> None:
    model = load_model("arm2.xml")
    with pytest.raises(LabError, match="no site 'hand'"):
        TaskSpace(model, site="hand")
    with pytest.raises(LabError, match="axes"):
        TaskSpace(model, axes=(0, 3))
    with pytest.raises(LabError, match="shape"):
        inverse_kinematics(TaskSpace(model), np.zeros(4), np.zeros(2))


def test_the_task_space_uses_its_own_copy_of_the_model() -> None:
    model = load_model("arm2.xml")
    task = TaskSpace(model)
    model.body_mass[model.body("link2").id] = 10.0
    mujoco.mj_setConst(model, mujoco.MjData(model))
    task.update(np.array([0.6, 0.9]))
    np.testing.assert_allclose(
        task.mass_matrix, closed_form_mass_matrix(np.array([0.6, 0.9])), rtol=1e-12
    )
