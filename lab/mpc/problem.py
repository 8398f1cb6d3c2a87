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


#: One sparse matrix's entries: (rows, columns, values).
_Entries = tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]


def _nonzeros(M: FloatArray, row0: int = 0, col0: int = 0) -> _Entries:
    rows, cols = np.nonzero(M)
    return row0 + rows, col0 + cols, M[rows, cols]


def _banded(
    M: FloatArray, count: int, row0: int, col0: int, row_step: int, col_step: int
) -> _Entries:
    """M's nonzeros ``count`` times, the k-th copy at (row0 + k·row_step, col0 + k·col_step)."""
    rows, cols, values = _nonzeros(M)
    k = np.arange(count)[:, None]
    return (
        (row0 + row_step * k + rows).ravel(),
        (col0 + col_step * k + cols).ravel(),
        np.tile(values, count),
    )


def _diagonal(count: int, row0: int, col0: int, value: float) -> _Entries:
    k = np.arange(count)
    return row0 + k, col0 + k, np.full(count, value)


def _csc(entries: list[_Entries], shape: tuple[int, int]) -> sparse.csc_matrix:
    rows, cols, values = (np.concatenate(part) for part in zip(*entries, strict=True))
    return sparse.csc_matrix((values, (rows, cols)), shape=shape)


def build_qp(problem: MpcProblem) -> QpMatrices:
    """The Hessian and the constraint matrix of ``problem`` (see the module docstring).

    Both are built from their entries directly and hold no explicit zeros: OSQP treats a stored
    zero as a structural nonzero, and the kron/block_diag form it was first written in stored
    the whole upper triangle of the N × N slack block (1830 entries at N = 60 for 60 values),
    which doubled OSQP's factorisation and solve times. tests/test_mpc.py pins these matrices
    to that form's values.
    """
    N, nx, nu = problem.horizon_steps, problem.n_states, problem.n_inputs
    states = np.asarray(problem.bounded_states, dtype=np.intp)
    nb = states.size
    n_x, n_u, n_s = (N + 1) * nx, N * nu, N * nb
    u0, s0 = n_x, n_x + n_u  # the first input's and the first slack's column
    n_z = problem.n_variables
    # ½ zᵀ H z: blockdiag(Q, …, Q, P, R, …, R, ρ₂ I), times 2, upper triangle (as OSQP takes it).
    rows, cols, values = (
        np.concatenate(part)
        for part in zip(
            _banded(problem.Q, N, 0, 0, nx, nx),
            _nonzeros(problem.P, N * nx, N * nx),
            _banded(problem.R, N, u0, u0, nu, nu),
            _diagonal(n_s, s0, s0, problem.slack_quadratic_penalty),
            strict=True,
        )
    )
    upper = rows <= cols
    H = sparse.csc_matrix((2.0 * values[upper], (rows[upper], cols[upper])), shape=(n_z, n_z))
    # 1. Dynamics: x_0 = x̂; A x_k + B u_k − x_{k+1} = −B d.
    entries = [
        _diagonal(nx, 0, 0, 1.0),
        _diagonal(N * nx, nx, nx, -1.0),
        _banded(problem.A, N, nx, 0, nx, nx),
        _banded(problem.B, N, nx, u0, nx, nu),
    ]
    row = n_x
    # 2. Torque bounds.
    entries.append(_diagonal(n_u, row, u0, 1.0))
    row += n_u
    # 3. Torque-rate bounds: u_k − u_{k−1} (u_{−1} is in the bounds).
    if problem.rate_max is not None:
        entries += [_diagonal(n_u, row, u0, 1.0), _diagonal(n_u - nu, row + nu, u0, -1.0)]
        row += n_u
    # 4. Soft angle bounds on x_1 … x_N (x_0 is measured: a bound on it could not be kept):
    # q_k − s_k ≤ q_max, then q_k + s_k ≥ q_min.
    bounded_columns = (nx + nx * np.arange(N)[:, None] + states).ravel()
    for slack_sign in (-1.0, 1.0):
        entries += [
            (row + np.arange(n_s), bounded_columns, np.ones(n_s)),
            _diagonal(n_s, row, s0, slack_sign),
        ]
        row += n_s
    # 5. s_k ≥ 0.
    entries.append(_diagonal(n_s, row, s0, 1.0))
    row += n_s
    return QpMatrices(H, _csc(entries, (row, n_z)))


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


class QpVectorsBuilder:
    """:func:`qp_vectors` for one problem, with the parts that never change (the slack cost, the
    tiled torque, rate and angle bounds, the infinities) built once: the same arrays, float for
    float, in ~40 % of the time (it runs at every MPC instant; tests/test_mpc.py pins the
    equality).

    Args:
        problem: The MPC problem.
    """

    def __init__(self, problem: MpcProblem) -> None:
        self.problem = problem
        N, nu = problem.horizon_steps, problem.n_inputs
        nb_rows = problem.n_slacks
        inf = np.full(nb_rows, np.inf)
        self._slack_cost = np.full(nb_rows, problem.slack_linear_penalty)
        self._u_min, self._u_max = np.tile(problem.u_min, N), np.tile(problem.u_max, N)
        self._rate = None if problem.rate_max is None else np.tile(problem.rate_max, N)
        self._later_starts = np.zeros((N - 1) * nu)
        self._lower_end = np.concatenate([-inf, np.tile(problem.x_min, N), np.zeros(nb_rows)])
        self._upper_end = np.concatenate([np.tile(problem.x_max, N), inf, inf])
        self._no_input = np.zeros(nu)

    def vectors(
        self,
        x0: ArrayLike,
        x_target: ArrayLike,
        u_target: ArrayLike,
        disturbance: ArrayLike | None = None,
        u_previous: ArrayLike | None = None,
    ) -> QpVectors:
        """As :func:`qp_vectors` (the same arguments)."""
        problem = self.problem
        N, nx, nu = problem.horizon_steps, problem.n_states, problem.n_inputs
        x_s = np.broadcast_to(np.asarray(x_target, dtype=float), (N + 1, nx))
        u_s = np.broadcast_to(np.asarray(u_target, dtype=float), (N, nu))
        d = self._no_input if disturbance is None else np.asarray(disturbance, dtype=float)
        h = np.concatenate(
            [
                (-2.0 * x_s[:N] @ problem.Q).ravel(),  # Q, P, R are symmetric
                -2.0 * problem.P @ x_s[N],
                (-2.0 * u_s @ problem.R).ravel(),
                self._slack_cost,
            ]
        )
        dynamics = np.concatenate([np.asarray(x0, dtype=float), np.tile(-problem.B @ d, N)])
        lower, upper = [dynamics, self._u_min], [dynamics, self._u_max]
        if self._rate is not None:
            previous = self._no_input if u_previous is None else np.asarray(u_previous, dtype=float)
            start = np.concatenate([previous, self._later_starts])
            lower.append(start - self._rate)
            upper.append(start + self._rate)
        lower.append(self._lower_end)
        upper.append(self._upper_end)
        return QpVectors(h, np.concatenate(lower), np.concatenate(upper))


def qp_cost(problem: MpcProblem, z: ArrayLike, vectors: QpVectors) -> float:
    """``½ zᵀ H z + hᵀ z`` for a decision vector z (the QP's objective, up to a constant)."""
    H = build_qp(problem).H
    z_ = np.asarray(z, dtype=float)
    full = H + sparse.triu(H, k=1).T
    return float(0.5 * z_ @ (full @ z_) + vectors.h @ z_)
