"""The linear MPC library (lab.mpc) and the discrete LQR it ends in, against independent solves:
python-control's dlqr, a dense KKT solve, scipy's trust-constr, and the closed forms of the
offset-free scheme."""

from __future__ import annotations

import functools
import math

import control
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import Bounds, LinearConstraint, minimize

from lab.linearization import LinearModel, linearize
from lab.mpc import DisturbanceEstimator, MpcProblem, OsqpMpc, SteadyStateTarget, qp_vectors
from lab.mpc.problem import MpcError, build_qp
from lab.sim.assets import load_model
from lab.state_feedback_design import DesignError, dlqr

PERIOD_S = 0.01
INF = np.inf


@functools.cache
def sampled(model_file: str, q0: tuple[float, ...]) -> tuple[LinearModel, np.ndarray, np.ndarray]:
    plant = linearize(load_model(model_file), list(q0) if len(q0) > 1 else q0[0])
    A, B = plant.discrete_matrices(PERIOD_S)
    return plant, A, B


PLANTS = {"joint": ("joint.xml", (1.2,)), "arm2": ("arm2.xml", (0.6, 0.8))}


def weights(nx: int, nu: int) -> tuple[np.ndarray, np.ndarray]:
    n = nx // 2
    return np.diag([1e3] * n + [1e-1] * n), 1e-2 * np.eye(nu)


def unconstrained(A: np.ndarray, B: np.ndarray, N: int) -> tuple[MpcProblem, np.ndarray]:
    Q, R = weights(*B.shape)
    design = dlqr(A, B, Q, R)
    nu, nb = B.shape[1], B.shape[0] // 2
    free = np.full(nu, INF)
    bounds = np.full(nb, INF)
    problem = MpcProblem(A, B, Q, R, design.P, N, -free, free, tuple(range(nb)), -bounds, bounds)
    return problem, design.K


@pytest.mark.parametrize("plant_name", list(PLANTS))
def test_dlqr_equals_python_controls_dlqr_and_p_solves_the_discrete_riccati_equation(
    plant_name: str,
) -> None:
    _, A, B = sampled(*PLANTS[plant_name])
    Q, R = weights(*B.shape)
    design = dlqr(A, B, Q, R)
    K, P, poles = control.dlqr(A, B, Q, R)
    assert np.allclose(design.K, K, rtol=1e-8), "K should equal python-control's dlqr()"
    assert np.allclose(design.P, P, rtol=1e-8), "P should equal python-control's dlqr()"
    assert np.allclose(np.sort_complex(design.closed_loop_poles), np.sort_complex(poles))
    riccati = A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q
    assert np.allclose(design.P, riccati, rtol=1e-9), "P should solve the discrete Riccati equation"
    assert np.all(np.abs(design.closed_loop_poles) < 1), "the discrete loop is stable: |z| < 1"


