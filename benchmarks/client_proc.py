"""Websocket clients for the server benchmarks, run as a separate process (as browsers are).

    python benchmarks/client_proc.py latency PORT [--singles N] [--drags N] [--slider LABEL]
    python benchmarks/client_proc.py scene PORT [--clients N] [--windows N] [--window-s S]

It talks to the parent on stdout, one line each: ``phase NAME`` when a phase starts or ends (the
parent snapshots server-side counters then), and a final ``result {json}``. Every time here is
``time.perf_counter()`` (CLOCK_MONOTONIC, shared by all processes on Linux).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from viser_client import ViserClient, gui_update  # noqa: E402

from lab.server.panels.report_view import REPORT_IMAGE_LABEL  # noqa: E402

KP_LABEL = "Kp"
#: In the scene benchmark every client presses "New step" this often [s].
STEP_PERIOD_S = 1.0
SINGLE_SPACING_S = 0.5
DRAG_RATE_HZ = 30.0
DRAG_DURATION_S = 2.0
#: After a drag, the plot is considered final once no new image arrived for this long.
QUIET_S = 1.5


def say(line: str) -> None:
    print(line, flush=True)


_T0 = time.perf_counter()


def log(line: str) -> None:
    """Progress on stderr (the parent shows it only if the client fails)."""
    print(f"[{time.perf_counter() - _T0:6.2f} s] {line}", file=sys.stderr, flush=True)


# -- benchmark 2: slider → new plot ---------------------------------------------------------


class ImageWatcher:
    """Records when an image prop update (new ``_data``) of one GUI image arrives."""

    def __init__(self) -> None:
        self.uuid: str | None = None
        self.arrivals: list[float] = []
        self.event = asyncio.Event()

    def on_message(self, t: float, message: dict[str, Any]) -> None:
        if (
            self.uuid is not None
            and message.get("type") == "GuiUpdateMessage"
            and message.get("uuid") == self.uuid
            and "_data" in message.get("updates", {})
        ):
            self.arrivals.append(t)
            self.event.set()

    async def next_after(self, t0: float, timeout_s: float) -> float | None:
        """Time of the first arrival after ``t0`` (waits up to ``timeout_s``)."""
        deadline = time.perf_counter() + timeout_s
        while True:
            later = [t for t in self.arrivals if t > t0]
            if later:
                return later[0]
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                return None
            self.event.clear()
            try:
                await asyncio.wait_for(self.event.wait(), remaining)
            except asyncio.TimeoutError:
                return None


async def wait_for(predicate: Any, timeout_s: float, what: str) -> None:
    deadline = time.perf_counter() + timeout_s
    while not predicate():
        if time.perf_counter() > deadline:
            raise SystemExit(f"client: timed out waiting for {what}")
        await asyncio.sleep(0.02)


def slider_values(slider: dict[str, Any], count: int) -> list[float]:
    """Values a student might set: alternating between 40 % and 60 % of the slider's range
    with a small jitter, so every change is a new value inside the range (never clamped)."""
    props = slider.get("props", {})
    low, high = float(props.get("min", 0.0)), float(props.get("max", 100.0))
    span = high - low
    return [low + span * (0.4 + 0.2 * (k % 2) + 0.01 * (k % 7)) for k in range(count)]


async def run_latency(
    port: int, singles: int, drags: int, slider_label: str = KP_LABEL
) -> dict[str, Any]:
    watcher = ImageWatcher()
    client = ViserClient(f"ws://127.0.0.1:{port}", watcher.on_message)
    await client.connect()
    await wait_for(
        lambda: (
            client.find_gui("GuiSliderMessage", slider_label) is not None
            and client.find_gui("GuiImageMessage", REPORT_IMAGE_LABEL) is not None
        ),
        20.0,
        f"the {slider_label} slider and the report image",
    )
    kp = client.find_gui("GuiSliderMessage", slider_label)
    image = client.find_gui("GuiImageMessage", REPORT_IMAGE_LABEL)
    assert kp is not None and image is not None
    watcher.uuid = image["uuid"]
    kp_uuid, kp_value = kp["uuid"], float(kp["value"])
    # The first report (of the default parameters) is rendered at connect: let it land.
    await wait_for(lambda: bool(watcher.arrivals), 20.0, "the first report image")
    await asyncio.sleep(1.0)

    # Single changes, spaced SINGLE_SPACING_S apart (never two in flight: attribution is exact).
    say("phase singles_start")
    single_latencies: list[float] = []
    timeouts = 0
    values = slider_values(kp, singles)
    next_send = time.perf_counter()
    for value in values:
        await asyncio.sleep(max(0.0, next_send - time.perf_counter()))
        t0 = time.perf_counter()
        await client.send(gui_update(kp_uuid, value))
        t1 = await watcher.next_after(t0, 10.0)
        if t1 is None:
            timeouts += 1
        else:
            single_latencies.append(t1 - t0)
        next_send = max(t0 + SINGLE_SPACING_S, time.perf_counter() + 0.05)
        kp_value = value
    say("phase singles_end")

    # Simulated drags at DRAG_RATE_HZ for DRAG_DURATION_S, alternately up and down.
    drag_results = []
    events = int(round(DRAG_RATE_HZ * DRAG_DURATION_S))
    for d in range(drags):
        await asyncio.sleep(1.0)
        start_value = kp_value
        direction = 1.0 if d % 2 == 0 else -1.0
        say(f"phase drag{d}_start")
        t_start = time.perf_counter()
        for k in range(1, events + 1):
            await asyncio.sleep(max(0.0, t_start + k / DRAG_RATE_HZ - time.perf_counter()))
            kp_value = start_value + direction * 1.0 * k
            await client.send(gui_update(kp_uuid, kp_value))
        t_release = time.perf_counter()
        # The final plot is the last image to arrive before the stream goes quiet.
        while True:
            last = watcher.arrivals[-1] if watcher.arrivals else 0.0
            quiet_since = max(last, t_release)
            if time.perf_counter() - quiet_since >= QUIET_S:
                break
            if time.perf_counter() - t_release > 15.0:
                break
            await asyncio.sleep(0.05)
        after = [t for t in watcher.arrivals if t > t_release]
        during = [t for t in watcher.arrivals if t_start < t <= t_release]
        final = after[-1] if after else None
        drag_results.append(
            {
                "final_delay_s": None if final is None else final - t_release,
                "images_during_drag": len(during),
                "images_after_release": len(after),
                "events": events,
                "drag_wall_s": t_release - t_start,
            }
        )
        say(f"phase drag{d}_end")
    await client.close()
    return {
        "single_latencies_s": single_latencies,
        "single_timeouts": timeouts,
        "drags": drag_results,
        "frames": client.frames,
        "bytes": client.bytes_received,
    }


# -- benchmark 3: scene updates to N clients ---------------------------------------------------


class SceneCounter:
    """Per client: when websocket frames carrying the arm's batched-mesh pose arrived."""

    def __init__(self) -> None:
        self.pose_frames: list[float] = []
        self._last_frame_t = -1.0
        self.replay_done = False
        self.image = ImageWatcher()

    def on_message(self, t: float, message: dict[str, Any]) -> None:
        kind = message.get("type")
        if kind == "ReplayDoneMessage":
            self.replay_done = True
        elif kind == "SceneNodeUpdateMessage":
            updates = message.get("updates", {})
            is_pose = "batched_wxyzs" in updates or "batched_positions" in updates
            is_arm = str(message.get("name", "")).startswith("/bodies/")
            # Count a frame once, however many nodes it moves.
            if is_pose and is_arm and t != self._last_frame_t:
                self._last_frame_t = t
                self.pose_frames.append(t)
        elif kind == "GuiUpdateMessage":
            self.image.on_message(t, message)


