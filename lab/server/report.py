"""Report plots and sweeps rendered in a separate process: latest-value-wins, pyplot-free.

Why a process: a headless lesson run and a matplotlib draw are ~120 ms of pure Python. Run on a
thread of the server they hold the GIL, and every session's physics thread — which drops the
GIL inside each ``mj_step`` and must win it back — stalls behind them (benchmarks/gil_convoy.py:
``mj_step`` falls from ~400 k/s to a few k/s next to one busy thread). In a worker process they
cost the live arms nothing. A headless run is a pure function of (lesson name, parameters), so it
moves across cleanly; the result (the run and the image) is pickled back.

Each session has one :class:`ReportWorker` thread that waits on a one-slot mailbox: during a
slider drag only the newest parameters are rendered, so the final plot is never seconds late.
"""

from __future__ import annotations

import functools
import logging
import multiprocessing
import queue
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from matplotlib.figure import Figure

from lab.errors import LabError
from lab.lesson import Lesson, LessonRun, run_lesson, sweep
from lab.parameters import spec_named
from lab.plots.render import figure_to_png, figure_to_rgb, new_figure
from lab.plots.sweep import draw_sweep
from lab.server.pacing import LatestValue
from lab.sim.assets import load_model

LOGGER = logging.getLogger("lab.server")


# -- work done in the render process (pure functions of picklable arguments) ---------------------


@functools.cache
def _model(model_file: str) -> mujoco.MjModel:
    """A compiled model, once per process (read only: every simulation copies it)."""
    return load_model(model_file)


@functools.cache
def _figure(lesson_name: str) -> Figure:
    """One reused report figure per lesson and process (reused artists draw ~2× faster)."""
    return new_figure()


def render_report(lesson: Lesson[Any, Any], params: Any) -> tuple[LessonRun[Any, Any], np.ndarray]:
    """Run the lesson headless on ``params`` and draw its report: (run, RGB image).

    The lesson itself is passed (it pickles by reference to its module's functions), so any
    lesson a server was given renders here, registered or not.
    """
    run = run_lesson(lesson, params, model=_model(lesson.model_file))
    figure = _figure(lesson.name)
    lesson.draw_report(figure, run)
    return run, figure_to_rgb(figure)


def render_report_png(lesson: Lesson[Any, Any], run: LessonRun[Any, Any]) -> bytes:
    """The report of a finished run as PNG bytes (for a download)."""
    figure = new_figure()
    lesson.draw_report(figure, run)
    return figure_to_png(figure)


def render_sweep(
    lesson: Lesson[Any, Any],
    params: Any,
    parameter: str,
    values: Sequence[float],
    progress_queue: Any,
) -> tuple[np.ndarray, int]:
    """Run :func:`lab.lesson.sweep` and draw it: (RGB image, how many runs diverged).

    Progress fractions are put on ``progress_queue`` (a manager queue: it crosses processes).
    """
    result = sweep(
        lesson,
        params,
        parameter,
        values,
        progress=progress_queue.put,
        model=_model(lesson.model_file),
    )
    series = [(label, result.metric(key)) for key, label in lesson.sweep_metrics]
    figure = new_figure()
    label = spec_named(lesson.params_type, parameter).display_label
    draw_sweep(figure, label, result.values, series, float(getattr(params, parameter)))
    return figure_to_rgb(figure), sum(run.diverged for run in result.runs)


def run_experiment(
    lesson: Lesson[Any, Any], name: str, params: Any, progress_queue: Any
) -> tuple[dict[str, Any], str, np.ndarray]:
    """Run one of the lesson's experiments and draw it: (summary, markdown, RGB image).

    Progress fractions are put on ``progress_queue`` (a manager queue: it crosses processes).
    """
    experiment = next((e for e in lesson.experiments if e.name == name), None)
    if experiment is None:
        raise LabError(f"lesson {lesson.name!r} has no experiment {name!r}")
    result = experiment.run(params, progress_queue.put)
    figure = new_figure()
    experiment.draw(figure, result)
    return result.summary, result.markdown, figure_to_rgb(figure)


