"""Admittance control on the real arm2 simulation, and how it compares with impedance control.

Oracles: the header's closed-form kinematics (via tests/test_impedance.py's helpers), the closed-
form step response of a mass–spring–damper, the series compliance of the two loops, and MuJoCo's
own wrist sensor and applied forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from test_impedance import FORCE_N, Q0, X0, X0_TASK, H, Push, jacobian, run_push, tip

from lab.controllers import (
    AdmittanceController,
    CartesianImpedance,
    Command,
    ImpedanceController,
    Observation,
)
from lab.controllers.admittance import inner_damping_limit_nms_rad
from lab.errors import LabError
from lab.kinematics import TaskSpace, inverse_kinematics
from lab.sim import Simulation, SimulationConfig, SiteForce, StepReference, load_model

ADMITTANCE = CartesianImpedance((300.0, 300.0), (15.0, 15.0), (1.0, 1.0))
INNER_KP, INNER_KD, FILTER_HZ = 6000.0, 30.0, 100.0
FRICTION_NM = 0.3


def admittance_controller(
    impedance: CartesianImpedance = ADMITTANCE,
    *,
    inner_kp_nm_rad: float = INNER_KP,
    inner_kd_nms_rad: float = INNER_KD,
    force_filter_hz: float = FILTER_HZ,
) -> AdmittanceController:
    return AdmittanceController(
        load_model("arm2.xml"),
        impedance,
        X0,
        H,
        inner_kp_nm_rad=inner_kp_nm_rad,
        inner_kd_nms_rad=inner_kd_nms_rad,
        force_filter_hz=force_filter_hz,
    )


@pytest.fixture(scope="module")
def pushes() -> dict[int, Push]:
    return {axis: run_push(admittance_controller(), axis) for axis in (0, 2)}


@pytest.mark.parametrize("axis", [0, 2], ids=["x", "z"])
def test_static_deflection_equals_force_over_stiffness(pushes: dict[int, Push], axis: int) -> None:
    task_axis = 0 if axis == 0 else 1
    expected = FORCE_N / ADMITTANCE.stiffness_n_m[task_axis]
    measured = pushes[axis].deflection_m[task_axis]
    assert measured == pytest.approx(expected, rel=0.05), (
        f"F/K_d = {1000 * expected:.2f} mm, measured {1000 * measured:.2f} mm"
    )


@pytest.mark.parametrize("axis", [0, 2], ids=["x", "z"])
def test_the_inner_loop_adds_its_compliance_in_series(pushes: dict[int, Push], axis: int) -> None:
    """Δx = (K_d⁻¹ + J K_p⁻¹ Jᵀ) F: the stiff joint loop yields by τ/K_p = Jᵀ F / K_p."""
    push = pushes[axis]
    force = np.array([FORCE_N, 0.0]) if axis == 0 else np.array([0.0, FORCE_N])
    j = jacobian(push.final_q_rad)
    compliance = np.diag(1.0 / np.asarray(ADMITTANCE.stiffness_n_m)) + j @ j.T / INNER_KP
    np.testing.assert_allclose(push.deflection_m, compliance @ force, atol=2e-5)


@pytest.mark.parametrize("axis", [0, 2], ids=["x", "z"])
def test_damping_ratio_and_mass_are_the_virtual_ones(pushes: dict[int, Push], axis: int) -> None:
    task_axis = 0 if axis == 0 else 1
    k, b, m = (
        getattr(ADMITTANCE, name)[task_axis]
        for name in ("stiffness_n_m", "damping_n_s_m", "mass_kg")
    )
    formula = b / (2 * math.sqrt(k * m))
    push = pushes[axis]
    assert push.zeta == pytest.approx(formula, rel=0.15), (
        f"ζ should be B_d/(2√(K_d M_d)) = {formula:.3f} with the virtual mass, measured {push.zeta:.3f}"
    )
    assert k / push.omega_n_rad_s**2 == pytest.approx(m, rel=0.05)


def test_command_terms_add_up_to_the_torque(pushes: dict[int, Push]) -> None:
    assert pushes[0].terms_sum_error_nm < 1e-9


def _observation(q: np.ndarray, force_world_n: np.ndarray, t_s: float = 0.0) -> Observation:
    """What the wrist sensor reads when ``force_world_n`` pushes the tip of the arm at q."""
    angle = q[0] + q[1]
    # ee_sensor frame: rotated about −y by q1 + q2 (tests/test_kinematics checks this frame).
    rotation = np.array(
        [[math.cos(angle), 0, -math.sin(angle)], [0, 1, 0], [math.sin(angle), 0, math.cos(angle)]]
    )
    reading = -(rotation.T @ force_world_n)
    return Observation(t_s, q, np.zeros(2), q, np.zeros(2), np.concatenate([reading, np.zeros(3)]))


def test_the_commanded_pose_follows_the_mass_spring_damper_step_response_exactly() -> None:
    k, b, m = 300.0, 15.0, 1.0
    controller = admittance_controller(
        CartesianImpedance((k, k), (b, b), (m, m)), force_filter_hz=math.inf
    )
    force = np.array([FORCE_N, 0.0, -2.0])
    x_c = []
    for step in range(400):
        controller.compute(_observation(Q0, force, step * H))
        x_c.append(controller.x_c_m.copy())
    t = H * np.arange(1, 401)  # x_c after the k-th update is x_c(k h)
    # The closed-form step response of m ë + b ė + k e = F from rest.
    wn, zeta = math.sqrt(k / m), b / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - zeta**2)
    shape = 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    deviation = np.array(x_c) - X0
    np.testing.assert_allclose(deviation[:, 0], force[0] / k * shape, atol=1e-9)
    np.testing.assert_allclose(deviation[:, 2], force[2] / k * shape, atol=1e-9)
    np.testing.assert_allclose(deviation[:, 1], 0.0, atol=1e-15)
    np.testing.assert_allclose(controller.measured_force_n, force, atol=1e-12)


def test_the_force_filter_is_a_first_order_low_pass_at_its_cutoff() -> None:
    controller = admittance_controller(force_filter_hz=10.0)
    controller.compute(_observation(Q0, np.zeros(3)))
    force = np.array([4.0, 0.0, 0.0])
    seen = []
    for step in range(1, 101):
        controller.compute(_observation(Q0, force, step * H))
        seen.append(controller.measured_force_n[0])
    t = H * np.arange(1, 101)
    np.testing.assert_allclose(seen, 4.0 * (1 - np.exp(-2 * math.pi * 10.0 * t)), atol=1e-9)


def test_the_measured_force_is_the_applied_force_in_the_world_frame() -> None:
    controller = admittance_controller()
    force = (3.0, 0.0, -4.0)
    simulation = Simulation(
        load_model("arm2.xml"),
        controller,
        StepReference.constant(Q0),
        SimulationConfig(disturbances=(SiteForce(0.0, force),)),
        initial_q_rad=Q0,
    )
    simulation.run(0.3)
    np.testing.assert_allclose(controller.measured_force_n, force, atol=0.05)


def test_reset_makes_a_run_repeat_exactly() -> None:
    controller = admittance_controller()
    config = SimulationConfig(
        disturbances=(SiteForce(0.05, (3.0, 0.0, -2.0)),), sensor_noise_std=0.2
    )
    simulation = Simulation(
        load_model("arm2.xml"), controller, StepReference.constant(Q0), config, initial_q_rad=Q0
    )
    first = simulation.run(0.3).trace
    assert np.any(controller.x_c_m != X0)
    simulation.reset()
    np.testing.assert_array_equal(controller.x_c_m, X0)
    np.testing.assert_array_equal(controller.measured_force_n, 0.0)
    second = simulation.run(0.3).trace
    np.testing.assert_array_equal(first.tau_command, second.tau_command)


def test_target_gains_and_filter_changed_live_take_effect() -> None:
    controller = admittance_controller()
    simulation = Simulation(
        load_model("arm2.xml"),
        controller,
        StepReference.constant(Q0),
        SimulationConfig(disturbances=(SiteForce(0.0, (FORCE_N, 0.0, 0.0)),)),
        initial_q_rad=Q0,
    )
    simulation.run(1.5)
    first = tip(simulation.q_rad)[0] - X0_TASK[0]
    controller.impedance = CartesianImpedance((600.0, 300.0), (25.0, 15.0), (1.0, 1.0))
    controller.inner_kp_nm_rad, controller.inner_kd_nms_rad = 9000.0, 70.0
    controller.force_filter_hz = 30.0
    target = X0 + np.array([-0.05, 0.0, 0.04])
    controller.x_d_m = target
    simulation.run(2.0)
    j = jacobian(simulation.q_rad)
    inner = (j @ j.T / 9000.0 @ np.array([FORCE_N, 0.0]))[0]
    assert first == pytest.approx(FORCE_N / 300.0, rel=0.05)
    assert tip(simulation.q_rad)[0] - target[0] == pytest.approx(FORCE_N / 600.0 + inner, rel=0.01)
    assert abs(controller.x_c_m[2] - target[2]) < 1e-4, "x_c settles on the new target"


def test_bad_parameters_are_clear_errors() -> None:
    model = load_model("arm2.xml")
    with pytest.raises(LabError, match="inner_kp_nm_rad"):
        AdmittanceController(
            model,
            ADMITTANCE,
            X0,
            H,
            inner_kp_nm_rad=-1.0,
            inner_kd_nms_rad=1.0,
            force_filter_hz=10.0,
        )
    with pytest.raises(LabError, match="force_filter_hz"):
        AdmittanceController(
            model, ADMITTANCE, X0, H, inner_kp_nm_rad=1.0, inner_kd_nms_rad=1.0, force_filter_hz=0.0
        )
    with pytest.raises(LabError, match="no sensor 'wrist_ft'"):
        AdmittanceController(
            model,
            ADMITTANCE,
            X0,
            H,
            inner_kp_nm_rad=1.0,
            inner_kd_nms_rad=1.0,
            force_filter_hz=10.0,
            sensor="wrist_ft",
        )


# -- impedance vs admittance with unmodelled joint friction --------------------------------------

TRACKING = CartesianImpedance.critically_damped((300.0, 300.0), (1.0, 1.0))
CIRCLE_RADIUS_M, CIRCLE_HZ = 0.05, 0.5
STEP_TARGET = X0 + np.array([0.06, 0.0, -0.03])


@dataclass
class CircleTarget:
    """Moves the wrapped controller's x_d on a circle in the x–z plane, with ẋ_d and ẍ_d."""

    inner: ImpedanceController | AdmittanceController

    def __post_init__(self) -> None:
        self.dt_s = self.inner.dt_s

    def reset(self) -> None:
        self.inner.reset()

    def compute(self, observation: Observation) -> Command:
        w, r, t = 2 * math.pi * CIRCLE_HZ, CIRCLE_RADIUS_M, observation.t_s
        c, s = math.cos(w * t), math.sin(w * t)
        self.inner.x_d_m[:] = X0 + r * np.array([c - 1, 0.0, s])
        self.inner.xd_d_m_s[:] = r * w * np.array([-s, 0.0, c])
        self.inner.xdd_d_m_s2[:] = -r * w * w * np.array([c, 0.0, s])
        return self.inner.compute(observation)


