"""OSQP solving the MPC's QP: set up (and factored) once, only the vectors updated per solve.

OSQP warm-starts every solve from the previous solution (its default), which is what makes a
receding horizon cheap: consecutive problems differ by one period. A solve that does not end
``solved`` (maximum iterations, primal infeasible, …) is returned as an :class:`MpcSolution`
with ``ok = False``: the caller decides what to apply, nothing raises.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp
from numpy.typing import ArrayLike, NDArray

from lab.mpc.problem import MpcProblem, QpVectors, QpVectorsBuilder, build_qp

FloatArray = NDArray[np.float64]

#: OSQP's settings for the MPC: tolerances of 1e-4 with solution polishing (once the active set
#: is found it is solved exactly, so the first input is exact where no bound is active). The
#: QP of a stiff design (Q/R = 10⁶) converges slowly when a soft bound is violated, so at most
#: 4000 iterations (~30 ms on this machine), then the controller falls back.
OSQP_SETTINGS = {
    "verbose": False,
    "eps_abs": 1e-4,
    "eps_rel": 1e-4,
    "polishing": True,
    "max_iter": 4000,
    "warm_starting": True,
}
#: OSQP's status values that count as a solution: solved, or solved to 10× the tolerances
#: ("solved inaccurate": within ~1e-3 of the bounds, which the controller then clips onto).
_SOLVED = {
    int(osqp.SolverStatus.OSQP_SOLVED),
    int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE),
}
#: A bound counts as active when the solution is this close to it (in its unit).
ACTIVE_TOLERANCE = 1e-4


@dataclass(frozen=True)
class MpcSolution:
    """One solve's outcome. N steps, nx states, nu inputs, nb bounded states.

    Attributes:
        ok: Whether OSQP solved the QP (``"solved"`` or ``"solved inaccurate"``); if not, the
            arrays hold whatever OSQP returned (possibly NaN) and must not be applied.
        status: OSQP's status text (``"solved"``, ``"maximum iterations reached"``, …).
        status_value: OSQP's status code (1 = solved).
        iterations: ADMM iterations.
        solve_time_s: Wall-clock time of the update and the solve [s].
        x: Predicted states x_0 … x_N, shape (N + 1, nx) (deviations).
        u: Predicted inputs u_0 … u_{N−1}, shape (N, nu) (deviations).
        slack: Slack of each soft bound, shape (N, nb).
    """

    ok: bool
    status: str
    status_value: int
    iterations: int
    solve_time_s: float
    x: FloatArray
    u: FloatArray
    slack: FloatArray

    @property
    def first_input(self) -> FloatArray:
        """u_0, the input a receding-horizon controller applies, shape (nu,)."""
        return self.u[0]


class OsqpMpc:
    """A :class:`~lab.mpc.problem.MpcProblem` set up in OSQP once; :meth:`solve` per instant.

    Args:
        problem: The MPC problem.
        settings: OSQP settings overriding :data:`OSQP_SETTINGS` (e.g. ``max_iter=1`` to see
            a failure).
    """

    def __init__(self, problem: MpcProblem, **settings: object) -> None:
        self.problem = problem
        matrices = build_qp(problem)
        self._vectors = QpVectorsBuilder(problem)
        vectors = self._vectors.vectors(np.zeros(problem.n_states), *self._zeros())
        self._solver = osqp.OSQP()
        self._solver.setup(
            matrices.H,
            vectors.h,
            matrices.G,
            vectors.lower,
            vectors.upper,
            **{**OSQP_SETTINGS, **settings},
        )

    def _zeros(self) -> tuple[FloatArray, FloatArray]:
        return np.zeros(self.problem.n_states), np.zeros(self.problem.n_inputs)

    def solve(
        self,
        x0: ArrayLike,
        x_target: ArrayLike | None = None,
        u_target: ArrayLike | None = None,
        disturbance: ArrayLike | None = None,
        u_previous: ArrayLike | None = None,
    ) -> MpcSolution:
        """Solve from the state ``x0`` towards ``(x_target, u_target)`` (default: the origin);
        see :func:`~lab.mpc.problem.qp_vectors` for the arguments."""
        start = time.perf_counter()
        x_s, u_s = self._zeros()
        vectors = self._vectors.vectors(
            x0,
            x_s if x_target is None else x_target,
            u_s if u_target is None else u_target,
            disturbance,
            u_previous,
        )
        result = self._update_and_solve(vectors)
        elapsed = time.perf_counter() - start
        return self._solution(result, elapsed)

    def _update_and_solve(self, vectors: QpVectors) -> object:
        self._solver.update(q=vectors.h, l=vectors.lower, u=vectors.upper)
        return self._solver.solve(raise_error=False)

    def _solution(self, result: object, elapsed_s: float) -> MpcSolution:
        problem = self.problem
        N, nx, nu = problem.horizon_steps, problem.n_states, problem.n_inputs
        info: Any = getattr(result, "info")  # noqa: B009 - OSQP's result is untyped
        z: FloatArray = np.asarray(getattr(result, "x"), dtype=np.float64)  # noqa: B009
        if z.size != problem.n_variables:
            z = np.full(problem.n_variables, np.nan)
        states_end = (N + 1) * nx
        inputs_end = states_end + N * nu
        return MpcSolution(
            ok=int(info.status_val) in _SOLVED and bool(np.all(np.isfinite(z))),
            status=str(info.status),
            status_value=int(info.status_val),
            iterations=int(info.iter),
            solve_time_s=elapsed_s,
            x=z[:states_end].reshape(N + 1, nx),
            u=z[states_end:inputs_end].reshape(N, nu),
            slack=z[inputs_end:].reshape(N, len(problem.bounded_states)),
        )
