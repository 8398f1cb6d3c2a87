"""The server's seam: a lesson written here, in the test, with a 3D target on the 7-joint arm
and a controller that declares an internal signal, runs in the browser's protocol through the
unchanged server — its gizmo moves in 3D, its push acts along y, its scope plots the signal."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np
import pytest
from helpers import wait_until
from matplotlib.figure import Figure

from lab.controllers import Command, Observation
from lab.controllers.base import Signal
from lab.controllers.gravity import GravityModel
from lab.errors import LabError
from lab.kinematics import TaskSpace, inverse_kinematics
from lab.lesson import (
    Lesson,
    LessonRun,
    LiveScope,
    ScenePath,
    ScopeSeries,
    TaskSpaceTarget,
    run_lesson,
)
from lab.parameters import slider
from lab.pushes import SPACE_DIRECTIONS, SitePush
from lab.server.app import LabServer
from lab.server.protocol_client import ProtocolClient
from lab.sim import Simulation, SimulationConfig, StepReference
from lab.sim.disturbances import SiteForce

Q0 = np.array([0.0, 0.4, 0.0, -1.2, 0.0, 1.0, 0.0])
BOX_LOW_M, BOX_HIGH_M = (0.2, -0.4, 0.4), (0.7, 0.4, 1.1)


@dataclass(frozen=True)
class Params:
    kp: float = slider(
        150.0, low=10.0, high=400.0, step=1.0, unit="N·m/rad", label="Kp", help="joint stiffness"
    )


@dataclass(frozen=True)
class Metrics:
    final_error_rad: float


class ReachController:
    """Joint PD + g(q) towards the joint angles that put the hand's site at x_d (IK).

    Declares one signal: ``error_norm`` = |q_goal − q| [rad].
    """

    signals = (Signal("error_norm", "rad", 1, "distance of the joints from their goal"),)

    def __init__(self, model: mujoco.MjModel, kp: float) -> None:
        self.dt_s = 0.001
        self.kp = kp
        self.gravity = GravityModel(model)
        self.task = TaskSpace(model, "ee", axes=(0, 1, 2))
        self.q_goal = Q0.copy()
        self.task.update_kinematics(Q0)
        self.x_d_m = self.task.position_m.copy()

    def reset(self) -> None:
        pass

    def reach(self, x_d_m: np.ndarray) -> None:
        self.x_d_m = np.array(x_d_m, dtype=float)
        self.q_goal = inverse_kinematics(self.task, self.x_d_m, self.q_goal, strict=False)

    def compute(self, observation: Observation) -> Command:
        e = self.q_goal - observation.q
        tau = self.kp * e - 0.15 * self.kp * observation.qd + self.gravity.torque(observation.q)
        return Command(tau, signals={"error_norm": (float(np.linalg.norm(e)),)})


def build(model: mujoco.MjModel, params: Params) -> Simulation:
    controller = ReachController(model, params.kp)
    return Simulation(
        model, controller, StepReference.constant(Q0), SimulationConfig(), initial_q_rad=Q0
    )


def apply(simulation: Simulation, params: Params) -> None:
    simulation.controller.kp = params.kp  # type: ignore[attr-defined]


def get_target(simulation: Simulation) -> np.ndarray:
    return simulation.controller.x_d_m.copy()  # type: ignore[attr-defined]


def set_target(simulation: Simulation, x_d_m: np.ndarray) -> None:
    simulation.controller.reach(x_d_m)  # type: ignore[attr-defined]


#: The seam lesson's path: a circle of this radius [m] about the target, in a horizontal plane.
RING_RADIUS_M = 0.1
_RING = np.linspace(0.0, 2.0 * np.pi, 33)
_RING_POINTS = RING_RADIUS_M * np.stack([np.cos(_RING), np.sin(_RING), 0.0 * _RING], axis=1)


def ring_around_target(simulation: Simulation) -> tuple[ScenePath, ...]:
    controller = simulation.controller
    cached = getattr(controller, "ring", None)
    if cached is None or not np.array_equal(cached[0], controller.x_d_m):  # type: ignore[attr-defined]
        x_d = controller.x_d_m.copy()  # type: ignore[attr-defined]
        cached = (x_d, ScenePath("ring", x_d + _RING_POINTS, (255, 200, 40)))
        controller.ring = cached  # type: ignore[attr-defined]
    return (cached[1],)


def error_sample(simulation: Simulation) -> tuple[float, ...]:
    signals = simulation.latest_signals
    return (float(signals["error_norm"][0]) if "error_norm" in signals else float("nan"),)


def measure(params: Params, result) -> Metrics:  # type: ignore[no-untyped-def]
    return Metrics(float(result.trace.signals["error_norm"][-1, 0]))


def draw(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    axes = figure.subplots()
    axes.plot(run.result.trace.t_s, run.result.trace.signals["error_norm"][:, 0])
    axes.set_xlabel("time [s]")
    axes.set_ylabel("|q_goal − q| [rad]")


REACH = Lesson(
    name="reach7",
    title="Reach in 3D",
    summary="A throw-away lesson of the seam test.",
    narrative="Drag x_d anywhere in the box.",
    params_type=Params,
    model_file="arm7.xml",
    duration_s=0.3,
    build_simulation=build,
    apply_params=apply,
    measure=measure,
    challenges=(),
    draw_report=draw,
    push=SitePush(site="ee", directions=SPACE_DIRECTIONS, high_n=30.0, default_n=10.0),
    target=TaskSpaceTarget(get_target, set_target, BOX_LOW_M, BOX_HIGH_M),
    scene_paths=ring_around_target,
    scope=LiveScope(
        (ScopeSeries("|e| [rad]"),), error_sample, left_label="joint error [rad]", left_min_span=0.1
    ),
)


@pytest.fixture(scope="module")
def tab() -> Iterator[tuple[ProtocolClient, object]]:
    server = LabServer({"reach7": REACH}, "reach7", port=0, render_processes=0)
    client = ProtocolClient(server.url)
    try:
        wait_until(lambda: len(server.sessions) == 1, what="the tab's session")
        (session,) = server.sessions.values()
        wait_until(lambda: session.stats.frames > 3, what="frames")
        yield client, session
    finally:
        client.close()
        server.stop()


def test_the_signal_a_controller_declares_is_in_the_headless_trace() -> None:
    run = run_lesson(REACH, Params())
    error = run.result.trace.signals["error_norm"]
    assert error.shape == (len(run.result.trace), 1)
    expected = np.linalg.norm(Q0 - run.result.trace.q_measured, axis=1)
    np.testing.assert_allclose(error[:, 0], expected, atol=1e-12)


def test_the_target_gizmo_moves_in_3d_and_the_hand_follows_it(tab) -> None:
    client, session = tab
    gizmo = client.wait_for(lambda m: m.get("name") == "/target_xd")
    assert list(gizmo["props"]["active_axes"]) == [True, True, True], "a 3D target"
    goal = np.array([0.45, 0.25, 0.8])
    client.move_gizmo("/target_xd", tuple(goal))
    wait_until(
        lambda: np.allclose(session.simulation.controller.x_d_m, goal), what="x_d on the arm"
    )
    tip = lambda: session.simulation.data.site("ee").xpos  # noqa: E731
    wait_until(lambda: np.linalg.norm(tip() - goal) < 0.02, 20, "the hand to reach x_d")
    client.move_gizmo("/target_xd", (5.0, -5.0, 0.0))  # clamped into the declared box
    wait_until(
        lambda: np.allclose(session.simulation.controller.x_d_m, (0.7, -0.4, 0.4)),
        what="the clamped x_d",
    )


def test_the_scope_plots_the_declared_signal(tab) -> None:
    client, session = tab

    def series_labels(message: dict) -> list[str]:
        fields = message.get("props") or message.get("updates") or {}
        return [s.get("label") for s in fields.get("series") or ()][1:]

    # The tab's scope chart is made with the frame, then dressed with the lesson's series.
    client.wait_for(lambda m: series_labels(m) == ["|e| [rad]"], timeout_s=30)
    wait_until(lambda: len(session.tab.scope.samples) > 10, what="scope samples")
    values = [sample[1] for sample in session.tab.scope.samples]
    assert all(np.isfinite(values)) and max(values) >= 0.0


def test_a_push_along_y_acts_on_the_3d_arm(tab) -> None:
    client, session = tab
    direction = client.gui_uuid("push direction")
    client.send_gui_value(direction, "+y (left)")
    wait_until(lambda: session.tab.push.params.direction == "+y (left)", what="the direction")
    session.command("Push")
    wait_until(
        lambda: any(isinstance(d, SiteForce) for d in session.simulation.live_disturbances),
        what="the push",
    )
    (push,) = [d for d in session.simulation.live_disturbances if isinstance(d, SiteForce)]
    np.testing.assert_allclose(push.force_n, (0.0, 10.0, 0.0))
    assert dataclasses.is_dataclass(session.tab.push.params)


def test_the_lessons_path_is_drawn_in_3d_once_and_again_only_when_it_moves(tab) -> None:
    client, session = tab

    def ring_messages() -> list[dict]:
        return [m for m in client.messages("LineSegmentsMessage") if m["name"] == "/paths/ring"]

    wait_until(lambda: len(ring_messages()) >= 1, what="the ring drawn")
    assert ring_messages()[-1]["props"]["thickness_units"] == "screen"
    x_d = session.simulation.controller.x_d_m.copy()
    wait_until(lambda: "/paths/ring" in session.view.drawn_paths, what="the ring's points")
    sent = len(ring_messages())
    drawn = session.view.drawn_paths["/paths/ring"]
    np.testing.assert_allclose(np.linalg.norm(drawn - x_d, axis=1), RING_RADIUS_M, rtol=1e-9)
    frames = session.stats.frames
    wait_until(lambda: session.stats.frames > frames + 10, what="more frames")
    assert len(ring_messages()) == sent, "an unchanged path is not sent again"
    moved = x_d + np.array([0.0, 0.1, 0.0])
    set_target(session.simulation, moved)
    wait_until(lambda: len(ring_messages()) == sent + 1, what="the ring redrawn")
    drawn = session.view.drawn_paths["/paths/ring"]
    np.testing.assert_allclose(np.linalg.norm(drawn - moved, axis=1), RING_RADIUS_M, rtol=1e-9)


def test_a_path_must_be_a_polyline_of_finite_3d_points() -> None:
    with pytest.raises(LabError, match="shape"):
        ScenePath("flat", np.zeros((4, 2)))
    with pytest.raises(LabError, match="finite"):
        ScenePath("lost", np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]))


def _kp_tenths_of_a_second(params: Params) -> float:
    return params.kp / 1000.0


def test_a_lesson_that_declares_its_run_duration_runs_that_long_per_its_settings() -> None:
    lesson = dataclasses.replace(REACH, run_duration=_kp_tenths_of_a_second)
    for kp in (100.0, 250.0):
        run = run_lesson(lesson, Params(kp=kp))
        steps = round(kp / 1000.0 / 0.001)
        assert len(run.result.trace) == steps, f"Kp = {kp}: {kp / 1000} s of 1 ms steps"
    assert len(run_lesson(lesson, Params(kp=100.0), duration_s=0.05).result.trace) == 50, (
        "an explicit duration wins"
    )
    assert REACH.duration_for(Params()) == REACH.duration_s, "without one, duration_s"


def test_a_run_duration_that_is_not_a_positive_time_is_refused_with_its_value() -> None:
    lesson = dataclasses.replace(REACH, run_duration=lambda params: -1.0)
    with pytest.raises(LabError, match=r"reach7: run_duration gave -1\.0 s"):
        run_lesson(lesson, Params())
