"""Report plots and sweeps rendered in a separate process: latest-value-wins, pyplot-free.

Why a process: a headless lesson run and a matplotlib draw are ~120 ms of pure Python. Run on a
thread of the server they hold the GIL, and every session's physics thread — which drops the
GIL inside each ``mj_step`` and must win it back — stalls behind them (benchmarks/gil_convoy.py:
``mj_step`` falls from ~400 k/s to a few k/s next to one busy thread). In a worker process they
cost the live arms nothing. A headless run is a pure function of (lesson name, parameters), so it
moves across cleanly; the result (the run and the image) is pickled back.

The processes sit behind :class:`RenderPool`, an ``Executor`` that replaces a process that died
and fails the jobs it had with a message for their tab (never a hang).

Each session has one :class:`ReportWorker` thread that waits on a one-slot mailbox: during a
slider drag only the newest parameters are rendered, so the final plot is never seconds late.
"""

from __future__ import annotations

import functools
import logging
import multiprocessing
import multiprocessing.connection
import os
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
#: A report whose render process died is tried this many times in all.
REPORT_ATTEMPTS = 2
#: How often a render pool's watcher checks that it is still the current one [s].
WATCH_PERIOD_S = 1.0


# -- work done in the render process (pure functions of picklable arguments) ---------------------


@functools.cache
def _model(model_file: str) -> mujoco.MjModel:
    """A compiled model, once per process (read only: every simulation copies it)."""
    return load_model(model_file)


@functools.cache
def _figure(lesson_name: str, text_scale: float = 1.0) -> Figure:
    """One reused report figure per lesson, text scale and process (reused artists draw ~2×
    faster)."""
    return new_figure(text_scale=text_scale)


def render_report(
    lesson: Lesson[Any, Any], params: Any, text_scale: float = 1.0
) -> tuple[LessonRun[Any, Any], np.ndarray]:
    """Run the lesson headless on ``params`` and draw its report: (run, RGB image), its text
    ``text_scale`` times larger (:func:`lab.plots.render.new_figure`; the projector layout's).

    The lesson itself is passed (it pickles by reference to its module's functions), so any
    lesson a server was given renders here, registered or not.
    """
    run = run_lesson(lesson, params, model=_model(lesson.model_file_for(params)))
    figure = _figure(lesson.name, text_scale)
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
    text_scale: float = 1.0,
) -> tuple[np.ndarray, int]:
    """Run :func:`lab.lesson.sweep` and draw it: (RGB image, how many runs diverged), its text
    ``text_scale`` times larger.

    Progress fractions are put on ``progress_queue`` (a manager queue: it crosses processes).
    """
    result = sweep(
        lesson,
        params,
        parameter,
        values,
        progress=progress_queue.put,
        model=_model(lesson.model_file_for(params)),
    )
    series = [(label, result.metric(key)) for key, label in lesson.sweep_metrics]
    figure = new_figure(text_scale=text_scale)
    label = spec_named(lesson.params_type, parameter).display_label
    draw_sweep(figure, label, result.values, series, float(getattr(params, parameter)))
    return figure_to_rgb(figure), sum(run.diverged for run in result.runs)


def run_experiment(
    lesson: Lesson[Any, Any], name: str, params: Any, progress_queue: Any, text_scale: float = 1.0
) -> tuple[dict[str, Any], str, np.ndarray]:
    """Run one of the lesson's experiments and draw it: (summary, markdown, RGB image), its
    text ``text_scale`` times larger.

    Progress fractions are put on ``progress_queue`` (a manager queue: it crosses processes).
    """
    experiment = next((e for e in lesson.experiments if e.name == name), None)
    if experiment is None:
        raise LabError(f"lesson {lesson.name!r} has no experiment {name!r}")
    result = experiment.run(params, progress_queue.put)
    figure = new_figure(text_scale=text_scale)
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


#: The render processes' environment, where the server's does not set these.
_RENDER_ENVIRONMENT = {"MUJOCO_GL": "disable", "OPENBLAS_NUM_THREADS": "1"}


