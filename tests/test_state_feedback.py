"""State feedback: closed forms and defining properties of each design, then the loop on the sim.

Tiers: K places eig(A − B K) where asked; LQR's K is R⁻¹BᵀP with P solving the Riccati
equation (and the scalar closed form); N̄ gives unit DC gain; the observer error decays at the
observer's rate; on the real simulation the step settles in ≈ 4/(ζ ωn), higher Q/R is faster
and costs more torque, the observer tracks with a noisy encoder, and LQR holds the 2-link arm
against a push.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from collections.abc import Callable

import control
import mujoco
import numpy as np
import pytest
import scipy.linalg

from lab.analysis import step_metrics
from lab.controllers import Controller, Observation
from lab.controllers.state_feedback import ObserverStateFeedback, StateFeedback
from lab.errors import LabError
from lab.linearization import LinearModel, linearize
from lab.sim import Push, Simulation, SimulationConfig, StepReference, Trace, load_model
from lab.state_feedback_design import (
    DesignError,
    NotControllableError,
    NotObservableError,
    ackermann,
    discrete_poles,
    lqr,
    observer_gain,
    overshoot_from_zeta,
    place_poles,
    poles_from_wn_zeta,
    reference_gain,
    settling_time_estimate,
)

H = 0.001  # control period [s]
WN, ZETA = 8.0, 0.7  # the joint's design: ωn [rad/s], ζ
STEP_RAD = 0.05  # a small reference step [rad]
ARM_Q0 = np.array([0.6, 0.8])  # the 2-link operating point [rad]


@pytest.fixture(scope="module")
def joint_model() -> mujoco.MjModel:
    return load_model("joint.xml")


@pytest.fixture(scope="module")
def arm_model() -> mujoco.MjModel:
    return load_model("arm2.xml")


@pytest.fixture(scope="module")
def upright(joint_model: mujoco.MjModel) -> LinearModel:
    """The joint above the horizontal (q0 = 2.5 rad): open-loop unstable."""
    return linearize(joint_model, 2.5)


@pytest.fixture(scope="module")
def arm(arm_model: mujoco.MjModel) -> LinearModel:
    return linearize(arm_model, ARM_Q0)


def sorted_poles(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=complex)
    return values[np.lexsort((values.imag, values.real))]


def step_run(
    model: mujoco.MjModel,
    controller: Controller,
    q0: float,
    duration_s: float,
    noise_std_rad: float = 0.0,
) -> Trace:
    """Hold q0 for 0.1 s, then step the reference by STEP_RAD; the run's trace."""
    reference = StepReference(np.array([q0]), np.array([q0 + STEP_RAD]), 0.1)
    config = SimulationConfig(noise_std_rad=noise_std_rad)
    result = Simulation(model, controller, reference, config, initial_q_rad=q0).run(duration_s)
    assert not result.diverged, f"the loop diverged: {result.divergence}"
    return result.trace


# -- pole placement --------------------------------------------------------------------------------


def test_place_puts_the_joints_closed_loop_poles_where_requested(upright: LinearModel) -> None:
    wanted = poles_from_wn_zeta(WN, ZETA)
    design = place_poles(upright.A, upright.B, wanted)
    achieved = sorted_poles(np.linalg.eigvals(upright.A - upright.B @ design.K))
    assert np.abs(achieved - sorted_poles(wanted)).max() < 1e-6, (
        f"eig(A − BK) should be the requested {wanted}, got {achieved}"
    )
    assert np.allclose(design.poles_achieved, achieved), "poles_achieved reports eig(A − BK)"
    assert np.allclose(design.K, control.place(upright.A, upright.B, wanted)), (
        "the gain should equal python-control's place()"
    )


