"""The computed-torque lesson on the real simulation, each claim against an independent
computation: the error dynamics by python-control, the tool point by the arm's closed-form
kinematics (arm2's header), the RMS errors from the trace.

"A perfect model" is ``plant_damping=False``: the plant's joint damping (which the rigid-body
model every law uses leaves out) is zeroed, mass error and payload are 0. With the damping on,
the measured deviation from the prediction is bounded separately (it is the model error the
narrative's step 1 points at)."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pickle
from typing import Any

import control
import numpy as np
import pytest

from lab.cli import main
from lab.lesson import LessonRun, run_lesson
from lab.sim.simulation import Simulation
from lessons import LESSONS
from lessons.computed_torque import ARM2_LESSON, ARM7_LESSON, Arm7Params, Metrics, Params
from lessons.computed_torque.arms import (
    ARM2,
    ARM7,
    TRAJECTORIES,
    arm_model,
    motion_end_s,
    tool_position_m,
)
from lessons.computed_torque.model import CONTROLLERS, SKIP_S
from lessons.computed_torque.report import predicted_error

Run = LessonRun[Params, Metrics]
#: arm2's link lengths and shoulder height [m] (assets/arm2.xml's header).
L1, L2, Z0 = 0.5, 0.4, 1.2
#: The metric keys each comparison entry has, as the top level of the JSON has them.
TRACKING_KEYS = [
    "rms_error_rad",
    "max_error_rad",
    "rms_torque_nm",
    "max_tool_error_m",
    "chattering",
    "time_at_limit_s",
]


@functools.cache
def run(name: str = "computed_torque", duration_s: float | None = None, **changes: Any) -> Run:
    """One headless run of a lesson (cached: several tests read the same run)."""
    lesson = LESSONS[name]
    params = dataclasses.replace(lesson.default_params(), **changes)
    return run_lesson(lesson, params, duration_s=duration_s)


def circle_run(name: str = "computed_torque", **changes: Any) -> Run:
    """A run that covers the circle at its speed (and no more)."""
    speed = changes.get("speed", 1.0)
    arm = ARM2 if name == "computed_torque" else ARM7
    end = motion_end_s(arm, "circle", speed)
    return run(name, duration_s=round(end + 0.1, 3), **changes)


def rms_error_from_trace(lesson_run: Run) -> float:
    """The largest per-joint RMS of q_d − q over [SKIP_S, the end of the motion], here."""
    trace, params = lesson_run.result.trace, lesson_run.params
    end = motion_end_s(ARM2, params.trajectory, params.speed)
    window = (trace.t_s >= SKIP_S) & (trace.t_s <= end)
    error = trace.q_ref[window] - trace.q[window]
    return float(np.max(np.sqrt(np.mean(error**2, axis=0))))


def arm2_tool_m(q: np.ndarray) -> np.ndarray:
    """arm2's tool point (x, z) [m] by its closed-form kinematics, shape (N, 2)."""
    q1, q12 = q[:, 0], q[:, 0] + q[:, 1]
    return np.stack(
        [L1 * np.sin(q1) + L2 * np.sin(q12), Z0 - L1 * np.cos(q1) - L2 * np.cos(q12)], 1
    )


# -- it runs ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("trajectory", TRAJECTORIES)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_arm2_runs_every_controller_on_every_trajectory(controller: str, trajectory: str) -> None:
    lesson_run = run(duration_s=0.6, controller=controller, trajectory=trajectory)
    assert not lesson_run.diverged, (
        f"{controller} on the {trajectory}: {lesson_run.result.divergence}"
    )
    tracking = lesson_run.metrics.tracking
    assert math.isfinite(tracking.max_tool_error_m), "the tool error should be measured"
    assert tracking.max_error_rad < 0.03, (
        f"{controller} on the {trajectory} should track after the initial 0.03 rad: "
        f"max error {tracking.max_error_rad:.4f} rad"
    )


