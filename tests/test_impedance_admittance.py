"""The impedance/admittance lesson on the real simulation, against independent computations.

The independent side reads the raw trace: tip positions from MuJoCo's own forward kinematics,
the contact force from the wrist sensor's reading (the wrist is massless, so |reading| is the
force on the tip), and the push forces as scheduled.
"""

from __future__ import annotations

import dataclasses
import json
import math

import mujoco
import numpy as np
import pytest

from lab.lesson import STEP_METRIC_KEYS, LessonRun, run_lesson
from lab.plots import new_figure, save_figure
from lab.plots.render import figure_to_rgb
from lab.pushes import SitePush
from lab.results import to_json
from lab.sim.assets import load_model
from lab.sim.environment import joint_angles_at
from lab.sim.trace import Trace
from lessons.impedance_admittance import LESSON, STIFF_WALL_N_M, Metrics, Params, build_simulation
from lessons.impedance_admittance import scenarios as sc
from lessons.impedance_admittance.report import run_rows

MODEL = load_model("arm2.xml")


def tip_x_m(trace: Trace) -> np.ndarray:
    data = mujoco.MjData(MODEL)
    x = np.zeros(len(trace))
    for k, q in enumerate(trace.q):
        data.qpos[:] = q
        mujoco.mj_kinematics(MODEL, data)
        x[k] = data.site("ee").xpos[0]
    return x


def force_size_n(trace: Trace) -> np.ndarray:
    return np.linalg.norm(trace.sensors[:, :3], axis=1)


def run(**changes: object) -> LessonRun[Params, Metrics]:
    return run_lesson(LESSON, dataclasses.replace(Params(), **changes))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def frictionless() -> dict[str, LessonRun[Params, Metrics]]:
    return {
        "impedance": run(joint_friction_nm=0.0),
        "admittance": run(joint_friction_nm=0.0, controller="admittance"),
        "shaping": run(joint_friction_nm=0.0, inertia_shaping=True),
    }


@pytest.fixture(scope="module")
def stiff_wall() -> dict[str, LessonRun[Params, Metrics]]:
    return {
        "impedance": run(wall_stiffness_n_m=STIFF_WALL_N_M),
        "admittance": run(wall_stiffness_n_m=STIFF_WALL_N_M, controller="admittance"),
        "shaping": run(wall_stiffness_n_m=STIFF_WALL_N_M, inertia_shaping=True),
        "admittance_light": run(
            wall_stiffness_n_m=STIFF_WALL_N_M,
            controller="admittance",
            mass_x_kg=0.1,
            mass_z_kg=0.1,
            damping_x_n_s_m=10.0,
            damping_z_n_s_m=10.0,
        ),
    }


def test_admittance_stiffness_is_k_d_in_series_with_the_inner_loop(
    frictionless: dict[str, LessonRun[Params, Metrics]],
) -> None:
    lesson_run = frictionless["admittance"]
    p = lesson_run.params
    data = mujoco.MjData(MODEL)
    data.qpos[:] = lesson_run.result.trace.q[lesson_run.result.trace.t_s < sc.PUSH_START_S][-1]
    mujoco.mj_forward(MODEL, data)
    jacobian = np.zeros((3, 2))
    mujoco.mj_jacSite(MODEL, data, jacobian, None, MODEL.site("ee").id)
    compliance = 1 / p.stiffness_x_n_m + float(jacobian[0] @ jacobian[0]) / p.inner_kp_nm_rad
    expected = 1 / compliance
    measured = lesson_run.metrics.measured_stiffness_n_m
    assert measured == pytest.approx(expected, rel=0.01), (
        f"K_d in series with the inner loop is {expected:.1f} N/m, measured {measured:.1f} N/m"
    )
    assert lesson_run.metrics.expected_stiffness_n_m == pytest.approx(expected, rel=0.01)