def test_place_puts_the_2_link_poles_where_requested(arm: LinearModel) -> None:
    wanted = np.concatenate([poles_from_wn_zeta(6.0, 0.8), poles_from_wn_zeta(9.0, 0.6)])
    design = place_poles(arm.A, arm.B, wanted)
    assert design.K.shape == (2, 4), f"two inputs, four states: K is 2×4, got {design.K.shape}"
    achieved = sorted_poles(np.linalg.eigvals(arm.A - arm.B @ design.K))
    assert np.abs(achieved - sorted_poles(wanted)).max() < 1e-6, f"{achieved} vs {wanted}"


def test_ackermann_places_the_poles_and_agrees_with_python_control(upright: LinearModel) -> None:
    wanted = poles_from_wn_zeta(WN, ZETA)
    design = ackermann(upright.A, upright.B, wanted)
    achieved = sorted_poles(np.linalg.eigvals(upright.A - upright.B @ design.K))
    assert np.abs(achieved - sorted_poles(wanted)).max() < 1e-6, f"{achieved} vs {wanted}"
    assert np.allclose(design.K.ravel(), control.acker(upright.A, upright.B, wanted)), (
        "Ackermann's K should equal python-control's acker()"
    )


def test_ackermann_places_a_repeated_pole_that_place_refuses(upright: LinearModel) -> None:
    double = poles_from_wn_zeta(WN, 1.0)  # critically damped: −ωn twice
    with pytest.raises(DesignError, match="ackermann"):
        place_poles(upright.A, upright.B, double)
    design = ackermann(upright.A, upright.B, double)
    # A double root moves by √(rounding error) ~ 1e-7: compare the characteristic polynomial.
    polynomial = np.poly(upright.A - upright.B @ design.K)
    assert np.allclose(polynomial, [1.0, 2 * WN, WN**2], rtol=1e-9), (
        f"the closed loop should be s² + 2ωn s + ωn² = s² + {2 * WN} s + {WN**2}, got {polynomial}"
    )