def test_arm7_computed_torque_tracks_its_3d_circle_within_2_mm() -> None:
    lesson_run = circle_run("computed_torque_arm7")
    assert not lesson_run.diverged
    tool = lesson_run.metrics.tracking.max_tool_error_m
    assert tool < 0.002, (
        f"measured 1.3 mm with the joints' damping unmodelled; got {1e3 * tool:.2f} mm"
    )
    # The circle is three-dimensional: the desired tool point moves along x, y and z.
    trace = lesson_run.result.trace
    desired = tool_position_m(arm_model("arm7.xml"), trace.q_ref[::50])
    assert np.all(np.ptp(desired, axis=0) > 0.05), f"span per axis {np.ptp(desired, axis=0)} m"


# -- the error dynamics ----------------------------------------------------------------------------


def python_control_error(
    t_s: np.ndarray, kp: float, kd: float, e0: float, ed0: float
) -> np.ndarray:
    system = control.ss([[0.0, 1.0], [-kp, -kd]], [[0.0], [0.0]], [[1.0, 0.0]], [[0.0]])
    return np.asarray(control.initial_response(system, T=t_s, X0=[e0, ed0]).outputs)


def test_the_reports_prediction_is_python_controls_initial_response() -> None:
    t = np.arange(0.0, 1.0, 0.001)
    for kp, kd, ed0 in ((900.0, 60.0, 0.0), (100.0, 5.0, 0.3), (400.0, 80.0, -1.0)):
        np.testing.assert_allclose(
            predicted_error(t, kp, kd, 0.03, ed0),
            python_control_error(t, kp, kd, 0.03, ed0),
            atol=1e-12,
            err_msg=f"ζ = {kd / (2 * math.sqrt(kp)):.2f}",
        )


@pytest.mark.parametrize(
    ("name", "transient_bound_rad", "tracking_bound_rad"),
    [("computed_torque", 0.0005, 0.002), ("computed_torque_arm7", 0.0005, 0.0005)],
)
def test_with_a_perfect_model_every_joint_follows_the_error_dynamics(
    name: str, transient_bound_rad: float, tracking_bound_rad: float
) -> None:
    """Measured: 0.28 mrad during the initial 0.3 s (about 1 % of e0: the 1 ms sampled loop
    and MuJoCo's semi-implicit Euler), then 1.4 mrad (arm2's fast circle) and 0.19 mrad (arm7)
    while moving — also with e0 = 0, so it is the sampling, not the prediction."""
    lesson_run = circle_run(name, plant_damping=False)
    trace, params = lesson_run.result.trace, lesson_run.params
    error = trace.q_ref - trace.q
    early = trace.t_s < 0.3
    for j in range(error.shape[1]):
        # The arm starts at rest and so does the circle: ė(0) = 0.
        predicted = python_control_error(trace.t_s, params.kp, params.kd_used, error[0, j], 0.0)
        deviation = np.abs(error[:, j] - predicted)
        assert deviation[early].max() < transient_bound_rad, (
            f"joint {j + 1}: the initial error should die out as ë + Kd ė + Kp e = 0 predicts; "
            f"off by {1e3 * deviation[early].max():.3f} mrad"
        )
        assert deviation[~early].max() < tracking_bound_rad, (
            f"joint {j + 1}: while the arm moves the error should stay on the prediction; off by "
            f"{1e3 * deviation[~early].max():.3f} mrad"
        )


def test_the_unmodelled_damping_moves_arm2_off_the_prediction_by_a_bounded_amount() -> None:
    damped = circle_run()
    trace, params = damped.result.trace, damped.params
    error = trace.q_ref - trace.q
    predicted = np.stack(
        [
            python_control_error(trace.t_s, params.kp, params.kd_used, error[0, j], 0.0)
            for j in (0, 1)
        ],
        1,
    )
    deviation = float(np.abs(error - predicted).max())
    # Measured 10.8 mrad (the elbow: b = 0.1 N·m·s/rad on M22 = 0.08 kg·m²), 8× the sampling's.
    assert 0.005 < deviation < 0.015, f"deviation {1e3 * deviation:.2f} mrad"