def warm_up() -> None:
    """Import the lessons and matplotlib in a fresh render process before the first request."""
    from lessons import LESSONS

    for lesson in LESSONS.values():
        _model(lesson.model_file)
        _figure(lesson.name)


def _ignore_ctrl_c() -> None:
    """Ctrl-C in a terminal reaches the whole process group; the server shuts the pool down."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def start_render_pool(workers: int = 1) -> ProcessPoolExecutor:
    """A pool of render processes, started with ``spawn`` (forking a process that runs threads —
    viser's, MuJoCo's — is unsafe) and warmed up in the background.

    The workers ignore Ctrl-C (the server stops them): SIGINT is ignored while they are spawned,
    so that they inherit that from their first instruction — a Ctrl-C during their imports would
    otherwise print a traceback — and again by their initializer.
    """
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if in_main_thread else None
    try:
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_ignore_ctrl_c,
        )
        for _ in range(workers):
            pool.submit(warm_up)  # starts the processes now, while SIGINT is ignored
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return pool


class ProgressQueues:
    """Queues that carry an experiment's progress from the render process to the session.

    A ``multiprocessing.Manager`` (its own small process) is started at the first request only:
    most sessions never run an experiment. With the inline executor a plain queue is enough.
    """

    def __init__(self, cross_process: bool) -> None:
        self._cross_process = cross_process
        self._manager: Any = None
        self._lock = threading.Lock()

    def new_queue(self) -> Any:
        if not self._cross_process:
            return queue.Queue()
        with self._lock:
            if self._manager is None:
                self._manager = multiprocessing.get_context("spawn").Manager()
            return self._manager.Queue()

    def shutdown(self) -> None:
        with self._lock:
            if self._manager is not None:
                self._manager.shutdown()
                self._manager = None


class InlineExecutor(Executor):
    """Runs the work in the calling thread (tests, or when no render process can be had)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # handed to the caller through the future
            future.set_exception(error)
        return future


# -- the session side ------------------------------------------------------------------------------


@dataclass(frozen=True)
class RenderedReport:
    """A finished report.

    Attributes:
        run: The headless run it shows.
        image: (H, W, 3) uint8 RGB.
        requested_at_s: ``time.perf_counter()`` when the parameters were submitted.
        finished_at_s: ``time.perf_counter()`` when the image was back in the server.
    """

    run: LessonRun[Any, Any]
    image: np.ndarray
    requested_at_s: float
    finished_at_s: float


class ReportWorker:
    """Renders one session's report for the newest submitted parameters."""

    def __init__(
        self,
        lesson: Lesson[Any, Any],
        executor: Executor,
        on_report: Callable[[RenderedReport], None],
        on_error: Callable[[str], None],
    ) -> None:
        self._lesson = lesson
        self._executor = executor
        self._on_report = on_report
        self._on_error = on_error
        self._mailbox: LatestValue[tuple[Any, float]] = LatestValue()
        self._thread = threading.Thread(
            target=self._loop, name=f"report-{lesson.name}", daemon=True
        )
        self._thread.start()

    def submit(self, params: Any) -> None:
        """Ask for a report of ``params`` (replaces any request not yet started)."""
        self._mailbox.put((params, time.perf_counter()))

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop after the render in progress (if any) and wait for the thread to end.

        Joining matters: a daemon thread still inside MuJoCo or matplotlib when the interpreter
        shuts down can crash the process on exit.
        """
        self._mailbox.close()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)

    def _loop(self) -> None:
        while True:
            request = self._mailbox.take()
            if request is None:
                return
            params, requested_at = request
            try:
                run, image = self._executor.submit(render_report, self._lesson, params).result()
            except LabError as error:
                self._on_error(str(error))
                continue
            except BrokenProcessPool:
                LOGGER.error("the render process died; rendering in the server from now on")
                self._executor = InlineExecutor()
                self._mailbox.put(request)
                continue
            except Exception:  # a bug must not kill the worker: log it, keep serving
                LOGGER.exception("report rendering failed")
                self._on_error("the report could not be drawn (see the server log)")
                continue
            self._on_report(RenderedReport(run, image, requested_at, time.perf_counter()))
