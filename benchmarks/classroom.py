"""A classroom on one machine (benchmark 13 of ``run.py``; also runnable alone): the figures
behind the README's "In the classroom".

    python benchmarks/classroom.py [--followers 29] [--seconds 30] [--changes 12] [--cycles 300]

A real ``robot-lab serve --present`` (a child process, as the teacher starts it), and in this
process one presenter and ``followers`` follower tabs, each a protocol client (no browser: the
page's own rendering is not counted):

1. **Watching** (``seconds``, the presenter pressing "New step" every 1.5 s): the scene rate each follower receives (arm poses per second:
   websocket frames that carry a scene update), and the server's CPU (cores: CPU seconds per
   wall second of the lab's process tree) and RSS, with its growth over the window.
2. **Presenting**: the presenter moves Kp ``changes`` times, 2 s apart; for each change and each
   follower, the time from the presenter's send to the follower receiving the new report image.
3. **Sandboxes come and go** (``cycles``, after 150 to warm up): a sandbox tab (``?token=<follower>&lesson=…``) opens,
   gets its report, and closes, one after the other; the lab's threads, render processes and
   RSS before and after (and after a settle time).

Targets (issue #16): scene rate to each follower ≥ 30 Hz; RSS growth ≤ 20 MB and no thread or
render-process leak after the cycles.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import psutil

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

from lab.server.panels.report_view import REPORT_IMAGE_LABEL  # noqa: E402
from lab.server.protocol_client import ProtocolClient  # noqa: E402

sys.path.insert(0, str(HERE))
from per_student import cpu_seconds, tree  # noqa: E402

#: Targets.
SCENE_RATE_TARGET_HZ = 30.0
RSS_GROWTH_TARGET_MB = 20.0
#: The slider the presenter moves, and the values it alternates between.
SLIDER, VALUES = "Kp [", (40.0, 60.0)
#: Sandboxes opened and closed before the cycles are measured. Tabs that come and go this fast
#: overlap (a session closes after its tab has gone), and the RSS climbs to the allocator's
#: high-water mark of those overlapping sessions, then stays: measured 487 → 556 → 572 → 572 MB
#: after 30, 180, 330 and 480 cycles. What grows after the warm-up is what the cycles leak.
WARM_UP_CYCLES = 150
#: How often the presenter presses "New step" while the class watches [s].
STEP_PERIOD_S = 1.5
#: viser's callback pool: threads that stay once started.
VISER_POOL_THREADS = 32


def rss_mb(processes: list[psutil.Process]) -> float:
    total = 0
    for p in processes:
        try:
            total += p.memory_info().rss
        except psutil.NoSuchProcess:
            continue
    return total / 1e6


def start_lab(port: int) -> tuple[subprocess.Popen[str], str, str]:
    """``robot-lab serve --present`` on ``port``: the process, the presenter's and the class's URL."""
    process = subprocess.Popen(
        [sys.executable, "-m", "lab", "serve", "--present", "--port", str(port)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    presenter = follower = None
    deadline = time.monotonic() + 60
    assert process.stdout is not None
    while time.monotonic() < deadline and (presenter is None or follower is None):
        line = process.stdout.readline()
        if not line:
            break
        found = re.search(r"(http://\S+\?token=[\w.~-]+)", line)
        if found and "class opens" in line:
            follower = found.group(1)
        elif found and "you present" in line:
            presenter = found.group(1)
    if presenter is None or follower is None:
        process.kill()
        raise RuntimeError("the lab did not print its two links")
    return process, presenter, follower


def frames_with_scene(client: ProtocolClient, since_s: float, until_s: float) -> int:
    """Websocket frames (one arrival time each) that carried a scene update in the window."""
    return len(
        {
            m["_received_s"]
            for m in client.messages("SceneNodeUpdateMessage")
            if since_s <= m["_received_s"] < until_s
        }
    )


def report_uuid(client: ProtocolClient) -> str:
    message = client.wait_for(
        lambda m: (
            m.get("type") == "GuiImageMessage" and m["props"].get("label") == REPORT_IMAGE_LABEL
        ),
        timeout_s=60,
    )
    return str(message["uuid"])


def first_image_after(client: ProtocolClient, uuid: str, after_s: float) -> float | None:
    for m in client.messages("GuiUpdateMessage"):
        if m["uuid"] == uuid and "_data" in m["updates"] and m["_received_s"] > after_s:
            return float(m["_received_s"])
    return None


def lab_counts(process: psutil.Process) -> tuple[int, int, float]:
    """The lab's threads (server process), render processes (children) and RSS [MB]."""
    return process.num_threads(), len(process.children(recursive=True)), rss_mb(tree(process))