def circle_error_m(t_s: np.ndarray, q: np.ndarray) -> np.ndarray:
    w, r = 2 * math.pi * CIRCLE_HZ, CIRCLE_RADIUS_M
    target = X0_TASK + r * np.stack([np.cos(w * t_s) - 1, np.sin(w * t_s)], axis=1)
    return np.linalg.norm(tip(q) - target, axis=1)


def tracking_errors(kind: str, friction_nm: float) -> tuple[float, float]:
    """(RMS error on the circle after 1 s, error 1 s after a 6 cm step of x_d) [m]."""

    def build() -> ImpedanceController | AdmittanceController:
        if kind == "impedance":
            return ImpedanceController(load_model("arm2.xml"), TRACKING, X0, H)
        return admittance_controller(TRACKING)

    model = load_model("arm2.xml")
    simulation = Simulation(
        model, CircleTarget(build()), StepReference.constant(Q0), initial_q_rad=Q0
    )
    simulation.model.dof_frictionloss[:] = friction_nm
    trace = simulation.run(2.5).trace
    late = trace.t_s >= 1.0
    rms = float(np.sqrt(np.mean(circle_error_m(trace.t_s, trace.q)[late] ** 2)))
    controller = build()
    simulation = Simulation(model, controller, StepReference.constant(Q0), initial_q_rad=Q0)
    simulation.model.dof_frictionloss[:] = friction_nm
    target = STEP_TARGET
    controller.x_d_m = target
    simulation.run(1.5)
    step = float(np.linalg.norm(tip(simulation.q_rad) - target[[0, 2]]))
    return rms, step


