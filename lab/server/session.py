"""One browser tab's lesson: its simulation thread and the loop that calls the lesson's hooks.

Threads: viser runs widget callbacks on its thread pool; they only record the new parameter
values or enqueue a command, under a lock. The session's simulation thread owns ``MjData`` and
the controller: each frame it applies the newest parameters, runs the control periods that are
due (paced to the wall clock), then draws: the arm in one flushed batch, the push and the
task-space gizmos, and every few frames the live scope. Reports are rendered by the tab's
:class:`~lab.server.report.ReportWorker` in the render process; the panels (see
:mod:`lab.server.layout`) are built from the lesson's declaration.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

import mujoco
import numpy as np

from lab.lesson import Lesson, ScenePath
from lab.server.frame import TabFrame
from lab.server.layout import TabContext, build_tab
from lab.server.pacing import RealTimeMeter, RealTimePacer
from lab.server.panels.controls import NEW_STEP, PUSH, RESET
from lab.server.push import live_site_force_n
from lab.server.report import ProgressQueues, RenderedReport
from lab.server.scene import ArmView
from lab.server.shown_frame import ShownFrame
from lab.server.task_space import TaskSpaceControls
from lab.sim.divergence import Divergence
from lab.sim.simulation import Simulation

LOGGER = logging.getLogger("lab.server")

#: Scene updates per second for each tab.
FRAME_RATE_HZ = 40.0
#: Between a closed lesson's last updates and the removal of its own widgets [s] (see
#: :meth:`LessonSession.release`).
RELEASE_PAUSE_S = 0.4
#: A simulation thread that fails this many frames in a row gives up (and says so).
MAX_FAILED_FRAMES = 5


@dataclasses.dataclass
class SessionStats:
    """Counters for benchmarks and tests (read from other threads; approximate)."""

    frames: int = 0
    control_steps: int = 0
    divergences: int = 0
    reports: int = 0
    last_report_latency_s: float = math.nan
    report_latencies_s: list[float] = dataclasses.field(default_factory=list)
    real_time_factor: float = math.nan
    #: Simulated time run in this tab, summed over resets and lesson restarts [s].
    simulated_s: float = 0.0
    failed_draws: int = 0


class LessonSession:
    """A lesson running live in one tab.

    Args:
        frame: The tab's frame (its client is the tab), kept across its lessons.
        lesson: The lesson to run.
        model: Its compiled MJCF (shared read-only; the simulation copies it).
        executor: Where headless runs and plots are computed (the server's render process).
        progress_queues: Where experiments' progress comes back from (default: same process).
        frame_rate_hz: Scene update rate.
        params: The parameters to start with (default: the lesson's defaults).
        on_params: Called with the new parameters after each change (viser's thread pool).
        on_model_change: Called with the new parameters when they need another model than the
            session's (``Lesson.model_for``); the caller rebuilds the session. Without it the
            session keeps its model.
        on_report: Called with each report shown in the tab (its worker's thread).

    Attributes:
        shown: The newest frame drawn (None before the first): what following tabs mirror.
    """

    def __init__(
        self,
        frame: TabFrame,
        lesson: Lesson[Any, Any],
        model: mujoco.MjModel,
        executor: Executor,
        progress_queues: ProgressQueues | None = None,
        frame_rate_hz: float = FRAME_RATE_HZ,
        params: Any | None = None,
        on_params: Callable[[Any], None] | None = None,
        on_model_change: Callable[[Any], None] | None = None,
        on_report: Callable[[RenderedReport], None] | None = None,
    ) -> None:
        client = frame.client
        self.frame, self.client, self.lesson, self.model = frame, client, lesson, model
        self.stats = SessionStats()
        self.shown: ShownFrame | None = None
        self._lock = threading.Lock()
        self._params = lesson.default_params() if params is None else params
        self._on_params = on_params
        self._on_model_change = on_model_change
        self.model_file = lesson.model_file_for(self._params)
        self._params_version = 0
        self._commands: queue.SimpleQueue[str] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._frame_period_s = 1.0 / frame_rate_hz
        self._meter = RealTimeMeter()
        self.simulation = lesson.build_simulation(model, self._params)
        self.simulation.record = False
        context = TabContext(
            client,
            lesson,
            model,
            lambda: self.params,
            executor,
            progress_queues or ProgressQueues(cross_process=False),
            self._stop,
            frame.report_text_scale,
        )
        self.tab = build_tab(context, frame, self._set_param, self.command)
        self.view = ArmView(client, model, *lesson.camera_for(self._params))
        self.task_space = TaskSpaceControls(client, lesson, self.simulation)
        self.tab.report.start(
            lesson, executor, client, self.stats, self._stop, on_report, frame.report_text_scale
        )
        self.tab.report.submit(self._params)
        self._thread = threading.Thread(
            target=self._run_loop, name=f"sim-{client.client_id}", daemon=True
        )
        self._thread.start()

    # -- viser's thread pool ------------------------------------------------------------------

    @property
    def params(self) -> Any:
        with self._lock:
            return self._params

    def command(self, name: str) -> None:
        """A Run button (Reset, New step, Push), carried out on the simulation thread."""
        if name in (RESET, NEW_STEP, PUSH):
            self._commands.put(name)

    def _set_param(self, name: str, value: Any) -> None:
        with self._lock:
            self._params = dataclasses.replace(self._params, **{name: value})
            self._params_version += 1
            params = self._params
        if self._on_model_change is not None and (
            self.lesson.model_file_for(params) != self.model_file
        ):
            self._on_model_change(params)  # a new session on the new model takes over
            return
        self.tab.report.submit(params)
        if self._on_params is not None:
            self._on_params(params)

    # -- the simulation thread ----------------------------------------------------------------

    def _run_loop(self) -> None:
        pacer = RealTimePacer(self.simulation.dt_s, self._frame_period_s)
        pacer.restart(time.perf_counter())
        applied_version, failures = 0, 0
        while not self._stop.is_set():
            frame_start = time.perf_counter()
            try:
                applied_version = self._advance(pacer, applied_version, frame_start)
                failures = 0
            except Exception as error:  # a bug must not silently kill this tab's arm
                failures += 1
                if not self._recover_from_error(error, pacer, failures):
                    return
            try:
                self._draw(self.simulation, frame_start)
            except Exception:  # a failed frame of drawing is not worth stopping the arm for
                self.stats.failed_draws += 1
                LOGGER.warning(
                    "session %s: a frame was not drawn", self.client.client_id, exc_info=True
                )
            self.stats.frames += 1
            now = time.perf_counter()
            self._stop.wait(max(0.0, pacer.next_frame_s(now) - now))

    def _advance(self, pacer: RealTimePacer, applied_version: int, frame_start: float) -> int:
        """The simulation's part of a frame: parameters, commands, the control periods due."""
        simulation = self.simulation
        with self._lock:
            version, params = self._params_version, self._params
        if version != applied_version:
            self.lesson.apply_params(simulation, params)
        self._handle_commands(simulation, params, pacer)
        self.task_space.apply(simulation)
        divergence: Divergence | None = None
        t0 = simulation.time_s
        for _ in range(pacer.steps_due(frame_start)):
            divergence = simulation.step()
            self.stats.control_steps += 1
            if divergence is not None:
                break
            self.tab.scope.sample(simulation)
        self._meter.frame(simulation.time_s - t0, frame_start)
        self.stats.simulated_s += max(0.0, simulation.time_s - t0)
        self.stats.real_time_factor = self._meter.factor
        if divergence is not None:
            self._recover(simulation, params, divergence, pacer)
        return version

    def _draw(self, simulation: Simulation, frame_start: float) -> None:
        q_ref = simulation.reference.position_rad(simulation.time_s)
        self.view.sync_static(simulation.model)
        self.view.update(simulation.data, q_ref, simulation.qpos_index)
        self.tab.push.draw(simulation, self.view, live_site_force_n(simulation))
        markers = self.task_space.draw(simulation, self.view)
        paths: tuple[ScenePath, ...] = ()
        if self.lesson.scene_paths is not None:
            paths = tuple(self.lesson.scene_paths(simulation))
            self.view.show_paths(paths)
        self.shown = ShownFrame(
            simulation.time_s,
            simulation.data.qpos.copy(),
            np.array(q_ref, dtype=float),
            paths,
            markers,
        )
        if self.tab.scope.refresh(frame_start):
            self.tab.controls.show_live(simulation.time_s, self.stats.real_time_factor)

    def _handle_commands(self, simulation: Simulation, params: Any, pacer: RealTimePacer) -> None:
        while True:
            try:
                command = self._commands.get_nowait()
            except queue.Empty:
                return
            if command == RESET:
                self._reset(simulation, params, pacer)
            elif command == NEW_STEP and self.lesson.new_step is not None:
                self.lesson.new_step(simulation, params)
            elif command == PUSH:
                self.tab.push.fire(simulation)

    def _reset(self, simulation: Simulation, params: Any, pacer: RealTimePacer) -> None:
        fresh = self.lesson.build_simulation(self.model, params)
        simulation.controller = fresh.controller
        simulation.reference = fresh.reference
        simulation.config = fresh.config
        simulation.reset(fresh.initial_q_rad)
        self.task_space.after_reset(simulation)
        self.tab.push.after_reset()
        self.tab.scope.clear()
        pacer.restart(time.perf_counter())

    def _recover(
        self, simulation: Simulation, params: Any, divergence: Divergence, pacer: RealTimePacer
    ) -> None:
        """An unstable loop is a lesson: reset the arm and tell this user why."""
        self.stats.divergences += 1
        LOGGER.info("session %s diverged: %s", self.client.client_id, divergence.reason)
        cause = self.tab.push.blame(simulation) or self.lesson.hint_after_divergence(params)
        self._reset(simulation, params, pacer)
        self.tab.controls.alert(
            self.client,
            "The loop went unstable",
            f"At t = {divergence.time_s:.2f} s {divergence.reason}. The arm was reset to its "
            f"start. {cause}",
        )

    def _recover_from_error(self, error: Exception, pacer: RealTimePacer, failures: int) -> bool:
        """Log a failed step and reset the arm; False once it keeps failing (the loop ends)."""
        LOGGER.exception("session %s: a frame failed", self.client.client_id)
        if failures >= MAX_FAILED_FRAMES:
            self.tab.controls.notify("**The live arm stopped** after an error; reload the page.")
            return False
        try:
            self._reset(self.simulation, self.params, pacer)
            self.tab.controls.alert(
                self.client,
                "The arm was reset after an internal error",
                f"{error} (see the server log). The lesson goes on from its start.",
            )
        except Exception:
            LOGGER.exception("session %s: the reset failed too", self.client.client_id)
        return True

    # -- lifecycle ----------------------------------------------------------------------------

    @property
    def failed(self) -> bool:
        """Whether the simulation thread has given up (it kept failing) without being closed."""
        return not self._thread.is_alive() and not self._stop.is_set()

    def release(self) -> None:
        """After :meth:`close`: clear this lesson's scene and remove its own widgets (the frame's
        stay for the next lesson).

        The pause comes first. The page applies a batch's updates after its removals, so an
        update still on its way when its widget's removal arrives is an error in the console.
        The widgets updated many times a second are the frame's and are never removed; the
        lesson's own are updated rarely (a challenge's result, a sweep's progress) and
        :meth:`close` has stopped what updates them: one pause lets the page apply what was
        sent before.
        """
        self.client.scene.reset()
        self.client.flush()
        time.sleep(RELEASE_PAUSE_S)
        self.tab.remove()

    def close(self, report_timeout_s: float = 10.0) -> None:
        """Stop the simulation thread and the report worker (the tab is gone or switching).

        Args:
            report_timeout_s: How long to wait for a report being rendered (a lesson switch
                need not wait: a late report is dropped, the tab's widgets untouched).
        """
        self._stop.set()
        self.tab.close()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self.tab.report.worker.close(report_timeout_s)