def bench_classroom(
    summary: Any = None,
    followers: int = 29,
    seconds: float = 30.0,
    changes: int = 12,
    cycles: int = 300,
    port: int = 8093,
) -> dict[str, Any]:
    """Benchmark 13 (see the module's text); figures printed, and added to ``summary``."""
    print(f"\n== 13. Classroom: 1 presenter + {followers} followers, then {cycles} sandboxes")
    print(
        "  OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE set: "
        + (
            ", ".join(k for k in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE") if k in os.environ)
            or "none"
        )
    )
    process, presenter_url, follower_url = start_lab(port)
    lab = psutil.Process(process.pid)
    figures: dict[str, Any] = {}
    clients: list[ProtocolClient] = []
    try:
        time.sleep(3.0)  # the render process warms up
        idle_rss = rss_mb(tree(lab))
        presenter = ProtocolClient(presenter_url, timeout_s=30)
        clients.append(presenter)
        presenter.gui_uuid(SLIDER, timeout_s=60)
        for _ in range(followers):
            clients.append(ProtocolClient(follower_url, timeout_s=30))
        tabs = clients[1:]
        uuids = [report_uuid(tab) for tab in tabs]
        time.sleep(5.0)  # every follower mirrors by now
        # 1. watching. viser sends a pose only when it changed (an arm at rest sends nothing):
        # the presenter keeps the arm moving with "New step", as a teacher demonstrating does.
        run_buttons = presenter.gui_uuid("Run")
        t0, c0, r0 = time.perf_counter(), cpu_seconds(tree(lab)), rss_mb(tree(lab))
        while time.perf_counter() - t0 < seconds:
            presenter.click_button(run_buttons, "New step")
            time.sleep(STEP_PERIOD_S)
        t1, c1, r1 = time.perf_counter(), cpu_seconds(tree(lab)), rss_mb(tree(lab))
        rates = [frames_with_scene(tab, t0, t1) / (t1 - t0) for tab in tabs]
        presenter_rate = frames_with_scene(presenter, t0, t1) / (t1 - t0)
        cores = (c1 - c0) / (t1 - t0)
        figures.update(
            scene_rate_min_hz=min(rates),
            scene_rate_median_hz=statistics.median(rates),
            presenter_rate_hz=presenter_rate,
            cores=cores,
            rss_idle_mb=idle_rss,
            rss_mb=r1,
            rss_growth_mb=r1 - r0,
        )
        print(
            f"  watching {seconds:.0f} s: scene rate per follower median "
            f"{statistics.median(rates):.1f} Hz, min {min(rates):.1f} Hz (target ≥ "
            f"{SCENE_RATE_TARGET_HZ:.0f}; the presenter's own: {presenter_rate:.1f} Hz); server {cores:.2f} cores; RSS {idle_rss:.0f} MB idle, "
            f"{r1:.0f} MB with {len(clients)} tabs ({r1 - r0:+.1f} MB over the window)"
        )
        # 2. presenting
        slider = presenter.gui_uuid(SLIDER)
        latencies: list[float] = []
        missed = 0
        for k in range(changes):
            sent_s = time.perf_counter()
            presenter.send_gui_value(slider, VALUES[k % 2])
            time.sleep(2.0)
            for tab, uuid in zip(tabs, uuids, strict=True):
                arrived = first_image_after(tab, uuid, sent_s)
                if arrived is None:
                    missed += 1
                else:
                    latencies.append(arrived - sent_s)
        latencies.sort()
        p95 = latencies[int(0.95 * (len(latencies) - 1))] if latencies else float("nan")
        med = statistics.median(latencies) if latencies else float("nan")
        figures.update(report_median_s=med, report_p95_s=p95, report_missed=missed)
        print(
            f"  presenting: Kp changed {changes}× → follower's new report median "
            f"{1e3 * med:.0f} ms, p95 {1e3 * p95:.0f} ms over {len(latencies)} arrivals "
            f"({missed} not within 2 s)"
        )
        for client in clients:
            client.close()
        clients.clear()
        time.sleep(5.0)
        # 3. sandboxes come and go (after WARM_UP_CYCLES, which fill the caches and viser's
        # callback pool: what grows after them is what the cycles leak)
        sandbox_url = f"{follower_url}&lesson=pid_terms"

        def cycle() -> bool:
            try:
                with ProtocolClient(sandbox_url, timeout_s=30) as tab:
                    tab.gui_uuid("Kp [", timeout_s=30)
                return True
            except Exception:
                return False

        for _ in range(WARM_UP_CYCLES):
            cycle()
        time.sleep(15.0)
        before = lab_counts(lab)
        t0 = time.perf_counter()
        failed = sum(not cycle() for _ in range(cycles))
        wall = time.perf_counter() - t0
        end = lab_counts(lab)
        time.sleep(15.0)
        settled = lab_counts(lab)
        grown = settled[2] - before[2]
        figures.update(
            cycles=cycles,
            cycles_failed=failed,
            threads_before=before[0],
            threads_settled=settled[0],
            render_before=before[1],
            render_settled=settled[1],
            cycle_rss_growth_mb=grown,
        )
        print(f"  {cycles} sandboxes opened and closed in {wall:.0f} s ({failed} failed)")
        for name, (threads, renders, rss) in (
            ("before", before),
            ("end", end),
            ("settled", settled),
        ):
            print(
                f"    {name:8s} threads {threads:4d}   render processes {renders}   "
                f"RSS {rss:7.1f} MB"
            )
        if summary is not None:
            summary.add(
                "13. classroom: scene rate per follower (min)",
                f"{min(rates):.1f} Hz",
                f"{followers} followers",
                f"≥ {SCENE_RATE_TARGET_HZ:.0f} Hz",
                min(rates) >= SCENE_RATE_TARGET_HZ,
            )
            summary.add(
                "13. classroom: presenter slider → follower report p95",
                f"{1e3 * p95:.0f} ms",
                f"median {1e3 * med:.0f} ms",
                "(none stated)",
                None,
            )
            summary.add(
                "13. classroom: after sandbox cycles: threads, render, RSS",
                f"{settled[0] - before[0]:+d}, {settled[1] - before[1]:+d}, {grown:+.1f} MB",
                f"{cycles} cycles",
                f"≤ +{VISER_POOL_THREADS} (pool), +0, ≤ +{RSS_GROWTH_TARGET_MB:.0f} MB",
                settled[1] == before[1]
                and settled[0] <= before[0] + VISER_POOL_THREADS
                and grown <= RSS_GROWTH_TARGET_MB,
            )
    finally:
        for client in clients:
            client.close()
        process.terminate()
        try:
            process.wait(20)
        except subprocess.TimeoutExpired:
            process.kill()
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--followers", type=int, default=29)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--changes", type=int, default=12)
    parser.add_argument("--cycles", type=int, default=300)
    parser.add_argument("--port", type=int, default=8093)
    args = parser.parse_args()
    bench_classroom(None, args.followers, args.seconds, args.changes, args.cycles, args.port)
    return 0


if __name__ == "__main__":
    sys.exit(main())
