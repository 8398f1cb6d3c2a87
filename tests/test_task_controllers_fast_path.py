"""The impedance and admittance controllers' per-period fast path (x, J, g evaluated on a data
of their own, the TaskSpace brought up to date only when read) gives exactly the numbers of a
TaskSpace updated at the measured state, and reading the TaskSpace changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.controllers import (
    AdmittanceController,
    CartesianImpedance,
    ImpedanceController,
    Observation,
)
from lab.controllers.impedance import external_force_from_sensor, sensor_address
from lab.kinematics import TaskSpace
from lab.sim import load_model

IMPEDANCE = CartesianImpedance((500.0, 800.0), (17.0, 25.0), (0.3, 0.5))
X_D = np.array([0.55, 0.0, 0.85])
H = 0.001


def observations(count: int = 40) -> list[Observation]:
    """Arbitrary measured states near the lesson's workspace, with wrist readings."""
    rng = np.random.default_rng(7)
    return [
        Observation(
            k * H,
            np.array([0.6, 0.9]) + rng.normal(scale=0.3, size=2),
            rng.normal(scale=1.0, size=2),
            np.zeros(2),
            np.zeros(2),
            rng.normal(scale=5.0, size=6),
        )
        for k in range(count)
    ]


def impedance_controller() -> ImpedanceController:
    return ImpedanceController(load_model("arm2.xml"), IMPEDANCE, X_D, H, force_filter_hz=50.0)


def admittance_controller() -> AdmittanceController:
    return AdmittanceController(
        load_model("arm2.xml"),
        IMPEDANCE,
        X_D,
        H,
        inner_kp_nm_rad=5000.0,
        inner_kd_nms_rad=50.0,
        force_filter_hz=50.0,
    )


def reference_task(q: np.ndarray, qd: np.ndarray) -> TaskSpace:
    task = TaskSpace(load_model("arm2.xml"))
    task.update(q, qd)
    return task


def test_a_plain_impedance_command_is_exactly_the_law_on_a_task_space_at_the_measured_state() -> (
    None
):
    controller = impedance_controller()
    for observation in observations():
        command = controller.compute(observation)
        task = reference_task(observation.q, observation.qd)
        axes = list(task.axes)
        force = np.asarray(IMPEDANCE.stiffness_n_m) * (X_D[axes] - task.position_m[axes])
        force += np.asarray(IMPEDANCE.damping_n_s_m) * (-task.velocity_m_s[axes])
        assert np.array_equal(command.terms["gravity"], task.gravity_nm)
        assert np.array_equal(controller.force_command_n[axes], force)
        np.testing.assert_allclose(
            command.tau, task.jacobian.T @ force + task.gravity_nm, rtol=0, atol=1e-12
        )


@pytest.mark.parametrize("make", [impedance_controller, admittance_controller])
def test_the_controllers_task_space_is_at_the_last_measured_state(make: object) -> None:
    controller = make()  # type: ignore[operator]
    for observation in observations(5):
        controller.compute(observation)
        task = reference_task(observation.q, observation.qd)
        for name in ("position_m", "velocity_m_s", "jacobian", "mass_matrix", "gravity_nm"):
            assert np.array_equal(getattr(controller.task, name), getattr(task, name)), name
        assert np.array_equal(controller.position_m, task.position_m)


@pytest.mark.parametrize("make", [impedance_controller, admittance_controller])
def test_reading_the_task_space_between_periods_changes_no_command(make: object) -> None:
    quiet, watched = make(), make()  # type: ignore[operator]
    for observation in observations():
        first = quiet.compute(observation)
        second = watched.compute(observation)
        assert watched.task.mass_matrix.shape == (2, 2)
        assert np.array_equal(first.tau, second.tau)
        assert dict(first.terms).keys() == dict(second.terms).keys()
        for name in first.terms:
            assert np.array_equal(first.terms[name], second.terms[name])


def test_the_admittance_gravity_and_sensed_force_are_those_of_a_task_space() -> None:
    controller = admittance_controller()
    address, site = sensor_address(controller.task.model, "ee_force")
    first = observations(1)[0]
    command = controller.compute(first)
    task = reference_task(first.q, first.qd)
    assert np.array_equal(command.terms["gravity"], task.gravity_nm)
    # The first period starts the filter at the reading itself.
    expected = external_force_from_sensor(task, first.sensors, address, site)
    assert np.array_equal(controller.measured_force_n, expected)


def test_an_admittance_filter_cutoff_changed_live_takes_its_new_factor() -> None:
    controller = admittance_controller()
    first, second = observations(2)
    controller.compute(first)
    before = controller.measured_force_n.copy()
    controller.force_filter_hz = 5.0
    controller.compute(second)
    address, site = sensor_address(controller.task.model, "ee_force")
    raw = external_force_from_sensor(
        reference_task(second.q, second.qd), second.sensors, address, site
    )
    alpha = 1.0 - math.exp(-2.0 * math.pi * 5.0 * H)
    assert np.array_equal(controller.measured_force_n, before + alpha * (raw - before))