def test_plain_impedance_apparent_mass_is_the_arms_task_inertia(
    frictionless: dict[str, LessonRun[Params, Metrics]],
) -> None:
    data = mujoco.MjData(MODEL)
    data.qpos[:] = lesson_q_at_rest(frictionless["impedance"])
    mujoco.mj_forward(MODEL, data)
    mass = np.zeros((2, 2))
    mujoco.mj_fullM(MODEL, data, mass)
    jacobian = np.zeros((3, 2))
    mujoco.mj_jacSite(MODEL, data, jacobian, None, MODEL.site("ee").id)
    task = jacobian[[0, 2]]
    inertia_xx = float(np.linalg.inv(task @ np.linalg.solve(mass, task.T))[0, 0])
    metrics = frictionless["impedance"].metrics
    assert metrics.expected_mass_kg == pytest.approx(inertia_xx, rel=0.01)
    assert metrics.measured_mass_kg == pytest.approx(inertia_xx, rel=0.1), (
        f"the push should feel Λ_xx = {inertia_xx:.3f} kg, identified {metrics.measured_mass_kg:.3f}"
    )


def lesson_q_at_rest(lesson_run: LessonRun[Params, Metrics]) -> np.ndarray:
    trace = lesson_run.result.trace
    return np.asarray(trace.q[trace.t_s < sc.PUSH_START_S][-1])


def test_friction_biases_the_stiffness_measured_for_impedance_only() -> None:
    default = {
        kind: run(controller=kind, environment="free") for kind in ("impedance", "admittance")
    }
    imp, adm = default["impedance"].metrics, default["admittance"].metrics
    assert abs(imp.measured_stiffness_n_m / imp.expected_stiffness_n_m - 1) > 0.05, (
        f"0.5 N·m of stiction should bias impedance's {imp.measured_stiffness_n_m:.0f} N/m"
    )
    assert adm.measured_stiffness_n_m == pytest.approx(adm.expected_stiffness_n_m, rel=0.01)


def test_on_the_soft_pad_both_are_stable_and_press_f_over_one_plus_kd_over_kpad() -> None:
    for kind in ("impedance", "admittance"):
        lesson_run = run(controller=kind, environment="spring", joint_friction_nm=0.0)
        trace, p = lesson_run.result.trace, lesson_run.params
        force = force_size_n(trace)[final_window(trace)]
        expected = p.contact_force_n / (1 + p.stiffness_x_n_m / p.spring_stiffness_n_m)
        assert np.std(force) < 0.01 * np.mean(force), f"{kind} should rest on the pad steadily"
        assert np.mean(force) == pytest.approx(expected, rel=0.03), (
            f"{kind}: pad and virtual spring in series should press {expected:.2f} N, "
            f"measured {np.mean(force):.2f} N"
        )
        assert lesson_run.metrics.contact_behaviour == "stable"


def test_sensor_noise_reaches_admittance_but_not_plain_impedance() -> None:
    def q_after(kind: str, noise_n: float) -> np.ndarray:
        params = dataclasses.replace(
            Params(), controller=kind, sensor_noise_n=noise_n, environment="free"
        )
        return build_simulation(MODEL, params).run(0.5).trace.q

    np.testing.assert_array_equal(q_after("impedance", 1.0), q_after("impedance", 0.0))
    assert not np.array_equal(q_after("admittance", 1.0), q_after("admittance", 0.0))


