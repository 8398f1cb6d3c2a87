"""The LQR lessons' claims, checked against independent computations and on the simulation.

Tiers: the gain in the JSON is R⁻¹BᵀP with P from scipy's Riccati solver on a model
linearised here (and matches the joint's closed-form A, B); the poles are eig(A − B K); the
trade-off costs equal the integrals of the linear closed loop; on the simulation, more Q/R
settles faster for more torque, the run lies on the linear curve, a big step sags exactly where
the linear law balances gravity, and the 2-link arm rides out the stated push.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from typing import Any

import mujoco
import numpy as np
import pytest
import scipy.linalg
from matplotlib.text import Text
from scipy.optimize import brentq

from lab.cli import main
from lab.controllers.state_feedback import StateFeedback
from lab.lesson import Lesson, LessonRun, run_lesson, sweep
from lab.linearization import linearize
from lab.plots.render import figure_to_rgb, new_figure
from lab.sim import Push
from lessons import LESSONS, lqr, lqr_arm2
from lessons.lqr import LESSON, Params
from lessons.lqr_arm2 import LESSON as LESSON_ARM
from lessons.lqr_arm2 import ArmParams

INERTIA, DAMPING, MGL = 0.26, 0.1, 4.905  # the joint [kg·m², N·m·s/rad, N·m]


@pytest.fixture(scope="module")
def default_run() -> LessonRun[Params, Any]:
    return run_lesson(LESSON, Params())


@pytest.fixture(scope="module")
def default_arm_run() -> LessonRun[ArmParams, Any]:
    return run_lesson(LESSON_ARM, ArmParams())


def joint_run(**changes: Any) -> LessonRun[Params, Any]:
    return run_lesson(LESSON, dataclasses.replace(Params(), **changes))


def arm_run(**changes: Any) -> LessonRun[ArmParams, Any]:
    return run_lesson(LESSON_ARM, dataclasses.replace(ArmParams(), **changes))


def weights(params: Params | ArmParams, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """Q and R as the lesson's narrative defines them, from the slider values."""
    q = [10.0**params.log10_q_angle] * n_joints + [10.0**params.log10_q_velocity] * n_joints
    return np.diag(q), 10.0**params.log10_r_torque * np.eye(n_joints)


def riccati_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def poles_of(pairs: list[list[float]]) -> np.ndarray:
    values = np.array([complex(re, im) for re, im in pairs])
    return values[np.lexsort((values.imag, values.real))]


def sorted_eigenvalues(matrix: np.ndarray) -> np.ndarray:
    values = np.linalg.eigvals(matrix)
    return values[np.lexsort((values.imag, values.real))]


def is_monotone(values: list[float], increasing: bool) -> bool:
    pairs = list(zip(values, values[1:], strict=False))
    return all(b > a for a, b in pairs) if increasing else all(b < a for a, b in pairs)


def json_of(lesson_run: LessonRun[Any, Any]) -> dict[str, Any]:
    summary: dict[str, Any] = json.loads(json.dumps(lesson_run.as_json(), allow_nan=False))
    return summary


# -- the design: Riccati, poles, the ratio Q/R --------------------------------------------------

JOINT_CASES = [
    Params(),
    Params(q0_rad=0.4, log10_q_angle=3.0, log10_q_velocity=-1.0, log10_r_torque=-2.0),
    Params(q0_rad=-3.0, log10_q_angle=-1.0, log10_q_velocity=3.0, log10_r_torque=2.0),
]


@pytest.mark.parametrize("params", JOINT_CASES, ids=["defaults", "stiff_low", "soft_upright"])
def test_the_joint_json_gain_is_r_inverse_b_transpose_p_from_the_riccati_equation(
    joint_model: mujoco.MjModel, params: Params
) -> None:
    plant = linearize(joint_model, params.q0_rad)
    expected = riccati_gain(plant.A, plant.B, *weights(params, 1))
    summary = json_of(run_lesson(LESSON, params, duration_s=0.2))
    K = np.array(summary["K"])
    assert K.shape == (1, 2), f"K for one joint is 1 × 2 [N·m/rad, N·m·s/rad], got {K.shape}"
    np.testing.assert_allclose(
        K, expected, rtol=1e-8, err_msg="K should be R⁻¹BᵀP with P solving the Riccati equation"
    )


