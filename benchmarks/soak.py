"""Soak and load runs of the server (benchmarks 6 and 7 of ``run.py``; also runnable alone).

    python benchmarks/soak.py soak [--cycles 300]            # connect/disconnect cycles
    python benchmarks/soak.py load [--tabs 20] [--seconds 120]  # many tabs, one spamming

6. **Soak**: ``cycles`` tabs open and close one after the other, in a mix of clean closes
   (the GUI arrived, then a close frame), abrupt ones (the camera message, then the socket shut
   within a few ms, no close frame) and mid-handshake ones (half an HTTP upgrade). Sessions,
   threads and the server's RSS are printed at the start, at the end and after a settle time.
7. **Load**: ``tabs`` tabs live at once for ``seconds``; tab 0 sends its Kp slider 300 times a
   second, every other tab moves its Kd slider every 5 s. Each tab's real-time factor
   (simulated ÷ wall time over the run, server side) and its slider → report latency.

The clients run in a child process (as browsers do), talking viser's protocol; every request
goes to 127.0.0.1 only, every loop is bounded in count and time.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import socket
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from viser_client import (  # noqa: E402
    SUBPROTOCOL,
    ViserClient,
    camera_message,
    encode_message,
    gui_update,
)

SPAM_RATE_HZ = 300.0
#: viser's callback pool: threads it starts as callbacks come and keeps.
VISER_POOL_THREADS = 32
OTHERS_PERIOD_S = 5.0


def rss_mb() -> float:
    """This process's resident memory [MB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


# -- the client side (child process) ----------------------------------------------------------


async def _clean(port: int) -> None:
    client = ViserClient(f"ws://127.0.0.1:{port}")
    await client.connect()
    deadline = time.perf_counter() + 20.0
    while client.find_gui("GuiSliderMessage", "") is None and time.perf_counter() < deadline:
        await asyncio.sleep(0.05)
    await client.close()


async def _abrupt(port: int) -> None:
    import websockets.asyncio.client as ws_client

    ws = await ws_client.connect(
        f"ws://127.0.0.1:{port}",
        subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
        max_size=None,
        ping_interval=None,
    )
    await ws.send(encode_message(camera_message()))
    await asyncio.sleep(random.uniform(0.0, 0.05))
    ws.transport.abort()  # no close frame: the tab vanished


def _mid_handshake(port: int) -> None:
    with socket.create_connection(("127.0.0.1", port), timeout=5) as raw:
        raw.sendall(
            b"GET / HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nUpgrade: websocket\r\nConnection: Up" % port
        )
        time.sleep(random.uniform(0.0, 0.05))


async def run_soak_clients(port: int, cycles: int) -> dict[str, Any]:
    kinds = {"clean": 0, "abrupt": 0, "mid_handshake": 0, "failed": 0}
    for k in range(cycles):
        kind = ("clean", "abrupt", "mid_handshake")[k % 3]
        try:
            if kind == "clean":
                await _clean(port)
            elif kind == "abrupt":
                await _abrupt(port)
            else:
                await asyncio.get_running_loop().run_in_executor(None, _mid_handshake, port)
            kinds[kind] += 1
        except Exception:
            kinds["failed"] += 1
    return kinds