@pytest.fixture(scope="module")
def tracking() -> dict[tuple[str, float], tuple[float, float]]:
    return {
        (kind, friction): tracking_errors(kind, friction)
        for kind in ("impedance", "admittance")
        for friction in (0.0, FRICTION_NM)
    }


def test_with_joint_friction_impedance_tracks_worse_than_admittance(
    tracking: dict[tuple[str, float], tuple[float, float]],
) -> None:
    impedance, admittance = (
        tracking[("impedance", FRICTION_NM)],
        tracking[("admittance", FRICTION_NM)],
    )
    assert impedance[0] > 3 * admittance[0], (
        f"circle with {FRICTION_NM} N·m friction: impedance RMS {1000 * impedance[0]:.2f} mm should "
        f"exceed admittance {1000 * admittance[0]:.2f} mm"
    )
    assert impedance[1] > 10 * admittance[1], (
        f"after a step of x_d with friction: impedance sticks {1000 * impedance[1]:.2f} mm short, "
        f"admittance {1000 * admittance[1]:.3f} mm"
    )


def test_impedance_sticks_within_the_friction_force_over_stiffness(
    tracking: dict[tuple[str, float], tuple[float, float]],
) -> None:
    q = np.array(_step_target_q())
    inverse_transpose = np.linalg.inv(jacobian(q)).T
    bound = (
        max(
            float(np.linalg.norm(inverse_transpose @ (FRICTION_NM * np.array(signs))))
            for signs in ((1, 1), (1, -1))
        )
        / TRACKING.stiffness_n_m[0]
    )
    assert tracking[("impedance", FRICTION_NM)][1] <= bound * 1.05