@pytest.mark.parametrize("kind", ["impedance", "admittance", "shaping"])
def test_static_deflection_equals_force_over_stiffness_within_5_percent(
    frictionless: dict[str, LessonRun[Params, Metrics]], kind: str
) -> None:
    lesson_run = frictionless[kind]
    trace, params = lesson_run.result.trace, lesson_run.params
    x = tip_x_m(trace)
    before = (trace.t_s >= sc.PUSH_START_S - 0.1) & (trace.t_s < sc.PUSH_START_S)
    held = (trace.t_s >= sc.RELEASE_S - 0.05) & (trace.t_s < sc.RELEASE_S)
    deflection = float(np.mean(x[held]) - np.mean(x[before]))
    expected = -params.push_force_n / params.stiffness_x_n_m
    assert deflection == pytest.approx(expected, rel=0.05), (
        f"{kind}: {params.push_force_n:g} N on K_d = {params.stiffness_x_n_m:g} N/m should deflect "
        f"{1e3 * expected:.2f} mm, measured {1e3 * deflection:.2f} mm"
    )
    measured = lesson_run.metrics.measured_stiffness_n_m
    assert measured == pytest.approx(params.push_force_n / -deflection, rel=0.03), (
        f"{kind}: the lesson's stiffness {measured:.0f} N/m should match F/Δx"
    )


def release_overshoot_damping_ratio(trace: Trace) -> float:
    """ζ from the overshoot of the free response after the push is released (a clean step)."""
    x = tip_x_m(trace)
    before = (trace.t_s >= sc.PUSH_START_S - 0.1) & (trace.t_s < sc.PUSH_START_S)
    held = (trace.t_s >= sc.RELEASE_S - 0.05) & (trace.t_s < sc.RELEASE_S)
    after = (trace.t_s >= sc.RELEASE_S) & (trace.t_s < sc.APPROACH_START_S)
    x0, x_held = float(np.mean(x[before])), float(np.mean(x[held]))
    overshoot = float(np.max(x[after]) - x0) / (x0 - x_held)
    log = math.log(overshoot)
    return -log / math.sqrt(math.pi**2 + log**2)


@pytest.mark.parametrize("kind", ["impedance", "admittance", "shaping"])
def test_measured_damping_ratio_matches_the_design_within_15_percent(
    frictionless: dict[str, LessonRun[Params, Metrics]], kind: str
) -> None:
    """ζ = B_d / (2 √(K_d M)) with M = M_d (admittance, shaping) or Λ_xx (plain impedance)."""
    lesson_run = frictionless[kind]
    p, m = lesson_run.params, lesson_run.metrics
    mass = p.mass_x_kg if kind != "impedance" else m.expected_mass_kg
    designed = p.damping_x_n_s_m / (2 * math.sqrt(p.stiffness_x_n_m * mass))
    from_overshoot = release_overshoot_damping_ratio(lesson_run.result.trace)
    assert from_overshoot == pytest.approx(designed, rel=0.15), (
        f"{kind}: the release overshoot gives ζ = {from_overshoot:.3f}, designed {designed:.3f}"
    )
    assert m.measured_damping_ratio == pytest.approx(designed, rel=0.15)
    assert m.expected_damping_ratio == pytest.approx(designed, rel=1e-9)


def final_window(trace: Trace) -> np.ndarray:
    return trace.t_s >= trace.t_s[-1] - sc.FINAL_WINDOW_S


def test_on_a_very_stiff_wall_impedance_stays_stable(
    stiff_wall: dict[str, LessonRun[Params, Metrics]],
) -> None:
    lesson_run = stiff_wall["impedance"]
    trace = lesson_run.result.trace
    force = force_size_n(trace)[final_window(trace)]
    assert not lesson_run.diverged
    assert np.all(force > 0), "impedance control should stay in contact at the end"
    assert np.std(force) < 0.01 * np.mean(force), (
        f"force should be steady, std {np.std(force):.3f} N"
    )
    assert np.mean(force) == pytest.approx(lesson_run.params.contact_force_n, rel=0.05)
    assert lesson_run.metrics.contact_behaviour == "stable"


