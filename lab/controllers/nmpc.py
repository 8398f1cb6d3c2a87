"""Nonlinear MPC for the pendulum swing-up, with CasADi and its bundled IPOPT.

The plant is one revolute joint under gravity, hanging at q = 0 and upright at q = ±π::

    I q̈ + b q̇ + m g l sin q = τ,    |τ| ≤ τ_max

with I, b and m g l read from the MuJoCo model (:func:`pendulum_parameters`), not typed in.

Every MPC period h = 1/``rate_hz`` the controller solves, by **multiple shooting** (states and
inputs at each node are decision variables; the dynamics are equality constraints between
nodes, one RK4 step of h each)::

    min  Σ_k  w_q (1 + cos q_k) + w_v q̇_k² + w_τ τ_k²   +   w_N (1 + cos q_N) + w_vN q̇_N²
    s.t. x_0 = measured state,  x_{k+1} = RK4(x_k, τ_k, h),  |τ_k| ≤ τ_max,  k = 0 … N − 1

1 + cos q is 0 upright and 2 hanging, and it does not care which way round the joint went up.
The solve is warm-started from the previous solution shifted by one node. The first input is
held (zero-order hold) over the MPC period while the 1 kHz physics runs. A failed solve (IPOPT
does not converge, or raises) is a typed outcome: the controller applies the previous plan's
next input (zero torque if it has none), counts the fallback and carries on.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, NamedTuple

import casadi
import mujoco
import numpy as np
from numpy.typing import NDArray

from lab.controllers.base import Command, Observation, Signal, SignalValue
from lab.errors import LabError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PendulumParameters:
    """The single joint's dynamics, ``I q̈ + b q̇ + m g l sin q = τ``, as MuJoCo has them.

    Attributes:
        inertia_kg_m2: I, the joint-space inertia about the hinge (armature included) [kg·m²].
        damping_nm_s_rad: b, viscous joint damping [N·m·s/rad].
        gravity_torque_nm: m g l, the largest gravity torque (link horizontal) [N·m].
    """

    inertia_kg_m2: float
    damping_nm_s_rad: float
    gravity_torque_nm: float

    @property
    def natural_frequency_rad_s(self) -> float:
        """√(m g l / I): the small-swing frequency hanging, and the unstable pole upright."""
        return math.sqrt(self.gravity_torque_nm / self.inertia_kg_m2)


def pendulum_parameters(model: mujoco.MjModel) -> PendulumParameters:
    """I, b and m g l of a one-joint model, computed by MuJoCo.

    I is the joint-space inertia M(q) from ``mj_fullM``, b the joint's ``dof_damping``, and
    m g l the subtree mass times |g| times the distance of its centre of mass from the hinge
    axis (from ``mj_forward`` hanging at rest).

    Raises:
        LabError: If the model has not exactly one hinge, or a friction loss the model lacks.
    """
    if model.nv != 1 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_HINGE:
        raise LabError(f"the pendulum model needs exactly one hinge joint, got nv = {model.nv}")
    if model.dof_frictionloss[0] != 0:
        raise LabError("the pendulum model has no friction loss; this joint has one")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((1, 1))
    mujoco.mj_fullM(model, data, mass_matrix)
    body = int(model.jnt_bodyid[0])
    axis = data.xaxis[0]
    lever = data.subtree_com[body] - data.xanchor[0]
    lever_m = float(np.linalg.norm(lever - axis * float(axis @ lever)))
    gravity = float(np.linalg.norm(model.opt.gravity))
    return PendulumParameters(
        inertia_kg_m2=float(mass_matrix[0, 0]),
        damping_nm_s_rad=float(model.dof_damping[0]),
        gravity_torque_nm=float(model.body_subtreemass[body]) * gravity * lever_m,
    )


def pendulum_dynamics(parameters: PendulumParameters) -> casadi.Function:
    """The CasADi function ``f(x, τ) -> ẋ`` with ``x = [q, q̇]`` [rad, rad/s], τ [N·m]."""
    x, tau = casadi.SX.sym("x", 2), casadi.SX.sym("tau")
    p = parameters
    qdd = (tau - p.damping_nm_s_rad * x[1] - p.gravity_torque_nm * casadi.sin(x[0])) / (
        p.inertia_kg_m2
    )
    return casadi.Function("pendulum", [x, tau], [casadi.vertcat(x[1], qdd)], ["x", "tau"], ["xd"])


def rk4_step(dynamics: casadi.Function, x: Any, tau: Any, h_s: float) -> Any:
    """One classical Runge–Kutta step of length ``h_s`` with τ held (a zero-order hold)."""
    k1 = dynamics(x, tau)
    k2 = dynamics(x + h_s / 2 * k1, tau)
    k3 = dynamics(x + h_s / 2 * k2, tau)
    k4 = dynamics(x + h_s * k3, tau)
    return x + h_s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@dataclass(frozen=True)
class SwingUpWeights:
    """The cost's weights (see the module docstring).

    Attributes:
        angle: w_q, on 1 + cos q per node [1]. velocity: w_v, on q̇² per node [s²/rad²].
        torque: w_τ, on τ² per node [1/(N·m)²]. terminal_angle: w_N, on 1 + cos q_N.
        terminal_velocity: w_vN, on q̇_N² [s²/rad²].
    """

    angle: float = 1.0
    velocity: float = 0.01
    torque: float = 0.001
    terminal_angle: float = 20.0
    terminal_velocity: float = 0.5


class SwingUpSolution(NamedTuple):
    """One solve's outcome.

    Attributes:
        success: IPOPT reported convergence.
        status: IPOPT's return status (or the exception's text).
        iterations: IPOPT iterations (0 if it raised).
        x: Predicted states [q, q̇] at the N + 1 nodes, shape (N + 1, 2) [rad, rad/s].
        tau: Planned inputs, shape (N,) [N·m].
        solve_time_s: Wall time of the solve [s].
    """

    success: bool
    status: str
    iterations: int
    x: FloatArray
    tau: FloatArray
    solve_time_s: float


class SwingUpProblem:
    """The multiple-shooting NLP of the swing-up, set up once and solved for each new state.

    Args:
        parameters: The pendulum's dynamics. torque_limit_nm: τ_max [N·m], > 0.
        horizon_steps: N, nodes in the horizon (≥ 2). period_s: h, the node spacing [s].
        weights: The cost's weights. max_iterations: IPOPT's ``max_iter``.
    """

    def __init__(
        self,
        parameters: PendulumParameters,
        torque_limit_nm: float,
        horizon_steps: int,
        period_s: float,
        weights: SwingUpWeights | None = None,
        max_iterations: int = 200,
    ) -> None:
        if not (math.isfinite(torque_limit_nm) and torque_limit_nm > 0):
            raise LabError(f"torque_limit_nm must be > 0 N·m, got {torque_limit_nm}")
        if horizon_steps < 2:
            raise LabError(f"horizon_steps must be at least 2, got {horizon_steps}")
        if not (math.isfinite(period_s) and period_s > 0):
            raise LabError(f"period_s must be > 0 s, got {period_s}")
        self.parameters, self.torque_limit_nm = parameters, torque_limit_nm
        self.horizon_steps, self.period_s = horizon_steps, period_s
        self.weights = weights if weights is not None else SwingUpWeights()
        #: ``f(x, τ) -> ẋ`` (see :func:`pendulum_dynamics`).
        self.dynamics = pendulum_dynamics(parameters)
        #: The CasADi ``nlpsol`` (IPOPT) that :meth:`solve` calls.
        self.solver = self._build(max_iterations)
        n = horizon_steps
        self._lbx = np.concatenate([np.full(2 * (n + 1), -np.inf), np.full(n, -torque_limit_nm)])
        self._ubx = np.concatenate([np.full(2 * (n + 1), np.inf), np.full(n, torque_limit_nm)])

    def _build(self, max_iterations: int) -> casadi.Function:
        n, h, w = self.horizon_steps, self.period_s, self.weights
        dynamics = self.dynamics
        states = casadi.SX.sym("X", 2, n + 1)
        inputs = casadi.SX.sym("U", n)
        x0 = casadi.SX.sym("x0", 2)
        cost: Any = 0
        gaps = [states[:, 0] - x0]
        for k in range(n):
            q, qd = states[0, k], states[1, k]
            cost += w.angle * (1 + casadi.cos(q)) + w.velocity * qd**2 + w.torque * inputs[k] ** 2
            gaps.append(states[:, k + 1] - rk4_step(dynamics, states[:, k], inputs[k], h))
        cost += w.terminal_angle * (1 + casadi.cos(states[0, n])) + w.terminal_velocity * (
            states[1, n] ** 2
        )
        nlp: dict[str, Any] = {
            "x": casadi.vertcat(casadi.vec(states), inputs),
            "p": x0,
            "f": cost,
            "g": casadi.vertcat(*gaps),
        }
        options: dict[str, Any] = {
            "ipopt.print_level": 0,
            "ipopt.max_iter": max_iterations,
            "ipopt.sb": "yes",
            "print_time": False,
        }
        return casadi.nlpsol("swing_up", "ipopt", nlp, options)

    def solve(self, x0: FloatArray, guess_x: FloatArray, guess_tau: FloatArray) -> SwingUpSolution:
        """Solve from the state ``x0`` = [q, q̇], starting IPOPT at the guess (warm start).

        Never raises for a solver failure: an exception inside the solve is returned as an
        unsuccessful solution with the guess as its plan.
        """
        n = self.horizon_steps
        start = time.perf_counter()
        guess = np.concatenate([guess_x.reshape(-1), guess_tau])
        try:
            found = self.solver(x0=guess, p=x0, lbx=self._lbx, ubx=self._ubx, lbg=0.0, ubg=0.0)
            stats = self.solver.stats()
            z = np.asarray(found["x"], dtype=float).ravel()
            success, status = bool(stats["success"]), str(stats["return_status"])
            iterations = int(stats.get("iter_count", 0))
        except Exception as error:  # noqa: BLE001 - a failed solve is an outcome, not a crash
            z, success, status, iterations = guess, False, f"{type(error).__name__}: {error}", 0
        elapsed = time.perf_counter() - start
        x = z[: 2 * (n + 1)].reshape(n + 1, 2)
        tau = np.clip(z[2 * (n + 1) :], -self.torque_limit_nm, self.torque_limit_nm)
        return SwingUpSolution(success, status, iterations, x, tau, elapsed)


def shifted(
    x: FloatArray, tau: FloatArray, dynamics: casadi.Function, period_s: float
) -> tuple[FloatArray, FloatArray]:
    """The warm start for the next solve: the plan (states ``x``, inputs ``tau``) moved one
    node on, its last input repeated and its last state propagated one more step."""
    last = np.asarray(rk4_step(dynamics, x[-1], tau[-1], period_s), dtype=float).ravel()
    return np.vstack([x[1:], last]), np.append(tau[1:], tau[-1])


def initial_guess(x0: FloatArray, horizon_steps: int) -> tuple[FloatArray, FloatArray]:
    """A cold start: the angle interpolated from ``x0`` to the nearest upright (+π from a
    wrapped angle ≥ 0, −π below), zero torque. Hanging at rest with zero torque is a
    stationary point of the NLP (the cost's gradient vanishes there), so a guess at rest would
    keep IPOPT there; an infeasible guess is fine in multiple shooting."""
    q0, qd0 = float(x0[0]), float(x0[1])
    wrapped = math.remainder(q0, 2 * math.pi)
    target = q0 - wrapped + (math.pi if wrapped >= 0 else -math.pi)
    fractions = np.linspace(0.0, 1.0, horizon_steps + 1)
    q = q0 + (target - q0) * fractions
    qd = qd0 * (1 - fractions)
    return np.column_stack([q, qd]), np.zeros(horizon_steps)


class SwingUpMpc:
    """The swing-up NMPC as a :class:`~lab.controllers.base.Controller` called at 1 kHz.

    It solves at its own rate, every ``solve_every`` calls (a period of ``h = solve_every ·
    dt_s``), and holds the first input in between (zero-order hold). The simulation calls it
    synchronously, so a solve that takes longer than h makes the simulation wait for it.

    Signals (recorded every call): ``solved`` (1 on a call that solved), ``solve_time_s`` (that
    solve's wall time, 0 on other calls), ``fallback`` (1 on a solve that failed and fell back),
    ``iterations`` (IPOPT's, 0 on other calls), ``predicted_q`` (the current plan's angles at
    its N + 1 nodes [rad], spaced h from the instant of the solve that made it: after a
    fallback, the last successful one).

    Args:
        problem: The NLP. dt_s: The call period [s]. solve_every: Calls per MPC period.
    """

    def __init__(self, problem: SwingUpProblem, dt_s: float, solve_every: int) -> None:
        if solve_every < 1:
            raise LabError(f"solve_every must be at least 1 call, got {solve_every}")
        self.problem, self.dt_s, self.solve_every = problem, dt_s, solve_every
        n = problem.horizon_steps
        self.signals = (
            Signal("solved", "1", 1, "1 on a control period that ran a solve"),
            Signal("solve_time_s", "s", 1, "wall time of this period's solve (0 if none)"),
            Signal("fallback", "1", 1, "1 if this period's solve failed and fell back"),
            Signal("iterations", "1", 1, "IPOPT's iterations in this period's solve"),
            Signal("predicted_q", "rad", n + 1, "the current plan's angles at its nodes"),
        )
        self.reset()

    def reset(self) -> None:
        """Forget the plan: the next call cold-starts."""
        self._calls = 0
        self._plan: SwingUpSolution | None = None
        self._guess: tuple[FloatArray, FloatArray] | None = None
        self._tau_held = 0.0
        self._next_plan_index = 0
        self.fallbacks = 0
        self.last_status = ""

    @property
    def plan(self) -> SwingUpSolution | None:
        """The last successful solve's plan (None before the first)."""
        return self._plan

    def compute(self, observation: Observation) -> Command:
        solved = self._calls % self.solve_every == 0
        self._calls += 1
        record = [0.0, 0.0, 0.0]
        if solved:
            solution = self._solve(np.array([observation.q[0], observation.qd[0]]))
            record = [solution.solve_time_s, 0.0 if solution.success else 1.0, solution.iterations]
        plan = self._plan
        predicted = plan.x[:, 0] if plan is not None else np.zeros(self.problem.horizon_steps + 1)
        tau = self._tau_held
        signals: dict[str, SignalValue] = {
            "solved": 1.0 if solved else 0.0,
            "solve_time_s": record[0],
            "fallback": record[1],
            "iterations": float(record[2]),
            "predicted_q": predicted.copy(),
        }
        return Command(np.array([tau]), {"mpc": np.array([tau])}, signals)

    def _solve(self, x0: FloatArray) -> SwingUpSolution:
        problem = self.problem
        guess = self._guess if self._guess is not None else initial_guess(x0, problem.horizon_steps)
        solution = problem.solve(x0, *guess)
        self.last_status = solution.status
        if solution.success:
            self._plan, self._next_plan_index = solution, 1
            self._tau_held = float(solution.tau[0])
            self._guess = shifted(solution.x, solution.tau, problem.dynamics, problem.period_s)
        else:
            # Warm-start the next solve from the stale guess moved on, not from the failure.
            self._guess = shifted(*guess, problem.dynamics, problem.period_s)
            self.fallbacks += 1
            self._tau_held = self._fallback_input()
        return solution

    def _fallback_input(self) -> float:
        """The previous plan's next input (zero if there is none left)."""
        plan, k = self._plan, self._next_plan_index
        if plan is None or k >= len(plan.tau):
            return 0.0
        self._next_plan_index += 1
        return float(plan.tau[k])
