"""The MPC's quadratic program: ``min ½ zᵀ H z + hᵀ z  s.t.  l ≤ G z ≤ g_upper``.

The decision vector stacks the whole predicted trajectory (the sparse, "uncondensed" form OSQP
is built for: the matrices stay banded and their pattern never changes)::

    z = [x_0, …, x_N,  u_0, …, u_{N−1},  s_1, …, s_N]      (x: nx, u: nu, s: one per bounded angle)

Rows of G, top to bottom:

1. dynamics, equalities: ``x_0 = x̂`` and ``A x_k + B u_k − x_{k+1} = −B d`` (k < N);
2. torque bounds: ``u_min ≤ u_k ≤ u_max``;
3. torque-rate bounds (if any): ``|u_0 − u_prev| ≤ Δ``, ``|u_k − u_{k−1}| ≤ Δ``;
4. soft angle bounds, k = 1 … N: ``q_k − s_k ≤ q_max`` and ``q_k + s_k ≥ q_min``;
5. ``s_k ≥ 0``.

Only the vectors change from one solve to the next (x̂, d, u_prev in the bounds; x_s, u_s in h),
so OSQP factors once. All quantities are deviations from the linearisation point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import scipy.sparse as sparse
from numpy.typing import ArrayLike, NDArray

from lab.errors import LabError

FloatArray = NDArray[np.float64]

#: Default price of a soft angle bound's slack: ρ₁ per rad (linear: large enough that the bound
#: holds exactly whenever it can, an "exact penalty") and ρ₂ per rad² (quadratic: keeps the QP
#: strictly convex in s).
SLACK_LINEAR_PENALTY = 1e4
SLACK_QUADRATIC_PENALTY = 1e5


class MpcError(LabError, ValueError):
    """An MPC problem cannot be built from the given matrices, bounds or horizon."""


@dataclass(frozen=True)
class MpcProblem:
    """A linear MPC problem on a sampled model, in deviation variables. nx states, nu inputs.

    Attributes:
        A: Sampled state matrix over one MPC period, shape (nx, nx).
        B: Sampled input matrix, shape (nx, nu) [state units per N·m].
        Q: State weight, shape (nx, nx). R: Input weight, shape (nu, nu).
        P: Terminal weight, shape (nx, nx) (the discrete Riccati solution).
        horizon_steps: N, the number of predicted MPC periods (≥ 1).
        u_min, u_max: Input bounds, shape (nu,) [N·m] (±inf = none).
        bounded_states: Indices of the states with soft bounds (the angles).
        x_min, x_max: Their bounds, shape (len(bounded_states),) (±inf = none).
        rate_max: Largest change of each input per MPC period [N·m], shape (nu,); None = no
            rate bound.
        slack_linear_penalty: ρ₁ [per unit of the bounded state].
        slack_quadratic_penalty: ρ₂ [per unit²].
    """

    A: FloatArray
    B: FloatArray
    Q: FloatArray
    R: FloatArray
    P: FloatArray
    horizon_steps: int
    u_min: FloatArray
    u_max: FloatArray
    bounded_states: tuple[int, ...] = ()
    x_min: FloatArray = field(default_factory=lambda: np.zeros(0))
    x_max: FloatArray = field(default_factory=lambda: np.zeros(0))
    rate_max: FloatArray | None = None
    slack_linear_penalty: float = SLACK_LINEAR_PENALTY
    slack_quadratic_penalty: float = SLACK_QUADRATIC_PENALTY

    def __post_init__(self) -> None:
        nx, nu = np.shape(self.B)
        for name, shape in (("A", (nx, nx)), ("Q", (nx, nx)), ("R", (nu, nu)), ("P", (nx, nx))):
            _set_array(self, name, shape)
        for name in ("u_min", "u_max"):
            _set_array(self, name, (nu,), finite=False)
        nb = len(self.bounded_states)
        for name in ("x_min", "x_max"):
            _set_array(self, name, (nb,), finite=False)
        if self.rate_max is not None:
            _set_array(self, "rate_max", (nu,))
            if np.any(self.rate_max <= 0):
                raise MpcError(f"rate_max must be > 0, got {self.rate_max.tolist()}")
        if not (isinstance(self.horizon_steps, int) and self.horizon_steps >= 1):
            raise MpcError(f"horizon_steps must be a whole number >= 1, got {self.horizon_steps}")
        if np.any(self.u_min > self.u_max) or np.any(self.x_min > self.x_max):
            raise MpcError("every lower bound must lie below its upper bound")
        if any(not 0 <= i < nx for i in self.bounded_states):
            raise MpcError(f"bounded_states {self.bounded_states} must index the {nx} states")
        penalties = (self.slack_linear_penalty, self.slack_quadratic_penalty)
        if not all(math.isfinite(p) and p > 0 for p in penalties):
            raise MpcError(f"the slack penalties must be finite and > 0, got {penalties}")

    @property
    def n_states(self) -> int:
        return int(self.B.shape[0])

    @property
    def n_inputs(self) -> int:
        return int(self.B.shape[1])

    @property
    def n_slacks(self) -> int:
        """One slack per bounded state per predicted step 1 … N."""
        return len(self.bounded_states) * self.horizon_steps

    @property
    def n_variables(self) -> int:
        N = self.horizon_steps
        return (N + 1) * self.n_states + N * self.n_inputs + self.n_slacks


def _set_array(problem: MpcProblem, name: str, shape: tuple[int, ...], finite: bool = True) -> None:
    array = np.array(getattr(problem, name), dtype=float)
    if array.shape != shape or (finite and not np.all(np.isfinite(array))):
        raise MpcError(f"{name} must be a finite array of shape {shape}, got {array.shape}")
    if np.any(np.isnan(array)):
        raise MpcError(f"{name} must not hold NaN")
    array.flags.writeable = False
    object.__setattr__(problem, name, array)


class QpMatrices(NamedTuple):
    """The constant part of the QP (sparse CSC).

    Attributes:
        H: Hessian, shape (n_z, n_z), upper triangle (as OSQP takes it).
        G: Constraint matrix, shape (n_rows, n_z).
    """

    H: sparse.csc_matrix
    G: sparse.csc_matrix


class QpVectors(NamedTuple):
    """The part of the QP that changes each solve.

    Attributes:
        h: Linear cost, shape (n_z,). lower, upper: Row bounds of G, shape (n_rows,).
    """

    h: FloatArray
    lower: FloatArray
    upper: FloatArray


def build_qp(problem: MpcProblem) -> QpMatrices:
    """The Hessian and the constraint matrix of ``problem`` (see the module docstring)."""
    N, nx, nu = problem.horizon_steps, problem.n_states, problem.n_inputs
    nb = len(problem.bounded_states)
    slack_weight = problem.slack_quadratic_penalty * np.eye(problem.n_slacks)
    H = 2.0 * sparse.block_diag(
        [sparse.kron(sparse.eye(N), problem.Q), problem.P]
        + [sparse.kron(sparse.eye(N), problem.R), slack_weight],
        format="csc",
    )
    # Dynamics: x_0 = x̂; A x_k + B u_k − x_{k+1} = −B d.
    shift = sparse.eye(N + 1, k=-1)
    dynamics_x = sparse.kron(shift, problem.A) - sparse.eye((N + 1) * nx)
    dynamics_x = sparse.lil_matrix(dynamics_x)
    dynamics_x[:nx, :nx] = np.eye(nx)
    input_rows = sparse.vstack([sparse.csc_matrix((1, N)), sparse.eye(N)])
    dynamics_u = sparse.kron(input_rows, problem.B)
    blocks = [[dynamics_x, dynamics_u, None]]
    blocks.append([None, sparse.eye(N * nu), None])
    if problem.rate_max is not None:
        difference = sparse.eye(N) - sparse.eye(N, k=-1)
        blocks.append([None, sparse.kron(difference, sparse.eye(nu)), None])
    pick = sparse.csc_matrix(
        (np.ones(nb), (np.arange(nb), np.array(problem.bounded_states, dtype=int))), (nb, nx)
    )
    # The bounded states of x_1 … x_N (x_0 is measured: a bound on it could not be kept).
    bounded = sparse.hstack([sparse.csc_matrix((N * nb, nx)), sparse.kron(sparse.eye(N), pick)])
    slacks = sparse.eye(N * nb)
    blocks.append([bounded, None, -slacks])
    blocks.append([bounded, None, slacks])
    blocks.append([None, None, slacks])
    G = sparse.bmat(blocks, format="csc")
    if G.shape[1] != problem.n_variables:  # pragma: no cover - a layout bug, not an input
        raise MpcError(f"the constraint matrix has {G.shape[1]} columns, not {problem.n_variables}")
    return QpMatrices(sparse.triu(H, format="csc"), G)


def qp_vectors(
    problem: MpcProblem,
    x0: ArrayLike,
    x_target: ArrayLike,
    u_target: ArrayLike,
    disturbance: ArrayLike | None = None,
    u_previous: ArrayLike | None = None,
) -> QpVectors:
    """The cost and bounds for one solve.

    Args:
        x0: The measured (estimated) state x̂, shape (nx,).
        x_target, u_target: What the cost is measured from: a steady state (x_s, u_s), shapes
            (nx,), (nu,), or a trajectory to follow, shapes (N + 1, nx), (N, nu).
        disturbance: d, an input disturbance held over the horizon, shape (nu,) (default 0).
        u_previous: The input applied over the last period, shape (nu,): the rate bound's start
            (default 0; unused without a rate bound).
    """
    N, nu = problem.horizon_steps, problem.n_inputs
    x_s = np.broadcast_to(np.asarray(x_target, dtype=float), (N + 1, problem.n_states))
    u_s = np.broadcast_to(np.asarray(u_target, dtype=float), (N, nu))
    d = np.zeros(nu) if disturbance is None else np.asarray(disturbance, dtype=float)
    slack_cost = np.full(problem.n_slacks, problem.slack_linear_penalty)
    h = np.concatenate(
        [
            (-2.0 * x_s[:N] @ problem.Q).ravel(),  # Q, P, R are symmetric
            -2.0 * problem.P @ x_s[N],
            (-2.0 * u_s @ problem.R).ravel(),
            slack_cost,
        ]
    )
    dynamics = np.concatenate([np.asarray(x0, dtype=float), np.tile(-problem.B @ d, N)])
    lower, upper = [dynamics, np.tile(problem.u_min, N)], [dynamics, np.tile(problem.u_max, N)]
    if problem.rate_max is not None:
        previous = np.zeros(nu) if u_previous is None else np.asarray(u_previous, dtype=float)
        rate = np.tile(problem.rate_max, N)
        start = np.concatenate([previous, np.zeros((N - 1) * nu)])
        lower.append(start - rate)
        upper.append(start + rate)
    nb_rows = problem.n_slacks
    inf = np.full(nb_rows, np.inf)
    lower += [-inf, np.tile(problem.x_min, N), np.zeros(nb_rows)]
    upper += [np.tile(problem.x_max, N), inf, inf]
    return QpVectors(h, np.concatenate(lower), np.concatenate(upper))


def qp_cost(problem: MpcProblem, z: ArrayLike, vectors: QpVectors) -> float:
    """``½ zᵀ H z + hᵀ z`` for a decision vector z (the QP's objective, up to a constant)."""
    H = build_qp(problem).H
    z_ = np.asarray(z, dtype=float)
    full = H + sparse.triu(H, k=1).T
    return float(0.5 * z_ @ (full @ z_) + vectors.h @ z_)