def test_on_a_very_stiff_wall_admittance_chatters(
    stiff_wall: dict[str, LessonRun[Params, Metrics]],
) -> None:
    lesson_run = stiff_wall["admittance"]
    trace = lesson_run.result.trace
    force = force_size_n(trace)[final_window(trace)]
    losses = int(np.count_nonzero(np.diff((force > 1e-6).astype(int)) < 0))
    assert not lesson_run.diverged, "with M_d = 0.3 kg it chatters but stays bounded"
    assert losses >= 2, f"the tip should bounce off the wall repeatedly, lost contact {losses}×"
    assert np.std(force) > 0.5 * lesson_run.params.contact_force_n, (
        f"the contact force should oscillate strongly, std {np.std(force):.2f} N"
    )
    assert lesson_run.metrics.contact_behaviour == "chattering"


def test_on_a_very_stiff_wall_inertia_shaping_chatters_like_admittance(
    stiff_wall: dict[str, LessonRun[Params, Metrics]],
) -> None:
    lesson_run = stiff_wall["shaping"]
    trace = lesson_run.result.trace
    force = force_size_n(trace)[final_window(trace)]
    losses = int(np.count_nonzero(np.diff((force > 1e-6).astype(int)) < 0))
    assert losses >= 2 and np.std(force) > 0.5 * lesson_run.params.contact_force_n, (
        f"shaping feeds the sensed force back: it should bounce ({losses} losses, "
        f"std {np.std(force):.2f} N)"
    )
    assert lesson_run.metrics.contact_behaviour == "chattering"


def test_the_impact_on_a_stiff_wall_overshoots_for_impedance_too(
    stiff_wall: dict[str, LessonRun[Params, Metrics]],
) -> None:
    trace = stiff_wall["impedance"].result.trace
    contact = trace.t_s >= sc.APPROACH_START_S
    force = force_size_n(trace)
    final = float(np.mean(force[final_window(trace)]))
    assert np.max(force[contact]) > 2 * final, (
        "the impact peak should exceed twice the steady force"
    )


def test_on_a_very_stiff_wall_light_admittance_diverges_and_is_reported(
    stiff_wall: dict[str, LessonRun[Params, Metrics]],
) -> None:
    lesson_run = stiff_wall["admittance_light"]
    assert lesson_run.diverged, "admittance with M_d = 0.1 kg on 3·10⁵ N/m should go unstable"
    divergence = lesson_run.result.divergence
    assert divergence is not None and "faster than" in divergence.reason
    assert np.max(np.abs(lesson_run.result.trace.qd)) > 8.0, "the joints were flung about"
    assert lesson_run.metrics.contact_behaviour == "unstable"
    assert not any(c.passed for c in lesson_run.challenges)
    figure = new_figure()
    LESSON.draw_report(figure, lesson_run)
    banners = [text for text in figure.texts if text.get_text().startswith("DIVERGED at")]
    assert len(banners) == 1, "the run's divergence is written on the report"
    figure_to_rgb(figure)  # lay it out
    renderer = figure.canvas.get_renderer()
    banner = banners[0].get_window_extent(renderer)
    titles = [axes._left_title for axes in figure.axes[:3]]  # the panels' titles (loc="left")
    assert all(title.get_text() for title in titles)
    for title in titles:
        assert not banner.overlaps(title.get_window_extent(renderer)), (
            f"the banner covers {title.get_text()!r}"
        )


def test_with_joint_friction_impedance_tracks_worse_than_admittance() -> None:
    errors = {}
    for kind in ("impedance", "admittance"):
        params = dataclasses.replace(
            Params(), controller=kind, joint_friction_nm=1.0, environment="free", push_force_n=0.0
        )
        result = build_simulation(MODEL, params).run(sc.REST_WINDOW_S[1])
        trace = result.trace
        rest = trace.t_s >= sc.REST_WINDOW_S[0]
        data = mujoco.MjData(MODEL)
        error = []
        for q in trace.q[rest]:
            data.qpos[:] = q
            mujoco.mj_kinematics(MODEL, data)
            error.append(np.hypot(*(data.site("ee").xpos[[0, 2]] - np.array(sc.FREE_END_M))))
        errors[kind] = float(np.mean(error))
        measured = LESSON.measure(params, result).free_rest_error_mm
        assert measured == pytest.approx(1e3 * errors[kind], rel=1e-6)
    assert errors["admittance"] < 1e-6, "the stiff joint PD keeps the tip within a micrometre"
    assert errors["impedance"] > 10 * errors["admittance"], (
        f"friction should spoil impedance ({1e3 * errors['impedance']:.2f} mm) far more than "
        f"admittance ({1e3 * errors['admittance']:.3f} mm)"
    )


