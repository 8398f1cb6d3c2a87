"""Cartesian impedance control on the real arm2 simulation, against independent computations.

Oracles: the closed-form kinematics and dynamics of assets/arm2.xml's header, MuJoCo's own
linearisation of the plant (lab.linearization, finite differences of mj_forward) closed by the
hand-derived linearisation of the control law, and python-control's ``damp`` on that loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import mujoco
import numpy as np
import pytest
from scipy.optimize import curve_fit

from lab.controllers import CartesianImpedance, Controller, ImpedanceController, Observation
from lab.errors import LabError
from lab.linearization import linearize
from lab.sim import Simulation, SimulationConfig, SiteForce, StepReference, load_model

L1, L2, Z0 = 0.5, 0.4, 1.2
M1, M2, LC1, LC2, I1, I2, G = 2.0, 1.5, 0.25, 0.20, 0.042, 0.020, 9.81
Q0 = np.array([0.6, 0.9])
H = 0.001
FORCE_N = 5.0
PUSH_AT_S = 0.3
IMPEDANCE = CartesianImpedance((300.0, 300.0), (15.0, 15.0), (1.0, 1.0))


def tip(q: np.ndarray) -> np.ndarray:
    """(x, z) [m] of the tip from the header's closed form, q of shape (..., 2)."""
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    return np.stack(
        [L1 * np.sin(q1) + L2 * np.sin(q12), Z0 - L1 * np.cos(q1) - L2 * np.cos(q12)], axis=-1
    )


X0_TASK = tip(Q0)
X0 = np.array([X0_TASK[0], 0.0, X0_TASK[1]])


def jacobian(q: np.ndarray) -> np.ndarray:
    q1, q12 = q[0], q[0] + q[1]
    return np.array(
        [
            [L1 * math.cos(q1) + L2 * math.cos(q12), L2 * math.cos(q12)],
            [L1 * math.sin(q1) + L2 * math.sin(q12), L2 * math.sin(q12)],
        ]
    )


def mass_matrix(q: np.ndarray) -> np.ndarray:
    c2 = math.cos(q[1])
    m11 = I1 + I2 + M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
    return np.array([[m11, m12], [m12, I2 + M2 * LC2**2]])


def gravity_stiffness(q: np.ndarray) -> np.ndarray:
    """∂g/∂q of the header's g(q)."""
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    a, b = (M1 * LC1 + M2 * L1) * G, M2 * LC2 * G
    return np.array([[a * c1 + b * c12, b * c12], [b * c12, b * c12]])


def task_inertia(q: np.ndarray) -> np.ndarray:
    inverse = np.linalg.inv(jacobian(q))
    return inverse.T @ mass_matrix(q) @ inverse


