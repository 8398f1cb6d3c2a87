"""The lab's web server: one viser server, one :class:`LessonSession` per browser tab.

Safe by default: binds 127.0.0.1 (a LAN address only when asked, with a warning), refuses
viser's public share tunnel even if a client asks for it, never switches silently to another
port, and validates every value a browser sends (see :mod:`lab.server.widgets`).
"""

from __future__ import annotations

import ipaddress
import logging
import signal
import socket
import sys
import threading
import time
import warnings
from concurrent.futures import Executor
from typing import Any

import mujoco
import viser

from lab.errors import LabError
from lab.lesson import Lesson
from lab.server.frame import TabFrame
from lab.server.report import InlineExecutor, ProgressQueues, start_render_pool
from lab.server.session import FRAME_RATE_HZ, LessonSession
from lab.sim.mujoco_logging import quiet_mujoco_logging

LOGGER = logging.getLogger("lab.server")

#: The interpreter's thread switch interval while the lab serves [s] (Python's default: 5 ms).
SWITCH_INTERVAL_S = 0.0005


class _LabViserServer(viser.ViserServer):
    """A viser server whose share tunnel can never be opened from a browser."""

    def request_share_url(self, verbose: bool = True) -> str | None:  # noqa: ARG002
        LOGGER.warning(
            "a client asked for a public share URL; refused (the lab never opens a tunnel)"
        )
        return None


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _check_port_free(host: str, port: int) -> None:
    """Raise a LabError naming the port if something already listens there."""
    if port == 0:
        return
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        # As the real server does: a port held only by closed connections (TIME_WAIT) is free;
        # one with a listener on it is not.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as error:
            raise LabError(
                f"port {port} on {host} is busy ({error.strerror}); stop the other program or "
                f"choose another port with --port"
            ) from None


