"""The computed-torque lesson's ``arm`` setting (arm2 | arm7), its scope joint picker and the
payload drawn at the tool: headless, on the real simulation (MuJoCo's own model, forward
kinematics and actuator forces as the independent references), and live over viser's protocol
(the tab rebuilt on the 7-joint model, the scope set up anew, the payload ball appearing and
going)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from collections.abc import Iterator
from typing import Any

import mujoco
import numpy as np
import pytest
from helpers import open_tab, wait_until

from lab.cli import main
from lab.errors import LabError
from lab.lesson import LiveScope, ScopeSeries, run_lesson
from lab.server.app import LabServer
from lab.server.panels.scope import ScopePanel
from lessons import LESSONS
from lessons.computed_torque import ARM2_LESSON, ARM7_LESSON, Arm7Params, Params
from lessons.computed_torque.arms import ARM2, ARM7, arm_model
from lessons.computed_torque.live import (
    PAYLOAD_DENSITY_KG_M3,
    make_scope,
    payload_marker,
    payload_radius_m,
)

ARM7_PARAMS = dataclasses.replace(Params(), arm="arm7", compare_on_sim=False)


# -- headless ------------------------------------------------------------------------------------


def test_arm_arm7_runs_on_the_seven_joint_model() -> None:
    assert ARM2_LESSON.model_file_for(ARM7_PARAMS) == "arm7.xml"
    model = ARM2_LESSON.load_model(ARM7_PARAMS)
    assert (model.nq, model.nu) == (7, 7), "MuJoCo's own count of arm7's joints and motors"
    lesson_run = run_lesson(ARM2_LESSON, ARM7_PARAMS, duration_s=0.3)
    assert not lesson_run.diverged
    assert lesson_run.result.trace.q.shape == (300, 7)
    assert ARM2_LESSON.duration_for(ARM7_PARAMS) == ARM7_LESSON.duration_for(Arm7Params())


def test_computed_torque_arm7_is_the_same_lesson_with_arm7_first() -> None:
    assert ARM7_LESSON.default_params().arm == "arm7" and Params().arm == "arm2"
    assert ARM7_LESSON.model_file == "arm7.xml" and ARM2_LESSON.model_file == "arm2.xml"
    same = dataclasses.replace(ARM7_PARAMS, scope_joint=Arm7Params().scope_joint)
    first = run_lesson(ARM2_LESSON, same, duration_s=0.3)
    second = run_lesson(ARM7_LESSON, dataclasses.replace(Arm7Params(), compare_on_sim=False), 0.3)
    np.testing.assert_array_equal(first.result.trace.q, second.result.trace.q)
    assert first.as_json() == second.as_json()


def test_the_cli_runs_arm7_with_the_robust_law(capsys: pytest.CaptureFixture[str]) -> None:
    settings = ["arm=arm7", "controller=robust", "compare_on_sim=false"]
    code = main(
        ["run", "computed_torque", "--json", "--duration", "0.3"]
        + [part for setting in settings for part in ("--set", setting)]
    )
    printed = json.loads(capsys.readouterr().out)
    assert code == 0 and printed["params"]["arm"] == "arm7"
    params = dataclasses.replace(ARM7_PARAMS, controller="robust")
    alone = run_lesson(ARM2_LESSON, params, duration_s=0.3)
    assert printed["max_error_rad"] == pytest.approx(alone.metrics.tracking.max_error_rad)


@pytest.mark.parametrize("setting", ["arm=arm9", "scope_joint=8"])
def test_a_bad_arm_or_joint_exits_2_with_one_line(
    capsys: pytest.CaptureFixture[str], setting: str
) -> None:
    code = main(["run", "computed_torque", "--set", setting])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    name, value = setting.split("=")
    assert f"{name}={value}" in lines[0], lines[0]


def test_a_model_that_is_not_the_arms_is_refused_naming_both() -> None:
    with pytest.raises(LabError, match=r"arm=arm7 runs on arm7.xml \(7 motors\).*has 2"):
        ARM2_LESSON.build_simulation(arm_model("arm2.xml"), ARM7_PARAMS)


def test_each_arm_has_its_own_camera() -> None:
    assert ARM2_LESSON.camera_for(Params()) == (ARM2.camera_position, ARM2.camera_look_at)
    assert ARM2_LESSON.camera_for(ARM7_PARAMS) == (ARM7.camera_position, ARM7.camera_look_at)
    assert ARM7_LESSON.camera_for(Arm7Params()) == ARM2_LESSON.camera_for(ARM7_PARAMS)


# -- the scope joint -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def arm7_moving() -> Any:
    """arm7 on its circle with a payload, 0.4 s in: every joint has an error and a torque."""
    params = dataclasses.replace(ARM7_PARAMS, payload_kg=3.0)
    simulation = ARM2_LESSON.build_simulation(arm_model("arm7.xml"), params)
    simulation.run(0.4)
    return simulation


@pytest.mark.parametrize("joint", ["1", "3", "7"])
def test_the_scope_shows_the_picked_joints_error_and_motor_force(arm7_moving, joint) -> None:
    scope = ARM2_LESSON.scope_for(dataclasses.replace(ARM7_PARAMS, scope_joint=joint))
    assert [s.label for s in scope.series] == [f"e{joint} [mrad]", f"τ{joint} [N·m]"]
    simulation = arm7_moving
    k = int(joint) - 1
    # The reference's q_d against MuJoCo's qpos, and MuJoCo's own actuator force.
    q_d = simulation.reference.position_rad(simulation.time_s)[k]
    q = simulation.data.joint(k).qpos[0]
    error_mrad, torque_nm = scope.sample(simulation)
    assert error_mrad == pytest.approx(1e3 * (q_d - q), abs=1e-9)
    assert torque_nm == pytest.approx(float(simulation.data.actuator_force[k]), abs=1e-9)
    assert abs(torque_nm) > 1e-4, "the motor is driving it (the wrist roll: ~1 mN·m)"
    assert scope is ARM2_LESSON.scope_for(dataclasses.replace(ARM7_PARAMS, scope_joint=joint))


def test_the_default_scope_joints_and_arm2s_highest_joint() -> None:
    assert ARM2_LESSON.scope_for(Params()) is make_scope(0) is ARM2_LESSON.scope
    assert ARM7_LESSON.scope_for(Arm7Params()) is make_scope(1) is ARM7_LESSON.scope
    # arm2 has two joints: a higher pick shows its joint 2, and the label says so.
    assert ARM2_LESSON.scope_for(dataclasses.replace(Params(), scope_joint="5")) is make_scope(1)


def test_the_scope_joint_picks_the_joint_of_the_step_metrics_and_the_torque_panel() -> None:
    params = dataclasses.replace(ARM7_PARAMS, scope_joint="4", initial_error_rad=0.05)
    lesson_run = run_lesson(ARM2_LESSON, params, duration_s=0.5)
    trace = lesson_run.result.trace
    error = trace.q_ref - trace.q
    # The step's IAE is ∫|r − y| dt = ∫|e| dt of the picked joint (trapezoid rule).
    iae = [float(np.trapezoid(np.abs(error[:, j]), trace.t_s)) for j in range(7)]
    assert lesson_run.metrics.step.iae == pytest.approx(iae[3], rel=1e-9)
    assert min(abs(iae[3] - iae[j]) for j in range(7) if j != 3) > 1e-6, "it is joint 4's"


class _Chart:
    def __init__(self) -> None:
        self.sent: list[str] = []

    def __setattr__(self, name: str, value: Any) -> None:
        if name != "sent":
            self.sent.append(name)
        object.__setattr__(self, name, value)


class _Client:
    @contextlib.contextmanager
    def atomic(self) -> Iterator[None]:
        yield


def test_a_scope_that_changes_sets_the_chart_up_anew_and_forgets_the_old_samples(
    arm7_moving,
) -> None:
    one = LiveScope((ScopeSeries("a"),), lambda simulation: (1.0,), "a")
    two = LiveScope((ScopeSeries("b"), ScopeSeries("c", "right")), lambda s: (2.0, 3.0), "b", "c")
    current = [one]
    chart = _Chart()
    panel = ScopePanel(_Client(), chart, one, lambda: current[0])  # type: ignore[arg-type]
    panel.sample(arm7_moving)
    assert panel.samples[-1][1:] == (1.0,)
    chart.sent.clear()
    current[0] = two
    panel._next_sample_t = 0.0
    panel.sample(arm7_moving)
    assert panel.scope is two and [s[1:] for s in panel.samples] == [(2.0, 3.0)]
    assert panel.refresh(100.0)
    assert {"series", "axes", "scales", "data"} <= set(chart.sent)
    assert [entry["label"] for entry in chart.series[1:]] == ["b", "c"]  # type: ignore[attr-defined]


# -- the payload ball -----------------------------------------------------------------------------


def test_the_payload_is_a_steel_ball_of_its_mass_at_the_tool_point(arm7_moving) -> None:
    (ball,) = payload_marker(arm7_moving)
    volume_m3 = 4.0 / 3.0 * math.pi * ball.radius_m**3
    assert volume_m3 * PAYLOAD_DENSITY_KG_M3 == pytest.approx(3.0, rel=1e-12)
    # The tool point by MuJoCo's forward kinematics on a fresh MjData at the arm's angles. The
    # ball, as the arm drawn beside it, is where the last step began (MuJoCo's kinematics run
    # before it integrates): 1 ms behind, under 0.1 mm at the tool's speed.
    model = arm_model("arm7.xml")
    data = mujoco.MjData(model)
    data.qpos[:] = arm7_moving.data.qpos
    mujoco.mj_kinematics(model, data)
    assert np.linalg.norm(ball.position_m - data.site("ee").xpos) < 1e-4
    np.testing.assert_array_equal(ball.position_m, arm7_moving.data.site("ee").xpos)
    empty = ARM2_LESSON.build_simulation(arm_model("arm7.xml"), ARM7_PARAMS)
    assert payload_marker(empty) == (), "nothing drawn without a payload"
    assert payload_radius_m(1.0) == pytest.approx(0.0312, abs=1e-4)


# -- live ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lab() -> Iterator[LabServer]:
    server = LabServer(
        {"computed_torque": LESSONS["computed_torque"]},
        "computed_torque",
        port=0,
        render_processes=0,
    )
    yield server
    server.stop()


def newest_uuid(client: Any, label_prefix: str) -> str:
    """The uuid of the newest GUI element whose label starts with ``label_prefix``."""
    for message in reversed(client.messages()):
        label = str((message.get("props") or {}).get("label") or "")
        if label.startswith(label_prefix):
            return str(message["uuid"])
    raise AssertionError(f"no {label_prefix!r} widget")


def test_the_tab_switches_arm_live_and_picks_a_joint_and_shows_the_payload(lab) -> None:
    client, session = open_tab(lab)
    try:
        assert session.model_file == "arm2.xml" and session.simulation.model.nu == 2
        client.send_gui_value(client.gui_uuid("Kp"), 400.0)
        wait_until(lambda: session.params.kp == 400.0, what="Kp = 400")
        client.send_gui_value(client.gui_uuid("arm"), "arm7")

        def rebuilt() -> Any:
            sessions = list(lab.sessions.values())
            return sessions[0] if sessions and sessions[0] is not session else None

        wait_until(lambda: rebuilt() is not None, what="a new session on arm7")
        new = rebuilt()
        assert new.model_file == "arm7.xml" and new.simulation.model.nq == 7
        assert new.params.arm == "arm7" and new.params.kp == 400.0, "the other values kept"
        np.testing.assert_allclose(new.client.camera.position, ARM7.camera_position)
        np.testing.assert_allclose(new.client.camera.look_at, ARM7.camera_look_at)
        wait_until(lambda: new.stats.frames > 3, what="arm7 to run")
        assert new.tab.scope.scope is make_scope(0)

        client.send_gui_value(newest_uuid(client, "scope joint"), "3")
        wait_until(lambda: new.tab.scope.scope is make_scope(2), what="the scope on joint 3")
        client.wait_for(
            lambda m: any(
                isinstance(entry, dict) and entry.get("label") == "e3 [mrad]"
                for entry in ((m.get("updates") or {}).get("series") or ())
            ),
            timeout_s=30.0,
        )
        assert list(lab.sessions.values()) == [new], "a joint pick keeps the model: no rebuild"

        client.click_button(newest_uuid(client, "Now"), "Pick up 3 kg")
        wait_until(lambda: "/markers/payload" in new.view.drawn_markers, what="the ball")
        centre, radius = new.view.drawn_markers["/markers/payload"]
        assert radius == pytest.approx(payload_radius_m(3.0))
        assert np.linalg.norm(centre - ARM7_TOOL_REACH_M[0]) < ARM7_TOOL_REACH_M[1]
        client.wait_for(lambda m: m.get("name") == "/markers/payload", timeout_s=30.0)
        client.click_button(newest_uuid(client, "Now"), "Drop it")
        wait_until(lambda: not new.view.drawn_markers, what="the ball gone")
    finally:
        client.close()


#: Where arm7's tool is while it goes round its circle: near the home tool point (0.55, 0, 0.6)
#: m, within the circle's diameter and the initial error's reach [m].
ARM7_TOOL_REACH_M = (np.array([0.55, 0.0, 0.6]), 0.35)


def test_a_lesson_without_the_per_setting_hooks_keeps_its_camera_and_scope() -> None:
    lesson = LESSONS["pid_terms"]
    params = lesson.default_params()
    assert lesson.camera_for(params) == (lesson.camera_position, lesson.camera_look_at)
    assert lesson.scope_for(params) is lesson.scope


@pytest.mark.parametrize(
    ("position", "radius", "named"),
    [
        ((0.0, 0.0), 0.1, "position_m"),
        ((0.0, 0.0, 1.0), 0.0, "radius_m"),
        ((0.0, math.nan, 1.0), 0.1, "position_m"),
    ],
)
def test_a_marker_refuses_a_bad_position_or_radius_naming_it(position, radius, named) -> None:
    from lab.lesson import SceneMarker

    with pytest.raises(LabError, match=named):
        SceneMarker("ball", np.array(position), radius)


def test_a_report_drawn_on_a_reused_figure_is_the_one_a_fresh_figure_draws() -> None:
    from lab.plots.render import figure_to_rgb, new_figure

    first = run_lesson(ARM2_LESSON, ARM7_PARAMS, duration_s=0.6)
    second = run_lesson(ARM2_LESSON, dataclasses.replace(ARM7_PARAMS, kp=400.0), duration_s=0.6)
    reused, fresh = new_figure(), new_figure()
    ARM2_LESSON.draw_report(reused, first)
    figure_to_rgb(reused)
    ARM2_LESSON.draw_report(reused, second)  # the same shape: its artists are reused
    ARM2_LESSON.draw_report(fresh, second)
    np.testing.assert_array_equal(figure_to_rgb(reused), figure_to_rgb(fresh))


def test_a_following_tabs_scope_takes_up_the_scope_it_mirrors() -> None:
    one = LiveScope((ScopeSeries("a"),), lambda simulation: (1.0,), "a")
    two = LiveScope((ScopeSeries("b"),), lambda simulation: (2.0,), "b")
    current = [one]
    chart = _Chart()
    panel = ScopePanel(_Client(), chart, one, lambda: current[0])  # type: ignore[arg-type]
    current[0] = two  # the presenter picked another joint
    panel.mirror([(0.0, 2.0), (0.01, 2.0)])
    assert panel.scope is two and len(panel.samples) == 2
    assert panel.refresh(100.0)
    assert [entry["label"] for entry in chart.series[1:]] == ["b"]  # type: ignore[attr-defined]