async def press_new_step(client: ViserClient, delay_s: float) -> None:
    """Press the "New step" button every STEP_PERIOD_S (the arm swings between two angles)."""
    buttons = client.find_gui("GuiButtonGroupMessage", "Run")
    assert buttons is not None and "New step" in buttons["props"]["options"]
    await asyncio.sleep(delay_s)
    start = time.perf_counter()
    k = 0
    while not client.closed:
        await client.send(
            {"type": "GuiUpdateMessage", "uuid": buttons["uuid"], "updates": {"value": "New step"}}
        )
        k += 1
        await asyncio.sleep(max(0.0, start + k * STEP_PERIOD_S - time.perf_counter()))


async def run_scene(
    port: int, n_clients: int, windows: int, window_s: float, drag_window: bool
) -> dict[str, Any]:
    counters = [SceneCounter() for _ in range(n_clients)]
    clients = [ViserClient(f"ws://127.0.0.1:{port}", c.on_message) for c in counters]
    for client in clients:  # one after the other, as tabs being opened
        await client.connect()
        await asyncio.sleep(0.2)
    log("connected")
    await wait_for(
        lambda: all(c.replay_done and c.pose_frames for c in counters), 60.0, "all clients live"
    )
    log("all clients live")
    # viser sends a pose only when it changed (np.array_equal): an arm at rest sends nothing.
    # Keep every arm moving, as a student would: press "New step" every STEP_PERIOD_S (a live
    # command; it triggers no report render, so the windows measure the live loop alone).
    for counter, client in zip(counters, clients, strict=True):
        image = client.find_gui("GuiImageMessage", REPORT_IMAGE_LABEL)
        assert image is not None
        counter.image.uuid = image["uuid"]
    pressers = [
        asyncio.get_running_loop().create_task(
            press_new_step(client, k * STEP_PERIOD_S / n_clients)
        )
        for k, client in enumerate(clients)
    ]
    # The parent answers "go" once every session's first report has rendered.
    say("phase live")
    await asyncio.get_running_loop().run_in_executor(None, sys.stdin.readline)
    log("go")
    await asyncio.sleep(2.0)
    results = []
    for w in range(windows):
        say(f"phase window{w}_start")
        t0, cpu0 = time.perf_counter(), time.process_time()
        await asyncio.sleep(window_s)
        t1, cpu1 = time.perf_counter(), time.process_time()
        say(f"phase window{w}_end")
        per_client = []
        for counter in counters:
            ts = [t for t in counter.pose_frames if t0 <= t < t1]
            gaps = [b - a for a, b in zip(ts, ts[1:], strict=False)]
            per_client.append(
                {
                    "rate_hz": len(ts) / (t1 - t0),
                    "max_gap_s": max(gaps) if gaps else None,
                    "gaps_s": gaps,
                }
            )
        results.append(
            {"wall_s": t1 - t0, "client_cpu_frac": (cpu1 - cpu0) / (t1 - t0), "clients": per_client}
        )
    drag_result = None
    if drag_window:
        # Extra: the same, while tab 0 drags its Kp slider at 30 Hz (report renders run).
        kp = clients[0].find_gui("GuiSliderMessage", KP_LABEL)
        assert kp is not None
        value = float(kp["value"])
        say("phase drag_start")
        t0, cpu0 = time.perf_counter(), time.process_time()
        k = 0
        while time.perf_counter() - t0 < window_s:
            k += 1
            await asyncio.sleep(max(0.0, t0 + k / DRAG_RATE_HZ - time.perf_counter()))
            value = 20.0 + (k % 120) * 0.5
            await clients[0].send(gui_update(kp["uuid"], value))
        t1, cpu1 = time.perf_counter(), time.process_time()
        say("phase drag_end")
        per_client = []
        for counter in counters:
            ts = [t for t in counter.pose_frames if t0 <= t < t1]
            gaps = [b - a for a, b in zip(ts, ts[1:], strict=False)]
            per_client.append(
                {
                    "rate_hz": len(ts) / (t1 - t0),
                    "max_gap_s": max(gaps) if gaps else None,
                    "gaps_s": gaps,
                }
            )
        images = [t for t in counters[0].image.arrivals if t0 <= t < t1]
        drag_result = {
            "wall_s": t1 - t0,
            "client_cpu_frac": (cpu1 - cpu0) / (t1 - t0),
            "clients": per_client,
            "events": k,
            "images_to_dragger": len(images),
        }
    for presser in pressers:
        presser.cancel()
    closed_early = sum(c.closed for c in clients)
    for client in clients:
        await client.close()
    return {"windows": results, "drag_window": drag_result, "closed_early": closed_early}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=("latency", "scene"))
    parser.add_argument("port", type=int)
    parser.add_argument("--singles", type=int, default=24)
    parser.add_argument("--drags", type=int, default=5)
    parser.add_argument("--slider", default=KP_LABEL, help="label prefix of the slider moved")
    parser.add_argument("--clients", type=int, default=10)
    parser.add_argument("--windows", type=int, default=3)
    parser.add_argument("--window-s", type=float, default=10.0)
    parser.add_argument("--drag-window", action="store_true", help="add a window with a drag")
    args = parser.parse_args()
    if args.mode == "latency":
        result = asyncio.run(run_latency(args.port, args.singles, args.drags, args.slider))
    else:
        result = asyncio.run(
            run_scene(args.port, args.clients, args.windows, args.window_s, args.drag_window)
        )
    say("result " + json.dumps(result))


if __name__ == "__main__":
    main()