class LabServer:
    """The lab, listening. Construct, use ``.port``, call :meth:`stop`.

    The render process is started with ``spawn``, which re-imports the main module: a script that
    constructs a LabServer must do it under ``if __name__ == "__main__":``.

    Args:
        lessons: name → lesson, in menu order.
        default_lesson: The lesson a new tab opens.
        host: Address to bind (default loopback only).
        port: TCP port; 0 = any free port.
        frame_rate_hz: Scene updates per second per tab.
        render_processes: Worker processes for headless runs and plots; 0 = render on the
            server's own threads (slower for every live arm: see :mod:`lab.server.report`).
    """

    def __init__(
        self,
        lessons: dict[str, Lesson[Any, Any]],
        default_lesson: str,
        host: str = "127.0.0.1",
        port: int = 8080,
        frame_rate_hz: float = FRAME_RATE_HZ,
        render_processes: int = 1,
    ) -> None:
        if default_lesson not in lessons:
            raise LabError(f"unknown lesson {default_lesson!r}; available: {', '.join(lessons)}")
        if not 0 <= port <= 65535:
            raise LabError(f"port {port} is not a TCP port; valid: 0 … 65535")
        quiet_mujoco_logging()
        # Every session thread drops the GIL inside each mj_step and must win it back; with the
        # default 5 ms switch interval one busy thread makes that wait dominate. 0.5 ms keeps the
        # physics at real time next to the viser loop (benchmarks/gil_convoy.py).
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self.lessons = lessons
        self.default_lesson = default_lesson
        self.frame_rate_hz = frame_rate_hz
        self._models: dict[str, mujoco.MjModel] = {}
        self._frames: dict[int, TabFrame] = {}
        self._sessions: dict[int, LessonSession] = {}
        self._sessions_lock = threading.Lock()
        _check_port_free(host, port)
        self.executor: Executor = (
            start_render_pool(render_processes) if render_processes > 0 else InlineExecutor()
        )
        self.progress_queues = ProgressQueues(cross_process=render_processes > 0)
        self.viser = _LabViserServer(host=host, port=port, verbose=False)
        if port != 0 and self.viser.get_port() != port:
            self.viser.stop()
            self.executor.shutdown(wait=False, cancel_futures=True)
            raise LabError(f"port {port} on {host} is busy; choose another port with --port")
        self.host = host
        self.viser.gui.configure_theme(
            show_share_button=False,
            control_width="large",
            brand_color=(230, 110, 30),
        )
        self.viser.on_client_connect(self._on_connect)
        self.viser.on_client_disconnect(self._on_disconnect)

    @property
    def port(self) -> int:
        return self.viser.get_port()

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    @property
    def sessions(self) -> dict[int, LessonSession]:
        """client id → live session (a snapshot)."""
        with self._sessions_lock:
            return dict(self._sessions)

    def _model(self, name: str) -> mujoco.MjModel:
        model = self._models.get(name)
        if model is None:
            model = self._models[name] = self.lessons[name].load_model()
        return model

    def _on_connect(self, client: viser.ClientHandle) -> None:
        titles = {name: entry.title for name, entry in self.lessons.items()}
        frame = TabFrame(client, titles, self.default_lesson, lambda: self._switch(client))
        with self._sessions_lock:
            self._frames[client.client_id] = frame
        with frame.switch_lock:
            self._open(frame, self.default_lesson)

    def _open(self, frame: TabFrame, lesson_name: str) -> None:
        session = LessonSession(
            frame,
            self.lessons[lesson_name],
            self._model(lesson_name),
            executor=self.executor,
            progress_queues=self.progress_queues,
            frame_rate_hz=self.frame_rate_hz,
        )
        with self._sessions_lock:
            self._sessions[frame.client.client_id] = session

    def _switch(self, client: viser.ClientHandle) -> None:
        """Open the lesson the tab's picker shows (viser's thread pool). One switch at a time
        per tab; picks made meanwhile are served by the switch that runs after, which opens
        the newest."""
        with self._sessions_lock:
            frame = self._frames.get(client.client_id)
        if frame is None:
            return
        with frame.switch_lock:
            lesson_name = frame.picked_lesson()
            with self._sessions_lock:
                session = self._sessions.get(client.client_id)
                if session is None or lesson_name is None or session.lesson.name == lesson_name:
                    return
                del self._sessions[client.client_id]
            session.close(report_timeout_s=0.0)  # a late report of the old lesson is dropped
            session.release()
            self._open(frame, lesson_name)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self._close(client.client_id)

    def _close(self, client_id: int) -> None:
        with self._sessions_lock:
            frame = self._frames.pop(client_id, None)
        if frame is None:
            return
        frame.close()
        with frame.switch_lock:  # after a switch in progress, whose session is then closed
            with self._sessions_lock:
                session = self._sessions.pop(client_id, None)
            if session is not None:
                session.close()

    def stop(self) -> None:
        """Stop every session and the server."""
        with self._sessions_lock:
            client_ids = list(self._frames)
        for client_id in client_ids:
            self._close(client_id)
        self.viser.stop()
        self.executor.shutdown(wait=True, cancel_futures=True)
        self.progress_queues.shutdown()


def _raise_keyboard_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def serve(lesson_name: str | None = None, host: str = "127.0.0.1", port: int = 8080) -> None:
    """Run the lab until Ctrl-C (``robot-lab serve``)."""
    from lessons import DEFAULT_LESSON, LESSONS, get_lesson

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    # A tab's last frame can be queued between its disconnect and its session's close; viser
    # drops it with a warning that means nothing to the person running the lab.
    warnings.filterwarnings("ignore", message="Queued a .* on a closed connection")
    name = lesson_name or DEFAULT_LESSON
    get_lesson(name)  # an unknown lesson is a clear error before anything starts
    if not is_loopback(host):
        print(
            f"WARNING: binding {host}: anyone who can reach this machine on the network can "
            "connect and drive the lab. There is no authentication.",
            file=sys.stderr,
        )
    print("Robot Control Lab: starting…", flush=True)
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    server: LabServer | None = None
    try:  # from the start: a Ctrl-C while the server starts up must stop it cleanly too
        server = LabServer(LESSONS, name, host=host, port=port)
        print(
            f"Robot Control Lab: open {server.url} in a browser (lesson: {name}). Ctrl-C stops.",
            flush=True,
        )
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\nRobot Control Lab: stopping…", flush=True)
    finally:
        if server is not None:
            server.stop()
            print("Robot Control Lab: stopped.", flush=True)
