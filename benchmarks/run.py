"""Benchmarks of the lab: headless speed, slider → plot latency, scene rate to 10 tabs.

    python benchmarks/run.py            # all of them (about 15 minutes)
    python benchmarks/run.py --only 2   # one of them (1 … 13; comma-separated)

6 and 7 are the soak and load runs (``soak.py``); 8 is linear MPC's solve time per step
(``mpc.py``); 9 is the swing-up NMPC's solve time per step; 10 is one student's lab, CPU and
memory (``per_student.py``); 11 is the adaptive_arm loop's speed; 12 (not in the default set)
is benchmark 1's control step against an older revision, ``--baseline REV``, in one process
(``step_baseline.py``); 13 is a classroom: a presenter, 29 followers and 300 sandboxes coming
and going (``classroom.py``).

Prints medians over repeated runs with their spread and a summary table. Asserts nothing and
exits 0. The machine is shared and noisy, so where it helps a ratio is measured in the same run
(raw ``mj_step`` speed is interleaved with the lesson runs).

How the server benchmarks talk to the server: a real ``LabServer`` runs in this process; the
websocket clients run in a child process (``client_proc.py``), speaking viser's own protocol
(``viser_client.py``): a browser is a separate process too, and keeping client decoding out of
this process keeps the server's CPU figure honest.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
REPO = HERE.parent
JOINT_XML = REPO / "assets" / "joint.xml"

# Targets.
RTF_TARGET = 50.0
STEP_RATIO_TARGET = 4.0  # one pid_terms control step ÷ one raw mj_step (issue #12)
LATENCY_P95_TARGET_S = 0.150
SCENE_RATE_TARGET_HZ = 30.0
REAL_TIME_TARGET = 0.99  # simulated seconds per wall second, every session
#: Lessons with a real-time-factor target of their own (headless run_lesson, recording on).
LESSON_RTF_TARGETS = {
    "computed_torque_arm7": 10.0,  # computed torque on the 7-joint arm
    "mrac": 10.0,  # MRAC on the joint (issue #15), a pure-Python adaptive law at 1 kHz
}
#: Lessons with a slider → report latency target of their own (p95) [s].
LESSON_LATENCY_TARGETS_S = {"computed_torque": 0.300, "computed_torque_arm7": 0.300}
#: The adaptive_arm loop's real-time factor (issue #15): Slotine–Li on arm2 at 1 kHz.
ADAPTIVE_ARM_RTF_TARGET = 20.0


# -- small statistics -------------------------------------------------------------------------


def pct(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if values else math.nan


def med(values: Sequence[float]) -> float:
    return float(statistics.median(values)) if values else math.nan


def spread(values: Sequence[float], fmt: Callable[[float], str]) -> str:
    return f"p25 {fmt(pct(values, 25))} / p75 {fmt(pct(values, 75))}"


def ms(seconds: float) -> str:
    return "n/a" if math.isnan(seconds) else f"{seconds * 1000:.0f} ms"


def section(title: str) -> None:
    print(f"\n=== {title} ===", flush=True)


class Summary:
    def __init__(self) -> None:
        self.rows: list[tuple[str, str, str, str, str]] = []

    def add(self, figure: str, median: str, spread_: str, target: str, met: bool | None) -> None:
        verdict = "n/a" if met is None else ("yes" if met else "NO")
        self.rows.append((figure, median, spread_, target, verdict))

    def print(self) -> None:
        header = ("figure", "median", "spread", "target", "met?")
        widths = [max(len(r[i]) for r in [header, *self.rows]) for i in range(5)]
        line = "  ".join(f"{{:<{w}}}" for w in widths)
        print("\n" + line.format(*header))
        print("  ".join("-" * w for w in widths))
        for row in self.rows:
            print(line.format(*row))


# -- benchmark 1: headless real-time factor ---------------------------------------------------


def openblas_settings() -> str:
    """Which of the OpenBLAS variables that change small linear algebra's speed are set."""
    return ", ".join(
        f"{name}={os.environ[name]}" if name in os.environ else f"{name} unset"
        for name in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
    )