def test_the_joint_gain_matches_the_closed_form_plant(joint_model: mujoco.MjModel) -> None:
    """I q̈ + b q̇ + m g l sin q = τ at q0: A = [[0, 1], [−mgl cos q0 / I, −b/I]], B = [0, 1/I]."""
    params = Params()
    A = np.array([[0.0, 1.0], [-MGL * math.cos(params.q0_rad) / INERTIA, -DAMPING / INERTIA]])
    B = np.array([[0.0], [1.0 / INERTIA]])
    expected = riccati_gain(A, B, *weights(params, 1))
    K = np.array(json_of(run_lesson(LESSON, params, duration_s=0.2))["K"])
    np.testing.assert_allclose(
        K, expected, rtol=1e-6, err_msg="the gain from the MuJoCo linearisation and from physics"
    )


def test_the_arm_json_gain_is_r_inverse_b_transpose_p_from_the_riccati_equation(
    arm_model: mujoco.MjModel, default_arm_run: LessonRun[ArmParams, Any]
) -> None:
    params = default_arm_run.params
    plant = linearize(arm_model, [params.shoulder_q0_rad, params.elbow_q0_rad])
    expected = riccati_gain(plant.A, plant.B, *weights(params, 2))
    K = np.array(json_of(default_arm_run)["K"])
    assert K.shape == (2, 4), f"K for two joints is 2 × 4, got {K.shape}"
    np.testing.assert_allclose(
        K, expected, rtol=1e-8, err_msg="K should be R⁻¹BᵀP with P solving the Riccati equation"
    )


@pytest.mark.parametrize("lesson", [LESSON, LESSON_ARM], ids=lambda lesson: lesson.name)
def test_the_json_poles_are_the_eigenvalues_of_a_minus_b_k(lesson: Lesson[Any, Any]) -> None:
    params = lesson.default_params()
    q0 = (
        params.q0_rad
        if isinstance(params, Params)
        else [params.shoulder_q0_rad, params.elbow_q0_rad]
    )
    plant = linearize(lesson.load_model(), q0)
    summary = json_of(run_lesson(lesson, params, duration_s=0.2))
    K = np.array(summary["K"])
    np.testing.assert_allclose(
        poles_of(summary["closed_loop_poles"]),
        sorted_eigenvalues(plant.A - plant.B @ K),
        rtol=1e-9,
        err_msg="the closed-loop poles are eig(A − B K)",
    )
    np.testing.assert_allclose(
        poles_of(summary["open_loop_poles"]), sorted_eigenvalues(plant.A), rtol=1e-9
    )
    assert all(re < 0 for re, _ in summary["closed_loop_poles"]), "LQR's loop is stable"


def test_the_default_joint_is_open_loop_unstable_and_lqr_stabilises_it(
    default_run: LessonRun[Params, Any],
) -> None:
    open_loop = default_run.metrics.design.open_loop_poles
    assert max(re for re, _ in open_loop) > 0, f"q0 = 2.5 rad is above the horizontal: {open_loop}"
    assert not default_run.diverged, "the LQR loop should hold the joint up there"


def test_scaling_q_and_r_together_leaves_the_gain_unchanged() -> None:
    base = run_lesson(LESSON, Params(), duration_s=0.2).metrics.design.K
    scaled = run_lesson(
        LESSON,
        Params(log10_q_angle=3.0, log10_q_velocity=1.0, log10_r_torque=1.0),
        duration_s=0.2,
    ).metrics.design.K
    np.testing.assert_allclose(scaled, base, rtol=1e-7, err_msg="only the ratio Q/R sets K")


# -- the trade-off ------------------------------------------------------------------------------


def integrated_costs(A_cl: np.ndarray, K: np.ndarray, step_rad: float) -> tuple[float, float]:
    """∫e² and ∫(u − u∞)² of the linear loop from z0 = [−s, 0], by exact sampling every 0.5 ms."""
    h, n = 5e-4, 20_000  # 10 s: the slowest default pole has decayed by e^-50
    Phi = scipy.linalg.expm(A_cl * h)
    z, e, u = np.array([-step_rad, 0.0]), np.empty(n), np.empty(n)
    for k in range(n):
        e[k], u[k] = -z[0], float(-(K @ z)[0])
        z = Phi @ z
    return float(np.trapezoid(e**2, dx=h)), float(np.trapezoid(u**2, dx=h))


