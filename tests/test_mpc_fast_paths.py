"""The MPC's fast paths give what the plain ones give: the QP's matrices built from their entries
(the kron/block-diagonal form's values, without its stored zeros), the vectors from a builder
(qp_vectors' arrays exactly), the steady-state target through LAPACK directly (scipy's lu_solve
exactly), the design reused across horizons, and the clipped LQR's comparison run cached on the
parameters other than the horizon (which it does not depend on)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sparse

from lab.controllers.mpc import mpc_design
from lab.lesson import run_lesson
from lab.linearization import linearize
from lab.mpc import MpcProblem, QpVectorsBuilder, SteadyStateTarget, qp_vectors
from lab.mpc.problem import build_qp
from lessons.mpc import LESSON, Params
from lessons.mpc.metrics import outcome_of, run_scenario
from lessons.mpc.model import asset_model, design_of


def _kron_form(problem: MpcProblem) -> tuple[sparse.csc_matrix, sparse.csc_matrix]:
    """H (upper triangle) and G as first written, with kron, block_diag and bmat."""
    N, nx, nu = problem.horizon_steps, problem.n_states, problem.n_inputs
    nb = len(problem.bounded_states)
    slack_weight = problem.slack_quadratic_penalty * np.eye(problem.n_slacks)
    H = 2.0 * sparse.block_diag(
        [sparse.kron(sparse.eye(N), problem.Q), problem.P]
        + [sparse.kron(sparse.eye(N), problem.R), slack_weight],
        format="csc",
    )
    shift = sparse.eye(N + 1, k=-1)
    dynamics_x = sparse.lil_matrix(sparse.kron(shift, problem.A) - sparse.eye((N + 1) * nx))
    dynamics_x[:nx, :nx] = np.eye(nx)
    input_rows = sparse.vstack([sparse.csc_matrix((1, N)), sparse.eye(N)])
    blocks = [[dynamics_x, sparse.kron(input_rows, problem.B), None]]
    blocks.append([None, sparse.eye(N * nu), None])
    if problem.rate_max is not None:
        difference = sparse.eye(N) - sparse.eye(N, k=-1)
        blocks.append([None, sparse.kron(difference, sparse.eye(nu)), None])
    pick = sparse.csc_matrix(
        (np.ones(nb), (np.arange(nb), np.array(problem.bounded_states, dtype=int))), (nb, nx)
    )
    bounded = sparse.hstack([sparse.csc_matrix((N * nb, nx)), sparse.kron(sparse.eye(N), pick)])
    slacks = sparse.eye(N * nb)
    blocks += [[bounded, None, -slacks], [bounded, None, slacks], [None, None, slacks]]
    return sparse.triu(H, format="csc"), sparse.bmat(blocks, format="csc")


def _problem(plant: str, horizon: int, rate_limit: float) -> MpcProblem:
    return design_of(Params(plant=plant, horizon_steps=horizon, rate_limit=rate_limit)).problem()


PROBLEMS = [("joint", 1, 0.0), ("joint", 30, 0.0), ("joint", 60, 500.0), ("arm2", 20, 300.0)]


def _same_csc(a: sparse.csc_matrix, b: sparse.csc_matrix) -> bool:
    return (
        a.shape == b.shape
        and np.array_equal(a.indptr, b.indptr)
        and np.array_equal(a.indices, b.indices)
        and np.array_equal(a.data, b.data)
    )


@pytest.mark.parametrize(("plant", "horizon", "rate_limit"), PROBLEMS)
def test_the_qp_matrices_hold_the_kron_forms_values_without_its_stored_zeros(
    plant: str, horizon: int, rate_limit: float
) -> None:
    problem = _problem(plant, horizon, rate_limit)
    matrices = build_qp(problem)
    for name, built, reference in zip("HG", matrices, _kron_form(problem), strict=True):
        assert np.count_nonzero(built.data == 0.0) == 0, f"{name} stores no zeros"
        reference = reference.copy()
        reference.eliminate_zeros()
        reference.sort_indices()
        assert _same_csc(built, reference), f"{name} holds the kron form's values, entry by entry"


@pytest.mark.parametrize(("plant", "horizon", "rate_limit"), PROBLEMS)
def test_the_vector_builder_gives_qp_vectors_arrays_float_for_float(
    plant: str, horizon: int, rate_limit: float
) -> None:
    problem = _problem(plant, horizon, rate_limit)
    builder = QpVectorsBuilder(problem)
    rng = np.random.default_rng(7)
    nx, nu, N = problem.n_states, problem.n_inputs, horizon
    for case in range(6):
        x0, x_s, u_s = rng.normal(size=nx), rng.normal(size=nx), rng.normal(size=nu)
        if case % 2:  # a path to follow instead of a steady state
            x_s, u_s = rng.normal(size=(N + 1, nx)), rng.normal(size=(N, nu))
        d, previous = (None, None) if case < 2 else (rng.normal(size=nu), rng.normal(size=nu))
        fast = builder.vectors(x0, x_s, u_s, d, previous)
        plain = qp_vectors(problem, x0, x_s, u_s, d, previous)
        for name, a, b in zip(("h", "lower", "upper"), fast, plain, strict=True):
            assert np.array_equal(a, b), f"{name} differs in case {case}"


def test_the_steady_state_target_solves_as_scipys_lu_solve_and_refuses_nan() -> None:
    problem = _problem("arm2", 5, 0.0)
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    target = SteadyStateTarget(problem.A, problem.B, C)
    system = np.block([[problem.A - np.eye(4), problem.B], [C, np.zeros((2, 2))]])
    factors = scipy.linalg.lu_factor(system)
    rng = np.random.default_rng(3)
    for _ in range(5):
        r, d = rng.normal(size=2), rng.normal(size=2)
        x_s, u_s = target.solve(r, d)
        expected = scipy.linalg.lu_solve(factors, np.concatenate([-problem.B @ d, r]))
        assert np.array_equal(np.concatenate([x_s, u_s]), expected)
    with pytest.raises(ValueError, match="NaN|nan|inf"):
        target.solve(np.array([np.nan, 0.0]), np.zeros(2))


@pytest.mark.parametrize("horizon", [3, 41])
def test_the_design_for_a_new_horizon_is_the_fresh_design_with_that_horizon(horizon: int) -> None:
    params = Params(horizon_steps=horizon, q_angle=2.5)
    design = design_of(params)
    plant = linearize(asset_model("joint.xml"), params.target_rad)
    Q, R = np.diag([10.0**2.5, 10.0**params.q_velocity]), 10.0**params.r_torque * np.eye(1)
    fresh = mpc_design(plant, 0.01, Q, R, horizon, params.torque_limit_nm, params.angle_max_rad)
    assert design.horizon_steps == horizon
    for name in ("A", "B", "Q", "R"):
        assert np.array_equal(getattr(design, name), getattr(fresh, name)), name
    assert np.array_equal(design.lqr.K, fresh.lqr.K) and np.array_equal(design.lqr.P, fresh.lqr.P)


def test_the_clipped_lqr_run_does_not_depend_on_the_horizon_so_its_cached_comparison_is_fresh() -> (
    None
):
    lqr = Params(controller="lqr_clipped", noise_std_rad=0.002)
    short, long = (
        run_scenario(dataclasses.replace(lqr, horizon_steps=n), 1.0).trace for n in (2, 70)
    )
    assert np.array_equal(short.q, long.q) and np.array_equal(short.tau, long.tau)
    run = run_lesson(LESSON, dataclasses.replace(lqr, controller="mpc", horizon_steps=17), 1.0)
    cached = run.metrics.comparison["lqr_clipped"]
    fresh = outcome_of(lqr, run_scenario(lqr, float(run.result.trace.t_s[-1]) + 1e-3))
    timing = {"solve_time_median_ms", "solve_time_p99_ms", "solve_time_max_ms"}
    for field in fresh._fields:
        if field not in timing:
            assert getattr(cached, field) == pytest.approx(
                getattr(fresh, field), nan_ok=True, rel=0
            )