# -- what the model buys ---------------------------------------------------------------------------


def test_pd_gravity_lags_more_than_computed_torque_and_more_at_higher_speed() -> None:
    pd = {
        speed: rms_error_from_trace(circle_run(controller="pd_gravity", speed=speed))
        for speed in (1.0, 2.0)
    }
    ct = {speed: rms_error_from_trace(circle_run(speed=speed)) for speed in (1.0, 2.0)}
    # Measured (arm2, Kp 900 1/s², ζ = 1): PD + gravity 6.6 → 28.3 mrad, computed torque 4.4 → 7.8.
    assert pd[2.0] > 3.0 * ct[2.0], (
        f"at speed 2: PD + gravity {pd[2.0]:.4f} vs CT {ct[2.0]:.4f} rad"
    )
    assert pd[2.0] > 3.0 * pd[1.0], f"PD + gravity should lag more when faster: {pd}"
    assert pd[1.0] > ct[1.0], (
        f"PD + gravity should lag more than computed torque at speed 1: {pd} vs {ct}"
    )
    for speed in (1.0, 2.0):
        metric = circle_run(controller="pd_gravity", speed=speed).metrics.tracking.rms_error_rad
        assert metric == pytest.approx(pd[speed], rel=1e-12), "the metric is the trace's RMS"


def test_error_grows_with_the_mass_error_and_the_robust_term_takes_it_back() -> None:
    errors = [rms_error_from_trace(circle_run(mass_error_pct=pct)) for pct in (0.0, 20.0, 50.0)]
    # Measured: 4.4, 7.6, 12.9 mrad.
    assert errors[0] < errors[1] < errors[2], f"RMS error at 0, 20, 50 %: {errors}"
    robust = rms_error_from_trace(circle_run(controller="robust", mass_error_pct=50.0))
    # Measured 0.72 mrad: 18× smaller.
    assert robust < errors[2] / 10, f"the robust term: {robust:.5f} vs {errors[2]:.5f} rad"


def test_max_tool_error_is_the_distance_by_arm2s_closed_form_kinematics() -> None:
    lesson_run = circle_run(controller="pd_gravity")
    trace = lesson_run.result.trace
    window = (trace.t_s >= SKIP_S) & (trace.t_s <= motion_end_s(ARM2, "circle", 1.0))
    distance = np.linalg.norm(
        arm2_tool_m(trace.q[window]) - arm2_tool_m(trace.q_ref[window]), axis=1
    )
    assert lesson_run.metrics.tracking.max_tool_error_m == pytest.approx(distance.max(), abs=1e-12)
    assert distance.max() > 0.01, (
        f"PD + gravity lags the circle by more than a centimetre (measured 13.8 mm): "
        f"{distance.max():.4f} m"
    )


# -- comparison, challenges, JSON --------------------------------------------------------------------


def test_the_comparison_has_the_four_laws_with_the_same_keys_and_reuses_the_chosen_run() -> None:
    lesson_run = circle_run(compare_on_sim=True, speed=2.0)
    summary = lesson_run.as_json()
    assert list(summary["comparison"]) == list(CONTROLLERS)
    for law, entry in summary["comparison"].items():
        assert list(entry) == TRACKING_KEYS, f"{law}: {list(entry)}"
    assert summary["comparison"]["computed_torque"] == {key: summary[key] for key in TRACKING_KEYS}
    alone = circle_run(controller="pd_gravity", speed=2.0).metrics.tracking
    assert lesson_run.metrics.comparison["pd_gravity"] == alone, "the same run as on its own"