async def run_load_clients(port: int, tabs: int, seconds: float) -> dict[str, Any]:
    arrivals: list[list[float]] = [[] for _ in range(tabs)]
    image_uuid: list[str | None] = [None] * tabs

    def watcher(k: int) -> Any:
        def on_message(t: float, message: dict[str, Any]) -> None:
            if (
                message.get("type") == "GuiUpdateMessage"
                and message.get("uuid") == image_uuid[k]
                and "_data" in message.get("updates", {})
            ):
                arrivals[k].append(t)

        return on_message

    clients = [ViserClient(f"ws://127.0.0.1:{port}", watcher(k)) for k in range(tabs)]
    for client in clients:
        await client.connect()
        await asyncio.sleep(0.1)
    deadline = time.perf_counter() + 90.0
    while time.perf_counter() < deadline and not all(
        c.find_gui("GuiSliderMessage", "Kd") and c.find_gui("GuiImageMessage", "report")
        for c in clients
    ):
        await asyncio.sleep(0.1)
    for k, client in enumerate(clients):
        image = client.find_gui("GuiImageMessage", "report")
        image_uuid[k] = image["uuid"] if image else None
    print("phase live", flush=True)
    await asyncio.sleep(3.0)
    latencies: list[float] = []
    kp = clients[0].find_gui("GuiSliderMessage", "Kp")
    start = time.perf_counter()

    dropped_after_s: list[float] = []

    async def spam() -> int:
        sent = 0
        while time.perf_counter() - start < seconds and kp is not None:
            sent += 1
            try:
                await clients[0].send(gui_update(kp["uuid"], 20.0 + (sent % 200) * 0.5))
            except Exception:  # the server closed the spamming tab's connection
                dropped_after_s.append(time.perf_counter() - start)
                break
            await asyncio.sleep(max(0.0, start + sent / SPAM_RATE_HZ - time.perf_counter()))
        return sent

    async def others(k: int) -> None:
        kd = clients[k].find_gui("GuiSliderMessage", "Kd")
        n = 0
        await asyncio.sleep(OTHERS_PERIOD_S * k / tabs)
        while time.perf_counter() - start < seconds - OTHERS_PERIOD_S and kd is not None:
            n += 1
            before = len(arrivals[k])
            t_send = time.perf_counter()
            await clients[k].send(gui_update(kd["uuid"], 1.0 + 0.5 * (n % 8)))
            while len(arrivals[k]) == before and time.perf_counter() - t_send < OTHERS_PERIOD_S:
                await asyncio.sleep(0.005)
            if len(arrivals[k]) > before:
                latencies.append(arrivals[k][before] - t_send)
            await asyncio.sleep(max(0.0, OTHERS_PERIOD_S - (time.perf_counter() - t_send)))

    sent, *_ = await asyncio.gather(spam(), *(others(k) for k in range(1, tabs)))
    print("phase done", flush=True)
    for client in clients:
        await client.close()
    return {
        "spam_sent": sent,
        "spam_dropped_after_s": dropped_after_s[0] if dropped_after_s else None,
        "latencies_s": latencies,
    }


def client_main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=("soak", "load"))
    parser.add_argument("port", type=int)
    parser.add_argument("--cycles", type=int, default=300)
    parser.add_argument("--tabs", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=120.0)
    args = parser.parse_args()
    if args.mode == "soak":
        result = asyncio.run(run_soak_clients(args.port, args.cycles))
    else:
        result = asyncio.run(run_load_clients(args.port, args.tabs, args.seconds))
    print("result " + json.dumps(result), flush=True)


# -- the server side (benchmarks/run.py) --------------------------------------------------------


def bench_soak(summary: Any, cycles: int = 300, settle_s: float = 15.0) -> None:
    """Benchmark 6: sessions, threads and RSS before and after ``cycles`` connect/disconnects."""
    import threading

    from run import lab_server, section

    section(f"6. Soak: {cycles} tabs opened and closed (clean, abrupt, mid-handshake)")
    with lab_server() as server:
        time.sleep(3.0)  # the render process warms up
        start = (len(server.sessions), threading.active_count(), rss_mb())
        t0 = time.perf_counter()
        result = run_client_process(["soak", str(server.port), "--cycles", str(cycles)], 1800)
        wall = time.perf_counter() - t0
        end = (len(server.sessions), threading.active_count(), rss_mb())
        time.sleep(settle_s)
        settled = (len(server.sessions), threading.active_count(), rss_mb())
    print(f"  cycles: {result} in {wall:.0f} s")
    for name, (sessions, threads, rss) in (("start", start), ("end", end), ("settled", settled)):
        print(f"  {name:8s} sessions {sessions:3d}   threads {threads:4d}   RSS {rss:7.1f} MB")
    grown = settled[2] - start[2]
    # viser runs callbacks on a pool of up to 32 threads that stay once started.
    ok = settled[0] == 0 and settled[1] <= start[1] + VISER_POOL_THREADS + 2 and grown < 150.0
    summary.add(
        "6. soak: sessions, threads, RSS after settling",
        f"{settled[0]}, {settled[1] - start[1]:+d}, {grown:+.0f} MB",
        f"{cycles} cycles",
        f"0, ≤ +{VISER_POOL_THREADS + 2} (pool), < +150 MB",
        ok,
    )