def test_the_lesson_reports_the_wall_stiffness_mujoco_measures(
    frictionless: dict[str, LessonRun[Params, Metrics]],
) -> None:
    lesson_run = frictionless["impedance"]
    assert lesson_run.metrics.measured_wall_stiffness_n_m == pytest.approx(
        lesson_run.params.wall_stiffness_n_m, rel=0.005
    )


def rest_error_mm(trace: Trace) -> float:
    """Mean |x − x_d| at rest after the free move [mm], by MuJoCo's FK."""
    data = mujoco.MjData(MODEL)
    rest = (trace.t_s >= sc.REST_WINDOW_S[0]) & (trace.t_s < sc.REST_WINDOW_S[1])
    errors = []
    for q in trace.q[rest]:
        data.qpos[:] = q
        mujoco.mj_kinematics(MODEL, data)
        errors.append(np.hypot(*(data.site("ee").xpos[[0, 2]] - np.array(sc.FREE_END_M))))
    return 1e3 * float(np.mean(errors))


@pytest.mark.slow
def test_json_reports_stiffness_damping_and_the_comparison_for_each_controller(
    stiff_wall: dict[str, LessonRun[Params, Metrics]],
) -> None:
    params = dataclasses.replace(Params(), **dict(LESSON.headless_defaults))  # type: ignore[arg-type]
    lesson_run = run_lesson(LESSON, params)
    report = json.loads(json.dumps(lesson_run.as_json(), allow_nan=False))
    for key in ("measured_stiffness_n_m", "measured_damping_n_s_m", "measured_wall_stiffness_n_m"):
        assert isinstance(report[key], float), f"{key} missing: {report.get(key)}"
    assert set(STEP_METRIC_KEYS) <= set(report), "every lesson carries the step keys"
    assert report["steady_state_error_rad"] is not None
    table = report["comparison"]
    assert set(table) == {"impedance", "admittance"}
    for kind, row in table.items():
        assert row["measured_stiffness_n_m"] == pytest.approx(params.stiffness_x_n_m, rel=0.15)
        assert row["measured_damping_n_s_m"] > 0
        assert row["stiff_wall_behaviour"] in {"stable", "chattering", "unstable"}, kind
        # The stiff-wall entries, recomputed from the raw sensor of the same run.
        trace = stiff_wall[kind].result.trace
        force = force_size_n(trace)[final_window(trace)]
        assert row["stiff_wall_oscillation_n"] == pytest.approx(float(np.std(force)), rel=1e-6)
    # The impedance row's free-motion error, recomputed from this very run's trace.
    assert table["impedance"]["free_rest_error_mm"] == pytest.approx(
        rest_error_mm(lesson_run.result.trace), rel=1e-6
    )
    # The seed's table, as this sim measures it with the default gains and 0.5 N·m friction.
    assert table["impedance"]["free_rest_error_mm"] > 10 * table["admittance"]["free_rest_error_mm"]
    assert table["impedance"]["stiff_wall_behaviour"] == "stable"
    assert table["admittance"]["stiff_wall_behaviour"] == "chattering"
    assert (
        table["impedance"]["spring_behaviour"]
        == table["admittance"]["spring_behaviour"]
        == "stable"
    )
    assert table["impedance"]["contact_behaviour"] == lesson_run.metrics.contact_behaviour
    figure = new_figure()
    LESSON.draw_report(figure, lesson_run)
    save_figure(figure, "/tmp/impedance_admittance_report.png")
    experiment = LESSON.experiments[0]
    result = experiment.run(params, lambda fraction: None)
    assert result.summary == to_json(lesson_run.metrics.comparison), (
        "the experiment is the same comparison"
    )
    assert "stable" in result.markdown and "|" in result.markdown
    figure = new_figure()
    experiment.draw(figure, result)
    assert all("[" in a.get_ylabel() for a in figure.axes if a.get_ylabel())
    save_figure(figure, "/tmp/impedance_admittance_experiment.png")