def bench_headless(summary: Summary, rounds: int = 25, duration_s: float | None = None) -> None:
    import mujoco

    from lab.lesson import run_lesson
    from lessons.pid_terms import LESSON, Params

    duration = duration_s if duration_s is not None else LESSON.duration_s
    section(f"1. Headless real-time factor: pid_terms at 1 kHz control, {duration:g} s runs")
    print(f"  environment: {openblas_settings()} (left as found)")
    raw_model = mujoco.MjModel.from_xml_path(str(JOINT_XML))
    raw_data = mujoco.MjData(raw_model)
    raw_steps = round(duration / float(raw_model.opt.timestep))
    model = LESSON.load_model()
    cases = {
        "Params()": Params(),
        "Params(gravity_compensation=True)": Params(gravity_compensation=True),
    }
    rtf: dict[str, list[float]] = {name: [] for name in cases}
    step_ratio: dict[str, list[float]] = {name: [] for name in cases}
    run_ratio: dict[str, list[float]] = {name: [] for name in cases}
    cpu_ratio: dict[str, list[float]] = {name: [] for name in cases}
    raw_rate: list[float] = []

    def time_run_lesson(params: Any) -> float:
        """Wall time of a whole graded run: load, build, simulate, measure [s]."""
        t0 = time.perf_counter()
        run = run_lesson(LESSON, params, duration_s=duration)
        wall = time.perf_counter() - t0
        assert not run.diverged
        return wall

    def time_step(params: Any) -> tuple[float, float, int]:
        """Wall and CPU time of the control steps alone (Simulation.run, built beforehand) [s],
        and how many steps ran."""
        simulation = LESSON.build_simulation(model, params)
        t0, c0 = time.perf_counter(), time.process_time()
        result = simulation.run(duration)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        assert not result.diverged
        return wall, cpu, len(result.trace)

    def raw_step_s() -> tuple[float, float]:
        """Wall and CPU time of one raw mj_step [s], over as many steps as a lesson run."""
        mujoco.mj_resetData(raw_model, raw_data)
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(raw_steps):
            mujoco.mj_step(raw_model, raw_data)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        return wall / raw_steps, cpu / raw_steps

    for params in cases.values():  # warm-up (imports, caches)
        time_run_lesson(params)
        time_step(params)
    for _ in range(rounds):
        for name, params in cases.items():
            # How many raw mj_steps one lesson control step costs, the raw step timed just
            # before and after the lesson's (one control period of pid_terms is one MuJoCo step
            # of joint.xml): the ratio holds on a shared machine whose speed drifts.
            wall_before, cpu_before = raw_step_s()
            wall, cpu, steps = time_step(params)
            wall_after, cpu_after = raw_step_s()
            raw_s = (wall_before + wall_after) / 2
            raw_rate.append(1.0 / raw_s)
            step_ratio[name].append(wall / steps / raw_s)
            cpu_ratio[name].append(cpu / steps / ((cpu_before + cpu_after) / 2))
            wall = time_run_lesson(params)
            rtf[name].append(duration / wall)
            run_ratio[name].append(wall / steps / raw_s)

    def x(value: float) -> str:
        return f"{value:.0f}×"

    def x1(value: float) -> str:
        return f"{value:.1f}×"

    print(
        f"{rounds} rounds; each times, per case, raw mj_step, the steps, raw mj_step, run_lesson."
    )
    print(
        f"  raw mujoco.mj_step on assets/joint.xml: median {med(raw_rate) / 1000:.0f} k steps/s"
        f" ({1e6 / med(raw_rate):.1f} µs), {spread(raw_rate, lambda v: f'{v / 1000:.0f} k')}"
    )
    for name in cases:
        ratio = step_ratio[name]
        print(f"  {name}:")
        print(
            f"    one control step (Simulation.step): median {x1(med(ratio))} a raw mj_step, "
            f"{spread(ratio, x1)} (each round's ratio to the raw step timed around it; "
            f"{1e6 * med(ratio) / med(raw_rate):.1f} µs); target ≤ {STEP_RATIO_TARGET:g}×"
        )
        print(
            f"    the same in CPU time (time.process_time, blind to waiting for a core): median "
            f"{x1(med(cpu_ratio[name]))}, {spread(cpu_ratio[name], x1)}"
        )
        print(
            f"    run_lesson (load, build, steps, measure): real-time factor median "
            f"{x(med(rtf[name]))}, {spread(rtf[name], x)}, min {x(min(rtf[name]))}; per step "
            f"{x1(med(run_ratio[name]))} a raw mj_step ({spread(run_ratio[name], x1)})"
        )
    plain, gravity = "Params()", "Params(gravity_compensation=True)"
    summary.add(
        "1. pid_terms step / raw mj_step",
        x1(med(step_ratio[plain])),
        spread(step_ratio[plain], x1),
        f"≤ {STEP_RATIO_TARGET:g}×",
        med(step_ratio[plain]) <= STEP_RATIO_TARGET,
    )
    summary.add(
        "1. ... in CPU time (context)",
        x1(med(cpu_ratio[plain])),
        spread(cpu_ratio[plain], x1),
        "—",
        None,
    )
    summary.add(
        "1. ... with gravity compensation",
        x1(med(step_ratio[gravity])),
        spread(step_ratio[gravity], x1),
        "—",
        None,
    )
    summary.add(
        "1. RTF pid_terms (run_lesson, 3 s)",
        x(med(rtf[plain])),
        spread(rtf[plain], x),
        f"≥ {RTF_TARGET:.0f}×",
        med(rtf[plain]) >= RTF_TARGET,
    )
    summary.add(
        "1. RTF pid_terms, gravity comp.",
        x(med(rtf[gravity])),
        spread(rtf[gravity], x),
        f"≥ {RTF_TARGET:.0f}×",
        med(rtf[gravity]) >= RTF_TARGET,
    )
    summary.add(
        "1. run_lesson per step / raw mj_step",
        x1(med(run_ratio[plain])),
        spread(run_ratio[plain], x1),
        "—",
        None,
    )
    summary.add(
        "1. raw mj_step joint.xml (context)",
        f"{med(raw_rate) / 1000:.0f} k/s",
        spread(raw_rate, lambda v: f"{v / 1000:.0f} k"),
        "—",
        None,
    )