def test_the_linear_costs_are_the_integrals_of_the_linear_closed_loop(
    joint_model: mujoco.MjModel,
) -> None:
    params = Params()
    design = lqr.joint_design(joint_model, params)
    K = design.lqr.K
    expected = integrated_costs(design.plant.A - design.plant.B @ K, K, params.step_rad)
    computed = lqr.step_costs(design.plant, K, params.step_rad)
    np.testing.assert_allclose(
        computed, expected, rtol=1e-4, err_msg="Lyapunov quadratic forms vs. the integrals"
    )


def test_the_trade_off_curve_buys_less_tracking_error_with_more_effort() -> None:
    curve = lqr.trade_off_curve(Params())
    effort, tracking = list(curve.effort_nm2_s), list(curve.tracking_cost_rad2_s)
    shown = ", ".join(
        f"10^{k:g}: {u:.3f} N²m²s / {e * 1000:.2f} mrad²s"
        for k, u, e in zip(curve.log10_scales, effort, tracking, strict=True)
    )
    assert len(effort) >= 8, f"the curve should have ~8 designs, has {len(effort)}"
    assert is_monotone(effort, increasing=True), f"effort should rise with Q/R: {shown}"
    assert is_monotone(tracking, increasing=False), f"tracking error should fall: {shown}"


@pytest.mark.parametrize(
    ("changes", "tracking_tolerance", "effort_tolerance"),
    [
        (dict(), 0.01, 0.1),  # gravity's curvature at q0 = 2.5 rad: +8 % effort (narrative)
        (dict(step_rad=0.02), 0.01, 0.01),  # a small step: the linear model holds
        (dict(q0_rad=3.05, log10_r_torque=-0.5), 0.01, 0.01),  # near upright: sin q is straight
    ],
)
def test_the_simulated_design_lies_on_the_trade_off_curve(
    changes: dict[str, Any], tracking_tolerance: float, effort_tolerance: float
) -> None:
    lesson_run = joint_run(**changes)
    metrics = lesson_run.metrics
    curve = lqr.trade_off_curve(lesson_run.params)
    here = int(np.argmin(np.abs(curve.log10_scales)))
    assert curve.log10_scales[here] == 0.0, "the curve passes through the current design"
    assert curve.tracking_cost_rad2_s[here] == pytest.approx(metrics.linear_tracking_cost_rad2_s)
    assert curve.effort_nm2_s[here] == pytest.approx(metrics.linear_effort_nm2_s)
    tracking = metrics.tracking_cost_rad2_s / metrics.linear_tracking_cost_rad2_s - 1
    effort = metrics.effort_nm2_s / metrics.linear_effort_nm2_s - 1
    assert abs(tracking) < tracking_tolerance and abs(effort) < effort_tolerance, (
        f"with {changes or 'the defaults'} the simulated run should sit on the linear curve: "
        f"∫e² off by {tracking:+.1%} (allowed {tracking_tolerance:.0%}), ∫(τ − τ∞)² off by "
        f"{effort:+.1%} (allowed {effort_tolerance:.0%})"
    )


# -- closed-loop behaviour on the simulation ------------------------------------------------------


def test_raising_q_over_r_shortens_settling_and_raises_peak_torque_on_the_sim() -> None:
    values = [1.0, 0.5, 0.0, -0.5, -1.0]  # lower R_torque: higher Q/R
    result = sweep(LESSON, Params(torque_limit_nm=50.0), "log10_r_torque", values)
    settling = result.metric("settling_time_s")
    peak = result.metric("peak_torque_nm")
    shown = ", ".join(
        f"R 10^{r:g}: {s:.3f} s / {p:.2f} N·m"
        for r, s, p in zip(values, settling, peak, strict=True)
    )
    assert is_monotone(settling, increasing=False), f"settling should shorten as Q/R rises: {shown}"
    assert is_monotone(peak, increasing=True), f"the peak torque should grow with Q/R: {shown}"


