"""A minimal task-space lesson for the server tests: the arm2 joints held by PD + gravity
compensation, a target x_d the browser drags (kept on the controller), a sensor force arrow.

It lives in its own module (not a test file) so the render process can import it by name.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from matplotlib.figure import Figure

from lab.controllers import Command, Observation
from lab.controllers.gravity import GravityModel
from lab.lesson import (
    ForceArrow,
    Lesson,
    LessonRun,
    LiveScope,
    ScopeSeries,
    TaskSpaceTarget,
)
from lab.parameters import slider
from lab.pushes import SitePush
from lab.sim import Simulation, SimulationConfig, StepReference

Q0 = np.array([0.6, 0.9])
X_D0 = np.array([0.5, 0.0, 0.7])


@dataclass(frozen=True)
class Params:
    kp: float = slider(
        60.0, low=0.0, high=200.0, step=1.0, unit="N·m/rad", label="Kp", help="joint stiffness"
    )


@dataclass(frozen=True)
class Metrics:
    final_shoulder_rad: float


class ProbeController:
    """Joint PD + g(q); ``x_d_m`` is only stored (the server's target lands here)."""

    def __init__(self, model: mujoco.MjModel, kp: float) -> None:
        self.dt_s = 0.001
        self.kp = kp
        self.gravity = GravityModel(model)
        self.x_d_m = X_D0.copy()

    def reset(self) -> None:
        pass

    def compute(self, observation: Observation) -> Command:
        e = observation.q_ref - observation.q
        return Command(self.kp * e - 2.0 * observation.qd + self.gravity.torque(observation.q))


def build(model: mujoco.MjModel, params: Params) -> Simulation:
    controller = ProbeController(model, params.kp)
    return Simulation(
        model, controller, StepReference.constant(Q0), SimulationConfig(), initial_q_rad=Q0
    )


def apply(simulation: Simulation, params: Params) -> None:
    controller = simulation.controller
    assert isinstance(controller, ProbeController)
    controller.kp = params.kp
    simulation.config = SimulationConfig()  # drops every disturbance, as a careless lesson might


def get_target(simulation: Simulation) -> np.ndarray:
    controller = simulation.controller
    assert isinstance(controller, ProbeController)
    return controller.x_d_m.copy()


def set_target(simulation: Simulation, x_d_m: np.ndarray) -> None:
    controller = simulation.controller
    assert isinstance(controller, ProbeController)
    controller.x_d_m = np.array(x_d_m, dtype=float)


def arrows(simulation: Simulation) -> list[ForceArrow]:
    data = simulation.data
    site = simulation.model.site("ee_sensor").id
    reading = data.sensor("ee_force").data
    world = data.site_xmat[site].reshape(3, 3) @ reading
    return [ForceArrow("measured", data.site_xpos[site].copy(), -world, (40, 120, 255))]


def tip_sample(simulation: Simulation) -> tuple[float, ...]:
    tip = simulation.data.site_xpos[simulation.model.site("ee").id]
    return (float(tip[0]), float(tip[2]), float(np.linalg.norm(simulation.data.xfrc_applied)))


SCOPE = LiveScope(
    (ScopeSeries("x [m]"), ScopeSeries("z [m]", color="#1f77b4"), ScopeSeries("|F| [N]", "right")),
    tip_sample,
    left_label="tip position [m]",
    right_label="force [N]",
)


def measure(params: Params, result) -> Metrics:  # type: ignore[no-untyped-def]
    return Metrics(float(result.trace.q[-1, 0]) if len(result.trace) else float("nan"))


def draw(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    axes = figure.subplots()
    axes.plot(run.result.trace.t_s, run.result.trace.q[:, 0])
    axes.set_xlabel("time [s]")


LESSON: Lesson[Params, Metrics] = Lesson(
    name="task_space_probe",
    title="Task-space probe",
    summary="Server test lesson.",
    narrative="A probe.",
    params_type=Params,
    model_file="arm2.xml",
    duration_s=0.2,
    build_simulation=build,
    apply_params=apply,
    measure=measure,
    challenges=(),
    draw_report=draw,
    push=SitePush(site="ee"),
    target=TaskSpaceTarget(
        get_target, set_target, (0.2, 0.0, 0.4), (0.8, 0.0, 1.1), axes=(True, False, True)
    ),
    force_arrows=arrows,
    scope=SCOPE,
    camera_position=(0.4, -2.2, 1.0),
    camera_look_at=(0.4, 0.0, 0.8),
)