def test_each_challenge_verdict_matches_the_metrics_it_reads() -> None:
    cases = {
        "model_error_tolerated": [
            circle_run(mass_error_pct=20.0, kp=1600.0),
            circle_run(mass_error_pct=20.0),
        ],
        "robust_and_quiet": [
            circle_run(controller="robust", payload_kg=1.0, rho=100.0, boundary_layer=0.1),
            circle_run(controller="robust", payload_kg=1.0),
        ],
        "feedforward_pays": [circle_run(compare_on_sim=True, speed=2.0), circle_run(speed=2.0)],
    }
    for name, (passing, failing) in cases.items():
        verdicts = [
            dict((c.name, c.passed) for c in r.challenges)[name] for r in (passing, failing)
        ]
        assert verdicts == [True, False], f"{name}: {verdicts}"
    # Against the numbers: the passing runs' metrics under the stated thresholds.
    assert cases["model_error_tolerated"][0].metrics.tracking.max_tool_error_m < 0.004
    assert cases["model_error_tolerated"][1].metrics.tracking.max_tool_error_m >= 0.004
    robust = cases["robust_and_quiet"][0].metrics.tracking
    assert robust.max_tool_error_m < 0.002 and robust.chattering < 1e-3
    assert cases["robust_and_quiet"][1].metrics.tracking.max_tool_error_m >= 0.002
    compared = cases["feedforward_pays"][0].metrics.comparison
    ratio = compared["pd_gravity"].max_tool_error_m / compared["computed_torque"].max_tool_error_m
    assert ratio > 5.0, f"measured 10×; got {ratio:.1f}×"


def test_arm7s_challenges_pass_only_where_their_numbers_say() -> None:
    # Measured: computed torque 1.5 / 2.1 mm at Kp 1600 with ±20 % (3.3 mm at Kp 900); the
    # robust law with 3 kg 0.41 mm at φ = 0.02 rad/s, 0.55 mm at the default φ = 0.05.
    name = "computed_torque_arm7"
    cases = {
        "model_error_tolerated": (
            circle_run(name, mass_error_pct=20.0, kp=1600.0),
            circle_run(name, mass_error_pct=20.0),
            0.0025,
        ),
        "robust_and_quiet": (
            circle_run(name, controller="robust", payload_kg=3.0, boundary_layer=0.02),
            circle_run(name, controller="robust", payload_kg=3.0),
            0.0005,
        ),
    }
    for challenge, (passing, failing, bound_m) in cases.items():
        verdicts = [{c.name: c.passed for c in r.challenges}[challenge] for r in (passing, failing)]
        tools = [r.metrics.tracking.max_tool_error_m for r in (passing, failing)]
        assert verdicts == [True, False], f"{challenge}: {verdicts}, tool errors {tools} m"
        assert tools[0] < bound_m <= tools[1], f"{challenge}: tool errors {tools} m vs {bound_m} m"


def test_a_thin_boundary_layer_chatters() -> None:
    """(K + ρ/φ) h < 2 holds for φ = 0.05 rad/s (0.63) and fails for φ = 0.005 (6.0)."""
    wide = circle_run(controller="robust", mass_error_pct=20.0).metrics.tracking.chattering
    thin = circle_run(
        controller="robust", mass_error_pct=20.0, boundary_layer=0.005
    ).metrics.tracking.chattering
    assert thin > 1e4 * max(wide, 1e-12), f"chattering {wide:.3g} → {thin:.3g} N²·m²"


