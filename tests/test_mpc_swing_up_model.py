"""The swing-up NMPC's parts (lab.controllers.nmpc and lessons.mpc_swing_up.analysis): the model
is MuJoCo's, the shooting step is the ODE's, the NLP keeps its constraints, a failed solve falls
back, and the counts the lesson reports match closed forms."""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
import pytest
import scipy.integrate
import scipy.optimize

from lab.controllers.base import Command, Observation
from lab.controllers.nmpc import (
    PendulumParameters,
    SwingUpMpc,
    SwingUpProblem,
    initial_guess,
    pendulum_dynamics,
    pendulum_parameters,
    rk4_step,
    shifted,
)
from lab.errors import LabError
from lab.sim import Simulation, SimulationConfig, StepReference, load_model
from lessons.mpc_swing_up.analysis import (
    arrival,
    direct_lift_angle_rad,
    solve_times,
    swing_count,
)

PERIOD_S = 0.05


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model("joint.xml")


@pytest.fixture(scope="module")
def parameters(model: mujoco.MjModel) -> PendulumParameters:
    return pendulum_parameters(model)


def _mujoco_acceleration(model: mujoco.MjModel, q: float, qd: float, tau: float) -> float:
    data = mujoco.MjData(model)
    data.qpos[0], data.qvel[0], data.ctrl[0] = q, qd, tau
    mujoco.mj_forward(model, data)
    return float(data.qacc[0])


def test_the_parameters_are_mujocos_inertia_damping_and_gravity_torque(
    model: mujoco.MjModel, parameters: PendulumParameters
) -> None:
    link = model.body("link").id
    # Independently: the parallel-axis theorem on the body's own inertia and centre of mass.
    mass = float(model.body_mass[link])
    lever = float(np.linalg.norm(model.body_ipos[link]))
    inertia = float(model.body_inertia[link][1]) + mass * lever**2
    assert parameters.inertia_kg_m2 == pytest.approx(inertia, rel=1e-9)
    data = mujoco.MjData(model)
    data.qpos[0] = math.pi / 2  # horizontal: gravity's torque is m g l
    mujoco.mj_forward(model, data)
    assert parameters.gravity_torque_nm == pytest.approx(float(data.qfrc_bias[0]), rel=1e-9)
    data.qpos[0], data.qvel[0] = 0.0, 1.0
    mujoco.mj_forward(model, data)
    assert parameters.damping_nm_s_rad == pytest.approx(-float(data.qfrc_passive[0]), rel=1e-9)


def test_the_parameters_follow_a_changed_model_rather_than_typed_in_numbers(
    model: mujoco.MjModel,
) -> None:
    heavier = copy.deepcopy(model)
    heavier.body_mass[heavier.body("link").id] *= 2.0
    heavier.dof_damping[0] = 0.3
    mujoco.mj_setConst(heavier, mujoco.MjData(heavier))
    changed = pendulum_parameters(heavier)
    nominal = pendulum_parameters(model)
    assert changed.gravity_torque_nm == pytest.approx(2 * nominal.gravity_torque_nm, rel=1e-9)
    assert changed.damping_nm_s_rad == pytest.approx(0.3)


def test_the_casadi_dynamics_match_mujocos_forward_accelerations_at_random_states(
    model: mujoco.MjModel, parameters: PendulumParameters
) -> None:
    dynamics = pendulum_dynamics(parameters)
    rng = np.random.default_rng(14)
    for q, qd, tau in zip(
        rng.uniform(-2 * np.pi, 2 * np.pi, 20),
        rng.uniform(-10, 10, 20),
        rng.uniform(-5, 5, 20),
        strict=True,
    ):
        xd = np.asarray(dynamics([q, qd], tau), dtype=float).ravel()
        expected = _mujoco_acceleration(model, q, qd, tau)
        assert xd[0] == pytest.approx(qd)
        assert xd[1] == pytest.approx(expected, rel=1e-9, abs=1e-9), (
            f"q̈ at q={q:.2f}, q̇={qd:.2f}, τ={tau:.2f}: CasADi {xd[1]}, MuJoCo {expected}"
        )


def test_one_rk4_step_agrees_with_scipys_integration_of_the_same_ode(
    parameters: PendulumParameters,
) -> None:
    dynamics = pendulum_dynamics(parameters)
    x0, tau = np.array([2.0, -3.0]), 1.7

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.asarray(dynamics(x, tau), dtype=float).ravel()

    exact = scipy.integrate.solve_ivp(rhs, (0, PERIOD_S), x0, rtol=1e-11, atol=1e-12).y[:, -1]
    step = np.asarray(rk4_step(dynamics, x0, tau, PERIOD_S), dtype=float).ravel()
    assert np.allclose(step, exact, atol=1e-5), f"RK4 {step} vs solve_ivp {exact}"