def report_breakdown(reps: int = 8) -> None:
    """What the report worker does per slider change, step by step (in this process, no server)."""
    from viser._scene_api import _encode_image_binary

    from lab.lesson import run_lesson
    from lab.plots.render import figure_to_rgb, new_figure
    from lessons.pid_terms import LESSON, Params

    model = LESSON.load_model()
    figure = new_figure()
    times: dict[str, list[float]] = {
        "run_lesson": [],
        "draw_report": [],
        "rasterise": [],
        "jpeg q88": [],
        "total": [],
    }
    for k in range(reps + 1):
        params = Params(kp=20.0 + k)
        t0 = time.perf_counter()
        run = run_lesson(LESSON, params, model=model)
        t1 = time.perf_counter()
        LESSON.draw_report(figure, run)
        t2 = time.perf_counter()
        image = figure_to_rgb(figure)
        t3 = time.perf_counter()
        _encode_image_binary(image, "jpeg", jpeg_quality=88)
        t4 = time.perf_counter()
        if k == 0:
            continue  # warm-up
        for key, value in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0), strict=True):
            times[key].append(value)
    parts = ", ".join(f"{key} {ms(med(v))}" for key, v in times.items())
    print(f"  server-side report pipeline (in-process, no server, median of {reps}): {parts}")


# -- benchmark 4: every lesson's headless run, report and graded run ---------------------------


