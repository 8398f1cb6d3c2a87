"""One browser tab's lesson: its own simulation, widgets, 3D arm, report plot and scope.

Threads (see ../shared/STYLE.md): viser runs widget callbacks on its thread pool; they only
record the new parameter values or enqueue a command, under a lock. The session's simulation
thread owns ``MjData`` and the controller: each frame it applies the newest parameters, runs the
control periods that are due (paced to the wall clock), pushes the arm's pose in one flushed
batch, and every few frames refreshes the scope. Reports are rendered on a separate worker.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

import mujoco
import numpy as np
import viser

from lab.errors import LabError
from lab.lesson import Lesson, LessonRun
from lab.parameters import param_specs, params_as_dict, spec_named
from lab.server.pacing import RealTimePacer
from lab.server.report import (
    ProgressQueues,
    RenderedReport,
    ReportWorker,
    measure_for_sweep,
    render_report_png,
    render_sweep,
    run_experiment,
)
from lab.server.scene import ArmView
from lab.server.task_space import (
    PUSH_DIRECTIONS,
    TaskSpaceControls,
    arrow_vector_m,
    site_id,
    site_push,
)
from lab.server.widgets import ParamControls
from lab.sim.disturbances import Push, SiteForce
from lab.sim.divergence import Divergence
from lab.sim.simulation import Simulation

LOGGER = logging.getLogger("lab.server")

#: Scene updates per second for each tab.
FRAME_RATE_HZ = 40.0
#: The live scope shows this much history [s], sampled every SCOPE_SAMPLE_S.
SCOPE_WINDOW_S = 6.0
SCOPE_SAMPLE_S = 0.01
#: The scope is redrawn at most this often [s].
SCOPE_REFRESH_S = 0.1
#: Widths of the docked control panel (left) and report panel (right) [px].
CONTROL_PANEL_WIDTH_PX = 380
REPORT_PANEL_WIDTH_PX = 560
#: The report image's label (benchmarks find the image by it).
REPORT_IMAGE_LABEL = "report: a headless run of the current settings (⤢ below it: full size)"
#: A live push lasts this long [s].
LIVE_PUSH_DURATION_S = 0.15
#: A Cartesian push (lessons with ``site_push``): force range [N] and duration range [s].
SITE_PUSH_FORCE_RANGE_N = (0.0, 100.0)
SITE_PUSH_DURATION_RANGE_S = (0.05, 5.0)
#: Where a Cartesian push's arrow starts, relative to the tip [m] (towards the camera).
PUSH_ARROW_OFFSET_M = np.array([0.0, -0.08, 0.0])
#: Site forces the session itself applies (kept when a lesson rebuilds its disturbances).
LIVE_SOURCES = ("push", "hand")


@dataclasses.dataclass
class SessionStats:
    """Counters for benchmarks and tests (read from other threads; approximate)."""

    frames: int = 0
    control_steps: int = 0
    divergences: int = 0
    reports: int = 0
    last_report_latency_s: float = math.nan
    report_latencies_s: list[float] = dataclasses.field(default_factory=list)


class LessonSession:
    """A lesson running live in one tab.

    Args:
        client: The tab.
        lesson: The lesson to run.
        model: Its compiled MJCF (shared read-only; the simulation copies it).
        lesson_names: name → title of every lesson, for the picker.
        on_pick_lesson: Called with a lesson name when the user picks another lesson.
        executor: Where headless runs and plots are computed (the server's render process).
        progress_queues: Where experiments' progress comes back from (default: same process).
        frame_rate_hz: Scene update rate.
    """

    def __init__(
        self,
        client: viser.ClientHandle,
        lesson: Lesson[Any, Any],
        model: mujoco.MjModel,
        lesson_names: dict[str, str],
        on_pick_lesson: Callable[[str], None],
        executor: Executor,
        progress_queues: ProgressQueues | None = None,
        frame_rate_hz: float = FRAME_RATE_HZ,
    ) -> None:
        self.client = client
        self.lesson = lesson
        self.model = model
        self.stats = SessionStats()
        self._lock = threading.Lock()
        self._params = lesson.default_params()
        self._params_version = 0
        self._commands: queue.SimpleQueue[str] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._last_report: RenderedReport | None = None
        self._push_strength_nm = 5.0
        self._site_push_force_n = 20.0
        self._site_push_duration_s = 1.0
        self._site_push_direction = next(iter(PUSH_DIRECTIONS))
        self._push_shown = False
        self.experiment_results: dict[str, dict[str, Any]] = {}
        self._alert: tuple[float, str] = (0.0, "")
        self._scope: deque[tuple[float, ...]] = deque(maxlen=int(SCOPE_WINDOW_S / SCOPE_SAMPLE_S))
        self._frame_period_s = 1.0 / frame_rate_hz
        self._executor = executor
        self._progress_queues = progress_queues or ProgressQueues(cross_process=False)

        self.simulation = lesson.build_simulation(model, self._params)
        self.simulation.record = False
        self._build_gui(lesson_names, on_pick_lesson)
        self.view = ArmView(client, model, lesson.camera_position, lesson.camera_look_at)
        self.task_space = TaskSpaceControls(client, lesson, self.simulation)
        self._push_site = site_id(model, lesson.push_site)
        self.report_worker = ReportWorker(lesson, executor, self._show_report, self._show_error)
        self.report_worker.submit(self._params)
        self._thread = threading.Thread(
            target=self._run_loop, name=f"sim-{client.client_id}", daemon=True
        )
        self._thread.start()

    # -- GUI ------------------------------------------------------------------------------------

    def _build_gui(
        self, lesson_names: dict[str, str], on_pick_lesson: Callable[[str], None]
    ) -> None:
        gui = self.client.gui
        lesson = self.lesson
        gui.add_markdown(f"## {lesson.title}\n{lesson.summary}")
        titles = {title: name for name, title in lesson_names.items()}
        picker = gui.add_dropdown(
            "Lesson", options=tuple(titles), initial_value=lesson_names[lesson.name]
        )

        @picker.on_update
        def _(event: Any) -> None:
            name = titles.get(str(event.target.value))
            if name is not None and name != lesson.name:
                on_pick_lesson(name)

        self.status = gui.add_markdown("Starting…")
        with gui.add_folder("Actions"):
            actions = ("Reset", "New step", "Push") if lesson.new_step else ("Reset", "Push")
            buttons = gui.add_button_group("Run", options=actions)
            buttons.on_click(lambda event: self._commands.put(str(event.target.value)))
            if lesson.site_push:
                self._build_site_push(gui)
            else:
                push = gui.add_slider(
                    "push [N·m]",
                    min=-20.0,
                    max=20.0,
                    step=0.5,
                    initial_value=self._push_strength_nm,
                    hint=f"Torque of the Push button, held for {LIVE_PUSH_DURATION_S * 1000:.0f} ms",
                )
                push.on_update(lambda event: self._set_push_strength(event.target))
        specs = param_specs(lesson.params_type)
        values = params_as_dict(self._params)
        self.controls: dict[str, ParamControls] = {}
        for group in dict.fromkeys(spec.group for spec in specs):
            with gui.add_folder(group, expand_by_default=group in ("Controller", "Parameters")):
                group_specs = tuple(spec for spec in specs if spec.group == group)
                self.controls[group] = ParamControls(gui, group_specs, values, self._set_param)
        with gui.add_folder("Challenges"):
            self.challenges = gui.add_markdown(self._challenges_markdown(None))
        with gui.add_folder("Downloads"):
            downloads = gui.add_button_group("Last run", options=("Data (CSV)", "Report (PNG)"))
            downloads.on_click(lambda event: self._download(str(event.target.value)))

        panel = gui.add_panel()
        with panel.add_tab("Report", viser.Icon.CHART_LINE):
            self.report_image = gui.add_image(
                np.full((500, 800, 3), 255, dtype=np.uint8),
                label=REPORT_IMAGE_LABEL,
                format="jpeg",
                jpeg_quality=88,
            )
            scope = lesson.scope
            series: list[dict[str, Any]] = [{"label": "t [s]"}]
            for trace in scope.series:
                entry: dict[str, Any] = {
                    "label": trace.label,
                    "stroke": trace.color,
                    "width": 2 if trace.side == "left" and not trace.dashed else 1.5,
                    "scale": trace.side,
                }
                if trace.dashed:
                    entry["dash"] = (6.0, 4.0)
                series.append(entry)
            axes: list[dict[str, Any]] = [
                {"label": "time [s]"},
                {"scale": "left", "label": scope.left_label},
            ]
            scales: dict[str, Any] = {"x": {"time": False}, "left": {"auto": True}}
            if scope.right_label:
                axes.append(
                    {
                        "scale": "right",
                        "side": 1,
                        "label": scope.right_label,
                        "grid": {"show": False},
                    }
                )
                scales["right"] = {"auto": True}
            self.scope = gui.add_uplot(
                data=tuple(np.zeros(2) for _ in series),
                series=tuple(series),  # type: ignore[arg-type]
                scales=scales,
                axes=tuple(axes),  # type: ignore[arg-type]
                title="Live scope",
                aspect=2.2,
            )
        if lesson.experiments:
            with panel.add_tab("Experiments", viser.Icon.FLASK):
                self._build_experiments_tab(gui)
        with panel.add_tab("Sweep", viser.Icon.CHART_DOTS):
            self._build_sweep_tab(gui)
        with panel.add_tab("Lesson", viser.Icon.BOOK):
            gui.add_markdown(lesson.narrative)
        panel.dock_right()
        panel.set_width(REPORT_PANEL_WIDTH_PX)
        main = gui.main_panel
        main.dock_left()
        main.set_width(CONTROL_PANEL_WIDTH_PX)

    def _build_site_push(self, gui: viser.GuiApi) -> None:
        """Force, direction and duration of the Push button, a Cartesian force at the tip."""
        low_n, high_n = SITE_PUSH_FORCE_RANGE_N
        low_s, high_s = SITE_PUSH_DURATION_RANGE_S
        force = gui.add_slider(
            "push force [N]",
            min=low_n,
            max=high_n,
            step=1.0,
            initial_value=self._site_push_force_n,
            hint="Force of the Push button on the end effector (or drag the hand gizmo at the tip)",
        )
        direction = gui.add_dropdown(
            "push direction",
            options=tuple(PUSH_DIRECTIONS),
            initial_value=self._site_push_direction,
            hint="World direction of the push (the arm moves in the x–z plane)",
        )
        duration = gui.add_slider(
            "push duration [s]",
            min=low_s,
            max=high_s,
            step=0.05,
            initial_value=self._site_push_duration_s,
            hint="How long the Push button's force is held",
        )
        force.on_update(
            lambda event: self._set_site_push("_site_push_force_n", event.target, low_n, high_n)
        )
        duration.on_update(
            lambda event: self._set_site_push("_site_push_duration_s", event.target, low_s, high_s)
        )

        @direction.on_update
        def _(event: Any) -> None:
            value = event.target.value
            if value in PUSH_DIRECTIONS:
                self._site_push_direction = value
            else:
                event.target.value = self._site_push_direction

    def _set_site_push(self, attribute: str, handle: Any, low: float, high: float) -> None:
        """Clamp a push setting from the browser; refuse (and restore) a non-number."""
        value = handle.value
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            handle.value = getattr(self, attribute)
            return
        clamped = min(max(float(value), low), high)
        if clamped != value:
            handle.value = clamped
        setattr(self, attribute, clamped)

    def _build_sweep_tab(self, gui: viser.GuiApi) -> None:
        names = self.lesson.sweep_parameters
        if not names:
            gui.add_markdown("This lesson has no sweep.")
            return
        gui.add_markdown(
            "Vary one parameter over a range, the others as set, and measure each run on the "
            "simulation: the gain-effects table, measured."
        )
        self.sweep_parameter = gui.add_dropdown("parameter", options=names, initial_value=names[0])
        self.sweep_low = gui.add_number("from", initial_value=5.0)
        self.sweep_high = gui.add_number("to", initial_value=80.0)
        self.sweep_points = gui.add_slider("points", min=3, max=12, step=1, initial_value=6)
        self.sweep_button = gui.add_button("Run sweep", icon=viser.Icon.PLAYER_PLAY)
        self.sweep_progress = gui.add_progress_bar(0.0, animated=False)
        self.sweep_status = gui.add_markdown("")
        self.sweep_image = gui.add_image(np.full((500, 800, 3), 255, dtype=np.uint8), format="jpeg")

        @self.sweep_parameter.on_update
        def _(_: Any) -> None:
            spec = spec_named(self.lesson.params_type, str(self.sweep_parameter.value))
            self.sweep_low.value = spec.low
            self.sweep_high.value = spec.high
            self._label_sweep_range(spec)

        self.sweep_button.on_click(lambda _: self._run_sweep())
        self._label_sweep_range(spec_named(self.lesson.params_type, names[0]))
        spec = spec_named(self.lesson.params_type, names[0])
        self.sweep_low.value, self.sweep_high.value = max(spec.low, 5.0), min(spec.high, 80.0)

    def _build_experiments_tab(self, gui: viser.GuiApi) -> None:
        self.experiment_widgets: dict[str, dict[str, Any]] = {}
        for index, experiment in enumerate(self.lesson.experiments):
            with gui.add_folder(experiment.title, expand_by_default=index == 0):
                gui.add_markdown(experiment.description)
                button = gui.add_button(f"Run: {experiment.title}", icon=viser.Icon.PLAYER_PLAY)
                widgets = {
                    "button": button,
                    "progress": gui.add_progress_bar(0.0, animated=False),
                    "result": gui.add_markdown(""),
                    "image": gui.add_image(
                        np.full((500, 800, 3), 255, dtype=np.uint8), format="jpeg", visible=False
                    ),
                }
                self.experiment_widgets[experiment.name] = widgets
                button.on_click(lambda _, name=experiment.name: self._run_experiment(name))

    def _run_experiment(self, name: str) -> None:
        """Run on viser's thread pool; the work itself happens in the render process."""
        widgets = self.experiment_widgets[name]
        widgets["button"].disabled = True
        widgets["progress"].value = 0.0
        widgets["result"].content = "Running…"
        progress = self._progress_queues.new_queue()
        try:
            future = self._executor.submit(run_experiment, self.lesson, name, self.params, progress)
            while not future.done():
                if self._stop.is_set():
                    future.cancel()
                    return
                self._drain_progress(progress, widgets["progress"], timeout_s=0.1)
            summary, markdown, image = future.result()
            self._drain_progress(progress, widgets["progress"], timeout_s=0.0)
            widgets["progress"].value = 100.0
            widgets["image"].image = image
            widgets["image"].visible = True
            widgets["result"].content = markdown
            self.experiment_results[name] = summary
        except LabError as error:
            widgets["result"].content = f"**Could not run it:** {error}"
        finally:
            widgets["button"].disabled = False

    @staticmethod
    def _drain_progress(progress: Any, bar: Any, timeout_s: float) -> None:
        latest = None
        try:
            latest = progress.get(timeout=timeout_s) if timeout_s > 0 else progress.get_nowait()
            while True:
                latest = progress.get_nowait()
        except queue.Empty:
            pass
        except (EOFError, OSError):  # the manager is gone (server stopping)
            return
        if isinstance(latest, (int, float)) and math.isfinite(latest):
            bar.value = 100.0 * min(max(float(latest), 0.0), 1.0)

    def _label_sweep_range(self, spec: Any) -> None:
        unit = f" [{spec.unit}]" if spec.unit else ""
        self.sweep_low.label = f"from{unit}"
        self.sweep_high.label = f"to{unit}"

    # -- callbacks (viser's thread pool) ----------------------------------------------------------

    def _set_param(self, name: str, value: Any) -> None:
        with self._lock:
            self._params = dataclasses.replace(self._params, **{name: value})
            self._params_version += 1
            params = self._params
        self.report_worker.submit(params)

    def _set_push_strength(self, handle: Any) -> None:
        value = handle.value
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            handle.value = self._push_strength_nm
            return
        clamped = min(max(float(value), -20.0), 20.0)
        if clamped != value:
            handle.value = clamped
        self._push_strength_nm = clamped

    @property
    def params(self) -> Any:
        with self._lock:
            return self._params

    def _download(self, which: str) -> None:
        report = self._last_report
        if report is None:
            self.client.add_notification(
                "Nothing to download yet",
                "The first report is still being computed.",
                auto_close_seconds=4,
            )
            return
        if which.startswith("Data"):
            content = report.run.result.trace.to_csv().encode()
            self.client.send_file_download(f"{self.lesson.name}_run.csv", content)
        else:
            png = self._executor.submit(render_report_png, self.lesson, report.run).result()
            self.client.send_file_download(f"{self.lesson.name}_report.png", png)

    def _run_sweep(self) -> None:
        name = str(self.sweep_parameter.value)
        spec = spec_named(self.lesson.params_type, name)
        low, high = float(self.sweep_low.value), float(self.sweep_high.value)
        points = int(self.sweep_points.value) if math.isfinite(self.sweep_points.value) else 6
        points = min(max(points, 3), 12)
        if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
            self.sweep_status.content = f"**From** must be below **to** (got {low:g} … {high:g})."
            return
        low, high = max(low, spec.low), min(high, spec.high)
        self.sweep_low.value, self.sweep_high.value = low, high
        self.sweep_button.disabled = True
        self.sweep_status.content = f"Running {points} simulations of {spec.display_label}…"
        try:
            values = np.linspace(low, high, points).tolist()
            image, diverged = self._sweep_in_render_process(name, spec.display_label, values)
            self.sweep_image.image = image
            self.sweep_status.content = f"Done: {points} runs of {self.lesson.duration_s:g} s." + (
                f" {diverged} diverged (gaps in the curves)." if diverged else ""
            )
        except LabError as error:
            self.sweep_status.content = f"Sweep failed: {error}"
        except _SessionClosed:
            return
        finally:
            self.sweep_button.disabled = False

    def _sweep_in_render_process(
        self, name: str, label: str, values: list[float]
    ) -> tuple[np.ndarray, int]:
        """One render-process task per value (progress as each finishes), then the figure."""
        params = self.params
        futures = [
            self._executor.submit(
                measure_for_sweep, self.lesson, dataclasses.replace(params, **{name: value})
            )
            for value in values
        ]
        results = []
        for k, future in enumerate(futures):
            if self._stop.is_set():
                for pending in futures:
                    pending.cancel()
                raise _SessionClosed
            results.append(future.result())
            self.sweep_progress.value = 100.0 * (k + 1) / (len(values) + 1)
        series = [
            (
                label_with_unit,
                [math.nan if diverged else float(metrics[key]) for metrics, diverged in results],
            )
            for key, label_with_unit in self.lesson.sweep_metrics
        ]
        image = self._executor.submit(
            render_sweep, label, values, series, float(getattr(params, name))
        ).result()
        self.sweep_progress.value = 100.0
        return image, sum(diverged for _, diverged in results)

    # -- reports (report worker thread) -----------------------------------------------------------

    def _show_report(self, report: RenderedReport) -> None:
        if self._stop.is_set():
            return
        with self.client.atomic():
            self.report_image.image = report.image
            self.challenges.content = self._challenges_markdown(report.run)
        self.client.flush()  # do not wait for viser's next 1/60 s send window
        self._last_report = report
        latency = time.perf_counter() - report.requested_at_s
        self.stats.reports += 1
        self.stats.last_report_latency_s = latency
        self.stats.report_latencies_s.append(latency)

    def _show_error(self, message: str) -> None:
        self.client.add_notification(
            "Could not run the lesson", message, color="red", auto_close_seconds=8
        )

    @staticmethod
    def _challenges_markdown(run: LessonRun[Any, Any] | None) -> str:
        if run is None:
            return "Measuring…"
        lines = []
        for challenge in run.challenges:
            mark = "**PASS**" if challenge.passed else "not yet"
            lines.append(f"{mark} · **{challenge.title}**: {challenge.spec}")
        if run.diverged and run.result.divergence is not None:
            lines.append(f"**The headless run diverged:** {run.result.divergence.reason}.")
        return "\n\n".join(lines)

    # -- the simulation thread --------------------------------------------------------------------

    def _run_loop(self) -> None:
        simulation = self.simulation
        pacer = RealTimePacer(simulation.dt_s, self._frame_period_s)
        applied_version = 0
        last_scope = 0.0
        next_sample_t = 0.0
        pacer.restart(time.perf_counter())
        while not self._stop.is_set():
            frame_start = time.perf_counter()
            with self._lock:
                version, params = self._params_version, self._params
            if version != applied_version:
                self._apply_params(simulation, params)
                applied_version = version
            self._handle_commands(simulation, params, pacer)
            self.task_space.apply(simulation)
            divergence: Divergence | None = None
            for _ in range(pacer.steps_due(frame_start)):
                divergence = simulation.step()
                self.stats.control_steps += 1
                if divergence is not None:
                    break
                if simulation.time_s >= next_sample_t:
                    self._scope.append((simulation.time_s, *self._scope_sample(simulation)))
                    next_sample_t = simulation.time_s + SCOPE_SAMPLE_S
            if divergence is not None:
                self._recover(simulation, params, divergence, pacer)
                next_sample_t = 0.0
            self._draw_frame(simulation)
            if frame_start - last_scope >= SCOPE_REFRESH_S:
                self._draw_scope()
                last_scope = frame_start
            self.stats.frames += 1
            now = time.perf_counter()
            self._stop.wait(max(0.0, pacer.next_frame_s(now) - now))

    def _apply_params(self, simulation: Simulation, params: Any) -> None:
        """The lesson's live change, keeping the pushes and the hand force this tab applies."""
        live = tuple(
            d
            for d in simulation.config.disturbances
            if isinstance(d, SiteForce) and d.source in LIVE_SOURCES
        )
        self.lesson.apply_params(simulation, params)
        missing = tuple(d for d in live if d not in simulation.config.disturbances)
        if missing:
            disturbances = (*simulation.config.disturbances, *missing)
            simulation.config = dataclasses.replace(simulation.config, disturbances=disturbances)

    def _scope_sample(self, simulation: Simulation) -> tuple[float, ...]:
        return self.lesson.scope.sample(simulation)

    def _handle_commands(self, simulation: Simulation, params: Any, pacer: RealTimePacer) -> None:
        while True:
            try:
                command = self._commands.get_nowait()
            except queue.Empty:
                return
            if command == "Reset":
                self._reset(simulation, params, pacer)
            elif command == "New step" and self.lesson.new_step is not None:
                self.lesson.new_step(simulation, params)
            elif command == "Push":
                self._push(simulation)

    def _reset(self, simulation: Simulation, params: Any, pacer: RealTimePacer) -> None:
        fresh = self.lesson.build_simulation(self.model, params)
        simulation.controller = fresh.controller
        simulation.reference = fresh.reference
        simulation.config = fresh.config
        simulation.reset(fresh.initial_q_rad)
        self.task_space.after_reset(simulation)
        self._scope.clear()
        pacer.restart(time.perf_counter())

    def _push(self, simulation: Simulation) -> None:
        now = simulation.time_s
        push: Push | SiteForce
        if self.lesson.site_push:
            push = site_push(
                self.lesson.push_site,
                now,
                self._site_push_force_n,
                self._site_push_direction,
                self._site_push_duration_s,
            )
        else:
            push = Push(now, self._push_strength_nm, LIVE_PUSH_DURATION_S)
        kept = tuple(d for d in simulation.config.disturbances if not _expired_push(d, now))
        simulation.config = dataclasses.replace(simulation.config, disturbances=(*kept, push))

    def _recover(
        self, simulation: Simulation, params: Any, divergence: Divergence, pacer: RealTimePacer
    ) -> None:
        """An unstable loop is a lesson: reset the arm and tell this user why."""
        self.stats.divergences += 1
        LOGGER.info("session %s diverged: %s", self.client.client_id, divergence.reason)
        self._reset(simulation, params, pacer)
        message = (
            f"At t = {divergence.time_s:.2f} s {divergence.reason}. The arm was reset to its start. "
            f"{self.lesson.divergence_hint}"
        )
        self._alert = (time.perf_counter() + 12.0, f"**The loop went unstable.** {message}")
        self.client.add_notification(
            "The loop went unstable", message, color="red", auto_close_seconds=10
        )

    def _draw_frame(self, simulation: Simulation) -> None:
        t = simulation.time_s
        q_ref = simulation.reference.position_rad(t)
        self.view.sync_static(simulation.model)
        self.view.update(simulation.data, q_ref, simulation.qpos_index)
        pushing = any(
            isinstance(d, Push) and d.torque_at(t) != 0 for d in simulation.config.disturbances
        )
        site_force = np.zeros(3)
        for d in simulation.config.disturbances:
            if isinstance(d, SiteForce) and d.source in LIVE_SOURCES and d.active_at(t):
                site_force += d.force_n
        self._draw_push(simulation, pushing, site_force)
        self.task_space.draw(simulation, self.view)

    def _draw_push(self, simulation: Simulation, pushing: bool, site_force_n: np.ndarray) -> None:
        """The push arrow: along the joint's tangent for a torque push, along the force for a
        Cartesian one (ending at the tip, length per newton as the force arrows)."""
        if self._push_site is None:
            return
        data = simulation.data
        if np.any(site_force_n):
            # From the tip along the force, set off towards the camera (−y) so that neither the
            # arm nor the lesson's own force arrows at the tip hide it.
            vector = arrow_vector_m(site_force_n)
            origin = data.site_xpos[self._push_site] + PUSH_ARROW_OFFSET_M
            self.view.show_push(origin, vector, True)
            self._push_shown = True
            return
        if not pushing:
            if self._push_shown:
                self.view.show_push(np.zeros(3), np.zeros(3), False)
                self._push_shown = False
            return
        joint = int(simulation.model.actuator_trnid[0, 0])
        tip = data.site_xpos[self._push_site]
        tangent = np.cross(data.xaxis[joint], tip - data.xanchor[joint])
        norm = float(np.linalg.norm(tangent))
        if norm > 0:
            direction = np.sign(self._push_strength_nm) * tangent / norm * 0.25
            self.view.show_push(tip - direction, direction, True)
            self._push_shown = True

    def _draw_scope(self) -> None:
        samples = list(self._scope)
        if len(samples) < 2:
            return
        # One compact array per series on the wire (rows of the transpose are strided views).
        columns = np.asarray(samples, dtype=float).T
        self.scope.data = tuple(np.ascontiguousarray(column) for column in columns)
        live = f"Live at real time: t = {self.simulation.time_s:.1f} s"
        until, alert = self._alert
        self.status.content = f"{live}\n\n{alert}" if time.perf_counter() < until else live

    # -- lifecycle ------------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the simulation thread and the report worker (the tab is gone or switching)."""
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self.report_worker.close()


def _expired_push(disturbance: object, now_s: float) -> bool:
    """A push (a joint torque pulse or a push button's site force) that is over."""
    if isinstance(disturbance, Push) or (
        isinstance(disturbance, SiteForce) and disturbance.source == "push"
    ):
        return disturbance.time_s + disturbance.duration_s < now_s
    return False


class _SessionClosed(Exception):
    """Raised inside a long action (a sweep) when its tab has gone."""
