"""The render processes: a dead one is replaced, its jobs fail with a message, stopping is quick."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

import pytest
from helpers import wait_until

from lab.errors import LabError
from lab.server.report import (
    InlineExecutor,
    RenderPool,
    RenderProcessLost,
    ReportWorker,
    render_report,
    start_render_pool,
)
from lessons import LESSONS


def bare_pool(workers: int) -> ProcessPoolExecutor:
    """A render pool without the lessons' warm-up (seconds of imports per process)."""
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
    pool.submit(os.getpid).result(timeout=60)  # its process is up
    return pool


@pytest.fixture
def pool() -> Any:
    render_pool = RenderPool(1, start=bare_pool)
    yield render_pool
    render_pool.shutdown(wait=True, cancel_futures=True, timeout_s=1.0)


def test_a_killed_render_process_is_replaced_and_the_next_job_runs_in_a_new_one(pool) -> None:
    (old_pid,) = pool.pids
    os.kill(old_pid, signal.SIGKILL)
    wait_until(lambda: pool.restarts == 1, 30, "the pool to replace its process while idle")
    new_pid = pool.submit(os.getpid).result(timeout=60)
    assert new_pid != old_pid, "the job should run in a new process"
    assert new_pid in pool.pids


def test_a_job_whose_process_dies_fails_with_a_message_instead_of_hanging(pool) -> None:
    (pid,) = pool.pids
    running = pool.submit(time.sleep, 60)
    queued = pool.submit(time.sleep, 60)
    time.sleep(0.5)  # the first is in the process now
    os.kill(pid, signal.SIGKILL)
    for future in (running, queued):
        with pytest.raises(RenderProcessLost, match="stopped unexpectedly"):
            future.result(timeout=15)
    assert isinstance(RenderProcessLost("x"), LabError), "the session shows LabErrors to its tab"
    assert pool.submit(os.getpid).result(timeout=60) != pid
    assert pool.restarts == 1, "one restart, however many jobs the process had"


def test_cancelling_a_queued_job_cancels_it(pool) -> None:
    blocker = pool.submit(time.sleep, 1.0)
    # A process pool hands the next job or two to its process at once (those run); the last of
    # several is still queued.
    queued = [pool.submit(time.sleep, 60) for _ in range(4)]
    assert queued[-1].cancel() and queued[-1].cancelled()
    blocker.result(timeout=30)
    for future in queued[:-1]:
        future.cancel()


def test_stopping_terminates_a_busy_process_and_fails_its_job() -> None:
    render_pool = RenderPool(1, start=bare_pool)
    (pid,) = render_pool.pids
    busy = render_pool.submit(time.sleep, 60)
    time.sleep(0.5)
    started = time.monotonic()
    render_pool.shutdown(wait=True, cancel_futures=True, timeout_s=0.5)
    assert time.monotonic() - started < 5, "stopping must not wait for a long job"
    with pytest.raises(LabError, match="stopping"):
        busy.result(timeout=10)
    assert not _alive(pid), "the render process should be gone"
    with pytest.raises(LabError, match="stopping"):
        render_pool.submit(os.getpid).result(timeout=1)
    assert render_pool.restarts == 0, "a stopped pool is not restarted"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie is gone for our purposes
        return stat.read().split(")")[-1].split()[0] != "Z"


def test_the_inline_executor_runs_one_job_at_a_time() -> None:
    executor = InlineExecutor()
    inside, overlaps = [0], []

    def job() -> None:
        inside[0] += 1
        overlaps.append(inside[0])
        time.sleep(0.02)
        inside[0] -= 1

    threads = [threading.Thread(target=lambda: executor.submit(job).result()) for _ in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert max(overlaps) == 1, "the jobs share a cached figure: never two at once"


class _LosesFirstJob(InlineExecutor):
    """An executor whose first job is lost to a dead render process."""

    def __init__(self) -> None:
        super().__init__()
        self.jobs = 0

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Future[Any]:
        self.jobs += 1
        if self.jobs == 1:
            future: Future[Any] = Future()
            future.set_exception(RenderProcessLost("the render process stopped unexpectedly"))
            return future
        return super().submit(fn, *args, **kwargs)


def test_a_report_lost_with_its_process_is_drawn_again_and_its_tab_told() -> None:
    lesson = LESSONS["pid_terms"]
    errors: list[str] = []
    reports: list[Any] = []
    worker = ReportWorker(lesson, _LosesFirstJob(), reports.append, errors.append)
    try:
        params = lesson.default_params()
        worker.submit(params)
        wait_until(lambda: bool(reports), 60, "the report, drawn again")
        assert len(errors) == 1 and "again" in errors[0], f"the tab is told: {errors}"
        assert reports[0].run.params == params
    finally:
        worker.close()


def test_render_report_is_what_the_worker_runs() -> None:
    lesson = LESSONS["pid_terms"]
    run, image = render_report(lesson, lesson.default_params())
    assert image.ndim == 3 and image.shape[2] == 3 and run.params == lesson.default_params()


def test_the_render_process_leaves_mujocos_opengl_and_its_subprocesses_alone() -> None:
    """glfw runs a Python subprocess at import; one that outlives a render process stopped
    during its imports prints a BrokenPipeError traceback into the server's terminal."""
    from helpers import imported

    render_pool = RenderPool(1)
    try:
        assert render_pool.submit(imported, "mujoco").result(timeout=120)
        assert not render_pool.submit(imported, "glfw").result(timeout=30)
    finally:
        render_pool.shutdown(wait=True, cancel_futures=True, timeout_s=1.0)


def test_render_processes_run_one_blas_thread_without_changing_the_servers_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    pool = start_render_pool()
    try:
        assert pool.submit(os.getenv, "OPENBLAS_NUM_THREADS").result(timeout=60) == "1"
        assert pool.submit(os.getenv, "MUJOCO_GL").result(timeout=60) in (
            "disable",
            os.getenv("MUJOCO_GL"),
        )
    finally:
        pool.shutdown()
    assert "OPENBLAS_NUM_THREADS" not in os.environ, "the server's own environment is left alone"