def run_client_process(args: list[str], timeout_s: float, on_phase: Any = None) -> dict[str, Any]:
    """Run this file as the client process; ``on_phase(name)`` at each phase line."""
    import subprocess
    import tempfile

    with tempfile.TemporaryFile("w+") as stderr:
        proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), *args],
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
        )
        assert proc.stdout is not None
        result = None
        deadline = time.perf_counter() + timeout_s
        for line in proc.stdout:
            if line.startswith("phase ") and on_phase is not None:
                on_phase(line[6:].strip())
            elif line.startswith("result "):
                result = json.loads(line[7:])
            if time.perf_counter() > deadline:
                proc.kill()
                break
        proc.wait(timeout=60)
        if result is None:
            stderr.seek(0)
            raise RuntimeError(f"client process failed: {stderr.read()[-2000:]}")
        return result


def bench_load(summary: Any, tabs: int = 20, seconds: float = 120.0) -> None:
    """Benchmark 7: every tab's real-time factor and report latency while one tab spams."""
    from run import lab_server, ms, pct, section

    section(f"7. Load: {tabs} tabs for {seconds:.0f} s, tab 0 sends a slider {SPAM_RATE_HZ:.0f}×/s")
    marks: dict[str, dict[int, tuple[float, float]]] = {}
    with lab_server() as server:

        def on_phase(name: str) -> None:
            # A tab's page is drawn before its session is in place: wait for every session.
            deadline = time.perf_counter() + 60.0
            while len(server.sessions) < tabs and time.perf_counter() < deadline:
                time.sleep(0.05)
            marks[name] = {
                client_id: (session.stats.simulated_s, time.perf_counter())
                for client_id, session in server.sessions.items()
            }

        result = run_client_process(
            ["load", str(server.port), "--tabs", str(tabs), "--seconds", str(seconds)],
            seconds + 300,
            on_phase,
        )
    live, done = marks.get("live", {}), marks.get("done", {})
    factors = [
        (done[k][0] - live[k][0]) / (done[k][1] - live[k][1]) for k in live.keys() & done.keys()
    ]
    latencies = result["latencies_s"]
    dropped = result.get("spam_dropped_after_s")
    print(
        f"  spam messages sent: {result['spam_sent']}"
        + (f" (the server closed that tab after {dropped:.1f} s)" if dropped else "")
    )
    if factors:
        print(
            f"  real-time factor per tab: median {statistics.median(factors):.3f}, "
            f"min {min(factors):.3f}, max {max(factors):.3f} ({len(factors)} tabs)"
        )
    if latencies:
        print(
            f"  other tabs' slider → report: median {ms(statistics.median(latencies))}, "
            f"p95 {ms(pct(latencies, 95))}, max {ms(max(latencies))} ({len(latencies)} moves)"
        )
    summary.add(
        f"7. load: {tabs} tabs, min real-time factor",
        f"{min(factors):.3f}" if factors else "—",
        f"report p95 {ms(pct(latencies, 95))}" if latencies else "—",
        "≥ 0.98 (measured, not a target)",
        None,
    )


if __name__ == "__main__":
    client_main()
