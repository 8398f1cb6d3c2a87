"""Benchmark 8: linear MPC (the lesson ``mpc``): OSQP's solve time per MPC step for N = 10, 30,
100 on the joint and the 2-link arm, against the MPC period, and the lesson's real-time factor.

    python benchmarks/run.py --only 8

Each figure is a 3 s run of the lesson's default step (to 1.2 rad next to the 1.22 rad limit,
a 1 N·m disturbance from 1.5 s) with MPC at 100 Hz; the solve time is the controller's own
measurement of every solve (updating OSQP's vectors and solving, warm-started). A figure, not
a test: it asserts nothing.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

#: Target (issue #14): median solve time below 1 ms at N = 30 on the joint [s].
MPC_JOINT_N30_MEDIAN_TARGET_S = 1e-3
HORIZONS = (10, 30, 100)
ROUNDS = 3


def _solve_times(plant: str, horizon: int) -> tuple[list[float], list[float], list[float], int]:
    """Over ROUNDS runs: every solve's wall-clock time [s] (the controller's own signal), its
    CPU time [s] (this thread's, around the solver call: what the solve costs when the two
    shared cores are not taken by others), OSQP's iterations, and the fallbacks."""
    from lab.controllers.mpc import ModelPredictiveController
    from lessons.mpc import LESSON, Params
    from lessons.mpc.metrics import fallbacks, solve_times_s
    from lessons.mpc.model import build_simulation

    params = dataclasses.replace(Params(), plant=plant, horizon_steps=float(horizon))
    wall: list[float] = []
    cpu: list[float] = []
    iterations: list[float] = []
    failed = 0
    for _ in range(ROUNDS):
        simulation = build_simulation(LESSON.load_model(), params)
        controller = simulation.controller
        assert isinstance(controller, ModelPredictiveController)
        solve = controller._solver.solve  # noqa: SLF001 - timing the solver call itself

        def timed(*args: Any, solve: Any = solve) -> Any:
            start = time.thread_time()
            solution = solve(*args)
            cpu.append(time.thread_time() - start)
            return solution

        controller._solver.solve = timed  # type: ignore[method-assign]  # noqa: SLF001
        trace = simulation.run(3.0).trace
        solved = np.isfinite(trace.signals["solve_time"][:, 0])
        wall += solve_times_s(trace).tolist()
        iterations += trace.signals["osqp_iterations"][solved, 0].tolist()
        failed += fallbacks(trace)
    return wall, cpu, iterations, failed


def bench_mpc(summary: Any) -> None:
    """Solve times per step and the lesson's real-time factor (see the module docstring)."""
    from run import med, ms, pct, section, spread

    from lab.lesson import run_lesson
    from lessons.mpc import LESSON, Params
    from lessons.mpc.model import build_simulation

    section(f"8. Linear MPC (OSQP): solve time per 10 ms step, {ROUNDS} × 3 s runs each")
    for plant in ("joint", "arm2"):
        for horizon in HORIZONS:
            wall, cpu, iterations, failed = _solve_times(plant, horizon)
            print(
                f"  {plant:<5} N = {horizon:<3}: wall median {1e3 * med(wall):.2f} ms, p99 "
                f"{1e3 * pct(wall, 99):.2f} ms, max {1e3 * max(wall):.1f} ms; CPU median "
                f"{1e3 * med(cpu):.2f} ms, p99 {1e3 * pct(cpu, 99):.2f} ms; OSQP iterations "
                f"median {med(iterations):.0f}, max {max(iterations):.0f}; fallbacks {failed}"
            )
            target = plant == "joint" and horizon == 30
            summary.add(
                f"8. MPC solve, {plant}, N = {horizon}",
                f"{1e3 * med(wall):.2f} ms",
                f"p99 {1e3 * pct(wall, 99):.2f} ms, CPU p99 {1e3 * pct(cpu, 99):.2f} ms",
                "median < 1 ms" if target else "p99 < 10 ms (period)",
                med(wall) < MPC_JOINT_N30_MEDIAN_TARGET_S if target else pct(wall, 99) < 0.01,
            )
    rtf, graded = [], []
    model = LESSON.load_model()
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        build_simulation(model, Params()).run(LESSON.duration_s)
        rtf.append(LESSON.duration_s / (time.perf_counter() - t0))
        t0 = time.perf_counter()
        run_lesson(LESSON, dataclasses.replace(Params(), horizon_sweep=True), model=model)
        graded.append(time.perf_counter() - t0)
    print(
        f"  the lesson's MPC run (1 kHz physics, MPC at 100 Hz, N = 30): RTF median "
        f"{med(rtf):.1f}× ({spread(rtf, lambda v: f'{v:.1f}')}); graded run with the "
        f"comparison and the horizon sweep {ms(med(graded))}"
    )
    summary.add(
        "8. mpc: RTF (simulation)",
        f"{med(rtf):.1f}×",
        spread(rtf, lambda v: f"{v:.1f}×"),
        "≥ 1×",
        med(rtf) >= 1,
    )