def bench_lessons(summary: Summary, rounds: int = 5) -> None:
    """Per lesson: the real-time factor of its default run, the report's draw + rasterise time
    (what every slider change costs in the render process), and the wall time of the graded
    ``robot-lab run`` (with its headless extras: relay test, chirp, controller comparison)."""
    import dataclasses

    from lab.lesson import run_lesson
    from lab.plots.render import figure_to_rgb, new_figure
    from lessons import LESSONS

    section(f"4. Every lesson: run, report and graded run (median of {rounds})")
    figure = new_figure()
    for name, lesson in LESSONS.items():
        params = lesson.default_params()
        model = lesson.load_model(params)
        # The run's own length (a lesson's run_duration may be shorter than duration_s).
        duration = lesson.duration_for(params)
        run_lesson(lesson, params, model=model)  # warm-up
        rtf, draw, graded = [], [], []
        for _ in range(rounds):
            t0 = time.perf_counter()
            run = run_lesson(lesson, params, model=model)
            t1 = time.perf_counter()
            lesson.draw_report(figure, run)
            figure_to_rgb(figure)
            t2 = time.perf_counter()
            rtf.append(duration / (t1 - t0))
            draw.append(t2 - t1)
        if lesson.headless_defaults:
            extras = dataclasses.replace(params, **dict(lesson.headless_defaults))
            for _ in range(max(1, rounds // 2)):
                t0 = time.perf_counter()
                run_lesson(lesson, extras, model=model)
                graded.append(time.perf_counter() - t0)
        graded_text = ms(med(graded)) if graded else "—"
        print(
            f"  {name:<22} RTF median {med(rtf):5.0f}× ({spread(rtf, lambda v: f'{v:.0f}')}), "
            f"draw + rasterise {ms(med(draw))} (max {ms(max(draw))}), graded run {graded_text}"
        )
        summary.add(
            f"4. {name}: draw + rasterise", ms(med(draw)), f"max {ms(max(draw))}", "—", None
        )
        if name == "computed_torque":
            computed_torque_breakdown()
        if name in LESSON_RTF_TARGETS:  # a lesson's own target (issue #13: arm7 at 1 kHz)
            target = LESSON_RTF_TARGETS[name]
            summary.add(
                f"4. {name}: RTF (run_lesson)",
                f"{med(rtf):.1f}×",
                spread(rtf, lambda v: f"{v:.1f}×"),
                f"≥ {target:g}×",
                med(rtf) >= target,
            )


def computed_torque_breakdown(reps: int = 5) -> None:
    """What one computed-torque report costs, per arm (issue #13): the run (and its real-time
    factor), the drawing, rasterising and JPEG, as the report worker does them (in-process)."""
    import dataclasses

    from viser._scene_api import _encode_image_binary

    from lab.lesson import run_lesson
    from lab.plots.render import figure_to_rgb, new_figure
    from lessons.computed_torque import LESSON, Params

    for arm in ("arm2", "arm7"):
        base = dataclasses.replace(Params(), arm=arm)
        model = LESSON.load_model(base)
        figure = new_figure()
        times: dict[str, list[float]] = {"run": [], "draw": [], "rasterise": [], "jpeg": []}
        rtf = []
        for k in range(reps + 1):
            params = dataclasses.replace(base, kp=800.0 + k)  # a slider moved: a new run
            t0 = time.perf_counter()
            run = run_lesson(LESSON, params, model=model)
            t1 = time.perf_counter()
            LESSON.draw_report(figure, run)
            t2 = time.perf_counter()
            image = figure_to_rgb(figure)
            t3 = time.perf_counter()
            _encode_image_binary(image, "jpeg", jpeg_quality=88)
            t4 = time.perf_counter()
            if k == 0:
                continue  # warm-up
            for key, value in zip(times, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
                times[key].append(value)
            rtf.append(LESSON.duration_for(params) / (t1 - t0))
        parts = ", ".join(f"{key} {ms(med(v))}" for key, v in times.items())
        total = med([sum(parts_) for parts_ in zip(*times.values(), strict=True)])
        print(
            f"  computed_torque arm={arm}: {parts}; total {ms(total)} "
            f"(run RTF {med(rtf):.1f}×, median of {reps})"
        )


def bench_adaptive_arm(summary: Summary, rounds: int = 5, duration_s: float = 10.0) -> None:
    """adaptive_arm (issue #15): the real-time factor of its adaptive loop alone (Slotine–Li
    on arm2, the default run's simulation) and of its graded run (run_lesson: that loop, then
    computed torque on the same run for the comparison), with raw mj_step interleaved."""
    import mujoco

    from lab.lesson import run_lesson
    from lessons.adaptive_arm import LESSON, Params
    from lessons.adaptive_arm.model import arm_model
    from lessons.adaptive_arm.plant import build_simulation

    section(f"11. adaptive_arm: the adaptive loop and the graded run (median of {rounds})")
    model, params = arm_model(), Params()
    data = mujoco.MjData(model)
    loop, graded, raw = [], [], []
    build_simulation(model, params).run(1.0)  # warm-up
    for _ in range(rounds):
        simulation = build_simulation(model, params)
        t0 = time.perf_counter()
        simulation.run(duration_s)
        loop.append(duration_s / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        run_lesson(LESSON, params, duration_s=duration_s, model=model)
        graded.append(duration_s / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, int(duration_s / model.opt.timestep))
        raw.append(duration_s / (time.perf_counter() - t0))
    print(
        f"  adaptive loop RTF {med(loop):.1f}× ({spread(loop, lambda v: f'{v:.1f}')}), graded "
        f"run {med(graded):.1f}×, raw mj_step {med(raw):.0f}× (loop/raw {med(raw) / med(loop):.1f})"
    )
    summary.add(
        "11. adaptive_arm: RTF of the adaptive loop",
        f"{med(loop):.1f}×",
        spread(loop, lambda v: f"{v:.1f}×"),
        f"≥ {ADAPTIVE_ARM_RTF_TARGET:g}×",
        med(loop) >= ADAPTIVE_ARM_RTF_TARGET,
    )
    summary.add(
        "11. adaptive_arm: RTF of the graded run (2 loops)",
        f"{med(graded):.1f}×",
        spread(graded, lambda v: f"{v:.1f}×"),
        "—",
        None,
    )


# -- the server and its client process ----------------------------------------------------------


@contextlib.contextmanager
def lab_server(default_lesson: str = "pid_terms") -> Any:
    """A real LabServer on a free loopback port (viser's banner kept off our output)."""
    from lab.server.app import LabServer
    from lessons import LESSONS

    with contextlib.redirect_stdout(io.StringIO()):
        server = LabServer(LESSONS, default_lesson, host="127.0.0.1", port=0)
    try:
        yield server
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def run_clients(
    args: list[str], on_phase: Callable[[str, Any], None], timeout_s: float
) -> dict[str, Any]:
    """Run client_proc.py; call ``on_phase(name, proc)`` at each phase line; return its result."""
    with tempfile.TemporaryFile("w+") as stderr:
        proc = subprocess.Popen(
            [sys.executable, str(HERE / "client_proc.py"), *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            cwd=str(REPO),
        )
        result: dict[str, Any] | None = None
        deadline = time.perf_counter() + timeout_s
        assert proc.stdout is not None
        for line in proc.stdout:
            line = line.strip()
            if line.startswith("phase "):
                on_phase(line[6:], proc)
            elif line.startswith("result "):
                result = json.loads(line[7:])
            if time.perf_counter() > deadline:
                proc.kill()
                break
        proc.wait(timeout=30)
        if result is None:
            stderr.seek(0)
            raise RuntimeError(f"client process failed (exit {proc.returncode}):\n{stderr.read()}")
        return result


def wait_sessions(server: Any, count: int, timeout_s: float) -> list[Any]:
    deadline = time.perf_counter() + timeout_s
    while time.perf_counter() < deadline:
        sessions = list(server.sessions.values())
        if len(sessions) >= count:
            return sessions
        time.sleep(0.02)
    raise RuntimeError(f"only {len(server.sessions)} of {count} sessions appeared")


# -- benchmark 2: slider → new plot -----------------------------------------------------------


def bench_latency(summary: Summary, singles: int = 24, drags: int = 5) -> None:
    section("2. Slider → new plot latency (1 client)")
    print(
        "Method: a real LabServer; one raw websocket client in a child process speaking "
        "viser's protocol\n  sends the browser's GuiUpdateMessage for the Kp slider "
        "(uuid from the GuiSliderMessage sent at\n  connect) and times until it receives the "
        "GuiUpdateMessage carrying the report image's new _data."
    )
    report_breakdown()
    with lab_server() as server:
        marks: dict[str, int] = {}
        sessions: list[Any] = []

        def on_phase(name: str, proc: Any) -> None:
            if not sessions:
                sessions.extend(wait_sessions(server, 1, 10.0))
            marks[name] = len(sessions[0].stats.report_latencies_s)

        result = run_clients(
            ["latency", str(server.port), "--singles", str(singles), "--drags", str(drags)],
            on_phase,
            timeout_s=120.0,
        )
        server_latencies = list(sessions[0].stats.report_latencies_s)
    single = result["single_latencies_s"]
    server_single = server_latencies[marks["singles_start"] : marks["singles_end"]]
    print(
        f"  single changes, {len(single)} spaced {0.5:g} s apart "
        f"(timeouts: {result['single_timeouts']}):"
    )
    print(
        f"    client-measured send → image received: median {ms(med(single))}, "
        f"p25 {ms(pct(single, 25))}, p75 {ms(pct(single, 75))}, p95 {ms(pct(single, 95))}, "
        f"max {ms(max(single) if single else math.nan)}"
    )
    print(
        f"    server-side (session.stats.report_latencies_s: submit → image handed to viser): "
        f"median {ms(med(server_single))}, p95 {ms(pct(server_single, 95))}"
    )
    finals = [d["final_delay_s"] for d in result["drags"] if d["final_delay_s"] is not None]
    print(f"  30 Hz drags of 2 s ({len(result['drags'])}; 60 Kp values each):")
    for k, d in enumerate(result["drags"]):
        server_drag = server_latencies[marks[f"drag{k}_start"] : marks[f"drag{k}_end"]]
        print(
            f"    drag {k}: final plot {ms(d['final_delay_s'] or math.nan)} after release; "
            f"images during drag {d['images_during_drag']}, after release "
            f"{d['images_after_release']}; renders {len(server_drag)}; last render latency "
            f"(server) {ms(server_drag[-1] if server_drag else math.nan)}"
        )
    p95 = pct(single, 95)
    summary.add(
        "2. slider→plot, single changes",
        ms(med(single)),
        f"p95 {ms(p95)} (p25 {ms(pct(single, 25))} / p75 {ms(pct(single, 75))})",
        f"p95 ≤ {ms(LATENCY_P95_TARGET_S)}",
        p95 <= LATENCY_P95_TARGET_S,
    )
    summary.add(
        "2. drag: final plot after release",
        ms(med(finals)),
        f"min {ms(min(finals))} / max {ms(max(finals))}" if finals else "n/a",
        f"≤ {ms(LATENCY_P95_TARGET_S)} (assumed)",
        bool(finals) and max(finals) <= LATENCY_P95_TARGET_S,
    )


# -- benchmark 5: slider → new plot in the other lessons --------------------------------------

#: Lesson → the slider benchmark 5 moves (a label prefix).
LESSON_SLIDERS = {
    "pid_terms": "Kp",  # again here, so every lesson's figure comes from one run
    "ziegler_nichols": "step",
    "pole_placement": "ωn",
    "lqr": "log10 Q_angle",
    "lqr_arm2": "log10 Q_angle",
    "impedance_admittance": "K_d x",
    "frequency_response": "Kp",
    "computed_torque": "Kp",
    "computed_torque_arm7": "Kp",
    "mpc": "horizon N",
    "mrac": "ω_m",
}


def bench_lesson_latency(summary: Summary, singles: int = 12) -> None:
    """Benchmark 2's single changes in every lesson, against the p95 target."""
    section(f"5. Slider → new plot latency in every lesson ({singles} changes each)")
    for lesson, slider in LESSON_SLIDERS.items():
        with lab_server(lesson) as server:
            try:
                result = run_clients(
                    [
                        "latency",
                        str(server.port),
                        "--singles",
                        str(singles),
                        "--drags",
                        "0",
                        "--slider",
                        slider,
                    ],
                    lambda name, proc: None,
                    timeout_s=120.0,
                )
            except RuntimeError as error:
                print(f"  {lesson}: failed: {error}".splitlines()[0])
                continue
        single = result["single_latencies_s"]
        print(
            f"  {lesson:<22} slider {slider!r}: median {ms(med(single))}, p95 "
            f"{ms(pct(single, 95))}, max {ms(max(single) if single else math.nan)} "
            f"(timeouts {result['single_timeouts']})"
        )
        p95 = pct(single, 95)
        target_s = LESSON_LATENCY_TARGETS_S.get(lesson, LATENCY_P95_TARGET_S)
        summary.add(
            f"5. slider→plot, {lesson}",
            ms(med(single)),
            f"p95 {ms(p95)}",
            f"p95 ≤ {ms(target_s)}",
            None if math.isnan(p95) else p95 <= target_s,
        )


# -- benchmark 3: scene rate to 10 clients ----------------------------------------------------


def _window_figures(
    window: dict[str, Any], start: dict[str, Any], end: dict[str, Any]
) -> dict[str, Any]:
    """One measurement window: client-side rates and gaps, server-side sim and CPU figures."""
    wall = end["wall"] - start["wall"]
    sim, steps, frames = [], [], []
    for (t0, n0, f0, d0, dt), (t1, n1, f1, d1, _) in zip(
        start["sessions"], end["sessions"], strict=True
    ):
        if d1 == d0:  # a divergence resets sim time; none expected with these parameters
            sim.append((t1 - t0) / wall)
        steps.append((n1 - n0) * dt / wall)
        frames.append((f1 - f0) / wall)
    return {
        "rates": [c["rate_hz"] for c in window["clients"]],
        "gaps": [g for c in window["clients"] for g in c["gaps_s"]],
        "sim": sim,
        "steps": steps,
        "frames": frames,
        "cpu": (end["cpu"] - start["cpu"]) / wall,
        "client_cpu": window["client_cpu_frac"],
    }


def _print_window(label: str, f: dict[str, Any]) -> None:
    print(
        f"  {label}: received scene rate per client min {min(f['rates']):.1f} / median "
        f"{med(f['rates']):.1f} / max {max(f['rates']):.1f} Hz; frame loop median "
        f"{med(f['frames']):.1f} Hz; sim time/wall min {min(f['sim']):.3f}; server CPU "
        f"{f['cpu']:.2f} cores, client process {f['client_cpu']:.2f}"
    )


def bench_scene(
    summary: Summary,
    clients: int = 10,
    windows: int = 3,
    window_s: float = 10.0,
    drag_window: bool = True,
) -> None:
    section(f"3. Scene updates to {clients} clients, each with its own session")
    print(
        f"Method: {clients} raw websocket clients (one child process) count the websocket "
        "frames carrying\n  SceneNodeUpdateMessage batched_wxyzs/batched_positions of the "
        f"arm (/bodies/...); {windows} windows of {window_s:g} s.\n  viser sends a pose only "
        'when it changed, so every client presses "New step" once a second\n  (a live '
        "command, no report render): every arm keeps swinging."
    )
    with lab_server() as server:
        snapshots: dict[str, dict[str, Any]] = {}
        sessions: list[Any] = []

        def on_phase(name: str, proc: Any) -> None:
            if not sessions:
                sessions.extend(wait_sessions(server, clients, 30.0))
            if name == "live":  # let every session's first report render, then start
                deadline = time.perf_counter() + 60.0
                while time.perf_counter() < deadline and any(s.stats.reports < 1 for s in sessions):
                    time.sleep(0.05)
                proc.stdin.write("go\n")
                proc.stdin.flush()
                return
            snapshots[name] = {
                "wall": time.perf_counter(),
                "cpu": time.process_time(),
                "sessions": [
                    (
                        s.simulation.time_s,
                        s.stats.control_steps,
                        s.stats.frames,
                        s.stats.divergences,
                        s.simulation.dt_s,
                    )
                    for s in sessions
                ],
                "tab0_reports": len(sessions[0].stats.report_latencies_s),
            }

        args = [
            "scene",
            str(server.port),
            "--clients",
            str(clients),
            "--windows",
            str(windows),
            "--window-s",
            str(window_s),
        ]
        result = run_clients(
            args + (["--drag-window"] if drag_window else []),
            on_phase,
            timeout_s=90.0 + (windows + 1) * window_s * 2,
        )
        tab0_latencies = list(sessions[0].stats.report_latencies_s)
    figs = [
        _window_figures(window, snapshots[f"window{w}_start"], snapshots[f"window{w}_end"])
        for w, window in enumerate(result["windows"])
    ]
    for w, f in enumerate(figs):
        _print_window(f"window {w}", f)
    rates = [r for f in figs for r in f["rates"]]
    gaps = [g for f in figs for g in f["gaps"]]
    sim = [r for f in figs for r in f["sim"]]
    steps = [r for f in figs for r in f["steps"]]
    frames = [r for f in figs for r in f["frames"]]
    cpu = [f["cpu"] for f in figs]
    print(
        f"  received scene rate over {len(rates)} client-windows: median {med(rates):.2f} Hz, "
        f"p5 {pct(rates, 5):.2f}, min {min(rates):.2f}"
    )
    print(
        f"  interval between pose frames at a client: median {ms(med(gaps))}, p95 "
        f"{ms(pct(gaps, 95))}, p99 {ms(pct(gaps, 99))}, worst {ms(max(gaps))}"
    )
    print(
        f"  session frame loop (server side, stats.frames): median {med(frames):.2f} Hz, "
        f"min {min(frames):.2f} Hz"
    )
    print(
        f"  sim time / wall (simulation.time_s): median {med(sim):.4f}, min {min(sim):.4f}; "
        f"control steps × dt / wall: median {med(steps):.4f}, min {min(steps):.4f}"
    )
    print(
        f"  server process CPU (process_time / wall): median {med(cpu):.2f} cores of "
        f"{os.cpu_count()}; clients closed early: {result['closed_early']}"
    )
    tolerance = 1.0 / window_s  # a window edge can cut one frame
    summary.add(
        f"3. scene rate per client ({clients} clients)",
        f"{med(rates):.1f} Hz",
        f"min {min(rates):.1f} / p5 {pct(rates, 5):.1f} Hz",
        f"≥ {SCENE_RATE_TARGET_HZ:.0f} Hz each",
        min(rates) >= SCENE_RATE_TARGET_HZ - tolerance,
    )
    summary.add(
        "3. session frame loop (server side)",
        f"{med(frames):.1f} Hz",
        f"min {min(frames):.1f} Hz",
        "(context)",
        None,
    )
    summary.add(
        "3. sim time / wall, every session",
        f"{med(sim):.3f}",
        f"min {min(sim):.3f}",
        f"≥ {REAL_TIME_TARGET} each",
        min(sim) >= REAL_TIME_TARGET and min(steps) >= REAL_TIME_TARGET,
    )
    summary.add(
        f"3. server CPU ({clients} clients)",
        f"{med(cpu):.2f} cores",
        f"min {min(cpu):.2f} / max {max(cpu):.2f}",
        "—",
        None,
    )
    drag = result.get("drag_window")
    if drag:
        f = _window_figures(drag, snapshots["drag_start"], snapshots["drag_end"])
        print(
            f"  extra: the same {window_s:g} s while tab 0 drags its Kp slider at 30 Hz "
            f"({drag['events']} events, {drag['images_to_dragger']} report images reached it):"
        )
        _print_window("drag window", f)
        renders = tab0_latencies[
            snapshots["drag_start"]["tab0_reports"] : snapshots["drag_end"]["tab0_reports"]
        ]
        print(
            f"    tab 0's report renders finished in the window: {len(renders)}, latency "
            f"(server: submit → image) median {ms(med(renders))}, max "
            f"{ms(max(renders) if renders else math.nan)}"
        )
        print(
            f"    interval between pose frames: p95 {ms(pct(f['gaps'], 95))}, worst "
            f"{ms(max(f['gaps']))}; sim time/wall median {med(f['sim']):.3f}, min "
            f"{min(f['sim']):.3f}"
        )
        summary.add(
            "3+. scene rate, one tab dragging",
            f"{med(f['rates']):.1f} Hz",
            f"min {min(f['rates']):.1f} Hz",
            f"≥ {SCENE_RATE_TARGET_HZ:.0f} Hz each",
            min(f["rates"]) >= SCENE_RATE_TARGET_HZ - tolerance,
        )
        summary.add(
            "3+. sim time / wall, one tab dragging",
            f"{med(f['sim']):.3f}",
            f"min {min(f['sim']):.3f}",
            f"≥ {REAL_TIME_TARGET} each",
            min(f["sim"]) >= REAL_TIME_TARGET and min(f["steps"]) >= REAL_TIME_TARGET,
        )


# -- benchmark 9: the swing-up NMPC's solve time per step -------------------------------------

#: (torque limit [N·m], horizon steps) of the swing-up runs timed; 20 Hz, the lesson's 6 s.
SWING_UP_CASES = ((2.5, 20.0), (2.5, 40.0), (1.5, 60.0), (2.5, 100.0))


def bench_swing_up(summary: Summary, rounds: int = 3) -> None:
    """``mpc_swing_up``: each IPOPT solve's wall time against the MPC period (the simulation
    waits for a late one), and the run's real-time factor, per horizon."""
    import dataclasses

    from lab.lesson import run_lesson
    from lessons.mpc_swing_up import LESSON

    section(f"9. Swing-up NMPC (CasADi/IPOPT): solve time per step ({rounds} runs each)")
    model = LESSON.load_model()
    for limit_nm, steps in SWING_UP_CASES:
        params = dataclasses.replace(
            LESSON.default_params(), torque_limit_nm=limit_nm, horizon_steps=steps
        )
        times_ms: list[float] = []
        rtf: list[float] = []
        outcome = ""
        for _ in range(rounds):
            t0 = time.perf_counter()
            run = run_lesson(LESSON, params, model=model)
            rtf.append(LESSON.duration_s / (time.perf_counter() - t0))
            trace = run.result.trace
            solved = trace.signals["solved"][:, 0] > 0
            times_ms += (1000 * trace.signals["solve_time_s"][solved, 0]).tolist()
            outcome = run.metrics.message
        period_ms = run.metrics.solve.period_ms
        p99 = pct(times_ms, 99)
        overruns = sum(t > period_ms for t in times_ms)
        print(
            f"  τ_max {limit_nm:g} N·m, N = {steps:.0f}: solve median {med(times_ms):.1f} ms, "
            f"p99 {p99:.1f} ms, max {max(times_ms):.1f} ms vs period {period_ms:g} ms "
            f"({overruns}/{len(times_ms)} overran); RTF {med(rtf):.1f}×; {outcome}"
        )
        summary.add(
            f"9. swing-up solve, τ_max {limit_nm:g}, N = {steps:.0f}",
            f"{med(times_ms):.1f} ms",
            f"p99 {p99:.1f} / max {max(times_ms):.1f} ms",
            f"p99 < period {period_ms:g} ms",
            p99 < period_ms,
        )


def main() -> int:
    from classroom import bench_classroom
    from mpc import bench_mpc
    from per_student import bench_per_student
    from soak import bench_load, bench_soak
    from step_baseline import bench_step_baseline

    # A session's frame loop can queue one last pose after its tab closed (teardown race in
    # lab.server.session): viser warns once per run; not a benchmark result.
    warnings.filterwarnings("ignore", message="Queued a SceneNodeUpdateMessage on a closed")
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--only", default="1,2,3,4,5,6,7,8,9,10,11,13", help="which benchmarks, e.g. 1,3"
    )
    parser.add_argument("--cycles", type=int, default=300, help="connect cycles in benchmark 6")
    parser.add_argument("--tabs", type=int, default=20, help="tabs in benchmark 7")
    parser.add_argument("--seconds", type=float, default=120.0, help="length of benchmark 7 [s]")
    parser.add_argument("--clients", type=int, default=10, help="clients in benchmark 3")
    parser.add_argument(
        "--baseline", default="main", help="the revision benchmark 12 compares the step with"
    )
    args = parser.parse_args()
    chosen = {part.strip() for part in args.only.split(",")}
    load = os.getloadavg()
    print(
        f"Robot Control Lab benchmarks: python {sys.version.split()[0]}, {os.cpu_count()} "
        f"cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    summary = Summary()
    steps: list[tuple[str, Callable[[Summary], None]]] = [
        ("1", bench_headless),
        ("2", bench_latency),
        ("3", lambda summary: bench_scene(summary, clients=args.clients)),
        ("4", bench_lessons),
        ("5", bench_lesson_latency),
        ("6", lambda summary: bench_soak(summary, cycles=args.cycles)),
        ("7", lambda summary: bench_load(summary, tabs=args.tabs, seconds=args.seconds)),
        ("8", bench_mpc),
        ("9", bench_swing_up),
        ("10", bench_per_student),
        ("11", bench_adaptive_arm),
        ("12", lambda summary: bench_step_baseline(summary, args.baseline)),
        ("13", lambda summary: bench_classroom(summary, cycles=args.cycles)),
    ]
    for key, bench in steps:
        if key not in chosen:
            continue
        t0 = time.perf_counter()
        try:
            bench(summary)
        except Exception as error:  # report and carry on: the script asserts nothing
            print(f"  benchmark {key} failed: {type(error).__name__}: {error}")
            summary.add(f"{key}. (failed)", "—", "—", "—", None)
        print(f"  ({time.perf_counter() - t0:.0f} s)")
    section("Summary")
    summary.print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