def test_every_corner_of_the_target_box_is_within_reach() -> None:
    target = LESSON.target
    assert target is not None
    for x in (target.low_m[0], target.high_m[0]):
        for z in (target.low_m[2], target.high_m[2]):
            q = joint_angles_at(MODEL, x, z)  # raises if out of reach
            assert abs(math.sin(q[1])) > 0.3, f"({x}, {z}) is too close to the stretched arm"


def test_each_challenge_can_be_passed() -> None:
    passing: dict[str, dict[str, object]] = {
        "gentle_touch": {"approach_time_s": 1.2},
        "stiff_admittance": {
            "controller": "admittance",
            "wall_stiffness_n_m": STIFF_WALL_N_M,
            "mass_x_kg": 1.0,
            "damping_x_n_s_m": 31.0,
            "inner_kp_nm_rad": 3000.0,
            "inner_kd_nms_rad": 30.0,
        },
        "precise_despite_friction": {"controller": "admittance", "environment": "free"},
        "as_designed": {"joint_friction_nm": 0.0, "environment": "free"},
    }
    for name, changes in passing.items():
        outcome = {c.name: c.passed for c in run(**changes).challenges}
        assert outcome[name], f"{name} should pass with {changes}: {outcome}"
    default = {c.name: c.passed for c in run().challenges}
    assert not default["precise_despite_friction"], "impedance with friction is not precise"
    assert not default["as_designed"], "friction biases the impedance's measured stiffness"


def test_live_changes_and_the_browser_hooks_act_on_the_running_simulation() -> None:
    params = Params()
    simulation = build_simulation(MODEL, params)
    simulation.run(0.2)
    changed = dataclasses.replace(
        params, controller="admittance", wall_stiffness_n_m=1.0e5, joint_friction_nm=2.0
    )
    LESSON.apply_params(simulation, changed)
    assert type(simulation.controller.inner).__name__ == "AdmittanceController"  # type: ignore[attr-defined]
    assert np.all(simulation.model.dof_frictionloss == 2.0)
    wall = simulation.model.geom("wall_box").id
    assert simulation.model.geom_solref[wall, 0] < 0, "direct (negative) solref"
    target = LESSON.target
    assert target is not None
    goal = target.clamp((0.5, 0.3, 0.95))
    target.set(simulation, goal)
    simulation.run(1.0)
    np.testing.assert_allclose(target.get(simulation), goal)
    assert np.linalg.norm(simulation.data.site("ee").xpos[[0, 2]] - goal[[0, 2]]) < 0.005
    assert LESSON.force_arrows is not None
    arrows = LESSON.force_arrows(simulation)
    assert {a.name for a in arrows} == {"commanded", "measured"}
    assert all(np.all(np.isfinite(a.force_n)) and a.origin_m.shape == (3,) for a in arrows)
    assert isinstance(LESSON.push, SitePush) and LESSON.push.site == "ee"


# -- the measurement helpers on signals whose answer is known -------------------------------------


def test_the_push_schedule_is_the_sum_of_the_site_forces_applied() -> None:
    forces = sc.push_forces(12.0)
    t = np.arange(0.0, 3.0, 0.001)
    applied = np.array([sum(f.force_n[0] for f in forces if f.active_at(float(s))) for s in t])
    np.testing.assert_allclose(sc.push_force_x_n(t, 12.0), applied, atol=1e-12)
    assert applied.min() == pytest.approx(-12.0)