def test_a_big_step_sags_by_the_error_where_the_linear_law_balances_gravity() -> None:
    lesson_run = joint_run(step_rad=0.6, torque_limit_nm=20.0)
    params, metrics = lesson_run.params, lesson_run.metrics
    K_q, N = metrics.design.K[0][0], metrics.design.reference_gain[0][0]
    q0, step = params.q0_rad, params.step_rad

    def net_torque(q: float) -> float:  # τ0 + N̄ s − K_q (q − q0) − m g l sin q, at rest
        return MGL * math.sin(q0) + N * step - K_q * (q - q0) - MGL * math.sin(q)

    expected = q0 + step - brentq(net_torque, q0, q0 + 2 * step)
    measured = metrics.step.steady_state_error
    assert abs(expected) > 0.02, "a 0.6 rad step should sag visibly"
    assert measured == pytest.approx(expected, rel=0.02), (
        f"the joint should rest where the linear law balances sin-gravity: error "
        f"{expected:.4f} rad expected, {measured:.4f} rad measured"
    )


def test_the_holding_torques_in_the_narrative_are_mujocos_gravity_at_q0() -> None:
    import re

    model = LESSON_ARM.load_model()
    data = mujoco.MjData(model)
    params = ArmParams()
    data.qpos[:] = [params.shoulder_q0_rad, params.elbow_q0_rad]
    mujoco.mj_forward(model, data)  # at rest: qfrc_bias is the gravity torque to hold
    stated = re.search(
        r"shoulder needs ([\d.]+) N·m \(and the elbow ([\d.]+) N·m\)", LESSON_ARM.narrative
    )
    assert stated is not None, "the narrative states the holding torques"
    assert [float(stated[1]), float(stated[2])] == pytest.approx(data.qfrc_bias, abs=0.05)


def test_the_arm_stays_within_the_stated_bound_after_the_push_and_recovers_in_time(
    default_arm_run: LessonRun[ArmParams, Any],
) -> None:
    """The narrative's promise: a 5 N·m, 50 ms push on the shoulder at 1.5 s moves no joint
    further than HOLD_BOUND_RAD and the arm is back within RECOVERY_BAND_RAD in time."""
    trace, metrics = default_arm_run.result.trace, default_arm_run.metrics
    pushed = trace.tau_external[:, 0] != 0
    assert np.isclose(trace.tau_external[pushed, 0], 5.0).all(), "a 5 N·m push"
    assert np.count_nonzero(pushed) == round(lqr_arm2.PUSH_DURATION_S * 1000), "lasting 50 ms"
    start = trace.t_s[pushed][0]
    assert start == pytest.approx(lqr_arm2.PUSH_TIME_S, abs=1.5e-3), (
        f"at the stated time: {start} s"
    )
    before = (trace.t_s >= lqr_arm2.PUSH_TIME_S - 0.1) & (trace.t_s < lqr_arm2.PUSH_TIME_S)
    deviation = np.abs(trace.q - trace.q[before].mean(axis=0))
    after = trace.t_s >= lqr_arm2.PUSH_TIME_S
    peak = deviation[after].max(axis=0)
    assert (peak < lqr_arm2.HOLD_BOUND_RAD).all(), (
        f"the push moved the joints {peak.round(4)} rad; the lesson promises < "
        f"{lqr_arm2.HOLD_BOUND_RAD} rad"
    )
    assert (peak > 0.1 * lqr_arm2.HOLD_BOUND_RAD).all(), f"the push should move both joints: {peak}"
    late = trace.t_s >= lqr_arm2.PUSH_TIME_S + lqr_arm2.RECOVERY_TIME_BOUND_S
    assert late.any() and (deviation[late] < lqr_arm2.RECOVERY_BAND_RAD).all(), (
        f"{lqr_arm2.RECOVERY_TIME_BOUND_S} s after the push the arm should be back within "
        f"{lqr_arm2.RECOVERY_BAND_RAD * 1000:g} mrad; still {deviation[late].max() * 1000:.2f} mrad off"
    )
    assert metrics.push.recovery_time_s < lqr_arm2.RECOVERY_TIME_BOUND_S, (
        f"{metrics.push.recovery_time_s} s"
    )
    np.testing.assert_allclose(
        [metrics.push.shoulder_peak_deviation_rad, metrics.push.elbow_peak_deviation_rad], peak
    )


# -- live changes ----------------------------------------------------------------------------------