def start_render_pool(workers: int = 1) -> ProcessPoolExecutor:
    """A pool of render processes, started with ``spawn`` (forking a process that runs threads —
    viser's, MuJoCo's — is unsafe) and warmed up in the background.

    The workers ignore Ctrl-C (the server stops them): SIGINT is ignored while they are spawned,
    so that they inherit that from their first instruction — a Ctrl-C during their imports would
    otherwise print a traceback — and again by their initializer.

    They start with MuJoCo's OpenGL off (``MUJOCO_GL=disable``, unless set): nothing here renders
    with it, and ``import mujoco`` would otherwise load glfw, which runs a Python subprocess per
    candidate library to read its version. A render process stopped during its imports leaves
    that subprocess printing a BrokenPipeError traceback into the server's terminal. And with
    one BLAS thread (``OPENBLAS_NUM_THREADS=1``, unless set): their matrices are 2×2 to 8×8, and
    on a loaded machine OpenBLAS's threads made one 4×4 triangular solve take 15.6 ms instead of
    0.02 ms (one LQR design 32 ms instead of 1.5 ms).
    """
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if in_main_thread else None
    unset = {name: value for name, value in _RENDER_ENVIRONMENT.items() if name not in os.environ}
    os.environ.update(unset)  # for the spawn only: the children copy the environment at start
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
        for name in unset:
            os.environ.pop(name, None)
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
    """Runs the work in the calling thread, one job at a time (tests, or ``render_processes=0``).

    One at a time as in a render process: the jobs reuse one cached figure per lesson, which
    two threads must not draw into at once.
    """

    def __init__(self) -> None:
        self._lock = threading.RLock()

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        future: Future[Any] = Future()
        with self._lock:
            try:
                future.set_result(fn(*args, **kwargs))
            except BaseException as error:  # handed to the caller through the future
                future.set_exception(error)
        return future


class RenderProcessLost(LabError):
    """A job's render process died before the job finished (a new process has been started)."""


class _RenderFuture(Future[Any]):
    """The future of a job in a :class:`RenderPool`: cancelling it cancels the job itself."""

    def __init__(self, job: Future[Any]) -> None:
        super().__init__()
        self._job = job
        self.cancel_requested = False

    def cancel(self) -> bool:
        # The job's done-callback settles this future (cancelled) at once.
        self.cancel_requested = True
        return self._job.cancel() or self.cancelled()


