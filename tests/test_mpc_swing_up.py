"""The swing-up lesson on the real simulation: it reaches upright in the stated time and swings,
a lower limit needs more swings (and a longer horizon), a too short horizon fails with a clear
message, the predictions are what then happens, and the JSON and CLI keep their interface."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
from typing import Any

import numpy as np
import pytest

from lab.cli import main
from lab.controllers.nmpc import SwingUpMpc
from lab.lesson import LessonRun, run_lesson
from lessons import LESSONS
from lessons.mpc_swing_up import (
    LESSON,
    Metrics,
    Params,
    apply_params,
    build_simulation,
    period_s,
)
from lessons.mpc_swing_up.analysis import UPRIGHT_TOLERANCE_RAD, distance_from_upright_rad

#: The narrative's figures: the defaults go up after one swing in about 2 s, 2 N·m needs two
#: swings, 1.5 N·m needs a 60-step horizon and then three.
DEFAULT_SWINGS = 1
DEFAULT_UPRIGHT_WITHIN_S = (1.5, 2.5)
LOWER_LIMIT_NM, LOWER_LIMIT_SWINGS = 2.0, 2
LOW_LIMIT_NM = 1.5
LONG_HORIZON_SWINGS = 3
LONG_HORIZON_STEPS = 60.0
ABOVE_GRAVITY_NM = 6.0


@pytest.fixture(scope="module")
def default_run() -> LessonRun[Params, Metrics]:
    return run_lesson(LESSON, Params())


@pytest.fixture(scope="module")
def low_limit_run() -> LessonRun[Params, Metrics]:
    """The low limit with the default (2 s) horizon: the narrative says it gets stuck."""
    return run_lesson(LESSON, Params(torque_limit_nm=LOW_LIMIT_NM), duration_s=4.0)


@pytest.fixture(scope="module")
def long_horizon_run() -> LessonRun[Params, Metrics]:
    params = Params(torque_limit_nm=LOW_LIMIT_NM, horizon_steps=LONG_HORIZON_STEPS)
    return run_lesson(LESSON, params, duration_s=5.0)


def test_the_lesson_is_registered_after_computed_torque_arm7() -> None:
    names = list(LESSONS)
    assert names.index("mpc_swing_up") > names.index("computed_torque_arm7")


def test_the_motor_cannot_lift_the_link_directly_at_the_default_limit(
    default_run: LessonRun[Params, Metrics],
) -> None:
    metrics = default_run.metrics
    assert Params().torque_limit_nm < metrics.gravity_torque_nm, "τ_max < m g l"
    assert metrics.direct_lift_angle_rad < math.pi / 2


def test_the_default_swings_up_within_the_stated_time_after_one_swing(
    default_run: LessonRun[Params, Metrics],
) -> None:
    metrics, trace = default_run.metrics, default_run.result.trace
    assert not default_run.diverged
    assert metrics.reached_upright, metrics.message
    low, high = DEFAULT_UPRIGHT_WITHIN_S
    assert low <= metrics.time_to_upright_s <= high, f"upright at {metrics.time_to_upright_s} s"
    assert metrics.swings == DEFAULT_SWINGS, f"{metrics.swings} swings"
    after = trace.t_s >= metrics.time_to_upright_s
    assert np.all(distance_from_upright_rad(trace.q[after, 0]) < UPRIGHT_TOLERANCE_RAD)
    assert metrics.step.settled, "held upright to the end"
    assert "upright after" in metrics.message


def test_every_applied_and_planned_torque_keeps_the_limit(
    default_run: LessonRun[Params, Metrics],
) -> None:
    trace, limit = default_run.result.trace, Params().torque_limit_nm
    assert np.max(np.abs(trace.tau_command)) <= limit + 1e-9
    assert default_run.metrics.max_abs_torque_nm == pytest.approx(limit), "it pushes at the limit"


def test_the_torque_is_held_between_solves_at_the_mpc_rate(
    default_run: LessonRun[Params, Metrics],
) -> None:
    trace = default_run.result.trace
    solved = trace.signals["solved"][:, 0] > 0
    assert np.count_nonzero(solved) == round(LESSON.duration_s / period_s(Params()))
    changes = np.flatnonzero(np.diff(trace.tau_command[:, 0]) != 0) + 1
    assert np.all(solved[changes]), "the command changes only at a solve (zero-order hold)"


def test_the_prediction_is_what_then_happens_on_the_physics(
    default_run: LessonRun[Params, Metrics],
) -> None:
    trace = default_run.result.trace
    steps = round(period_s(Params()) * 1000)
    for k in np.flatnonzero(trace.signals["solved"][:, 0] > 0)[5:25:5]:
        predicted = trace.signals["predicted_q"][k]
        if trace.signals["fallback"][k, 0]:
            continue
        actual = trace.q[k + steps, 0]
        assert predicted[1] == pytest.approx(actual, abs=2e-3), (
            f"at {trace.t_s[k]:.2f} s the plan said {predicted[1]:.4f} rad one period on, "
            f"the physics went to {actual:.4f}"
        )


def test_the_solve_times_reported_are_those_of_the_trace(
    default_run: LessonRun[Params, Metrics],
) -> None:
    trace, solve = default_run.result.trace, default_run.metrics.solve
    solved = trace.signals["solved"][:, 0] > 0
    times_ms = 1000 * trace.signals["solve_time_s"][solved, 0]
    assert solve.median_ms == pytest.approx(float(np.median(times_ms)))
    assert solve.max_ms == pytest.approx(float(times_ms.max()))
    assert solve.median_ms <= solve.p99_ms <= solve.max_ms
    assert solve.overruns == int(np.count_nonzero(times_ms > solve.period_ms))
    assert solve.fallbacks == 0 and solve.period_ms == pytest.approx(50.0)


def test_a_limit_below_what_the_horizon_can_do_fails_with_a_clear_message(
    low_limit_run: LessonRun[Params, Metrics],
) -> None:
    metrics = low_limit_run.metrics
    assert not low_limit_run.diverged, "failing to swing up is an outcome, not a divergence"
    assert not metrics.reached_upright and math.isnan(metrics.time_to_upright_s)
    assert metrics.message.startswith("did not reach upright")
    assert "lengthen the horizon or raise the torque limit" in metrics.message
    highest = math.degrees(float(np.max(np.abs(low_limit_run.result.trace.q[:, 0]))))
    assert f"(highest: {highest:.0f}°)" in metrics.message
    summary = low_limit_run.as_json()
    assert summary["reached_upright"] is False and summary["time_to_upright_s"] is None


def test_a_lower_limit_on_the_same_horizon_needs_more_swings(
    default_run: LessonRun[Params, Metrics],
) -> None:
    lower = run_lesson(LESSON, Params(torque_limit_nm=LOWER_LIMIT_NM), duration_s=4.0).metrics
    assert lower.reached_upright, lower.message
    assert lower.swings == LOWER_LIMIT_SWINGS > default_run.metrics.swings, (
        f"τ_max {LOWER_LIMIT_NM} N·m: {lower.swings} swings; "
        f"{Params().torque_limit_nm} N·m: {default_run.metrics.swings}"
    )
    assert lower.time_to_upright_s > default_run.metrics.time_to_upright_s


def test_a_longer_horizon_swings_the_weaker_motor_up_with_more_swings(
    default_run: LessonRun[Params, Metrics], long_horizon_run: LessonRun[Params, Metrics]
) -> None:
    weak = long_horizon_run.metrics
    assert weak.reached_upright, weak.message
    assert weak.swings == LONG_HORIZON_SWINGS > default_run.metrics.swings, (
        f"τ_max {LOW_LIMIT_NM} N·m: {weak.swings} swings; default: {default_run.metrics.swings}"
    )
    assert weak.time_to_upright_s > default_run.metrics.time_to_upright_s
    assert (
        long_horizon_run.challenges[0].name == "low_torque"
        and long_horizon_run.challenges[0].passed
    )


def test_a_motor_stronger_than_gravity_goes_straight_up_without_a_swing() -> None:
    run = run_lesson(LESSON, Params(torque_limit_nm=ABOVE_GRAVITY_NM), duration_s=2.0)
    assert run.metrics.gravity_torque_nm < ABOVE_GRAVITY_NM
    assert run.metrics.reached_upright and run.metrics.swings == 0, run.metrics.message


def test_new_parameters_give_the_live_simulation_a_new_nmpc_and_limit() -> None:
    params = Params()
    simulation = build_simulation(LESSON.load_model(), params)
    simulation.run(0.2)
    changed = dataclasses.replace(params, torque_limit_nm=1.0, horizon_steps=12.0, mpc_rate_hz=40)
    apply_params(simulation, changed)
    controller = simulation.controller
    assert isinstance(controller, SwingUpMpc)
    assert controller.problem.horizon_steps == 12 and controller.solve_every == 25
    assert controller.problem.torque_limit_nm == 1.0 and simulation.config.torque_limit_nm == 1.0
    simulation.run(0.2)
    assert np.max(np.abs(simulation.recorder.trace().tau[-200:, 0])) <= 1.0 + 1e-9


def test_a_solver_that_fails_inside_the_lesson_falls_back_and_the_run_reports_it() -> None:
    params = Params()
    simulation = build_simulation(LESSON.load_model(), params)
    controller = simulation.controller
    assert isinstance(controller, SwingUpMpc)

    def broken(**_: object) -> None:
        raise RuntimeError("injected")

    controller.problem.solver = broken  # type: ignore[assignment]
    result = simulation.run(0.5)
    metrics = LESSON.measure(params, result)
    assert not result.diverged
    assert metrics.solve.fallbacks == metrics.solve.solves == 10
    assert metrics.message.endswith("; 10 solve(s) failed and fell back")
    assert np.all(result.trace.tau[:, 0] == 0.0), "with no plan, the fallback is zero torque"


def _cli(*arguments: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(arguments))
    return code, out.getvalue(), err.getvalue()


def test_run_json_gives_the_swing_up_keys() -> None:
    code, out, _ = _cli("run", "mpc_swing_up", "--json", "--set", "torque_limit_nm=6")
    assert code == 0
    summary: dict[str, Any] = json.loads(out)
    for key in (
        "reached_upright",
        "time_to_upright_s",
        "swings",
        "solve_time_median_ms",
        "solve_time_p99_ms",
        "solve_time_max_ms",
        "mpc_period_ms",
        "fallbacks",
        "overruns",
        "challenges",
        "diverged",
    ):
        assert key in summary, f"missing {key}"
    assert isinstance(summary["reached_upright"], bool) and isinstance(summary["swings"], int)


@pytest.mark.parametrize(
    ("setting", "named"),
    [("torque_limit_nm=0.1", "torque_limit_nm"), ("horizon_steps=500", "horizon_steps")],
)
def test_bad_values_exit_2_with_one_line_naming_the_parameter(setting: str, named: str) -> None:
    code, _, err = _cli("run", "mpc_swing_up", "--json", "--set", setting)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], err


@pytest.mark.parametrize(
    ("q_deg", "upright_deg"),
    [(10.0, 180.0), (179.0, 180.0), (-10.0, -180.0), (-200.0, -180.0), (400.0, 540.0)],
)
def test_the_scope_shows_the_upright_the_link_is_nearest_to(
    q_deg: float, upright_deg: float
) -> None:
    from lessons.mpc_swing_up import SCOPE, nearest_upright_rad

    assert math.degrees(nearest_upright_rad(math.radians(q_deg))) == pytest.approx(upright_deg)
    simulation = LESSON.build_simulation(LESSON.load_model(), LESSON.default_params())
    simulation.data.qpos[:] = math.radians(q_deg)  # (the one joint)
    q, upright, _ = SCOPE.sample(simulation)
    assert (q, upright) == pytest.approx((q_deg, upright_deg))