@pytest.fixture(scope="module")
def problem(parameters: PendulumParameters) -> SwingUpProblem:
    return SwingUpProblem(parameters, 2.5, 30, PERIOD_S)


def test_a_solution_keeps_the_torque_limit_and_its_nodes_follow_the_dynamics(
    problem: SwingUpProblem, parameters: PendulumParameters
) -> None:
    x0 = np.array([0.4, 1.5])
    solution = problem.solve(x0, *initial_guess(x0, problem.horizon_steps))
    assert solution.success, solution.status
    assert np.all(np.abs(solution.tau) <= 2.5 + 1e-9), f"|τ| up to {np.abs(solution.tau).max()}"
    assert np.allclose(solution.x[0], x0, atol=1e-8)
    dynamics = pendulum_dynamics(parameters)
    for k in range(problem.horizon_steps):
        tau = float(solution.tau[k])

        def rhs(_t: float, x: np.ndarray, tau: float = tau) -> np.ndarray:
            return np.asarray(dynamics(x, tau), dtype=float).ravel()

        exact = scipy.integrate.solve_ivp(rhs, (0, PERIOD_S), solution.x[k], rtol=1e-10).y[:, -1]
        assert np.allclose(solution.x[k + 1], exact, atol=1e-4), f"node {k + 1}"


def test_ipopt_prints_nothing_while_it_solves(
    parameters: PendulumParameters, capfd: pytest.CaptureFixture[str]
) -> None:
    quiet = SwingUpProblem(parameters, 2.5, 10, PERIOD_S)
    x0 = np.array([0.2, 0.0])
    assert quiet.solve(x0, *initial_guess(x0, 10)).success
    out, err = capfd.readouterr()
    assert out == "" and err == "", f"IPOPT printed: {out[:200]!r} {err[:200]!r}"


def test_the_warm_start_from_the_shifted_plan_needs_fewer_iterations_than_a_cold_start(
    problem: SwingUpProblem,
) -> None:
    x0 = np.array([0.3, 1.0])
    first = problem.solve(x0, *initial_guess(x0, problem.horizon_steps))
    x1 = first.x[1]
    warm = problem.solve(x1, *shifted(first.x, first.tau, problem.dynamics, PERIOD_S))
    cold = problem.solve(x1, *initial_guess(x1, problem.horizon_steps))
    assert warm.success and cold.success
    assert warm.iterations < cold.iterations, (
        f"warm start {warm.iterations} iterations, cold {cold.iterations}"
    )


def test_a_cold_start_does_not_sit_at_the_stationary_point_of_hanging_still() -> None:
    x, tau = initial_guess(np.array([0.0, 0.0]), 10)
    assert x[0, 0] == 0.0 and x[-1, 0] == pytest.approx(math.pi)
    assert np.all(tau == 0.0)
    x, _ = initial_guess(np.array([-0.5, 0.0]), 10)
    assert x[-1, 0] == pytest.approx(-math.pi), "below zero, the nearest upright is −π"


def _observation(t_s: float, q: float = 0.0, qd: float = 0.0) -> Observation:
    return Observation(t_s, np.array([q]), np.array([qd]), np.array([math.pi]), np.zeros(1))


def test_an_injected_solver_exception_falls_back_to_the_previous_plan_and_is_counted(
    parameters: PendulumParameters,
) -> None:
    problem = SwingUpProblem(parameters, 2.5, 20, PERIOD_S)
    controller = SwingUpMpc(problem, 0.001, 50)
    first = controller.compute(_observation(0.0, 0.1))
    plan = controller.plan
    assert plan is not None and controller.fallbacks == 0

    def broken(**_: object) -> None:
        raise RuntimeError("injected solver failure")

    problem.solver = broken  # type: ignore[assignment]
    commands: list[Command] = [
        controller.compute(_observation(k * 0.001, 0.1)) for k in range(1, 51)
    ]
    failed = commands[-1]
    assert controller.fallbacks == 1
    assert "RuntimeError: injected solver failure" in controller.last_status
    assert failed.signals["fallback"] == 1.0 and failed.signals["solved"] == 1.0
    assert float(failed.tau[0]) == pytest.approx(float(plan.tau[1])), (
        "the fallback is the previous plan's next torque"
    )
    assert all(float(c.tau[0]) == float(first.tau[0]) for c in commands[:-1]), "held (ZOH)"