class RenderPool(Executor):
    """Render processes that are replaced when one dies, behind the ``Executor`` interface.

    When a render process dies (killed, out of memory, a crash in native code), every job it
    had fails with :class:`RenderProcessLost` — a message for the tab, never a hang — and a
    fresh pool is started at once, so the next job runs in a new process. A lost job is not
    retried here: a job that kills its process would kill the next one too (the caller may
    try again, as :class:`ReportWorker` does once).

    Args:
        workers: Number of render processes.
        start: Starts a pool (tests pass a cheaper one).
    """

    def __init__(
        self, workers: int = 1, start: Callable[[int], ProcessPoolExecutor] | None = None
    ) -> None:
        self._workers = workers
        self._start = start or start_render_pool
        self._lock = threading.Lock()
        self._closed = False
        #: How many times the processes have been replaced.
        self.restarts = 0
        self._pool = self._start(workers)
        self._start_watching(self._pool)

    def _start_watching(self, pool: ProcessPoolExecutor) -> None:
        """A thread that replaces ``pool`` as soon as one of its processes dies (also while
        idle: the next job should not wait for a process to start)."""
        threading.Thread(target=self._watch, args=(pool,), name="render-watch", daemon=True).start()

    def _watch(self, pool: ProcessPoolExecutor) -> None:
        while True:
            with self._lock:
                if self._closed or self._pool is not pool:
                    return
            # Read each time: a pool starts its processes as jobs arrive.
            processes = list((pool._processes or {}).values())  # type: ignore[attr-defined]
            sentinels = [process.sentinel for process in processes]
            if not sentinels:
                time.sleep(WATCH_PERIOD_S)
            elif multiprocessing.connection.wait(sentinels, timeout=WATCH_PERIOD_S):
                break
        self._replace(pool)

    @property
    def pids(self) -> tuple[int, ...]:
        """Process ids of the current render processes (those started so far)."""
        with self._lock:
            return tuple(self._pool._processes or ())  # type: ignore[attr-defined]

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        with self._lock:
            pool, closed = self._pool, self._closed
        if closed:
            return _failed(LabError("the lab is stopping"))
        try:
            job = pool.submit(fn, *args, **kwargs)
        except BrokenProcessPool:  # it died while idle: this job never ran, so run it anew
            replacement = self._replace(pool)
            if replacement is None:
                return _failed(LabError("the lab is stopping"))
            pool = replacement
            try:
                job = pool.submit(fn, *args, **kwargs)
            except (BrokenProcessPool, RuntimeError):
                return _failed(RenderProcessLost("the render process could not be restarted"))
        except RuntimeError:  # shut down meanwhile
            return _failed(LabError("the lab is stopping"))
        future = _RenderFuture(job)
        job.add_done_callback(lambda done: self._settle(future, done, pool))
        return future

    def _settle(self, future: _RenderFuture, job: Future[Any], pool: ProcessPoolExecutor) -> None:
        if job.cancelled():
            if future.cancel_requested or not self._closed:
                Future.cancel(future)
            else:  # cancelled by shutdown: its caller is told why, not left with a bare cancel
                future.set_exception(LabError("the lab is stopping"))
            return
        error = job.exception()
        if isinstance(error, BrokenProcessPool):
            if self._replace(pool) is None:
                future.set_exception(LabError("the lab is stopping"))
            else:
                future.set_exception(
                    RenderProcessLost(
                        "the render process stopped unexpectedly; a new one has been started"
                    )
                )
        elif error is not None:
            future.set_exception(error)
        else:
            future.set_result(job.result())

    def _replace(self, broken: ProcessPoolExecutor) -> ProcessPoolExecutor | None:
        """The current pool, replacing ``broken`` if it still is (once, however many jobs it
        failed); None once the pool is shut down."""
        with self._lock:
            if self._closed:
                return None
            if self._pool is broken:
                LOGGER.error("the render process died; starting a new one")
                broken.shutdown(wait=False, cancel_futures=True)
                self._pool = self._start(self._workers)
                self._start_watching(self._pool)
                self.restarts += 1
            return self._pool

    def shutdown(
        self, wait: bool = True, *, cancel_futures: bool = False, timeout_s: float = 2.0
    ) -> None:
        """Stop the processes: pending jobs are cancelled if asked; with ``wait``, a process
        still busy after ``timeout_s`` is terminated (a long experiment must not hold up
        stopping the lab)."""
        with self._lock:
            self._closed = True
            pool = self._pool
        processes = list((pool._processes or {}).values())  # type: ignore[attr-defined]
        pool.shutdown(wait=False, cancel_futures=cancel_futures)
        if not wait:
            return
        deadline = time.monotonic() + timeout_s
        for process in processes:
            process.join(max(0.0, deadline - time.monotonic()))
        for process in processes:
            if process.is_alive():
                LOGGER.info(
                    "a render process did not stop in time (still starting, or busy); terminating it"
                )
                process.terminate()
                process.join(1.0)
            if process.is_alive():
                process.kill()
                process.join(1.0)


def _failed(error: BaseException) -> Future[Any]:
    future: Future[Any] = Future()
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
    """Renders one session's report for the newest submitted parameters, its text
    ``text_scale`` times larger (the projector layout's, :mod:`lab.server.frame`)."""

    def __init__(
        self,
        lesson: Lesson[Any, Any],
        executor: Executor,
        on_report: Callable[[RenderedReport], None],
        on_error: Callable[[str], None],
        text_scale: float = 1.0,
    ) -> None:
        self._lesson = lesson
        self._text_scale = text_scale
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
            if request is None or self._mailbox.closed:  # closed: nobody will see the report
                return
            params, requested_at = request
            rendered = self._render(params)
            if rendered is not None:
                run, image = rendered
                self._on_report(RenderedReport(run, image, requested_at, time.perf_counter()))

    def _render(self, params: Any) -> tuple[LessonRun[Any, Any], np.ndarray] | None:
        """The run and image of ``params``, or None after telling the tab why not.

        A render process that died under the job is replaced by the pool; the job is tried
        once more in the new process.
        """
        for attempt in range(1, REPORT_ATTEMPTS + 1):
            try:
                result: tuple[LessonRun[Any, Any], np.ndarray]
                result = self._executor.submit(
                    render_report, self._lesson, params, self._text_scale
                ).result()
                return result
            except RenderProcessLost as error:
                if attempt < REPORT_ATTEMPTS and not self._mailbox.closed:
                    self._on_error(f"{error}. Drawing the report again.")
                    continue
                self._on_error(str(error))
            except LabError as error:
                self._on_error(str(error))
            except Exception:  # a bug must not kill the worker: log it, keep serving
                LOGGER.exception("report rendering failed")
                self._on_error("the report could not be drawn (see the server log)")
            return None
        return None