def fit_damping_ratio(t_s: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(ζ, ω_n [rad/s]) of y(t) = y∞ + A e^{−σt} cos(ω_d t + φ), least squares."""

    def model(
        t: np.ndarray, final: float, a: float, sigma: float, w: float, phi: float
    ) -> np.ndarray:
        return final + a * np.exp(-sigma * t) * np.cos(w * t + phi)

    best: tuple[float, np.ndarray] | None = None
    for w0 in (4.0, 8.0, 15.0, 25.0, 40.0):
        try:
            p, _ = curve_fit(model, t_s, y, p0=[y[-1], y[0] - y[-1], 3.0, w0, 0.0], maxfev=20000)
        except RuntimeError:
            continue
        residual = float(np.sum((model(t_s, *p) - y) ** 2))
        if best is None or residual < best[0]:
            best = (residual, p)
    assert best is not None, "no damped sinusoid fits the response"
    sigma, w = best[1][2], abs(best[1][3])
    return sigma / math.hypot(sigma, w), math.hypot(sigma, w)


@dataclass(frozen=True)
class Push:
    """A constant force switched on at PUSH_AT_S, and what the tip did."""

    deflection_m: np.ndarray  # (2,) x, z: final mean minus the start
    final_q_rad: np.ndarray  # (2,) the configuration it oscillated about
    zeta: float
    omega_n_rad_s: float
    terms_sum_error_nm: float


def run_push(controller: Controller, axis: int, duration_s: float = 3.0) -> Push:
    force = [0.0, 0.0, 0.0]
    force[axis] = FORCE_N
    config = SimulationConfig(disturbances=(SiteForce(PUSH_AT_S, (force[0], force[1], force[2])),))
    simulation = Simulation(
        load_model("arm2.xml"), controller, StepReference.constant(Q0), config, initial_q_rad=Q0
    )
    result = simulation.run(duration_s)
    assert not result.diverged, result.divergence
    trace = result.trace
    x = tip(trace.q)
    final = x[trace.t_s > duration_s - 0.3].mean(axis=0)
    pushed = trace.t_s > PUSH_AT_S
    task_axis = 0 if axis == 0 else 1
    zeta, omega = fit_damping_ratio(trace.t_s[pushed] - PUSH_AT_S, x[pushed, task_axis])
    terms = sum(trace.terms[name] for name in trace.terms)
    error = float(np.max(np.abs(terms - trace.tau_command)))
    final_q = trace.q[trace.t_s > duration_s - 0.3].mean(axis=0)
    return Push(final - X0_TASK, final_q, zeta, omega, error)


def impedance_controller(shaping: bool) -> ImpedanceController:
    return ImpedanceController(load_model("arm2.xml"), IMPEDANCE, X0, H, inertia_shaping=shaping)


@pytest.fixture(scope="module")
def pushes() -> dict[tuple[bool, int], Push]:
    """Plain and inertia-shaped impedance, each pushed along world x and along world z."""
    return {
        (shaping, axis): run_push(impedance_controller(shaping), axis)
        for shaping in (False, True)
        for axis in (0, 2)
    }


def linearized_closed_loop_modes(impedance: CartesianImpedance) -> list[tuple[float, np.ndarray]]:
    """(ζ, task-space direction) of each mode of plain impedance linearised at Q0.

    Plant: MuJoCo's finite-difference A, B at rest at Q0 (it includes the joint damping b).
    Law, linearised by hand: δτ = −Jᵀ K J δq − Jᵀ B J δq̇ + (∂g/∂q) δq.
    """
    plant = linearize(load_model("arm2.xml"), Q0, output="state")
    j = jacobian(Q0)
    stiffness, damping = np.diag(impedance.stiffness_n_m), np.diag(impedance.damping_n_s_m)
    gain = np.hstack([-j.T @ stiffness @ j + gravity_stiffness(Q0), -j.T @ damping @ j])
    closed = control.ss(plant.A + plant.B @ gain, np.zeros((4, 1)), np.eye(4), np.zeros((4, 1)))
    _, zetas, poles = control.damp(closed, doprint=False)
    eigenvalues, vectors = np.linalg.eig(closed.A)
    modes = []
    for pole, zeta in zip(poles, zetas, strict=True):
        if pole.imag <= 0:
            continue
        vector = vectors[:, int(np.argmin(np.abs(eigenvalues - pole)))]
        direction = np.abs(j @ vector[:2])
        modes.append((float(zeta), direction / np.linalg.norm(direction)))
    return modes


@pytest.mark.parametrize("shaping", [False, True], ids=["plain", "inertia_shaping"])
@pytest.mark.parametrize("axis", [0, 2], ids=["x", "z"])
def test_static_deflection_equals_force_over_stiffness(
    pushes: dict[tuple[bool, int], Push], shaping: bool, axis: int
) -> None:
    push = pushes[(shaping, axis)]
    task_axis = 0 if axis == 0 else 1
    expected = FORCE_N / IMPEDANCE.stiffness_n_m[task_axis]
    measured = push.deflection_m[task_axis]
    assert measured == pytest.approx(expected, rel=0.05), (
        f"a {FORCE_N} N push should deflect the tip by F/K_d = {1000 * expected:.2f} mm, "
        f"measured {1000 * measured:.2f} mm"
    )
    # The other axis barely moves: K_d is diagonal.
    assert abs(push.deflection_m[1 - task_axis]) < 0.05 * expected


@pytest.mark.parametrize("axis", [0, 2], ids=["x", "z"])
def test_plain_impedance_damping_ratio_matches_the_linearized_closed_loop(
    pushes: dict[tuple[bool, int], Push], axis: int
) -> None:
    measured = pushes[(False, axis)].zeta
    modes = linearized_closed_loop_modes(IMPEDANCE)
    # At Q0 Λ is nearly diagonal, so each mode moves the tip (almost) along one axis.
    task_axis = 0 if axis == 0 else 1
    zeta, direction = max(modes, key=lambda mode: mode[1][task_axis])
    assert direction[task_axis] > 0.95
    assert measured == pytest.approx(zeta, rel=0.15), (
        f"measured ζ = {measured:.3f}, the linearised closed loop's mode has ζ = {zeta:.3f}"
    )


@pytest.mark.parametrize("axis", [0, 2], ids=["x", "z"])
def test_without_shaping_the_apparent_mass_is_the_arms_task_inertia(
    pushes: dict[tuple[bool, int], Push], axis: int
) -> None:
    task_axis = 0 if axis == 0 else 1
    push = pushes[(False, axis)]
    apparent_kg = IMPEDANCE.stiffness_n_m[task_axis] / push.omega_n_rad_s**2
    # Λ(q) where the tip oscillates: the deflected configuration (Λ_xx grows 9 % over the
    # 17 mm deflection along x: the apparent mass changes with the pose).
    inertia = task_inertia(push.final_q_rad)[task_axis, task_axis]
    assert apparent_kg == pytest.approx(inertia, rel=0.05), (
        f"K_d/ω_n² = {apparent_kg:.3f} kg should be the arm's Λ = {inertia:.3f} kg, "
        f"not M_d = {IMPEDANCE.mass_kg[task_axis]} kg"
    )
    # Λ's own ζ = B/(2√(KΛ)) misses the arm's joint damping b q̇, which adds J⁻ᵀ b J⁻¹ at the
    # tip; with it the simple formula holds too.
    inverse = np.linalg.inv(jacobian(push.final_q_rad))
    joint_damping = 0.1 * (inverse.T @ inverse)[task_axis, task_axis]
    damping = IMPEDANCE.damping_n_s_m[task_axis] + joint_damping
    formula = damping / (2 * math.sqrt(IMPEDANCE.stiffness_n_m[task_axis] * inertia))
    assert push.zeta == pytest.approx(formula, rel=0.15)


@pytest.mark.parametrize("axis", [0, 2], ids=["x", "z"])
def test_inertia_shaping_gives_the_damping_ratio_and_mass_asked_for(
    pushes: dict[tuple[bool, int], Push], axis: int
) -> None:
    task_axis = 0 if axis == 0 else 1
    push = pushes[(True, axis)]
    k, b, m = (
        getattr(IMPEDANCE, name)[task_axis]
        for name in ("stiffness_n_m", "damping_n_s_m", "mass_kg")
    )
    formula = b / (2 * math.sqrt(k * m))
    assert push.zeta == pytest.approx(formula, rel=0.15), (
        f"with inertia shaping ζ should be B_d/(2√(K_d M_d)) = {formula:.3f}, measured {push.zeta:.3f}"
    )
    assert k / push.omega_n_rad_s**2 == pytest.approx(m, rel=0.1)
    # And it differs from the arm's own inertia along this axis, so shaping did something.
    assert abs(task_inertia(Q0)[task_axis, task_axis] - m) > 0.4


@pytest.mark.parametrize("shaping", [False, True], ids=["plain", "inertia_shaping"])
def test_command_terms_add_up_to_the_torque(
    pushes: dict[tuple[bool, int], Push], shaping: bool
) -> None:
    assert pushes[(shaping, 0)].terms_sum_error_nm < 1e-9


@pytest.mark.parametrize("shaping", [False, True], ids=["plain", "inertia_shaping"])
def test_the_torque_is_the_jacobian_transpose_of_the_commanded_force_plus_gravity(
    shaping: bool,
) -> None:
    controller = impedance_controller(shaping)
    q, qd = np.array([0.65, 0.85]), np.array([0.2, -0.1])
    model = load_model("arm2.xml")
    sensors = np.zeros(model.nsensordata)
    command = controller.compute(Observation(0.0, q, qd, Q0, np.zeros(2), sensors))
    g = command.terms["gravity"]
    np.testing.assert_allclose(
        command.tau - g, jacobian(q).T @ controller.force_command_n[[0, 2]], atol=1e-9
    )
    assert controller.force_command_n[1] == 0.0
    if not shaping:
        x = tip(q)
        expected = np.asarray(IMPEDANCE.stiffness_n_m) * (X0_TASK - x) - np.asarray(
            IMPEDANCE.damping_n_s_m
        ) * (jacobian(q) @ qd)
        np.testing.assert_allclose(controller.force_command_n[[0, 2]], expected, atol=1e-9)


def test_target_and_gains_changed_live_take_effect() -> None:
    controller = impedance_controller(False)
    force = SiteForce(0.0, (FORCE_N, 0.0, 0.0))
    simulation = Simulation(
        load_model("arm2.xml"),
        controller,
        StepReference.constant(Q0),
        SimulationConfig(disturbances=(force,)),
        initial_q_rad=Q0,
    )
    simulation.run(1.5)
    first = tip(simulation.q_rad)[0] - X0_TASK[0]
    controller.impedance = CartesianImpedance((600.0, 300.0), (25.0, 15.0))
    target = X0 + np.array([-0.05, 0.0, 0.04])
    controller.x_d_m = target
    simulation.run(2.0)
    deflection = tip(simulation.q_rad) - target[[0, 2]]
    assert first == pytest.approx(FORCE_N / 300.0, rel=0.05)
    assert deflection[0] == pytest.approx(FORCE_N / 600.0, rel=0.05), "K_d changed live"
    assert abs(deflection[1]) < 1e-3, "the new target was reached"


def test_reset_makes_a_run_repeat_exactly() -> None:
    controller = impedance_controller(True)
    config = SimulationConfig(
        disturbances=(SiteForce(0.05, (3.0, 0.0, -2.0)),), sensor_noise_std=0.2
    )
    simulation = Simulation(
        load_model("arm2.xml"), controller, StepReference.constant(Q0), config, initial_q_rad=Q0
    )
    first = simulation.run(0.3).trace
    simulation.reset()
    second = simulation.run(0.3).trace
    np.testing.assert_array_equal(first.tau_command, second.tau_command)
    controller.reset()
    np.testing.assert_array_equal(controller.force_command_n, 0.0)
    np.testing.assert_array_equal(controller.measured_force_n, 0.0)


def test_bad_parameters_are_clear_errors() -> None:
    model = load_model("arm2.xml")
    with pytest.raises(LabError, match="stiffness_n_m must be >= 0"):
        CartesianImpedance((-1.0, 300.0), (10.0, 10.0))
    with pytest.raises(LabError, match="mass_kg must be > 0"):
        CartesianImpedance((300.0, 300.0), (10.0, 10.0), (0.0, 1.0))
    with pytest.raises(LabError, match="x_d_m must be a world 3-vector"):
        ImpedanceController(model, IMPEDANCE, np.zeros(2), H)
    with pytest.raises(LabError, match="force sensor 'wrist_ft'"):
        ImpedanceController(model, IMPEDANCE, X0, H, inertia_shaping=True, sensor="wrist_ft")
    with pytest.raises(LabError, match="dt_s"):
        ImpedanceController(model, IMPEDANCE, X0, 0.0)


def test_critically_damped_gains_give_zeta_one() -> None:
    impedance = CartesianImpedance.critically_damped((400.0, 100.0), (2.0, 0.5))
    assert impedance.damping_ratio() == pytest.approx((1.0, 1.0))
    # The same gains on the arm's own inertia (no shaping): ζ = B/(2√(KΛ)).
    inertia = np.diag(task_inertia(Q0))
    expected = [
        b / (2 * math.sqrt(k * m))
        for k, b, m in zip((400.0, 100.0), impedance.damping_n_s_m, inertia, strict=True)
    ]
    assert impedance.damping_ratio(tuple(inertia)) == pytest.approx(expected)


def test_the_task_space_of_the_controller_is_the_nominal_model() -> None:
    model = load_model("arm2.xml")
    controller = ImpedanceController(model, IMPEDANCE, X0, H)
    model.body_mass[model.body("link2").id] = 9.0
    mujoco.mj_setConst(model, mujoco.MjData(model))
    controller.task.update(Q0)
    np.testing.assert_allclose(controller.task.mass_matrix, mass_matrix(Q0), rtol=1e-12)


def test_shaping_to_the_arms_own_inertia_needs_almost_no_force_feedback() -> None:
    inertia = task_inertia(Q0)  # nearly diagonal at Q0
    impedance = CartesianImpedance((300.0, 300.0), (15.0, 15.0), (inertia[0, 0], inertia[1, 1]))
    controller = ImpedanceController(load_model("arm2.xml"), impedance, X0, H, inertia_shaping=True)
    force = np.array([5.0, 0.0, 0.0])
    angle = Q0.sum()
    rotation = np.array(
        [[math.cos(angle), 0, -math.sin(angle)], [0, 1, 0], [math.sin(angle), 0, math.cos(angle)]]
    )
    sensors = np.concatenate([-(rotation.T @ force), np.zeros(3)])
    command = controller.compute(Observation(0.0, Q0, np.zeros(2), Q0, np.zeros(2), sensors))
    np.testing.assert_allclose(controller.measured_force_n, force, atol=1e-12)
    # Jᵀ (Λ M_d⁻¹ − I) F_ext back in task space: only Λ's small off-diagonal term remains.
    feedback = np.linalg.solve(jacobian(Q0).T, command.terms["force_feedback"])
    np.testing.assert_allclose(feedback, [0.0, inertia[1, 0] / inertia[0, 0] * 5.0], atol=1e-9)
    assert np.linalg.norm(feedback) < 0.01 * np.linalg.norm(force)
