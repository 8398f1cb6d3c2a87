"""``lab.state_feedback_design``: closed forms and defining properties of each design.

K places eig(A − B K) where asked; LQR's K is R⁻¹BᵀP with P solving the Riccati equation (and
the scalar closed form); N̄ gives unit DC gain; the observer error decays at the observer's rate;
bad input is refused with a message naming the problem. The controllers that run these designs
on the simulation are tested in tests/test_state_feedback.py.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import control
import mujoco
import numpy as np
import pytest
import scipy.linalg

from lab.controllers import Observation
from lab.controllers.state_feedback import ObserverStateFeedback
from lab.errors import LabError
from lab.linearization import LinearModel, linearize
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
ARM_Q0 = np.array([0.6, 0.8])  # the 2-link operating point [rad]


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
