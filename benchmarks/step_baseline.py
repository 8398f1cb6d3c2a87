"""Benchmark 12: one pid_terms control step now against the same step in an older revision.

Both trees are imported into this one process (the older one from ``git archive`` in a
temporary directory, under the same package names, swapped in and out of ``sys.modules``), and
their runs are interleaved with raw ``mj_step`` runs: on a shared machine whose speed drifts by
2× between minutes, only a ratio measured round by round says what a change bought. Also checks
that both trees record the same trace (a speed-up must not change a number).
"""

from __future__ import annotations

import contextlib
import importlib
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
_PACKAGES = ("lab", "lessons")


def _ours(name: str) -> bool:
    return name.split(".")[0] in _PACKAGES


@contextlib.contextmanager
def _revision_tree(revision: str) -> Iterator[Path]:
    """The revision's ``lab``, ``lessons`` and ``assets`` in a temporary directory."""
    with tempfile.TemporaryDirectory(prefix="robot-lab-baseline-") as directory:
        archive = Path(directory) / "tree.tar"
        subprocess.run(
            ["git", "-C", str(REPO), "archive", "-o", str(archive), revision, *_PACKAGES, "assets"],
            check=True,
        )
        with tarfile.open(archive) as tar:
            tar.extractall(directory, filter="data")
        yield Path(directory)


def _import_from(root: Path) -> ModuleType:
    """``lessons.pid_terms`` imported from ``root``; this process's own modules are put back."""
    saved = {name: module for name, module in sys.modules.items() if _ours(name)}
    for name in saved:
        del sys.modules[name]
    sys.path.insert(0, str(root))
    try:
        return importlib.import_module("lessons.pid_terms")
    finally:
        sys.path.remove(str(root))
        for name in [name for name in sys.modules if _ours(name)]:
            del sys.modules[name]
        sys.modules.update(saved)


def _step_s(pid_terms: ModuleType, params: dict[str, Any], duration_s: float) -> tuple[float, Any]:
    """Wall time of one control step (Simulation.run, built beforehand) [s], and the trace."""
    lesson = pid_terms.LESSON
    simulation = lesson.build_simulation(lesson.load_model(), pid_terms.Params(**params))
    t0 = time.perf_counter()
    result = simulation.run(duration_s)
    return (time.perf_counter() - t0) / len(result.trace), result.trace


def _raw_step_s(steps: int) -> float:
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(REPO / "assets" / "joint.xml"))
    data = mujoco.MjData(model)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - t0) / steps


def bench_step_baseline(
    summary: Any, revision: str, rounds: int = 25, duration_s: float = 3.0
) -> None:
    """Print, per pid_terms case, both trees' step ÷ raw mj_step and their ratio (medians)."""
    print(f"\n=== 12. pid_terms control step: this tree against {revision} ===", flush=True)
    with _revision_tree(revision) as root:
        before = _import_from(root)
    now = importlib.import_module("lessons.pid_terms")
    steps = round(duration_s * 1000)
    for label, params in (
        ("Params()", {}),
        ("gravity compensation", {"gravity_compensation": True}),
    ):
        _step_s(before, params, 0.5), _step_s(now, params, 0.5)  # warm-up
        old_x, new_x, gain = [], [], []
        for k in range(rounds):
            raw_before = _raw_step_s(steps)
            if k % 2:  # either tree first in turn: a machine that speeds up or slows down
                new_s, new_trace = _step_s(now, params, duration_s)  # within a round favours
                old_s, old_trace = _step_s(before, params, duration_s)  # neither
            else:
                old_s, old_trace = _step_s(before, params, duration_s)
                new_s, new_trace = _step_s(now, params, duration_s)
            raw_s = (raw_before + _raw_step_s(steps)) / 2
            old_x.append(old_s / raw_s)
            new_x.append(new_s / raw_s)
            gain.append(new_s / old_s)
        same = all(
            np.array_equal(getattr(old_trace, name), getattr(new_trace, name))
            for name in ("t_s", "q", "qd", "tau", "tau_command")
        )
        median = statistics.median
        print(
            f"  {label}: step ÷ raw mj_step {median(old_x):.1f}× at {revision} → "
            f"{median(new_x):.1f}× now; now ÷ then {median(gain):.2f} (median of {rounds} "
            f"interleaved rounds); identical traces: {same}"
        )
        summary.add(
            f"12. step now ÷ {revision}, {label}",
            f"{median(gain):.2f}",
            f"{median(old_x):.1f}× → {median(new_x):.1f}× raw",
            "—",
            None,
        )
