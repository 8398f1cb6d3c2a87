"""The MPC lesson on the real simulation: the limit LQR-clipped crosses and MPC keeps, the
bounds every applied input and predicted state respect, offset-free tracking, the horizon
sweep, the fallback on a failed solve, the 2-link arm, the live extras and the bad values."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
from typing import Any

import numpy as np
import pytest

from lab.cli import main
from lab.controllers.mpc import ClippedLqr, ModelPredictiveController
from lab.errors import LabError
from lab.lesson import LessonRun, run_lesson
from lab.plots import new_figure
from lab.plots.render import figure_to_rgb
from lab.sim.assets import load_model
from lab.trajectories import Quintic
from lessons.mpc import LESSON, Params, challenges, live
from lessons.mpc.metrics import (
    Metrics,
    horizon_sweep,
    outcome_of,
    solve_times_s,
)
from lessons.mpc.model import DISTURBANCE_TIME_S, STEP_TIME_S, build_simulation, controller_of

#: m g l of the joint (assets/joint.xml): the gravity torque's amplitude [N·m].
MGL_NM = 4.905


@pytest.fixture(scope="module")
def default_run() -> LessonRun[Params, Metrics]:
    return run_lesson(LESSON, Params())


@pytest.fixture(scope="module")
def sweep() -> Any:
    return horizon_sweep(Params(), 1.0)


def test_on_the_default_step_lqr_clipped_crosses_the_limit_and_mpc_does_not(
    default_run: LessonRun[Params, Metrics],
) -> None:
    traces, limit = default_run.metrics.comparison_traces, Params().angle_max_rad
    lqr_past = float(traces["lqr_clipped"].q[:, 0].max()) - limit
    mpc_past = float(traces["mpc"].q[:, 0].max()) - limit
    assert 0.3 < lqr_past < 0.36, f"the clipped LQR should pass the limit by ~0.33 rad: {lqr_past}"
    assert mpc_past < 0.0, f"MPC should stay inside the limit, is past it by {mpc_past} rad"
    comparison = default_run.metrics.comparison
    assert comparison["lqr_clipped"].max_angle_violation_rad == pytest.approx(lqr_past)
    assert comparison["mpc"].max_angle_violation_rad == 0.0
    assert default_run.metrics.outcome == comparison["mpc"], "the run is the MPC's"
    assert comparison["mpc"].closed_loop_cost < comparison["lqr_clipped"].closed_loop_cost, (
        "MPC minimises the cost under the limits: lower than the clipped LQR's"
    )


def test_every_applied_input_and_every_predicted_state_keeps_its_bound(
    default_run: LessonRun[Params, Metrics],
) -> None:
    params, trace = default_run.params, default_run.result.trace
    assert np.all(np.abs(trace.tau_command) <= params.torque_limit_nm + 1e-6), (
        "MPC commands no more than the torque limit (the motor never has to clip it)"
    )
    solved = np.isfinite(trace.signals["solve_time"][:, 0])
    predicted_q = trace.signals["predicted_q"][solved]
    predicted_tau = trace.signals["predicted_tau"][solved]
    # Within OSQP's tolerance (1e-4, 10× that for a "solved inaccurate" solve).
    assert np.all(np.abs(predicted_tau) <= params.torque_limit_nm + 1e-3)
    slack = trace.signals["angle_slack"][solved]
    # OSQP's tolerances (1e-4, relative to the largest entries, ~25 N·m) let a solution pass a
    # row's bound by a few mrad.
    assert np.all(np.abs(predicted_q) <= params.angle_max_rad + slack + 3e-3), (
        "every predicted angle within the bound plus the slack it took (to OSQP's tolerance)"
    )
    assert np.mean(slack[:, 0] > 1e-4) < 0.1, "the bound holds without slack at most instants"
    assert np.allclose(predicted_q[:, 0], trace.q_measured[solved, 0], atol=1e-6), (
        "x_0 is the measured state"
    )
    active = trace.signals["angle_bound_active"][solved, 0]
    assert active.any(), "the angle bound should be active while MPC brakes"


def test_both_controllers_end_on_the_target_under_the_constant_disturbance(
    default_run: LessonRun[Params, Metrics],
) -> None:
    params = default_run.params
    expected_torque = MGL_NM * math.sin(params.target_rad) - params.disturbance_nm
    for name, trace in default_run.metrics.comparison_traces.items():
        end = trace.t_s >= trace.t_s[-1] - 0.2
        error = abs(params.target_rad - float(trace.q[end, 0].mean()))
        assert error < 1e-5, f"{name}: offset-free, yet {error:.2e} rad off the target"
        assert float(trace.tau[end, 0].mean()) == pytest.approx(expected_torque, abs=1e-4), (
            f"{name}: at rest the motor holds m g l sin q minus the disturbance"
        )
        estimate = trace.signals["disturbance_estimate"][end, 0].mean()
        assert estimate == pytest.approx(params.disturbance_nm, abs=1e-3), (
            f"{name}: d̂ should settle on the {params.disturbance_nm} N·m load"
        )
        assert default_run.metrics.comparison[name].final_error_rad < 1e-5
    assert default_run.metrics.step.settled, "the step settles before the disturbance"
    assert STEP_TIME_S + default_run.metrics.step.settling_time_s < DISTURBANCE_TIME_S


def test_with_no_bound_active_mpc_in_the_simulation_runs_as_the_clipped_lqr() -> None:
    params = dataclasses.replace(
        Params(), target_rad=0.3, angle_max_rad=3.0, torque_limit_nm=40.0, r_torque=0.0
    )
    runs = {}
    for name in ("mpc", "lqr_clipped"):
        varied = dataclasses.replace(params, controller=name)
        runs[name] = build_simulation(LESSON.load_model(), varied).run(0.6).trace
    assert np.all(np.abs(runs["mpc"].tau) < 40.0 - 1.0), "no torque bound should be active"
    assert np.allclose(runs["mpc"].tau, runs["lqr_clipped"].tau, atol=1e-3), (
        "unconstrained MPC with the Riccati terminal cost applies the discrete LQR's input"
    )
    assert np.allclose(runs["mpc"].q, runs["lqr_clipped"].q, atol=1e-6)


def test_the_predictions_start_at_the_measured_angle_and_meet_what_happened_once_settled(
    default_run: LessonRun[Params, Metrics],
) -> None:
    metrics, trace = default_run.metrics, default_run.metrics.comparison_traces["mpc"]
    assert len(metrics.predictions) == 3
    for prediction in metrics.predictions:
        k = int(np.argmin(np.abs(trace.t_s - prediction.time_s)))
        assert prediction.predicted_rad[0] == pytest.approx(trace.q[k, 0], abs=1e-5)
        later = int(np.argmin(np.abs(trace.t_s - prediction.t_s[5])))
        assert prediction.actual_rad[5] == pytest.approx(trace.q[later, 0], abs=1e-12)
    assert metrics.prediction_errors_rad[-1] < 1e-3, (
        "near the target the linear prediction is what happens"
    )
    assert metrics.prediction_errors_rad[0] > metrics.prediction_errors_rad[-1], (
        "far from the linearisation point (and with the disturbance estimate still moving) the "
        "prediction is off more"
    )


def test_the_solve_times_and_iterations_are_read_from_the_trace(
    default_run: LessonRun[Params, Metrics],
) -> None:
    trace = default_run.result.trace
    times = solve_times_s(trace)
    assert times.size == 300, "3 s at 100 Hz"
    outcome = default_run.metrics.outcome
    assert outcome.solve_time_median_ms == pytest.approx(1e3 * np.median(times))
    assert outcome.solve_time_p99_ms == pytest.approx(1e3 * np.percentile(times, 99))
    assert outcome.fallbacks == 0
    solved = np.isfinite(trace.signals["solve_time"][:, 0])
    iterations = trace.signals["osqp_iterations"][solved, 0]
    braking = trace.signals["angle_bound_active"][solved, 0] > 0
    idle = ~braking & (trace.t_s[solved] > 1.0)
    assert np.median(iterations[braking]) > np.median(iterations[idle]), (
        "more ADMM iterations while the bounds are active than at rest"
    )
    assert np.all(trace.signals["osqp_status"][solved, 0] == 1), "every solve ended solved"


def test_the_horizon_sweep_keeps_the_cost_and_loses_the_limit_below_ten_steps(
    sweep: Any, default_run: LessonRun[Params, Metrics]
) -> None:
    by_n = {point.horizon_steps: point for point in sweep}
    lqr = default_run.metrics.comparison["lqr_clipped"].max_angle_violation_rad
    assert by_n[2].max_angle_violation_rad == pytest.approx(lqr, abs=2e-3), (
        "N = 2 sees the limit too late: it runs as the clipped LQR"
    )
    assert by_n[5].max_angle_violation_rad > 0.01
    for horizon in (10, 20, 40):
        assert by_n[horizon].max_angle_violation_rad == 0.0, f"N = {horizon} keeps the limit"
    costs = [by_n[horizon].closed_loop_cost for horizon in (10, 20, 40)]
    assert max(costs) / min(costs) < 1.001, f"N ≥ 10 leaves the cost alone: {costs}"


def test_a_solver_that_always_fails_falls_back_to_the_clipped_lqr_and_is_counted() -> None:
    params = Params()
    simulation = build_simulation(LESSON.load_model(), params)
    simulation.controller = controller_of(params, max_iter=1)
    result = simulation.run(0.5)
    controller = simulation.controller
    assert isinstance(controller, ModelPredictiveController)
    assert not result.diverged
    assert controller.fallbacks == 50, "every one of the 50 solves failed"
    assert outcome_of(params, result).fallbacks == 50, "the run reports each fallback"
    reference = build_simulation(LESSON.load_model(), params)
    reference.controller = controller_of(dataclasses.replace(params, controller="lqr_clipped"))
    assert isinstance(reference.controller, ClippedLqr)
    lqr_trace = reference.run(0.5).trace
    assert np.allclose(result.trace.tau, lqr_trace.tau), "the fallback is the clipped LQR input"


def test_a_torque_rate_limit_is_kept_by_both_controllers() -> None:
    params = dataclasses.replace(Params(), rate_limit=200.0)
    for name in ("mpc", "lqr_clipped"):
        varied = dataclasses.replace(params, controller=name)
        trace = build_simulation(LESSON.load_model(), varied).run(1.0).trace
        steps = np.abs(np.diff(trace.tau_command[::10, 0]))
        assert steps.max() <= 200.0 * 0.01 + 1e-6, f"{name}: a step of {steps.max()} N·m in 10 ms"


def test_without_an_angle_bound_mpc_still_overshoots_far_less_planning_its_braking(
    default_run: LessonRun[Params, Metrics],
) -> None:
    params = dataclasses.replace(Params(), angle_max_rad=3.0)
    overshoot = {}
    for name in ("mpc", "lqr_clipped"):
        varied = dataclasses.replace(params, controller=name)
        trace = build_simulation(LESSON.load_model(), varied).run(1.0).trace
        overshoot[name] = float(trace.q[:, 0].max()) - params.target_rad
        solved = np.isfinite(trace.signals["solve_time"][:, 0])
        if name == "mpc":
            assert not trace.signals["angle_bound_active"][solved].any(), "no angle bound active"
    assert 0.01 < overshoot["mpc"] < 0.05, f"MPC overshoots by ~0.03 rad: {overshoot['mpc']}"
    assert 0.3 < overshoot["lqr_clipped"] < 0.4, f"LQR by ~0.35 rad: {overshoot['lqr_clipped']}"
    default = default_run.result.trace
    assert float(default.q[:, 0].max()) < Params().angle_max_rad < Params().target_rad + 0.03, (
        "with the bound 0.02 rad above the target it is the bound that holds MPC"
    )


@pytest.fixture(scope="module")
def arm_runs() -> dict[float, LessonRun[Params, Metrics]]:
    return {
        limit: run_lesson(
            LESSON,
            dataclasses.replace(Params(), plant="arm2", angle_max_rad=limit),
            duration_s=1.2,
        )
        for limit in (1.22, 1.3)
    }


def test_on_the_2_link_arm_mpc_keeps_a_limit_with_margin_the_clipped_lqr_crosses(
    arm_runs: dict[float, LessonRun[Params, Metrics]],
) -> None:
    for limit, run in arm_runs.items():
        traces, comparison = run.metrics.comparison_traces, run.metrics.comparison
        assert traces["mpc"].q.shape[1] == 2, "the arm's own model runs"
        for trace in traces.values():
            assert np.all(np.abs(trace.tau_command) <= run.params.torque_limit_nm + 1e-6)
        assert abs(float(traces["mpc"].q[-1, 1])) < 0.01, "the elbow is held straight"
        assert comparison["lqr_clipped"].max_angle_violation_rad > 0.05, f"limit {limit}"
    tight, loose = arm_runs[1.22].metrics.comparison, arm_runs[1.3].metrics.comparison
    assert tight["mpc"].max_angle_violation_rad < 0.03, "at most ~0.02 rad with 0.02 of margin"
    assert 0.12 < tight["lqr_clipped"].max_angle_violation_rad < 0.18, "~0.15 rad"
    assert loose["mpc"].max_angle_violation_rad == 0.0, "MPC keeps a limit 0.1 rad away"
    assert 0.05 < loose["lqr_clipped"].max_angle_violation_rad < 0.09, "~0.07 rad"


def test_the_challenges_pass_on_the_settings_the_narrative_gives(
    default_run: LessonRun[Params, Metrics],
) -> None:
    passed = {c.name: c.passed for c in default_run.challenges}
    assert passed["brake_in_time"] and passed["offset_free"]
    assert not passed["tame_lqr"], "tame_lqr needs the clipped LQR"
    cases = {
        "tame_lqr": dict(controller="lqr_clipped", q_velocity=0.5),
        "short_horizon": dict(horizon_steps=8.0, q_velocity=0.0),
    }
    for name, change in cases.items():
        run = run_lesson(LESSON, dataclasses.replace(Params(), **change), duration_s=1.2)
        assert {c.name: c.passed for c in run.challenges}[name], f"{name} with {change}"
    lqr = run_lesson(LESSON, dataclasses.replace(Params(), controller="lqr_clipped"), 1.2)
    assert not {c.name: c.passed for c in lqr.challenges}["tame_lqr"], "the default LQR crosses"


def test_the_real_time_challenge_reads_the_p99_against_the_period(
    default_run: LessonRun[Params, Metrics],
) -> None:
    metrics = default_run.metrics
    params = dataclasses.replace(default_run.params, horizon_steps=60.0)
    outcome = metrics.comparison["mpc"]._replace(solve_time_p99_ms=1.0)
    quick = dataclasses.replace(metrics, comparison={**metrics.comparison, "mpc": outcome})
    slow = dataclasses.replace(
        metrics, comparison={**metrics.comparison, "mpc": outcome._replace(solve_time_p99_ms=12.0)}
    )
    check = next(c for c in challenges.CHALLENGES if c.name == "real_time").check
    assert check(params, quick) and not check(params, slow)
    assert not check(default_run.params, quick), "N = 30 is too short for it"


def test_the_live_view_draws_the_limit_at_its_angle_and_the_predicted_tool_path() -> None:
    params = Params()
    simulation = build_simulation(LESSON.load_model(), params)
    simulation.run(0.2)
    paths = {path.name: path for path in live.scene_paths(simulation)}
    assert set(paths) == {"limit +", "limit −", "predicted"}
    for name, sign in (("limit +", 1.0), ("limit −", -1.0)):
        start, end = paths[name].points_m
        # q = 0 hangs down; q about +y turns the tip towards −x (assets/joint.xml).
        limit = sign * params.angle_max_rad
        expected = np.array([-math.sin(limit), 0.0, -math.cos(limit)])
        direction = (end - start) / np.linalg.norm(end - start)
        assert np.allclose(direction, expected, atol=1e-9), f"{name} points along ±limit"
    predicted = paths["predicted"].points_m
    controller = simulation.controller
    assert isinstance(controller, ModelPredictiveController) and controller.solution is not None
    assert len(predicted) == 31, "x_0 … x_N, N = 30"
    q0 = float(controller.solution.x[0, 0] + controller.design.plant.q0[0])
    assert np.allclose(predicted[0], [-0.5 * math.sin(q0), 0.0, 1.0 - 0.5 * math.cos(q0)])
    assert live.scene_paths(simulation)[0] is paths["limit +"], "the limit is drawn once"
    sample = LESSON.scope.sample(simulation)
    assert len(sample) == len(LESSON.scope.series)
    assert sample[2] == pytest.approx(math.degrees(params.angle_max_rad))
    assert sample[4:] == (params.torque_limit_nm, -params.torque_limit_nm)


def test_a_live_change_swaps_the_controller_and_keeps_the_arm_running() -> None:
    simulation = build_simulation(LESSON.load_model(), Params())
    simulation.run(0.3)
    changed = dataclasses.replace(Params(), horizon_steps=12.0, plant="arm2")
    LESSON.apply_params(simulation, changed)
    controller = simulation.controller
    assert isinstance(controller, ModelPredictiveController)
    assert controller.design.horizon_steps == 12
    assert controller.design.n_joints == 1, "the simulation keeps its plant (a tab is rebuilt)"
    assert not simulation.run(0.2).diverged
    assert LESSON.new_step is not None
    LESSON.new_step(simulation, changed)
    assert simulation.reference.position_rad(simulation.time_s + 1.0)[0] == 0.0


def test_the_report_draws_both_controllers_and_the_sweep(
    default_run: LessonRun[Params, Metrics], sweep: Any
) -> None:
    figure = new_figure()
    LESSON.draw_report(figure, default_run)
    assert len(figure.axes) == 4, "angle, torque, solve time, and the sweep's empty panel"
    with_sweep = dataclasses.replace(
        default_run, metrics=dataclasses.replace(default_run.metrics, horizon_sweep=sweep)
    )
    LESSON.draw_report(figure, with_sweep)
    pixels = figure_to_rgb(figure)
    assert np.count_nonzero(np.any(pixels < 200, axis=2)) > 5000
    assert len(figure.axes) == 5, "angle, torque, solve time, sweep and its twin axis"


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("horizon_steps=2.5", "horizon_steps must be a whole number"),
        ("torque_limit_nm=3", "more than the torque limit"),
        ("plant=arm3", "plant"),
    ],
)
def test_bad_values_exit_2_with_one_line_naming_the_value(setting: str, message: str) -> None:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["run", "mpc", "--json", "--set", setting, "--set", "horizon_sweep=false"])
    lines = err.getvalue().strip().splitlines()
    assert code == 2 and len(lines) == 1, err.getvalue()
    assert message in lines[0]


def test_a_fractional_horizon_is_a_lab_error() -> None:
    with pytest.raises(LabError, match="2.5"):
        build_simulation(load_model("joint.xml"), dataclasses.replace(Params(), horizon_steps=2.5))


def test_with_a_preview_of_a_quintic_mpc_follows_it_closer_than_holding_its_set_point() -> None:
    params = dataclasses.replace(Params(), angle_max_rad=3.0, disturbance_nm=0.0)
    quintic = Quintic(np.array([0.0]), np.array([1.2]), duration_s=0.8, start_time_s=0.1)
    errors = {}
    for name, preview in (("preview", quintic), ("set-point", None)):
        simulation = build_simulation(LESSON.load_model(), params)
        design = controller_of(params).design
        simulation.controller = ModelPredictiveController(design, 1e-3, preview=preview)
        simulation.reference = quintic
        trace = simulation.run(1.2).trace
        errors[name] = float(np.sqrt(np.mean((trace.q_ref[:, 0] - trace.q[:, 0]) ** 2)))
    assert errors["preview"] < 0.05 * errors["set-point"], (
        f"seeing the trajectory ahead should cut the RMS error: {errors}"
    )
    controller = ModelPredictiveController(controller_of(params).design, 1e-3, preview=quintic)
    path = controller.reference_path(0.5, np.zeros(1))
    assert path is not None
    x_ref, u_ref = path
    times = 0.5 + 0.01 * np.arange(31)
    expected = [quintic.position_rad(t)[0] for t in times]
    assert np.allclose(x_ref[:, 0] + controller.design.plant.q0[0], expected)
    A, B = controller.design.A, controller.design.B
    assert np.allclose(x_ref[1:], x_ref[:-1] @ A.T + u_ref @ B.T, atol=1e-4), (
        "u_ref makes the model follow x_ref (to what B's range allows)"
    )


def test_the_lessons_quintic_reference_is_previewed_by_mpc_and_tracked_closer_than_by_lqr() -> None:
    params = dataclasses.replace(Params(), reference="quintic", disturbance_nm=0.0)
    errors = {}
    for name in ("mpc", "lqr_clipped"):
        simulation = build_simulation(
            LESSON.load_model(), dataclasses.replace(params, controller=name)
        )
        assert isinstance(simulation.reference, Quintic)
        if name == "mpc":
            controller = simulation.controller
            assert isinstance(controller, ModelPredictiveController)
            assert controller.preview is simulation.reference
        trace = simulation.run(1.0).trace
        errors[name] = float(np.max(np.abs(trace.q_ref[:, 0] - trace.q[:, 0])))
    assert errors["mpc"] < 0.05 * errors["lqr_clipped"], f"over twenty times closer: {errors}"
    assert 0.08 < errors["lqr_clipped"] < 0.13, "the clipped LQR lags by ~0.1 rad at the worst"
    LESSON.new_step(simulation, params)  # type: ignore[misc]
    assert isinstance(simulation.reference, Quintic), "the new step is a quintic too"