def _step_target_q() -> np.ndarray:
    task = TaskSpace(load_model("arm2.xml"))
    return inverse_kinematics(task, STEP_TARGET, Q0)


def test_friction_is_what_separates_them(
    tracking: dict[tuple[str, float], tuple[float, float]],
) -> None:
    # Impedance feels the friction directly as a force at the tip: its errors grow with it.
    assert tracking[("impedance", FRICTION_NM)][0] > 1.5 * tracking[("impedance", 0.0)][0]
    assert tracking[("impedance", FRICTION_NM)][1] > 10 * tracking[("impedance", 0.0)][1]
    # The stiff inner loop of admittance control rejects it (error τ_f / K_p ≈ 0.05 mrad).
    assert tracking[("admittance", FRICTION_NM)][0] == pytest.approx(
        tracking[("admittance", 0.0)][0], rel=0.25, abs=2e-4
    )
    assert tracking[("admittance", FRICTION_NM)][1] < 5e-4


@pytest.mark.parametrize("fraction", [0.8, 1.2])
def test_inner_damping_above_its_sampling_limit_chatters(fraction: float) -> None:
    q_target = np.array([0.8, 0.3])
    task = TaskSpace(load_model("arm2.xml"))
    task.update(q_target)
    limit = inner_damping_limit_nms_rad(task.mass_matrix, H)
    controller = admittance_controller(TRACKING, inner_kd_nms_rad=fraction * limit)
    controller.x_d_m = task.position_m.copy()
    simulation = Simulation(
        load_model("arm2.xml"), controller, StepReference.constant(Q0), initial_q_rad=Q0
    )
    trace = simulation.run(1.0).trace
    swing = np.abs(np.diff(trace.tau[-100:], axis=0)).max()
    if fraction < 1:
        assert swing < 0.5, (
            f"K_d = {fraction:.0%} of the limit {limit:.1f} should settle; τ swings {swing:.1f} N·m"
        )
    else:
        assert swing > 10, (
            f"K_d = {fraction:.0%} of the limit {limit:.1f} should chatter; τ swings {swing:.1f} N·m"
        )


def test_a_start_away_from_the_target_is_bumpless() -> None:
    k, b, m = 300.0, 30.0, 1.0
    controller = admittance_controller(CartesianImpedance((k, k), (b, b), (m, m)))
    target = X0 + np.array([0.03, 0.0, 0.0])
    controller.x_d_m = target
    controller.reset()
    first = controller.compute(_observation(Q0, np.zeros(3)))
    # The first command starts from where the arm is: x_c has moved by one period's worth of
    # the virtual motion (½ (K/M) e h² ≈ 5 µm), not 3 cm, so the stiff P term stays small
    # (a jump to x_d would ask for ~K_p · 0.05 rad ≈ 300 N·m).
    assert np.abs(first.terms["p"]).max() < 0.5
    np.testing.assert_allclose(controller.x_c_m, X0, atol=1e-5)
    x_c = [controller.x_c_m[0]]
    for step in range(1, 300):
        controller.compute(_observation(Q0, np.zeros(3), step * H))
        x_c.append(controller.x_c_m[0])
    # From there x_c approaches x_d as the virtual mass–spring–damper released from rest.
    t = H * np.arange(1, 301)  # x_c after the k-th update is x_c(k h)
    wn, zeta = math.sqrt(k / m), b / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - zeta**2)
    shape = 1 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    np.testing.assert_allclose(np.array(x_c) - X0[0], 0.03 * shape, atol=1e-9)