def test_identify_recovers_a_known_mass_spring_damper() -> None:
    """x'' = (F − B ẋ − K x)/M under the staircase push, integrated finely, then identified."""
    mass, damping, stiffness, dt = 0.4, 9.0, 700.0, 0.001
    t = np.arange(0.0, sc.APPROACH_START_S, dt)
    force = sc.push_force_x_n(t, 10.0)
    x, v, fine = 0.0, 0.0, 20
    position, velocity = np.zeros(t.size), np.zeros(t.size)
    for k in range(t.size):
        position[k], velocity[k] = x, v
        for _ in range(fine):  # semi-implicit Euler at dt / 20
            v += (force[k] - damping * v - stiffness * x) / mass * dt / fine
            x += v * dt / fine
    tip = sc.TipTrace(
        np.column_stack([0.5 + position, np.zeros(t.size)]),
        np.column_stack([velocity, np.zeros(t.size)]),
        np.zeros((t.size, 2)),
    )
    identified = sc.identify(t, tip, 10.0, dt)
    assert identified.stiffness_n_m == pytest.approx(stiffness, rel=0.01)
    assert identified.mass_kg == pytest.approx(mass, rel=0.03)
    assert identified.damping_n_s_m == pytest.approx(damping, rel=0.03)
    expected_ratio = damping / (2 * math.sqrt(stiffness * mass))
    assert identified.damping_ratio == pytest.approx(expected_ratio, rel=0.03)


def _contact_of(force_n: np.ndarray, diverged: bool = False) -> sc.Contact:
    t = sc.APPROACH_START_S + 0.001 * np.arange(force_n.size)
    external = np.column_stack([-force_n, np.zeros(force_n.size)])
    tip = sc.TipTrace(np.zeros((t.size, 2)), np.zeros((t.size, 2)), external)
    return sc.contact(t, tip, diverged)


def test_contact_classification_of_known_force_signals() -> None:
    t = 0.001 * np.arange(1500)
    touch = (t >= 0.2).astype(float)
    steady = touch * (10 + 10 * np.exp(-(t - 0.2) / 0.05))
    result = _contact_of(steady)
    assert result.behaviour == "stable" and result.losses == 0
    assert result.overshoot_pct == pytest.approx(100.0, rel=0.01)
    band = math.log(10 / 0.5)  # |F − 10| = 10 e^(−τ/0.05) falls below 0.5 N (5 %)
    assert result.settling_time_s == pytest.approx(0.05 * band, abs=0.002)
    bouncing = touch * np.maximum(0.0, 10 + 30 * np.sin(2 * np.pi * 15 * t))
    chatter = _contact_of(bouncing)
    assert chatter.behaviour == "chattering" and chatter.final_losses >= 4
    assert _contact_of(bouncing, diverged=True).behaviour == "unstable"
    assert _contact_of(np.zeros(500)).behaviour == "no contact"


@pytest.mark.slow
def test_the_lesson_runs_live_in_a_browser_tab_with_the_gizmo_and_a_controller_switch() -> None:
    from helpers import wait_until

    from lab.server.app import LabServer
    from lab.server.protocol_client import ProtocolClient

    server = LabServer({LESSON.name: LESSON}, LESSON.name, port=0, render_processes=0)
    try:
        with ProtocolClient(server.url) as client:
            wait_until(lambda: len(server.sessions) == 1, what="the tab's session")
            session = next(iter(server.sessions.values()))
            wait_until(lambda: session.stats.frames > 5, timeout_s=20, what="frames")

            def wrapper() -> sc.ScenarioController:
                controller = session.simulation.controller
                assert isinstance(controller, sc.ScenarioController)
                return controller

            client.move_gizmo("/target_xd", (0.5, 0.0, 0.9))
            wait_until(lambda: np.allclose(wrapper().inner.x_d_m, (0.5, 0.0, 0.9)), what="x_d")
            assert not wrapper().scheduled, "a dragged target stops the scenario's schedule"
            client.send_gui_value(client.gui_uuid("controller"), "admittance")
            wait_until(
                lambda: type(wrapper().inner).__name__ == "AdmittanceController",
                what="the switch to admittance",
            )
            np.testing.assert_allclose(wrapper().inner.x_d_m, (0.5, 0.0, 0.9))
            steps = session.stats.control_steps
            wait_until(lambda: session.stats.control_steps > steps + 100, what="steps")
            assert session.stats.divergences == 0
            assert np.all(np.isfinite(session.simulation.q_rad))
    finally:
        server.stop()