def test_iteration_limit_is_a_failed_solve_that_falls_back_inside_a_running_simulation(
    model: mujoco.MjModel, parameters: PendulumParameters
) -> None:
    problem = SwingUpProblem(parameters, 2.5, 20, PERIOD_S, max_iterations=1)
    controller = SwingUpMpc(problem, 0.001, 50)
    simulation = Simulation(
        model, controller, StepReference.constant(math.pi), SimulationConfig(torque_limit_nm=2.5)
    )
    result = simulation.run(0.5)
    assert not result.diverged
    solved = result.trace.signals["solved"][:, 0] > 0
    assert np.count_nonzero(solved) == 10
    assert controller.fallbacks == 10 and "Maximum_Iterations_Exceeded" in controller.last_status
    assert np.all(result.trace.signals["fallback"][solved, 0] == 1.0)
    assert np.all(result.trace.tau[:, 0] == 0.0), "no plan ever succeeded: the fallback is 0 N·m"


def test_bad_problem_settings_are_refused_naming_the_value(
    parameters: PendulumParameters,
) -> None:
    with pytest.raises(LabError, match="torque_limit_nm must be > 0 N·m, got 0"):
        SwingUpProblem(parameters, 0.0, 20, PERIOD_S)
    with pytest.raises(LabError, match="horizon_steps must be at least 2, got 1"):
        SwingUpProblem(parameters, 1.0, 1, PERIOD_S)


def test_a_swing_is_one_reversal_of_the_velocity_as_a_cosine_has_two_per_period() -> None:
    t = np.arange(0.0, 3.0, 0.001)
    frequency_hz = 2.0
    # cos(2π f t) for T = 3 s at f = 2 Hz crosses zero at t = 1/(4f) + k/(2f): 2 f T = 12 times.
    assert swing_count(np.cos(2 * np.pi * frequency_hz * t)) == 12
    rng = np.random.default_rng(0)
    assert swing_count(0.01 * rng.standard_normal(1000)) == 0, "jitter inside the dead band"


def test_arrival_is_the_start_of_the_final_stay_upright_and_needs_a_hold() -> None:
    t = np.arange(0.0, 3.0, 0.001)
    q = np.where(t < 1.2, 0.0, -math.pi + 0.05)
    found = arrival(t, q)
    assert found.reached and found.time_s == pytest.approx(1.2, abs=1e-3)
    short = arrival(t, np.where(t < 2.8, 0.0, math.pi))
    assert not short.reached and math.isnan(short.time_s)


def test_solve_times_count_the_solves_longer_than_the_period() -> None:
    times = solve_times(np.array([0.01, 0.02, 0.06, 0.03]), 0.05, fallbacks=1)
    assert times.overruns == 1 and times.max_ms == pytest.approx(60.0)
    assert times.median_ms == pytest.approx(25.0) and times.period_ms == pytest.approx(50.0)


def test_a_constant_torque_lifts_the_undamped_link_as_far_as_the_energy_balance_says(
    model: mujoco.MjModel, parameters: PendulumParameters
) -> None:
    undamped = copy.deepcopy(model)
    undamped.dof_damping[0] = 0.0
    undamped.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    data = mujoco.MjData(undamped)
    torque = 2.5
    data.ctrl[0] = torque
    highest = 0.0
    for _ in range(3000):
        mujoco.mj_step(undamped, data)
        highest = max(highest, float(data.qpos[0]))
    predicted = direct_lift_angle_rad(torque, parameters.gravity_torque_nm)
    assert highest == pytest.approx(predicted, rel=2e-3), (
        f"MuJoCo lifts to {highest:.4f} rad, τ q = m g l (1 − cos q) says {predicted:.4f}"
    )
    assert math.degrees(predicted) == pytest.approx(65.0, abs=0.5), "the narrative's 65°"


def test_past_the_tangent_ratio_a_constant_torque_takes_the_link_over_the_top() -> None:
    # The line τq/(mgl) touches 1 − cos q where tan(q/2) = q: at the ratio sin q ≈ 0.7246.
    half = scipy.optimize.brentq(lambda x: math.tan(x) - 2 * x, 1.0, 1.5)
    ratio = math.sin(2 * half)
    assert ratio == pytest.approx(0.7246, abs=1e-4)
    assert math.isfinite(direct_lift_angle_rad(ratio - 1e-3, 1.0))
    assert math.isinf(direct_lift_angle_rad(ratio + 1e-3, 1.0))