def test_the_cli_prints_the_metric_keys(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", "computed_torque", "--json", "--duration", "3.3"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in [*TRACKING_KEYS, "comparison", "challenges", "diverged"]:
        assert key in summary, f"--json should print {key}"
    assert len(summary["comparison"]) == 4, "headless, the comparison is on by default"


@pytest.mark.parametrize(
    ("setting", "named"),
    [
        ("controller=foo", ["controller", "foo", "pd_gravity | pd_feedforward"]),
        ("kp=-1", ["kp", "-1", "1 … 2500 1/s²"]),
    ],
)
def test_bad_values_exit_2_with_one_line(
    capsys: pytest.CaptureFixture[str], setting: str, named: list[str]
) -> None:
    code = main(["run", "computed_torque", "--set", setting])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2 and len(lines) == 1, f"exit {code}, stderr {captured.err!r}"
    for text in named:
        assert text in lines[0], f"{text!r} should be named: {lines[0]}"


# -- live changes ------------------------------------------------------------------------------------


def test_a_live_payload_change_is_the_plant_a_fresh_build_has_and_survives_a_reset() -> None:
    model = arm_model("arm2.xml")
    params = Params()
    live = ARM2_LESSON.build_simulation(model, params)
    loaded = dataclasses.replace(params, payload_kg=1.5)
    ARM2_LESSON.apply_params(live, loaded)
    fresh = ARM2_LESSON.build_simulation(model, loaded)
    live.reset()

    def state(simulation: Simulation) -> np.ndarray:
        return np.concatenate([simulation.model.body_mass, simulation.model.body_ipos.ravel()])

    np.testing.assert_array_equal(state(live), state(fresh))
    assert live.nominal_model.body_mass.sum() == pytest.approx(model.body_mass.sum()), (
        "the controller's believed model must not learn the payload"
    )
    a, b = live.run(0.3).trace, fresh.run(0.3).trace
    np.testing.assert_allclose(a.q, b.q, atol=1e-12)


def test_a_live_trajectory_change_starts_the_new_one_now_and_keeps_it_for_other_sliders() -> None:
    simulation = ARM7_LESSON.build_simulation(arm_model("arm7.xml"), Arm7Params())
    simulation.run(0.2)
    ARM7_LESSON.apply_params(simulation, dataclasses.replace(Arm7Params(), trajectory="quintic"))
    reference = simulation.reference
    assert getattr(reference, "start_time_s", None) == pytest.approx(0.2)
    ARM7_LESSON.apply_params(
        simulation, dataclasses.replace(Arm7Params(), trajectory="quintic", kp=400.0)
    )
    assert simulation.reference is reference, "a gain change keeps the trajectory"
    result = simulation.run(0.3)
    assert not result.diverged


@pytest.mark.parametrize("name", ["computed_torque", "computed_torque_arm7"])
def test_the_lesson_and_its_run_pickle_for_the_servers_render_process(name: str) -> None:
    """The server renders reports in another process: the lesson goes there pickled (by
    reference to module-level functions) and the run comes back pickled."""
    lesson = pickle.loads(pickle.dumps(LESSONS[name]))
    lesson_run = pickle.loads(pickle.dumps(run(name, duration_s=0.3)))
    assert lesson.name == name and len(lesson_run.result.trace) == 300
    params = lesson.default_params()
    assert lesson.scope.sample(lesson.build_simulation(lesson.load_model(), params))[0] == (
        pytest.approx(1e3 * params.initial_error_rad)
    ), "the scope shows the scope joint's error e0 [mrad] at the start"


def _distance_to_polyline_m(point: np.ndarray, polyline: np.ndarray) -> float:
    start, end = polyline[:-1], polyline[1:]
    along = end - start
    fraction = np.clip(np.einsum("ij,ij->i", point - start, along) / np.sum(along**2, axis=1), 0, 1)
    return float(np.min(np.linalg.norm(start + fraction[:, None] * along - point, axis=1)))


@pytest.mark.parametrize("lesson", [ARM2_LESSON, ARM7_LESSON], ids=lambda lesson: lesson.name)
def test_the_3d_view_draws_the_circle_the_tool_is_asked_to_follow(lesson: Any) -> None:
    import mujoco

    assert lesson.scene_paths is not None
    simulation = lesson.build_simulation(lesson.load_model(), lesson.default_params())
    (path,) = lesson.scene_paths(simulation)
    np.testing.assert_allclose(path.points_m[0], path.points_m[-1], atol=1e-12)  # closed
    assert lesson.scene_paths(simulation)[0] is path, "the same path while nothing changes"
    # The tool point where the trajectory puts the joints (MuJoCo's forward kinematics on a
    # fresh MjData) lies on the drawn polyline, within its chord error r (1 − cos(π/96)).
    model = lesson.load_model()
    data = mujoco.MjData(model)
    radius = float(np.max(np.linalg.norm(path.points_m - path.points_m.mean(axis=0), axis=1)))
    chord_error = radius * (1 - math.cos(math.pi / (len(path.points_m) - 1)))
    for t in np.linspace(0.0, 12.0, 60):
        data.qpos[:] = simulation.reference.position_rad(float(t))
        mujoco.mj_kinematics(model, data)
        tool = data.site("ee").xpos
        assert _distance_to_polyline_m(tool, path.points_m) <= chord_error + 1e-6, f"at {t:.1f} s"


def test_a_joint_space_trajectory_draws_no_tool_path() -> None:
    assert ARM2_LESSON.scene_paths is not None
    simulation = ARM2_LESSON.build_simulation(
        ARM2_LESSON.load_model(), Params(trajectory="quintic")
    )
    assert ARM2_LESSON.scene_paths(simulation) == ()


@pytest.mark.parametrize("lesson", [ARM2_LESSON, ARM7_LESSON], ids=lambda lesson: lesson.name)
def test_a_run_lasts_until_its_trajectory_ends_and_a_second_more(lesson: Any) -> None:
    arm = ARM2 if lesson is ARM2_LESSON else ARM7
    first = lesson.default_params()
    assert first.arm == arm.name
    for trajectory in ("quintic", "circle"):
        for speed in (0.5, 1.0, 2.0):
            params = dataclasses.replace(first, trajectory=trajectory, speed=speed)
            end_s = motion_end_s(arm, trajectory, speed)
            assert lesson.duration_for(params) == pytest.approx(end_s + 1.0)
            assert lesson.duration_for(params) <= lesson.duration_s + 1e-12, "within the longest"
    sines = dataclasses.replace(first, trajectory="sines", speed=2.0)
    circle = dataclasses.replace(sines, trajectory="circle")
    assert lesson.duration_for(sines) == lesson.duration_for(circle), "the sines run as the circle"
    slowest = max(
        lesson.duration_for(dataclasses.replace(first, arm=name, trajectory=kind, speed=0.5))
        for kind in TRAJECTORIES
        for name in ("arm2", "arm7")
    )
    assert slowest == pytest.approx(lesson.duration_s), "duration_s is the longest run, any arm"


def test_a_headless_run_of_the_default_circle_stops_a_second_after_it() -> None:
    lesson_run = run_lesson(ARM2_LESSON, dataclasses.replace(Params(), compare_on_sim=False))
    end_s = motion_end_s(ARM2, "circle", 1.0)
    assert lesson_run.result.trace.t_s[-1] == pytest.approx(end_s + 1.0 - 0.001, abs=1e-9)


def test_the_torque_limit_scales_every_motor_of_arm7_by_its_own_rating() -> None:
    model = arm_model("arm7.xml")
    rating = np.max(np.abs(model.actuator_ctrlrange), axis=1)
    params = dataclasses.replace(Arm7Params(), torque_limit_scale=0.25, compare_on_sim=False)
    simulation = ARM7_LESSON.build_simulation(model, params)
    np.testing.assert_allclose(simulation.torque_limit_nm, 0.25 * rating)
    assert set(rating.tolist()) == {87.0, 12.0}, "arm7's shoulder and wrist motors differ"
    tight = run("computed_torque_arm7", duration_s=1.0, torque_limit_scale=0.1)
    peak = np.max(np.abs(tight.result.trace.tau), axis=0)
    assert np.all(peak <= 0.1 * rating + 1e-12), "no motor beyond 10 % of its rating"
    assert tight.metrics.tracking.time_at_limit_s > 0, "and the limit is hit, and reported"
