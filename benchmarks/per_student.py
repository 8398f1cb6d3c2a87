"""What one student's lab costs (benchmark 10 of ``run.py``; also runnable alone): the numbers
behind the per-student limits in ``docs/classroom.md``.

    python benchmarks/per_student.py [--seconds 30] [--lessons pid_terms,computed_torque_arm7]

For each lesson, a real ``robot-lab serve`` (a child process, as jupyter-server-proxy starts it)
with one tab (a protocol client in this process, so that decoding is not counted): the lab's
process tree's CPU (cores: CPU seconds per wall second, server and render process together) and
memory (PSS), in three phases: started with no tab, one tab watching the live arm, and the
same tab moving a slider once a second (a new report each time, as a student does).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import psutil

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

#: Lessons measured by default: the lightest (one joint) and the heaviest (7 joints at 1 kHz).
DEFAULT_LESSONS = ("pid_terms", "computed_torque_arm7")
#: The slider each lesson's burst moves, with two values it alternates between.
SLIDERS = {"pid_terms": ("Kp", (40.0, 60.0)), "computed_torque_arm7": ("Kp", (300.0, 500.0))}


@dataclass(frozen=True)
class Phase:
    """One phase's cost: cores used (CPU s per wall s) and the tree's PSS at its end [MB]."""

    cores: float
    pss_mb: float


def tree(process: psutil.Process) -> list[psutil.Process]:
    return [process, *process.children(recursive=True)]


def cpu_seconds(processes: list[psutil.Process]) -> float:
    total = 0.0
    for p in processes:
        try:
            times = p.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += times.user + times.system
    return total


def pss_mb(processes: list[psutil.Process]) -> float:
    """The tree's proportional set size [MB]: each shared page (MuJoCo's, numpy's libraries,
    mapped by both processes) counted once across them, as a memory cgroup charges it — not the
    sum of RSS, which counts the shared libraries once per process."""
    total = 0
    for p in processes:
        try:
            total += p.memory_full_info().pss
        except psutil.NoSuchProcess:
            continue
    return total / 1e6


def measure(process: psutil.Process, seconds: float, during: Any = None) -> Phase:
    """The tree's cost over ``seconds`` (``during()`` called every second meanwhile)."""
    processes = tree(process)
    c0, t0 = cpu_seconds(processes), time.perf_counter()
    end = t0 + seconds
    while time.perf_counter() < end:
        if during is not None:
            during()
        time.sleep(min(1.0, max(0.0, end - time.perf_counter())))
    processes = tree(process)  # the render process may have started meanwhile
    return Phase((cpu_seconds(processes) - c0) / (time.perf_counter() - t0), pss_mb(processes))


def start_lab(lesson: str) -> tuple[subprocess.Popen[str], str]:
    """``robot-lab serve --port 0 --lesson LESSON`` and the URL it prints."""
    child = subprocess.Popen(
        [sys.executable, "-m", "lab", "serve", "--port", "0", "--lesson", lesson],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=REPO,
    )
    assert child.stdout is not None
    deadline = time.perf_counter() + 60
    for line in child.stdout:
        found = re.search(r"open (http://\S+) in a browser", line)
        if found:
            return child, found.group(1)
        if time.perf_counter() > deadline:
            break
    child.kill()
    raise RuntimeError(f"the lab for {lesson} did not print its URL")


def bench_lesson(lesson: str, seconds: float) -> dict[str, Phase]:
    from lab.server.protocol_client import ProtocolClient

    child, url = start_lab(lesson)
    process = psutil.Process(child.pid)
    try:
        phases = {"no tab": measure(process, min(seconds, 10.0))}
        client = ProtocolClient(url)
        try:
            label, values = SLIDERS.get(lesson, ("Kp", (40.0, 60.0)))
            slider = client.gui_uuid(label, timeout_s=60)
            time.sleep(3.0)  # the first report and the scene's meshes
            phases["live tab"] = measure(process, seconds)
            sent = [0]

            def move() -> None:
                client.send_gui_value(slider, values[sent[0] % 2])
                sent[0] += 1

            phases["slider 1/s"] = measure(process, seconds, move)
        finally:
            client.close()
    finally:
        child.terminate()
        try:
            child.wait(15)
        except subprocess.TimeoutExpired:
            child.kill()
    return phases


def bench_per_student(
    summary: Any | None = None, seconds: float = 30.0, lessons: Any = None
) -> None:
    blas = {k: os.environ[k] for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE") if k in os.environ}
    print(
        f"\n== 10. One student's lab: CPU and memory of `robot-lab serve` with one tab "
        f"({seconds:g} s a phase; load average {os.getloadavg()[0]:.2f}; OpenBLAS settings: "
        f"{blas or 'none set'})"
    )
    for lesson in lessons or DEFAULT_LESSONS:
        phases = bench_lesson(lesson, seconds)
        for name, phase in phases.items():
            print(f"  {lesson:<22} {name:<11} {phase.cores:5.2f} cores  {phase.pss_mb:6.0f} MB")
        worst = max(phases.values(), key=lambda phase: phase.cores)
        peak_mb = max(phase.pss_mb for phase in phases.values())
        if summary is not None:
            summary.add(
                f"10. one student, {lesson}",
                f"{worst.cores:.2f} cores",
                f"{peak_mb:.0f} MB",
                "(figures for docs/classroom.md)",
                None,
            )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="length of a phase [s]")
    parser.add_argument("--lessons", default=",".join(DEFAULT_LESSONS), help="comma-separated")
    args = parser.parse_args()
    bench_per_student(None, args.seconds, [name.strip() for name in args.lessons.split(",")])
    return 0


if __name__ == "__main__":
    sys.exit(main())