def test_above_the_inner_kd_limit_the_report_names_the_admittance_arm_chatters() -> None:
    base = dataclasses.replace(LESSON.default_params(), controller="admittance", environment="free")
    limit = run_lesson(LESSON, base).metrics.inner_kd_limit_nms_rad
    assert 40.0 < limit < 200.0, f"a limit inside the slider's range: {limit:.0f} N·m·s/rad"

    def torque_jitter_nm(kd: float) -> float:
        """Period-to-period change of the motor torques over the last 0.3 s, at the pose
        where the limit was computed (the run's last)."""
        run = run_lesson(LESSON, dataclasses.replace(base, inner_kd_nms_rad=kd))
        return float(np.abs(np.diff(run.result.trace.tau[-300:], axis=0)).max())

    # The narrative: "quiet at 1.05× the estimate, chattering at 1.2×".
    below, above = torque_jitter_nm(1.05 * limit), torque_jitter_nm(1.2 * limit)
    assert below < 0.5, f"at 1.05× the limit the loop is quiet: {below:.3g} N·m per period"
    assert above > 10 * below and above > 5.0, (
        f"above it the joint loop chatters: {above:.3g} N·m per period (below: {below:.3g})"
    )
    rows = {
        row[0]: row
        for row in run_rows(
            run_lesson(LESSON, dataclasses.replace(base, inner_kd_nms_rad=1.2 * limit))
        )
    }
    assert "above the limit" in rows["inner K_D limit (≈ chatter onset)"][2]


def test_the_divergence_hint_names_the_controller_in_use() -> None:
    impedance = LESSON.hint_after_divergence(Params())
    admittance = LESSON.hint_after_divergence(
        dataclasses.replace(Params(), controller="admittance")
    )
    shaped = LESSON.hint_after_divergence(dataclasses.replace(Params(), inertia_shaping=True))
    assert impedance.startswith("Impedance") and "admittance" not in impedance.lower()
    assert admittance.startswith("Admittance")
    assert shaped.startswith("Inertia-shaped impedance")


def test_the_scope_shows_the_tips_force_with_one_sign_for_measured_and_commanded() -> None:
    from lessons.impedance_admittance import SCOPE

    names = [series.label for series in SCOPE.series]
    for controller in ("impedance", "admittance"):
        params = dataclasses.replace(Params(), controller=controller)
        simulation = build_simulation(LESSON.load_model(), params)
        simulation.run(sc.SCENARIO_END_S - sc.FINAL_WINDOW_S)
        samples = []
        while simulation.time_s < sc.SCENARIO_END_S:
            simulation.step()
            samples.append(dict(zip(names, SCOPE.sample(simulation), strict=True)))
        measured = float(np.mean([s["F_x by the tip, measured [N]"] for s in samples]))
        commanded = float(np.mean([s["F_x commanded [N]"] for s in samples]))
        assert commanded > 1.0 and measured > 1.0, (
            f"{controller}: pressing into the wall, both lines should be positive: "
            f"{measured:.2f} N measured by the F/T sensor, {commanded:.2f} N commanded"
        )
        if controller == "impedance":  # (admittance chatters on this wall: no steady contact)
            assert measured == pytest.approx(commanded, rel=0.1), (
                f"in a steady contact the two lines meet: {measured:.2f} N measured, "
                f"{commanded:.2f} N commanded"
            )
