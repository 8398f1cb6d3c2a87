"""Model predictive control in the lab's simulation, and the clipped LQR it is compared with.

Both controllers run on the same sampled model (MuJoCo's own, :meth:`LinearModel.discrete_matrices`
at the MPC period, a whole number of the simulation's 1 ms control periods) and hold their input
between instants (a zero-order hold). Both are offset-free the same way: a disturbance estimate
d̂ and the steady state (x_s, u_s) that holds the reference against it
(:mod:`lab.mpc.offset_free`). They differ only in how they pick the input:

* :class:`ClippedLqr`: ``u = u_s − K (x − x_s)`` (K from :func:`~lab.state_feedback_design.dlqr`),
  then clipped to the torque (and rate) limit. It does not know the angle limit.
* :class:`ModelPredictiveController`: the first input of the QP over N periods
  (:mod:`lab.mpc`), which knows the torque, angle and rate limits. Given a ``preview`` (a
  trajectory, :mod:`lab.trajectories`) it follows the reference over the whole horizon
  instead of holding the set-point the observation carries. If OSQP fails (maximum
  iterations, infeasible) it applies the clipped LQR input instead: the stated safe input.
  ``fallbacks`` counts those instants; nothing raises.

Signals (recorded every 1 ms period; the MPC's are those of its latest solve): the predicted
angles, velocities and torques over the horizon, the solve time (NaN between solves), OSQP's
status and iteration count, whether a fallback was used, which bounds are active, and d̂.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from lab.controllers.base import Command, Observation, Signal, SignalValue
from lab.linearization import LinearModel
from lab.mpc.offset_free import DisturbanceEstimator, SteadyStateTarget
from lab.mpc.problem import MpcError, MpcProblem
from lab.mpc.solver import ACTIVE_TOLERANCE, MpcSolution, OsqpMpc
from lab.state_feedback_design import LqrDesign, dlqr

FloatArray = NDArray[np.float64]


class Preview(Protocol):
    """Where MPC reads the reference over its horizon: any :class:`lab.sim.reference.Reference`
    is one, e.g. a :class:`lab.trajectories.Quintic` (declared here, so that the controllers do
    not import the simulation layer above them)."""

    def position_rad(self, t_s: float) -> np.ndarray:
        """r(t) [rad], shape (n,)."""
        ...

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """ṙ(t) [rad/s], shape (n,)."""
        ...


@dataclass(frozen=True)
class MpcDesign:
    """A sampled design about an operating point. n joints, nx = 2n states, m = n motors.

    Attributes:
        plant: The arm linearised about (q0, τ0).
        period_s: The MPC (and clipped LQR) period [s].
        A, B: The plant sampled over one period with a zero-order hold.
        Q, R: State and input weights.
        lqr: The discrete LQR on (A, B, Q, R): K and the terminal cost P.
        horizon_steps: N.
        torque_limit_nm: |τ| ≤ this, each motor [N·m].
        angle_limit_rad: |q_j| ≤ this for each bounded joint, soft [rad] (inf = none).
        bounded_joints: The joints whose angle is bounded (the lessons: the first).
        rate_limit_nm_s: |τ̇| ≤ this [N·m/s]; None = none.
        disturbance_gain: λ of the disturbance estimate, per period.
    """

    plant: LinearModel
    period_s: float
    A: FloatArray
    B: FloatArray
    Q: FloatArray
    R: FloatArray
    lqr: LqrDesign
    horizon_steps: int
    torque_limit_nm: float
    angle_limit_rad: float
    rate_limit_nm_s: float | None
    disturbance_gain: float
    bounded_joints: tuple[int, ...] = (0,)

    @property
    def n_joints(self) -> int:
        return int(self.plant.q0.size)

    def problem(self) -> MpcProblem:
        """The MPC problem in deviations from (q0, τ0)."""
        q0, tau0 = self.plant.q0, self.plant.tau0
        limit, bounded = self.angle_limit_rad, list(self.bounded_joints)
        rate = None
        if self.rate_limit_nm_s is not None:
            rate = np.full(tau0.size, self.rate_limit_nm_s * self.period_s)
        return MpcProblem(
            self.A,
            self.B,
            self.Q,
            self.R,
            self.lqr.P,
            self.horizon_steps,
            u_min=-self.torque_limit_nm - tau0,
            u_max=self.torque_limit_nm - tau0,
            bounded_states=self.bounded_joints,
            x_min=-limit - q0[bounded],
            x_max=limit - q0[bounded],
            rate_max=rate,
        )


def mpc_design(
    plant: LinearModel,
    period_s: float,
    Q: FloatArray,
    R: FloatArray,
    horizon_steps: int,
    torque_limit_nm: float,
    angle_limit_rad: float = math.inf,
    rate_limit_nm_s: float | None = None,
    disturbance_gain: float = 0.3,
    bounded_joints: tuple[int, ...] = (0,),
) -> MpcDesign:
    """Sample ``plant`` at ``period_s`` and solve the discrete LQR (see :class:`MpcDesign`)."""
    if not torque_limit_nm > 0 or not angle_limit_rad > 0:
        raise MpcError(
            f"the torque and angle limits must be > 0, got {torque_limit_nm} N·m, "
            f"{angle_limit_rad} rad"
        )
    if np.any(np.abs(plant.tau0) >= torque_limit_nm):
        raise MpcError(
            f"holding q0 takes {np.abs(plant.tau0).max():.3g} N·m, more than the torque limit "
            f"{torque_limit_nm:g} N·m"
        )
    A, B = plant.discrete_matrices(period_s)
    design = dlqr(A, B, Q, R)
    return MpcDesign(
        plant,
        period_s,
        A,
        B,
        np.asarray(Q, dtype=float),
        np.asarray(R, dtype=float),
        design,
        horizon_steps,
        torque_limit_nm,
        angle_limit_rad,
        rate_limit_nm_s,
        disturbance_gain,
        bounded_joints,
    )


class _SampledController:
    """What both controllers share: the hold, the disturbance estimate and the target."""

    signals: tuple[Signal, ...]

    def __init__(self, design: MpcDesign, dt_s: float) -> None:
        steps = design.period_s / dt_s
        if not (steps >= 1 and abs(steps - round(steps)) < 1e-6):
            raise MpcError(
                f"the MPC period {design.period_s} s must be a whole number of control periods "
                f"of {dt_s} s"
            )
        self.design, self.dt_s = design, dt_s
        self._steps_per_period = int(round(steps))
        plant = design.plant
        n = design.n_joints
        self._q0, self._tau0, self._n = plant.q0, plant.tau0, n
        self._estimator = DisturbanceEstimator(design.A, design.B, design.disturbance_gain)
        tracked = np.hstack([np.eye(n), np.zeros((n, n))])
        self._target = SteadyStateTarget(design.A, design.B, tracked)
        self._limit = design.torque_limit_nm
        self._rate = (
            None if design.rate_limit_nm_s is None else design.rate_limit_nm_s * design.period_s
        )

    def reset(self) -> None:
        self._calls = 0
        self._estimator.reset()
        self._u = np.zeros(self._tau0.size)
        self._tau = self._tau0.copy()
        self._held: Mapping[str, SignalValue] = {}
        self._first = True

    def compute(self, observation: Observation) -> Command:
        solving = self._calls % self._steps_per_period == 0
        self._calls += 1
        if not solving:
            return Command(self._tau, {}, self._held)
        start = time.perf_counter()
        x = np.concatenate([observation.q - self._q0, observation.qd])
        disturbance = self._estimator.update(x)
        x_s, u_s = self._target.solve(observation.q_ref - self._q0, disturbance)
        u_previous = None if self._first else self._u
        u, signals = self._plan(x, x_s, u_s, disturbance, u_previous)
        self._first = False
        self._u = u
        self._estimator.applied(u)
        self._tau = self._tau0 + u
        signals["disturbance_estimate"] = disturbance
        self._held = {**signals, "solve_time": math.nan}
        return Command(self._tau, {}, {**signals, "solve_time": time.perf_counter() - start})

    def _plan(
        self,
        x: FloatArray,
        x_s: FloatArray,
        u_s: FloatArray,
        disturbance: FloatArray,
        u_previous: FloatArray | None,
    ) -> tuple[FloatArray, dict[str, SignalValue]]:
        raise NotImplementedError

    def _clipped_lqr(
        self, x: FloatArray, x_s: FloatArray, u_s: FloatArray, u_previous: FloatArray | None
    ) -> FloatArray:
        """``u_s − K (x − x_s)``, clipped to the rate limit (if any) and the torque limit."""
        u = u_s - self.design.lqr.K @ (x - x_s)
        if self._rate is not None and u_previous is not None:
            u = np.clip(u, u_previous - self._rate, u_previous + self._rate)
        return np.clip(u, -self._limit - self._tau0, self._limit - self._tau0)

    def _torque_active(self, u: FloatArray) -> FloatArray:
        tau = self._tau0 + u
        return (np.abs(tau) >= self._limit - ACTIVE_TOLERANCE).astype(float)


class ClippedLqr(_SampledController):
    """Discrete LQR, offset-free, clipped to the torque (and rate) limit (module docstring).

    Args:
        design: The sampled design. dt_s: The simulation's control period [s] (the design's
            period is a whole number of them).
    """

    def __init__(self, design: MpcDesign, dt_s: float) -> None:
        super().__init__(design, dt_s)
        m = self._tau0.size
        self.signals = (
            Signal("solve_time", "s", 1, "time to compute the input (NaN between instants)"),
            Signal("torque_bound_active", "1", m, "1 where the input sits at the torque limit"),
            Signal("disturbance_estimate", "N·m", m, "the estimated constant input disturbance"),
        )
        self.reset()

    def _plan(
        self,
        x: FloatArray,
        x_s: FloatArray,
        u_s: FloatArray,
        disturbance: FloatArray,
        u_previous: FloatArray | None,
    ) -> tuple[FloatArray, dict[str, SignalValue]]:
        u = self._clipped_lqr(x, x_s, u_s, u_previous)
        return u, {"torque_bound_active": self._torque_active(u)}


class ModelPredictiveController(_SampledController):
    """Linear MPC solved by OSQP each period, the clipped LQR as its fallback (module docstring).

    Args:
        design: The sampled design. dt_s: The simulation's control period [s].
        preview: The reference over the horizon (see :meth:`reference_path`), or None.
        osqp_settings: Overrides of :data:`lab.mpc.solver.OSQP_SETTINGS` (a test sets
            ``max_iter=1`` to make every solve fail).
    """

    def __init__(
        self,
        design: MpcDesign,
        dt_s: float,
        *,
        preview: Preview | None = None,
        **osqp_settings: object,
    ) -> None:
        super().__init__(design, dt_s)
        #: The reference over the coming horizon (a trajectory), or None: the set-point the
        #: observation carries is held over the horizon.
        self.preview = preview
        self._B_pinv = np.linalg.pinv(design.B)
        self._problem = design.problem()
        self._solver = OsqpMpc(self._problem, **osqp_settings)
        N, n, m = design.horizon_steps, self._n, self._tau0.size
        self.signals = (
            Signal("predicted_q", "rad", (N + 1) * n, "predicted angles q_0 … q_N, joint-minor"),
            Signal("predicted_qd", "rad/s", (N + 1) * n, "predicted velocities over the horizon"),
            Signal("predicted_tau", "N·m", N * m, "predicted torques τ_0 … τ_{N−1}"),
            Signal("solve_time", "s", 1, "time to update and solve the QP (NaN between solves)"),
            Signal("osqp_status", "1", 1, "OSQP's status code (1 = solved)"),
            Signal("osqp_iterations", "1", 1, "OSQP's ADMM iterations"),
            Signal("fallback", "1", 1, "1 if the solve failed and the clipped LQR was applied"),
            Signal("torque_bound_active", "1", m, "1 where the input sits at the torque limit"),
            Signal("angle_bound_active", "1", n, "1 where a predicted angle reaches its limit"),
            Signal("angle_slack", "rad", n, "the largest slack the soft angle bound took"),
            Signal("rate_bound_active", "1", m, "1 where the torque changes at the rate limit"),
            Signal("disturbance_estimate", "N·m", m, "the estimated constant input disturbance"),
        )
        #: Instants at which the solve failed and the fallback was applied, since the reset.
        self.fallbacks = 0
        self.reset()

    def reset(self) -> None:
        super().reset()
        self._now_s = 0.0
        self.fallbacks = 0
        #: The latest solve (None before the first).
        self.solution: MpcSolution | None = None

    def reference_path(
        self, t_s: float, disturbance: FloatArray
    ) -> tuple[FloatArray, FloatArray] | None:
        """The preview's states and inputs over the horizon (deviations), or None without one.

        ``x_ref,k = [r(t + k h) − q0, ṙ(t + k h)]`` for k = 0 … N, and the input that makes the
        model follow it, ``u_ref,k = B⁺ (x_ref,k+1 − A x_ref,k) − d̂`` (for a constant r this is
        the steady state u_s).
        """
        if self.preview is None:
            return None
        h, N = self.design.period_s, self.design.horizon_steps
        times = t_s + h * np.arange(N + 1)
        x_ref = np.array(
            [
                np.concatenate(
                    [self.preview.position_rad(t) - self._q0, self.preview.velocity_rad_s(t)]
                )
                for t in times
            ]
        )
        u_ref = (x_ref[1:] - x_ref[:-1] @ self.design.A.T) @ self._B_pinv.T - disturbance
        return x_ref, u_ref

    def compute(self, observation: Observation) -> Command:
        self._now_s = observation.t_s
        return super().compute(observation)

    def _plan(
        self,
        x: FloatArray,
        x_s: FloatArray,
        u_s: FloatArray,
        disturbance: FloatArray,
        u_previous: FloatArray | None,
    ) -> tuple[FloatArray, dict[str, SignalValue]]:
        previous = np.zeros(self._tau0.size) if u_previous is None else u_previous
        problem = self._problem
        if u_previous is None and problem.rate_max is not None:
            previous = np.clip(u_s - self.design.lqr.K @ (x - x_s), problem.u_min, problem.u_max)
        path = self.reference_path(self._now_s, disturbance)
        x_target, u_target = (x_s, u_s) if path is None else path
        solution = self._solver.solve(x, x_target, u_target, disturbance, previous)
        self.solution = solution
        if solution.ok:
            # Within OSQP's tolerance of the bounds (~1e-4 N·m): clipped onto them exactly.
            u = np.clip(solution.first_input, problem.u_min, problem.u_max)
            if problem.rate_max is not None:
                u = np.clip(u, previous - problem.rate_max, previous + problem.rate_max)
            x_pred, u_pred = solution.x, solution.u
        else:
            self.fallbacks += 1
            u = self._clipped_lqr(x, x_s, u_s, u_previous)
            x_pred = np.tile(x, (problem.horizon_steps + 1, 1))
            u_pred = np.tile(u, (problem.horizon_steps, 1))
        return u, self._signals(solution, u, previous, x_pred, u_pred)

    def _signals(
        self,
        solution: MpcSolution,
        u: FloatArray,
        u_previous: FloatArray,
        x_pred: FloatArray,
        u_pred: FloatArray,
    ) -> dict[str, SignalValue]:
        n, problem = self._n, self._problem
        bounded = list(problem.bounded_states)
        q_pred = self._q0 + x_pred[:, :n]
        slack, active = np.zeros(n), np.zeros(n)
        # The ufuncs' reduce rather than np.max / np.any: the same values without their ~5 µs
        # of dispatch each (this runs at every MPC instant).
        if solution.ok:
            slack[bounded] = np.maximum.reduce(solution.slack, axis=0)
        predicted = x_pred[1:, bounded]
        near = (predicted >= problem.x_max - ACTIVE_TOLERANCE) | (
            predicted <= problem.x_min + ACTIVE_TOLERANCE
        )
        active[bounded] = np.logical_or.reduce(near, axis=0)
        rate = np.zeros(u.size)
        if problem.rate_max is not None:
            rate = (np.abs(u - u_previous) >= problem.rate_max - ACTIVE_TOLERANCE).astype(float)
        return {
            "predicted_q": q_pred.ravel(),
            "predicted_qd": x_pred[:, n:].ravel(),
            "predicted_tau": (self._tau0 + u_pred).ravel(),
            "osqp_status": float(solution.status_value),
            "osqp_iterations": float(solution.iterations),
            "fallback": 0.0 if solution.ok else 1.0,
            "torque_bound_active": self._torque_active(u),
            "angle_bound_active": active,
            "angle_slack": slack,
            "rate_bound_active": rate,
        }