def test_apply_params_swaps_the_design_in_place_and_moves_the_reference(
    joint_model: mujoco.MjModel,
) -> None:
    simulation = LESSON.build_simulation(joint_model, Params())
    simulation.run(0.3)
    changed = Params(q0_rad=2.0, log10_r_torque=-1.0)
    LESSON.apply_params(simulation, changed)
    controller = simulation.controller
    assert isinstance(controller, StateFeedback), "still state feedback"
    np.testing.assert_allclose(controller.K, lqr.joint_design(joint_model, changed).lqr.K)
    assert simulation.time_s == pytest.approx(0.3), "applying parameters does not restart"
    assert simulation.reference.final_rad == pytest.approx([2.2]), "to the new q0 + step"
    assert simulation.initial_q_rad == pytest.approx([2.0]), "a reset starts at the new q0"
    result = simulation.run(2.0)
    assert abs(simulation.q_rad[0] - 2.2) < 0.01, f"it should settle there: {simulation.q_rad}"
    assert not result.diverged, "and stay under control"


def test_new_step_toggles_the_reference_between_q0_and_the_step(
    joint_model: mujoco.MjModel,
) -> None:
    params = Params()
    simulation = LESSON.build_simulation(joint_model, params)
    simulation.run(0.2)
    assert LESSON.new_step is not None, "the lesson offers a new-step button"
    LESSON.new_step(simulation, params)
    assert simulation.reference.position_rad(0.3) == pytest.approx([params.q0_rad])
    LESSON.new_step(simulation, params)
    assert simulation.reference.position_rad(0.3) == pytest.approx([params.q0_rad + 0.2])


def test_apply_arm_params_keeps_a_live_push_and_resizes_the_scheduled_one(
    arm_model: mujoco.MjModel,
) -> None:
    simulation = LESSON_ARM.build_simulation(arm_model, ArmParams())
    simulation.run(0.2)
    live = Push(0.2, 3.0, 0.2)
    simulation.config = dataclasses.replace(
        simulation.config, disturbances=(*simulation.config.disturbances, live)
    )
    LESSON_ARM.apply_params(simulation, ArmParams(push_torque_nm=-8.0, log10_q_angle=4.0))
    pushes = {(d.time_s, d.torque_nm) for d in simulation.config.disturbances}
    assert pushes == {(0.2, 3.0), (lqr_arm2.PUSH_TIME_S, -8.0)}, (
        f"pushes after the change: {pushes}"
    )
    controller = simulation.controller
    assert isinstance(controller, StateFeedback) and controller.K.shape == (2, 4)


# -- challenges ----------------------------------------------------------------------------------

#: For each challenge, parameters found by a small offline search over the weights.
PASSING: dict[tuple[str, str], dict[str, Any]] = {
    ("lqr", "fast_unsaturated"): dict(log10_q_velocity=-0.5, log10_r_torque=-1.0),
    ("lqr", "linear_at_heart"): dict(q0_rad=3.05, log10_r_torque=-0.5),
    ("lqr", "big_step"): dict(
        step_rad=0.6,
        torque_limit_nm=20.0,
        log10_q_angle=4.0,
        log10_q_velocity=1.0,
        log10_r_torque=-1.0,
    ),
    ("lqr_arm2", "stiff_hold"): dict(log10_q_angle=4.0, log10_r_torque=-1.0, torque_limit_nm=20.0),
    ("lqr_arm2", "quick_recovery"): dict(log10_q_angle=4.3, log10_r_torque=0.0),
}


def test_every_challenge_has_a_passing_parameter_set_listed_here() -> None:
    names = {(lesson.name, c.name) for lesson in (LESSON, LESSON_ARM) for c in lesson.challenges}
    assert names == set(PASSING), f"every challenge should be tested here: {sorted(names)}"
    for lesson in (LESSON, LESSON_ARM):
        assert len(lesson.challenges) >= 2, f"{lesson.name} should have at least two challenges"


@pytest.mark.parametrize("key", sorted(PASSING), ids=lambda key: f"{key[0]}-{key[1]}")
def test_a_good_parameter_set_passes_the_challenge(key: tuple[str, str]) -> None:
    lesson_name, name = key
    lesson_run = joint_run(**PASSING[key]) if lesson_name == "lqr" else arm_run(**PASSING[key])
    outcome = {c.name: c.passed for c in lesson_run.challenges}
    assert outcome[name], f"{name} should pass with {PASSING[key]}: {lesson_run.metrics}"


@pytest.mark.parametrize("lesson_name", ["lqr", "lqr_arm2"])
def test_the_default_parameters_fail_every_challenge(
    lesson_name: str,
    default_run: LessonRun[Params, Any],
    default_arm_run: LessonRun[ArmParams, Any],
) -> None:
    lesson_run = default_run if lesson_name == "lqr" else default_arm_run
    passed = [c.name for c in lesson_run.challenges if c.passed]
    assert passed == [], f"the defaults should leave every challenge to the student: {passed}"