def test_dlqr_refuses_a_non_definite_r_and_an_unstabilisable_pair() -> None:
    with pytest.raises(DesignError, match="positive definite"):
        dlqr([[1.1]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(DesignError, match="stabilis"):
        dlqr(np.diag([1.2, 0.5]), [[0.0], [1.0]], np.eye(2), [[1.0]])


@pytest.mark.parametrize("plant_name", list(PLANTS))
@pytest.mark.parametrize("horizon", [1, 5, 30])
def test_unconstrained_mpc_with_the_riccati_terminal_cost_applies_the_discrete_lqr_input(
    plant_name: str, horizon: int
) -> None:
    _, A, B = sampled(*PLANTS[plant_name])
    problem, K = unconstrained(A, B, horizon)
    solver = OsqpMpc(problem)
    rng = np.random.default_rng(horizon)
    for _ in range(5):
        x0 = rng.normal(scale=[0.2] * (A.shape[0] // 2) + [1.0] * (A.shape[0] // 2))
        solution = solver.solve(x0)
        assert solution.ok, solution.status
        lqr_input = -K @ x0
        assert np.allclose(
            solution.first_input, lqr_input, atol=1e-4 * (1 + abs(lqr_input).max())
        ), (
            f"N = {horizon}: MPC's first input {solution.first_input} should be the discrete "
            f"LQR's {lqr_input}"
        )


def test_unconstrained_mpc_towards_a_steady_state_applies_u_s_minus_k_times_x_minus_x_s() -> None:
    _, A, B = sampled(*PLANTS["joint"])
    problem, K = unconstrained(A, B, 10)
    target = SteadyStateTarget(A, B, np.array([[1.0, 0.0]]))
    d = np.array([0.4])
    x_s, u_s = target.solve(np.array([0.05]), d)
    x0 = np.array([-0.1, 0.3])
    solution = OsqpMpc(problem).solve(x0, x_s, u_s, disturbance=d)
    expected = u_s - K @ (x0 - x_s)
    assert np.allclose(solution.first_input, expected, atol=1e-4)


def dense_equality_qp(problem: MpcProblem, x0: np.ndarray) -> np.ndarray:
    """The QP with only its equality rows (the dynamics), solved from its KKT system."""
    matrices, vectors = build_qp(problem), qp_vectors(problem, x0, *zeros(problem))
    H = matrices.H.toarray()
    H = H + np.triu(H, 1).T
    equalities = vectors.lower == vectors.upper
    G = matrices.G.toarray()[equalities]
    b = vectors.lower[equalities]
    n_z, n_eq = H.shape[0], G.shape[0]
    kkt = np.block([[H, G.T], [G, np.zeros((n_eq, n_eq))]])
    # The slacks appear in no equality; their cost is only linear + quadratic: s = −h/(2ρ₂) < 0
    # unconstrained, so fix them at 0 (their bound s ≥ 0 is active) by removing them.
    keep = np.arange(n_z) < n_z - problem.n_slacks
    kkt = np.block([[H[np.ix_(keep, keep)], G[:, keep].T], [G[:, keep], np.zeros((n_eq, n_eq))]])
    right = np.concatenate([-vectors.h[keep], b])
    return np.linalg.solve(kkt, right)[: int(keep.sum())]


def zeros(problem: MpcProblem) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(problem.n_states), np.zeros(problem.n_inputs)


def test_with_no_bound_active_the_osqp_solution_is_the_dense_kkt_solution() -> None:
    _, A, B = sampled(*PLANTS["arm2"])
    problem, _ = unconstrained(A, B, 8)
    x0 = np.array([0.05, -0.03, 0.2, 0.1])
    solution = OsqpMpc(problem).solve(x0)
    exact = dense_equality_qp(problem, x0)
    nx_all = (problem.horizon_steps + 1) * problem.n_states
    assert np.allclose(solution.x.ravel(), exact[:nx_all], atol=1e-6)
    assert np.allclose(solution.u.ravel(), exact[nx_all:], atol=1e-4)


def small_constrained_problem(rate: bool = False) -> MpcProblem:
    _, A, B = sampled(*PLANTS["joint"])
    Q, R = weights(2, 1)
    design = dlqr(A, B, Q, R)
    return MpcProblem(
        A,
        B,
        Q,
        R,
        design.P,
        6,
        u_min=np.array([-2.0]),
        u_max=np.array([2.0]),
        bounded_states=(0,),
        x_min=np.array([-0.05]),
        x_max=np.array([0.05]),
        rate_max=np.array([0.8]) if rate else None,
    )


def condensed(problem: MpcProblem) -> tuple[np.ndarray, np.ndarray]:
    """``x_{1…N} = Φ x0 + Γ u`` of the dynamics, stacked: Φ (N·nx, nx), Γ (N·nx, N·nu)."""
    N, A, B = problem.horizon_steps, problem.A, problem.B
    nx, nu = B.shape
    Phi = np.vstack([np.linalg.matrix_power(A, k + 1) for k in range(N)])
    Gamma = np.zeros((N * nx, N * nu))
    for k in range(N):
        for j in range(k + 1):
            block = np.linalg.matrix_power(A, k - j) @ B
            Gamma[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = block
    return Phi, Gamma


def scipy_solution(problem: MpcProblem, x0: np.ndarray) -> tuple[np.ndarray, float]:
    """The same QP condensed to (u, s) — the states eliminated through the dynamics — solved
    by scipy's trust-region interior-point method (``trust-constr``) with the exact gradient
    and Hessian. Returns the inputs and the cost (x0's stage included). (SLSQP stops short on
    this problem: its quasi-Newton Hessian cannot span slack weights of 1e5 and input weights
    of 1e-2.)"""
    N, nx = problem.horizon_steps, problem.n_states
    Phi, Gamma = condensed(problem)
    Q_bar = scipy.linalg.block_diag(*([problem.Q] * (N - 1) + [problem.P]))
    R_bar = np.kron(np.eye(N), problem.R)
    rho1, rho2 = problem.slack_linear_penalty, problem.slack_quadratic_penalty
    free = Phi @ x0
    hessian = scipy.linalg.block_diag(2 * (Gamma.T @ Q_bar @ Gamma + R_bar), 2 * rho2 * np.eye(N))
    linear = np.concatenate([2 * Gamma.T @ Q_bar @ free, np.full(N, rho1)])
    constant = float(x0 @ problem.Q @ x0 + free @ Q_bar @ free)

    def cost(z: np.ndarray) -> float:
        return float(0.5 * z @ hessian @ z + linear @ z + constant)

    angles = Gamma[0::nx]  # the angle of x_1 … x_N (the joint has one)
    angle_free = free[0::nx]
    eye = np.eye(N)
    constraints = [
        LinearConstraint(np.hstack([angles, -eye]), -np.inf, problem.x_max[0] - angle_free),
        LinearConstraint(np.hstack([angles, eye]), problem.x_min[0] - angle_free, np.inf),
    ]
    low = np.concatenate([np.full(N, problem.u_min[0]), np.zeros(N)])
    high = np.concatenate([np.full(N, problem.u_max[0]), np.full(N, np.inf)])
    result = minimize(
        cost,
        np.zeros(2 * N),
        jac=lambda z: hessian @ z + linear,
        hess=lambda z: hessian,
        method="trust-constr",
        bounds=Bounds(low, high),
        constraints=constraints,
        options={"gtol": 1e-10, "xtol": 1e-12, "maxiter": 5000},
    )
    assert result.status in (1, 2), result.message
    return result.x[:N], float(result.fun)


@pytest.mark.parametrize("x0", [[0.0, 0.6], [0.02, 1.0], [0.03, 0.8]])
def test_with_bounds_active_the_osqp_solution_agrees_with_scipys_interior_point_solve(
    x0: list[float],
) -> None:
    problem = small_constrained_problem()
    state = np.array(x0)
    solution = OsqpMpc(problem).solve(state)
    assert solution.ok, solution.status
    u_scipy, cost_scipy = scipy_solution(problem, state)
    assert np.any(np.abs(solution.u) >= 2.0 - 1e-4), "the torque bound should be active here"
    assert np.allclose(solution.u[:, 0], u_scipy, atol=1e-3), (
        f"OSQP's inputs {solution.u[:, 0]} should be scipy's {u_scipy}"
    )
    z = np.concatenate([solution.x.ravel(), solution.u.ravel(), solution.slack.ravel()])
    vectors = qp_vectors(problem, state, *zeros(problem))
    H = build_qp(problem).H.toarray()
    osqp_cost = 0.5 * z @ (H + np.triu(H, 1).T) @ z + vectors.h @ z
    assert osqp_cost == pytest.approx(cost_scipy, rel=1e-4)


def test_every_predicted_input_and_state_keeps_the_bounds_angles_within_their_slack() -> None:
    problem = small_constrained_problem(rate=True)
    solver = OsqpMpc(problem)
    for x0 in ([-0.2, 1.5], [0.04, -2.0], [0.0, 0.0], [0.03, 3.0]):
        solution = solver.solve(np.array(x0), u_previous=np.array([0.5]))
        assert solution.ok, solution.status
        u = solution.u[:, 0]
        assert np.all(np.abs(u) <= 2.0 + 1e-5), f"inputs {u} should stay within ±2"
        steps = np.diff(np.concatenate([[0.5], u]))
        assert np.all(np.abs(steps) <= 0.8 + 1e-5), f"input steps {steps} should stay within ±0.8"
        q, slack = solution.x[1:, 0], solution.slack[:, 0]
        assert np.all(slack >= -1e-6)
        assert np.all(q <= 0.05 + slack + 1e-5) and np.all(q >= -0.05 - slack - 1e-5)


def test_a_state_past_the_bound_is_still_solved_the_slack_taking_the_unavoidable_violation() -> (
    None
):
    problem = small_constrained_problem()
    solution = OsqpMpc(problem).solve(np.array([0.04, 6.0]))  # cannot stop before 0.05 rad
    assert solution.ok, f"a soft bound never makes the QP infeasible: {solution.status}"
    assert solution.slack.max() > 1e-3, "the violation should be taken up by the slack"
    assert np.all(solution.u[:2, 0] <= -2.0 + 1e-4), "it brakes with all it has"


def test_a_solver_stopped_after_one_iteration_reports_failure_without_raising() -> None:
    problem = small_constrained_problem()
    solution = OsqpMpc(problem, max_iter=1).solve(np.array([-0.2, 1.5]))
    assert not solution.ok
    assert "maximum iterations" in solution.status


def test_the_disturbance_estimate_converges_as_one_minus_gain_to_the_k() -> None:
    _, A, B = sampled(*PLANTS["joint"])
    estimator = DisturbanceEstimator(A, B, gain=0.3)
    d, x, u = np.array([1.5]), np.array([0.1, 0.0]), np.array([0.2])
    errors = []
    for _ in range(8):
        errors.append(float(d[0] - estimator.update(x)[0]))
        estimator.applied(u)
        x = A @ x + B @ (u + d)
    assert errors[0] == pytest.approx(1.5)
    expected = [1.5 * 0.7 ** max(k - 1, 0) for k in range(1, 8)]
    assert np.allclose(errors[1:], [1.5 * 0.7**k for k in range(1, 8)], rtol=1e-6), expected


def test_the_steady_state_target_holds_the_reference_against_the_disturbance() -> None:
    _, A, B = sampled(*PLANTS["arm2"])
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    x_s, u_s = SteadyStateTarget(A, B, C).solve(np.array([0.1, -0.2]), np.array([0.5, 1.0]))
    assert np.allclose(A @ x_s + B @ (u_s + np.array([0.5, 1.0])), x_s, atol=1e-12)
    assert np.allclose(C @ x_s, [0.1, -0.2])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"horizon_steps": 0}, "horizon_steps"),
        ({"u_min": np.array([3.0])}, "lower bound"),
        ({"rate_max": np.array([-1.0])}, "rate_max"),
        ({"slack_linear_penalty": math.nan}, "penalties"),
        ({"Q": np.eye(3)}, "Q must be"),
    ],
)
def test_a_bad_problem_is_refused_naming_the_problem(change: dict, message: str) -> None:
    problem = small_constrained_problem()
    fields = {name: getattr(problem, name) for name in problem.__dataclass_fields__}
    with pytest.raises(MpcError, match=message):
        MpcProblem(**{**fields, **change})


def test_the_sampled_model_is_the_zero_order_hold_of_the_continuous_one_to_its_accuracy() -> None:
    plant, A, _ = sampled(*PLANTS["joint"])
    exact = scipy.linalg.expm(plant.A * PERIOD_S)
    assert np.allclose(A, exact, atol=2e-3), "MuJoCo's 10-step map ≈ e^{A h}"


def test_the_terminal_cost_is_what_the_lqr_law_still_pays_from_x_n() -> None:
    _, A, B = sampled(*PLANTS["arm2"])
    Q, R = weights(*B.shape)
    design = dlqr(A, B, Q, R)
    x0 = np.array([0.05, -0.02, 0.3, 0.1])
    x, paid = x0, 0.0
    for _ in range(5000):  # the closed loop decays well within 50 s
        u = -design.K @ x
        paid += float(x @ Q @ x + u @ R @ u)
        x = A @ x + B @ u
    assert paid == pytest.approx(float(x0 @ design.P @ x0), rel=1e-9)


def test_hard_bounds_that_contradict_each_other_are_a_typed_infeasible_outcome() -> None:
    problem = small_constrained_problem(rate=True)
    # The last input was 30 N·m and may change by 0.8 per period: |u| ≤ 2 cannot be reached.
    solution = OsqpMpc(problem).solve(np.zeros(2), u_previous=np.array([30.0]))
    assert not solution.ok
    assert "infeasible" in solution.status


def test_a_path_target_that_stands_still_is_the_steady_state_target() -> None:
    _, A, B = sampled(*PLANTS["joint"])
    problem, _ = unconstrained(A, B, 6)
    x_s, u_s = SteadyStateTarget(A, B, np.array([[1.0, 0.0]])).solve(np.array([0.05]), [0.2])
    still = qp_vectors(problem, [0.0, 0.1], np.tile(x_s, (7, 1)), np.tile(u_s, (6, 1)), [0.2])
    held = qp_vectors(problem, [0.0, 0.1], x_s, u_s, [0.2])
    for a, b in zip(still, held, strict=True):
        assert np.array_equal(a, b)