# -- LQR ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("plant", ["upright", "arm"])
def test_lqr_gain_is_r_inverse_b_transpose_p_with_p_solving_the_riccati_equation(
    plant: str, request: pytest.FixtureRequest
) -> None:
    linear: LinearModel = request.getfixturevalue(plant)
    n, m = linear.B.shape
    Q = np.diag([100.0] * (n // 2) + [1.0] * (n // 2))
    R = 0.5 * np.eye(m)
    design = lqr(linear.A, linear.B, Q, R)
    P = scipy.linalg.solve_continuous_are(linear.A, linear.B, Q, R)
    assert np.allclose(design.P, P, rtol=1e-9), "P should be the stabilising Riccati solution"
    assert np.allclose(design.K, np.linalg.solve(R, linear.B.T @ P), rtol=1e-9), "K = R⁻¹BᵀP"
    A, B = linear.A, linear.B
    residual = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T @ P) + Q
    assert np.abs(residual).max() < 1e-8, f"Riccati residual {np.abs(residual).max():.2e}"
    K_control, _, _ = control.lqr(A, B, Q, R)
    assert np.allclose(design.K, K_control, rtol=1e-8), "K should equal python-control's lqr()"
    assert (design.closed_loop_poles.real < 0).all(), f"unstable: {design.closed_loop_poles}"


def test_scalar_lqr_matches_its_closed_form() -> None:
    """ẋ = a x + b u, J = ∫ q x² + r u²: P = r (a + √(a² + b² q/r)) / b², pole −√(a² + b² q/r)."""
    a, b, q, r = 2.0, 3.0, 5.0, 0.5
    root = math.sqrt(a**2 + b**2 * q / r)
    design = lqr([[a]], [[b]], [[q]], [[r]])
    assert design.P[0, 0] == pytest.approx(r * (a + root) / b**2, rel=1e-12), "scalar P"
    assert design.K[0, 0] == pytest.approx((a + root) / b, rel=1e-12), "scalar K = b P / r"
    assert design.closed_loop_poles[0] == pytest.approx(-root, rel=1e-12), "pole −√(a² + b²q/r)"


# -- observer and reference gain -------------------------------------------------------------------


@pytest.mark.parametrize("plant", ["upright", "arm"])
def test_reference_gain_makes_the_closed_loop_dc_gain_one(
    plant: str, request: pytest.FixtureRequest
) -> None:
    linear: LinearModel = request.getfixturevalue(plant)
    n, m = linear.B.shape
    K = lqr(linear.A, linear.B, np.eye(n), np.eye(m)).K
    N = reference_gain(linear.A, linear.B, linear.C, K)
    closed = control.ss(linear.A - linear.B @ K, linear.B @ N, linear.C, 0)
    assert np.allclose(control.dcgain(closed), np.eye(m), atol=1e-9), (
        f"with N̄ the DC gain from r to y should be the identity, got {control.dcgain(closed)}"
    )
    A_d, B_d = linear.discrete_matrices(H)
    N_d = reference_gain(A_d, B_d, linear.C, K, domain="discrete")
    sampled = control.ss(A_d - B_d @ K, B_d @ N_d, linear.C, 0, H)
    assert np.allclose(control.dcgain(sampled), np.eye(m), atol=1e-9), "and on the sampled loop"


def test_the_observer_error_decays_at_the_observer_poles_rate(upright: LinearModel) -> None:
    """Run the observer-based controller on the sampled linear plant, fit log‖x̂ − x‖."""
    A_d, B_d = upright.discrete_matrices(H)
    K = place_poles(upright.A, upright.B, poles_from_wn_zeta(WN, ZETA)).K
    N = reference_gain(upright.A, upright.B, upright.C, K)
    slowest = -20.0  # observer poles −20 and −60 rad/s: the error decays as e^{−20 t}
    L = observer_gain(A_d, upright.C, discrete_poles([slowest, -60.0], H), domain="discrete")
    controller = ObserverStateFeedback(upright, K, L, N, H)
    q0, dx = upright.q0, np.array([0.05, 0.0])  # the estimate starts 0.05 rad off
    truth = []
    for k in range(600):
        truth.append(upright.x0 + dx)
        q = q0 + upright.C @ dx
        command = controller.compute(Observation(k * H, q, dx[1:], q0 + 0.02, np.zeros(1)))
        dx = A_d @ dx + B_d @ (command.tau - upright.tau0)
    history = controller.history()
    error = np.linalg.norm(history.x_hat - np.array(truth), axis=1)
    window = (history.t_s >= 0.2) & (history.t_s <= 0.5)
    rate = np.polyfit(history.t_s[window], np.log(error[window]), 1)[0]
    assert rate == pytest.approx(slowest, rel=0.02), (
        f"the estimation error should decay like e^({slowest} t), the slowest observer pole; "
        f"the fitted rate is {rate:.2f} 1/s"
    )


def test_the_observer_based_loop_has_the_controller_and_observer_poles(
    upright: LinearModel,
) -> None:
    """Separation principle: in (x, e) coordinates the loop is block-triangular."""
    A_d, B_d = upright.discrete_matrices(H)
    C = upright.C
    controller_poles = discrete_poles(poles_from_wn_zeta(WN, ZETA), H)
    observer_poles = discrete_poles(poles_from_wn_zeta(40.0, 0.7), H)
    K = place_poles(A_d, B_d, controller_poles, domain="discrete").K
    L = observer_gain(A_d, C, observer_poles, domain="discrete")
    loop = np.block([[A_d, -B_d @ K], [L @ C, A_d - B_d @ K - L @ C]])  # state (x, x̂)
    expected = sorted_poles(np.concatenate([controller_poles, observer_poles]))
    assert np.abs(sorted_poles(np.linalg.eigvals(loop)) - expected).max() < 1e-6, (
        "the loop's poles should be the controller's plus the observer's"
    )


# -- helpers ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("zeta", [0.3, 0.7, 1.0, 2.0])
def test_poles_from_wn_zeta_are_the_roots_of_the_second_order_polynomial(zeta: float) -> None:
    poles = poles_from_wn_zeta(WN, zeta)
    assert np.allclose(np.poly(poles), [1.0, 2 * zeta * WN, WN**2], rtol=1e-12), (
        f"ωn = {WN}, ζ = {zeta}: the poles {poles} should be the roots of s² + 2ζωn s + ωn²"
    )
    four = poles_from_wn_zeta(WN, zeta, n_poles=4, real_pole_factor=5.0)
    extra = np.sort(four[~np.isin(four, poles)].real)
    assert np.allclose(extra, [-5.5 * zeta * WN, -5.0 * zeta * WN]), (
        f"n_poles = 4 adds real poles at −5ζωn and −5.5ζωn = {-5 * zeta * WN}, "
        f"{-5.5 * zeta * WN}; got {four}"
    )


def test_settling_and_overshoot_estimates_follow_the_second_order_formulas() -> None:
    assert settling_time_estimate(WN, ZETA) == pytest.approx(4 / (ZETA * WN)), "4/(ζ ωn)"
    assert overshoot_from_zeta(1.2) == 0.0, "no overshoot without oscillation (ζ >= 1)"
    for zeta in (0.2, 0.5, 0.7):
        system = control.tf([WN**2], [1.0, 2 * zeta * WN, WN**2])
        info = control.step_info(system, T=np.linspace(0, 3, 30001))
        assert overshoot_from_zeta(zeta) == pytest.approx(info["Overshoot"], abs=0.01), (
            f"ζ = {zeta}: step_info measures {info['Overshoot']:.3f} % overshoot"
        )


def test_discrete_poles_map_the_s_plane_by_exp_sh() -> None:
    s = np.array([-2.0 + 3.0j, -2.0 - 3.0j])
    assert np.allclose(discrete_poles(s, 0.01), np.exp(s * 0.01)), "z = e^{s h}"


# -- refusals --------------------------------------------------------------------------------------

A2 = np.array([[0.0, 1.0], [15.0, -0.4]])
B2 = np.array([[0.0], [3.8]])
UNCONTROLLABLE = (np.diag([1.0, 2.0]), np.array([[1.0], [0.0]]))

REFUSALS: list[tuple[str, Callable[[], object], type[LabError], str]] = [
    ("B rows", lambda: place_poles(A2, np.ones((3, 1)), [-1, -2]), DesignError, r"\(2, m\)"),
    (
        "uncontrollable",
        lambda: place_poles(*UNCONTROLLABLE, [-1, -2]),
        NotControllableError,
        "rank 1 < 2",
    ),
    ("pole count", lambda: place_poles(A2, B2, [-1]), DesignError, "need 2 finite poles"),
    ("right half-plane", lambda: place_poles(A2, B2, [1, -2]), DesignError, "left half-plane"),
    ("conjugates", lambda: place_poles(A2, B2, [-1 + 1j, -2]), DesignError, "conjugate pairs"),
    (
        "outside unit circle",
        lambda: place_poles(A2, B2, [0.5, 1.2], domain="discrete"),
        DesignError,
        r"\|z\| < 1",
    ),
    ("two inputs", lambda: ackermann(A2, np.eye(2), [-1, -2]), DesignError, "needs one input"),
    (
        "R not PD",
        lambda: lqr(A2, B2, np.eye(2), [[0.0]]),
        DesignError,
        "R must be positive definite",
    ),
    (
        "Q asymmetric",
        lambda: lqr(A2, B2, [[1, 1], [0, 1]], [[1]]),
        DesignError,
        "Q must be symmetric",
    ),
    ("Q indefinite", lambda: lqr(A2, B2, np.diag([-1, 1]), [[1]]), DesignError, "semi-definite"),
    ("Q shape", lambda: lqr(A2, B2, np.eye(3), [[1]]), DesignError, r"expected \(2, 2\)"),
    ("unstabilisable", lambda: lqr(*UNCONTROLLABLE, np.eye(2), [[1]]), DesignError, "stabilis"),
    (
        "unobservable",
        lambda: observer_gain(np.diag([1.0, 2.0]), [[1.0, 0.0]], [-1, -2]),
        NotObservableError,
        "not observable",
    ),
    (
        "outputs ≠ inputs",
        lambda: reference_gain(A2, B2, np.eye(2), [[1.0, 1.0]]),
        DesignError,
        "as many outputs as inputs",
    ),
    (
        "K shape",
        lambda: StateFeedback([[1.0, 2.0, 3.0]], [[1.0]], [0.0], [0.0], H),
        DesignError,
        "K has shape",
    ),
    ("wn", lambda: poles_from_wn_zeta(-1.0, 0.5), DesignError, "ωn > 0"),
]


@pytest.mark.parametrize(
    ("case", "call", "error", "message"), REFUSALS, ids=[case for case, *_ in REFUSALS]
)
def test_bad_input_raises_a_design_error_naming_the_problem(
    case: str, call: Callable[[], object], error: type[LabError], message: str
) -> None:
    with pytest.raises(error, match=message):
        call()


# -- on the real simulation ------------------------------------------------------------------------


@pytest.mark.parametrize("q0", [0.5, 2.5])
def test_pole_placement_on_the_sim_settles_in_about_4_over_zeta_wn(
    joint_model: mujoco.MjModel, q0: float
) -> None:
    linear = linearize(joint_model, q0)
    K = place_poles(linear.A, linear.B, poles_from_wn_zeta(WN, ZETA)).K
    N = reference_gain(linear.A, linear.B, linear.C, K)
    trace = step_run(joint_model, StateFeedback(K, N, linear.q0, linear.tau0, H), q0, 2.0)
    metrics = step_metrics(trace.t_s, trace.q[:, 0], trace.q_ref[:, 0], step_time_s=0.1)
    expected = settling_time_estimate(WN, ZETA)
    assert abs(metrics.settling_time_s - expected) < 0.2 * expected, (
        f"at q0 = {q0} rad a {STEP_RAD} rad step with ωn = {WN}, ζ = {ZETA} should settle "
        f"within 20 % of 4/(ζ ωn) = {expected:.3f} s, took {metrics.settling_time_s:.3f} s"
    )
    assert metrics.overshoot_pct == pytest.approx(overshoot_from_zeta(ZETA), abs=1.0), (
        f"overshoot {metrics.overshoot_pct:.2f} % should be near {overshoot_from_zeta(ZETA):.2f} %"
    )
    assert abs(metrics.steady_state_error) < 0.01 * STEP_RAD, (
        f"N̄ should leave < 1 % error for a small step, got {metrics.steady_state_error:.2e} rad"
    )


def test_raising_q_over_r_shortens_settling_and_raises_peak_torque(
    joint_model: mujoco.MjModel,
) -> None:
    q0 = 0.5
    linear = linearize(joint_model, q0)
    ratios = (10.0, 100.0, 1000.0, 10000.0)
    settling, peak = [], []
    for ratio in ratios:
        K = lqr(linear.A, linear.B, np.diag([ratio, 0.0]), [[1.0]]).K
        N = reference_gain(linear.A, linear.B, linear.C, K)
        trace = step_run(joint_model, StateFeedback(K, N, linear.q0, linear.tau0, H), q0, 4.0)
        metrics = step_metrics(
            trace.t_s,
            trace.q[:, 0],
            trace.q_ref[:, 0],
            u=trace.tau[:, 0] - linear.tau0[0],
            step_time_s=0.1,
        )
        settling.append(metrics.settling_time_s)
        peak.append(metrics.peak_abs_input)
    table = ", ".join(
        f"Q/R = {r:g}: {t:.3f} s, {u:.2f} N·m"
        for r, t, u in zip(ratios, settling, peak, strict=True)
    )
    assert all(np.diff(settling) < 0), f"settling should shorten as Q/R rises: {table}"
    assert all(np.diff(peak) > 0), f"peak torque (beyond τ0) should rise with Q/R: {table}"


def observer_controller(
    linear: LinearModel, *, use_true_state: bool = False
) -> ObserverStateFeedback:
    K = place_poles(linear.A, linear.B, poles_from_wn_zeta(WN, ZETA)).K
    N = reference_gain(linear.A, linear.B, linear.C, K)
    A_d, _ = linear.discrete_matrices(H)
    z_poles = discrete_poles(poles_from_wn_zeta(5 * WN, ZETA), H)
    L = observer_gain(A_d, linear.C, z_poles, domain="discrete")
    return ObserverStateFeedback(linear, K, L, N, H, use_true_state=use_true_state)


def test_the_observer_loop_tracks_a_step_from_a_noisy_encoder_and_its_estimate_converges(
    joint_model: mujoco.MjModel, upright: LinearModel
) -> None:
    noise_rad, q0 = 0.002, float(upright.q0[0])
    controller = observer_controller(upright)
    reference = StepReference(np.array([q0]), np.array([q0 + STEP_RAD]), 0.5)
    simulation = Simulation(
        joint_model,
        controller,
        reference,
        SimulationConfig(noise_std_rad=noise_rad),
        initial_q_rad=q0 + 0.03,  # the estimate starts at q0: 0.03 rad off
    )
    result = simulation.run(2.5)
    assert not result.diverged, f"the observer loop diverged: {result.divergence}"
    trace, history = result.trace, controller.history()
    # 5 % band: the encoder noise (σ = 4 % of the step) would break a 2 % band.
    metrics = step_metrics(
        trace.t_s, trace.q[:, 0], trace.q_ref[:, 0], step_time_s=0.5, settling_band=0.05
    )
    assert metrics.settling_time_s < 1.5 * settling_time_estimate(WN, ZETA), (
        f"the observer-based loop should settle the step, took {metrics.settling_time_s:.3f} s"
    )
    error = history.x_hat - np.hstack([trace.q, trace.qd])
    late = trace.t_s >= 2.0
    rms_q, rms_qd = np.sqrt((error[late] ** 2).mean(axis=0))
    assert abs(error[0, 0]) > 0.029, "the estimate should have started 0.03 rad off"
    assert rms_q < noise_rad, f"q̂ should converge to within the noise: rms {rms_q:.2e} rad"
    assert rms_qd < 0.05, f"q̂̇ should converge to the true velocity: rms {rms_qd:.3f} rad/s"
    assert np.allclose(controller.estimate, history.x_hat[-1]), "estimate is the latest one"


def test_the_true_state_toggle_gives_exactly_the_state_feedback_loop(
    joint_model: mujoco.MjModel, upright: LinearModel
) -> None:
    toggled = observer_controller(upright, use_true_state=True)
    plain = StateFeedback(toggled.K, toggled.reference_gain, upright.q0, upright.tau0, H)
    q0 = float(upright.q0[0])
    with_toggle = step_run(joint_model, toggled, q0, 1.0, noise_std_rad=0.001)
    with_plain = step_run(joint_model, plain, q0, 1.0, noise_std_rad=0.001)
    assert np.array_equal(with_toggle.tau_command, with_plain.tau_command), (
        "feeding the measured state, the observer controller is plain state feedback"
    )


def test_with_a_perfect_start_the_observer_loop_moves_like_full_state_feedback(
    joint_model: mujoco.MjModel, upright: LinearModel
) -> None:
    """Separation principle on the sim: the estimate never needs to converge, so the observer
    only changes the response by what the linear model gets wrong."""
    q0 = float(upright.q0[0])
    estimated = step_run(joint_model, observer_controller(upright), q0, 1.5)
    measured = step_run(joint_model, observer_controller(upright, use_true_state=True), q0, 1.5)
    difference = np.abs(estimated.q - measured.q).max()
    assert difference < 0.02 * STEP_RAD, (
        f"the responses differ by {difference:.2e} rad, more than 2 % of the step"
    )


def test_lqr_holds_the_2_link_arm_within_0_05_rad_after_a_push(
    arm_model: mujoco.MjModel, arm: LinearModel
) -> None:
    """A 5 N·m, 50 ms push on the shoulder (0.25 N·m·s): both joints stay within 0.05 rad of
    q0, the peak is what the linear model predicts (±10 %), and after 2.8 s the arm is back
    within 2 mrad."""
    bound_rad, push = 0.05, Push(0.2, 5.0, 0.05, joint=0)
    design = lqr(arm.A, arm.B, np.diag([100.0, 100.0, 1.0, 1.0]), np.eye(2))
    N = reference_gain(arm.A, arm.B, arm.C, design.K)
    controller = StateFeedback(design.K, N, arm.q0, arm.tau0, H)
    config = SimulationConfig(disturbances=(push,))
    result = Simulation(
        arm_model, controller, StepReference.constant(ARM_Q0), config, initial_q_rad=ARM_Q0
    ).run(3.0)
    assert not result.diverged, f"the arm diverged: {result.divergence}"
    deviation = np.abs(result.trace.q - ARM_Q0)
    peak = deviation.max(axis=0)
    assert (peak < bound_rad).all(), f"the push moved the joints {peak} rad, beyond {bound_rad}"
    # The push is a generalized force held over each control period, exactly like ctrl.
    A_d, B_d = arm.discrete_matrices(H)
    dx, predicted = np.zeros(4), np.zeros(2)
    for t_s in result.trace.t_s:
        dx = (A_d - B_d @ design.K) @ dx + B_d @ np.array([push.torque_at(t_s), 0.0])
        predicted = np.maximum(predicted, np.abs(dx[:2]))
    assert np.allclose(peak, predicted, rtol=0.1), (
        f"peak deviation {peak} rad should match the linear prediction {predicted} rad"
    )
    assert (deviation[-1] < 0.002).all(), f"3 s after the push: still {deviation[-1]} rad off"


# -- purity ----------------------------------------------------------------------------------------

PURE_RUN = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    from lab.linearization import linearize
    from lab.plots.pole_map import draw_pole_map
    from lab.plots.render import new_figure, figure_to_rgb
    from lab.sim import Simulation, StepReference, load_model
    from lab.controllers.state_feedback import ObserverStateFeedback, StateFeedback
    from lab.state_feedback_design import (discrete_poles, lqr, observer_gain, place_poles,
                                    poles_from_wn_zeta, reference_gain)

    model = load_model("joint.xml")
    plant = linearize(model, 2.5)
    K = place_poles(plant.A, plant.B, poles_from_wn_zeta(8.0, 0.7)).K
    lqr(plant.A, plant.B, np.eye(2), np.eye(1))
    N = reference_gain(plant.A, plant.B, plant.C, K)
    A_d, _ = plant.discrete_matrices(0.001)
    L = observer_gain(A_d, plant.C, discrete_poles([-40.0, -50.0], 0.001), domain="discrete")
    for controller in (StateFeedback(K, N, plant.q0, plant.tau0, 0.001),
                       ObserverStateFeedback(plant, K, L, N, 0.001)):
        Simulation(model, controller, StepReference.constant(2.5), initial_q_rad=2.5).run(0.05)
    figure = new_figure()
    draw_pole_map(figure, np.linalg.eigvals(plant.A), np.linalg.eigvals(plant.A - plant.B @ K))
    figure_to_rgb(figure)
    print(json.dumps(sorted(m for m in sys.modules if m == "matplotlib.pyplot"
                            or m == "control" or m.startswith("control."))))
    """
)


def test_linearizing_designing_and_controlling_never_import_pyplot_or_python_control() -> None:
    """python-control imports matplotlib.pyplot, so the pure path must not import it."""
    completed = subprocess.run(
        [sys.executable, "-c", PURE_RUN], capture_output=True, text=True, timeout=60
    )
    assert completed.returncode == 0, f"the pure run failed:\n{completed.stderr}"
    loaded = json.loads(completed.stdout.strip().splitlines()[-1])
    assert loaded == [], f"the pure path loaded {loaded[:5]}"