# -- the command line and the report -------------------------------------------------------------

JOINT_JSON = {"K", "closed_loop_poles", "settling_time_s", "tracking_cost_rad2_s", "effort_nm2_s"}
ARM_JSON = {"K", "closed_loop_poles", "shoulder_peak_deviation_rad", "recovery_time_s"}


@pytest.mark.parametrize(
    ("lesson_name", "keys", "shape"), [("lqr", JOINT_JSON, (1, 2)), ("lqr_arm2", ARM_JSON, (2, 4))]
)
def test_robot_lab_run_json_prints_the_gain_the_poles_and_the_metrics(
    capsys: pytest.CaptureFixture[str], lesson_name: str, keys: set[str], shape: tuple[int, int]
) -> None:
    assert main(["run", lesson_name, "--json"]) == 0, f"`robot-lab run {lesson_name}` failed"
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1, f"--json should print one line, got {len(lines)}"
    summary = json.loads(lines[0])
    assert summary["lesson"] == lesson_name and set(summary) >= keys, f"keys: {sorted(summary)}"
    assert np.array(summary["K"]).shape == shape, f"K should be {shape}: {summary['K']}"
    n_states = shape[1]
    assert np.array(summary["closed_loop_poles"]).shape == (n_states, 2), "poles as [re, im]"
    assert all(isinstance(summary[key], float) for key in keys - {"K", "closed_loop_poles"})
    assert summary["diverged"] is False, "the defaults do not diverge"


@pytest.mark.parametrize("lesson_name", ["lqr", "lqr_arm2"])
def test_both_lessons_are_registered_run_short_stay_finite_and_draw_their_reports(
    lesson_name: str,
) -> None:
    lesson = LESSONS[lesson_name]
    lesson_run = run_lesson(lesson, lesson.default_params(), duration_s=0.3)
    trace = lesson_run.result.trace
    assert not lesson_run.diverged and len(trace) == 300, "0.3 s at 1 kHz, under control"
    for name in ("q", "qd", "tau"):
        assert np.isfinite(getattr(trace, name)).all(), f"{lesson_name}: {name} is not finite"
    json_of(lesson_run)  # metrics the run did not reach are null, never NaN
    figure = new_figure()
    lesson.draw_report(figure, lesson_run)
    pixels = figure_to_rgb(figure)
    assert np.count_nonzero(np.any(pixels < 200, axis=2)) > 5000, "the report should draw lines"
    assert len(figure.axes) >= 4, "angle, torque, pole map and trade-off (or push) panels"


@pytest.mark.parametrize(
    ("lesson_name", "changes"),
    [
        ("lqr", dict(step_rad=0.0)),
        ("lqr", dict(torque_limit_nm=0.5)),  # cannot hold q0: the joint falls, measured as such
        ("lqr", dict(log10_q_angle=5.0, log10_r_torque=-4.0, noise_std_rad=0.01)),
        ("lqr_arm2", dict(step_rad=0.0, push_torque_nm=0.0)),
        ("lqr_arm2", dict(torque_limit_nm=1.0)),
        ("lqr_arm2", dict(log10_q_angle=5.0, log10_r_torque=-4.0, push_torque_nm=20.0)),
    ],
)
def test_edge_parameters_within_range_measure_draw_and_give_valid_json(
    lesson_name: str, changes: dict[str, Any]
) -> None:
    lesson_run = joint_run(**changes) if lesson_name == "lqr" else arm_run(**changes)
    summary = json_of(lesson_run)  # raises on NaN: what was not measured is null
    assert len(summary["K"]) >= 1 and summary["closed_loop_poles"], "the design is always there"
    figure = new_figure()
    LESSONS[lesson_name].draw_report(figure, lesson_run)
    assert np.ptp(figure_to_rgb(figure)) > 0, f"{lesson_name} {changes}: a blank report"
    shown = [text.get_text() for text in figure.findobj(Text) if text.get_visible()]
    assert not [t for t in shown if re.search(r"\bnan\b", t, re.IGNORECASE)], (
        f"{lesson_name} {changes}: what was not measured is said in words, never 'nan'"
    )
