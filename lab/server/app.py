"""The lab's web server: one viser server, one :class:`LessonSession` per browser tab.

Safe by default: binds 127.0.0.1 (a LAN address only when asked, with a warning), refuses
viser's public share tunnel even if a client asks for it, never switches silently to another
port, answers only requests that name the lab in ``Host`` and come from its own page (or an
``--allow-origin``), ignores frames of the wrong shape or type before viser reads them
(:mod:`lab.server.guards`), and validates every value a browser sends
(:mod:`lab.server.widgets`).

A tab's page address is a link to its setup (:mod:`lab.links`): a tab opened with
``?lesson=X&kp=…`` starts lesson X with those values, made safe, and is told what was ignored or
clamped; the address bar and the link under the picker follow the tab's lesson and values
(:mod:`lab.server.page_link`).

Nothing outlives its tab: a tab that closes while its session is still being built gets that
session closed as soon as it is built; a session whose simulation thread dies of an error is
restarted (and its tab told); :meth:`LabServer.stop` ends every session and the render
processes within a few seconds.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import io
import ipaddress
import logging
import signal
import socket
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor
from typing import Any, Literal

import mujoco
import viser

from lab.errors import LabError
from lab.lesson import Lesson
from lab.links import PROJECTOR_KEY, Link, link_query, read_link, wants_projector
from lab.parameters import params_as_dict
from lab.server import guards
from lab.server.access_token import AccessToken, check_token, new_token
from lab.server.classroom import ClassPanel, ClassTokens, Role, Roster, add_name_field
from lab.server.follower import FollowerView
from lab.server.frame import TabFrame
from lab.server.memory import release_freed_memory
from lab.server.origin import OriginPolicy, authority
from lab.server.page_link import (
    ROUTE,
    Coalesced,
    PageLinks,
    connect_query,
    is_browser,
    replace_url_script,
    run_script,
)
from lab.server.report import InlineExecutor, ProgressQueues, RenderPool
from lab.server.session import FRAME_RATE_HZ, LessonSession
from lab.server.visibility import RELEASE_AFTER_S, VisibilityReports
from lab.server.visibility import ROUTE as VISIBILITY_ROUTE
from lab.sim.assets import load_model
from lab.sim.mujoco_logging import quiet_mujoco_logging

LOGGER = logging.getLogger("lab.server")

#: The interpreter's thread switch interval while the lab serves [s] (Python's default: 5 ms).
SWITCH_INTERVAL_S = 0.0005
#: How often the supervisor looks for a session whose simulation thread died [s].
SUPERVISE_PERIOD_S = 0.5
#: Memory freed by closed sessions is handed back at most this often [s].
TRIM_PERIOD_S = 10.0
#: A tab's session is restarted at most MAX_RESTARTS times within RESTART_WINDOW_S [s].
MAX_RESTARTS = 3
RESTART_WINDOW_S = 60.0
#: How long stopping waits for the sessions' threads, and for a busy render process [s].
STOP_SESSIONS_TIMEOUT_S = 3.0
STOP_RENDER_TIMEOUT_S = 1.0
#: How long a browser tab's connect waits for its page's address before opening the default
#: lesson [s]; an address that comes later is opened when it comes.
LINK_WAIT_S = 10.0
#: Tabs with a live arm at once, unless ``--max-sessions`` says otherwise: the size of the load
#: benchmark (benchmarks/soak.py load: 20 tabs on one 2-core machine). Each holds a
#: simulation thread; the next tab is told the lab is full rather than slowing everyone.
DEFAULT_MAX_SESSIONS = 20
#: The address to open on this machine for a server bound to every interface.
LOCAL_NAME_OF_WILDCARD = {"0.0.0.0": "127.0.0.1", "::": "::1", "": "127.0.0.1"}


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


def _check_address(host: str, port: int) -> None:
    """Raise a LabError naming the real problem if the lab cannot listen on ``host``:``port``
    (an unknown name, an address of another machine, a busy or privileged port)."""
    try:
        family, kind, _, _, address = socket.getaddrinfo(
            host or None, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )[0]
    except socket.gaierror as error:
        raise LabError(
            f"host {host!r} is not a name or address this machine knows ({error.strerror}); "
            "use 127.0.0.1, or one of this machine's addresses with --host"
        ) from None
    with socket.socket(family, kind) as probe:
        # As the real server does: a port held only by closed connections (TIME_WAIT) is free;
        # one with a listener on it is not.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(address)
        except OSError as error:
            raise LabError(_bind_problem(host, port, error)) from None


def _bind_problem(host: str, port: int, error: OSError) -> str:
    reason = error.strerror or str(error)
    if error.errno == errno.EADDRINUSE:
        return (
            f"port {port} on {host} is busy ({reason}); stop the other program or choose "
            "another port with --port"
        )
    if error.errno == errno.EADDRNOTAVAIL:
        return (
            f"host {host} is not an address of this machine ({reason}); use 127.0.0.1, or "
            "one of this machine's addresses with --host"
        )
    if error.errno == errno.EACCES:
        return f"port {port} needs administrator rights ({reason}); choose one above 1023"
    return f"cannot listen on {host} port {port} ({reason})"


@dataclasses.dataclass
class _Tab:
    """One browser tab's place in the server.

    viser runs the connect and the disconnect callback of a tab on its thread pool, in either
    order and concurrently (a tab that closes while its session is still being built). The
    tab's lock makes its changes one at a time; ``departed`` is set before waiting for the
    lock, so a build in progress sees it when done and closes what it built.
    """

    lock: threading.Lock = dataclasses.field(default_factory=threading.Lock)
    #: What the tab keeps across its lessons (made when it connects).
    frame: TabFrame | None = None
    session: LessonSession | None = None
    connected: bool = False
    departed: bool = False
    restarts_s: list[float] = dataclasses.field(default_factory=list)
    #: Whether the tab holds one of the lab's ``max_sessions`` places.
    admitted: bool = False
    #: Runs out when the tab has been hidden for ``release_hidden_after_s``.
    hidden_timer: threading.Timer | None = None
    #: The lesson and values of a session given back while the tab was hidden.
    kept: Link | None = None
    #: Held while the tab's link is read and sent (the newest values are sent last).
    link_lock: threading.Lock = dataclasses.field(default_factory=threading.Lock)
    #: Shows the tab's link after a value change, at most every ADDRESS_PERIOD_S.
    link_updates: Coalesced | None = None
    #: In a ``--present`` lab (see :mod:`lab.server.classroom`): the tab's role, its mirror of
    #: the presenter while it follows, the presenter's Class tab, the token its links carry.
    role: Role = "sandbox"
    follower: FollowerView | None = None
    class_panel: ClassPanel | None = None
    token: AccessToken | None = None
    #: The page asked for the projector layout (``?projector=1``): its links keep asking.
    projector: bool = False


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
        allowed_origins: Web origins besides the lab's own that may open it, e.g. a proxy's
            ``https://lab.example.edu`` (see :mod:`lab.server.origin`).
        token: A secret every request must show (see :mod:`lab.server.access_token`); None
            for none. :attr:`url` carries it.
        max_sessions: Tabs with a live arm at once; the next one is told the lab is full.
        release_hidden_after_s: A browser tab hidden this long gives its live arm back (its
            session closes); shown again, it restarts with its values (see
            :mod:`lab.server.visibility`).
        present: A classroom lab (see :mod:`lab.server.classroom`): ``token`` (or a fresh
            one) is the presenter's, a fresh follower token opens :attr:`follower_url`.
    """

    def __init__(
        self,
        lessons: dict[str, Lesson[Any, Any]],
        default_lesson: str,
        host: str = "127.0.0.1",
        port: int = 8080,
        frame_rate_hz: float = FRAME_RATE_HZ,
        render_processes: int = 1,
        allowed_origins: Sequence[str] = (),
        token: str | None = None,
        max_sessions: int = DEFAULT_MAX_SESSIONS,
        release_hidden_after_s: float = RELEASE_AFTER_S,
        present: bool = False,
    ) -> None:
        if not release_hidden_after_s > 0:
            raise LabError(f"release_hidden_after_s={release_hidden_after_s!r} must be > 0 s")
        if not (isinstance(max_sessions, int) and max_sessions >= 1):
            raise LabError(f"max_sessions={max_sessions!r}: at least 1 tab must fit")
        if token is not None:
            check_token(token)
        if present and token is None:
            token = new_token()
        if default_lesson not in lessons:
            raise LabError(f"unknown lesson {default_lesson!r}; available: {', '.join(lessons)}")
        if not 0 <= port <= 65535:
            raise LabError(f"port {port} is not a TCP port; valid: 0 … 65535")
        origins = tuple(allowed_origins)
        OriginPolicy.for_server(host, port, origins)  # a malformed origin fails before binding
        quiet_mujoco_logging()
        # Every session thread drops the GIL inside each mj_step and must win it back; with the
        # default 5 ms switch interval one busy thread makes that wait dominate. 0.5 ms keeps the
        # physics at real time next to the viser loop (benchmarks/gil_convoy.py).
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        self.lessons = lessons
        self.default_lesson = default_lesson
        self.max_sessions = max_sessions
        self.release_hidden_after_s = release_hidden_after_s
        self.frame_rate_hz = frame_rate_hz
        self._models: dict[str, mujoco.MjModel] = {}
        self._models_lock = threading.Lock()
        self._tabs: dict[int, _Tab] = {}
        self._presenter_tab: _Tab | None = None
        self._lock = threading.Lock()
        self._stopping = False
        _check_address(host, port)
        self.executor: Executor = (
            RenderPool(render_processes) if render_processes > 0 else InlineExecutor()
        )
        self.progress_queues = ProgressQueues(cross_process=render_processes > 0)
        self.page_links = PageLinks(self._open_late_link)
        self.visibility = VisibilityReports(self._on_visibility)
        self.viser = _LabViserServer(host=host, port=port, verbose=False)
        self.host = host
        try:
            if port != 0 and self.viser.get_port() != port:
                raise LabError(f"port {port} on {host} is busy; choose another port with --port")
            self.origin_policy = OriginPolicy.for_server(host, self.viser.get_port(), origins)
            self.token = None if token is None else AccessToken(token, self.viser.get_port())
            #: A ``--present`` lab's tokens and class (None otherwise).
            self.classroom: ClassTokens | None = None
            self.roster = Roster()
            if present and self.token is not None:
                follower = AccessToken(new_token(), self.viser.get_port())
                self.classroom = ClassTokens(self.token, follower)
            guards.install(
                self.viser,
                self.origin_policy,
                {ROUTE: self.page_links.answer, VISIBILITY_ROUTE: self.visibility.answer},
                () if self.token is None else (self.token, *self._follower_tokens()),
            )
        except LabError:
            self.viser.stop()
            self.executor.shutdown(wait=False, cancel_futures=True)
            raise
        self.viser.gui.configure_theme(
            show_share_button=False,
            control_width="large",
            brand_color=(230, 110, 30),
        )
        self.viser.on_client_connect(self._on_connect)
        self.viser.on_client_disconnect(self._on_disconnect)
        self._supervisor_stop = threading.Event()
        self._supervisor = threading.Thread(
            target=self._supervise, name="lab-supervisor", daemon=True
        )
        self._supervisor.start()

    @property
    def port(self) -> int:
        return self.viser.get_port()

    @property
    def url(self) -> str:
        """Where to open the lab on this machine (a server on every interface: loopback)."""
        url = self._local_address()
        return url if self.token is None else f"{url}/?{self.token.query()}"

    def _local_address(self) -> str:
        host = LOCAL_NAME_OF_WILDCARD.get(self.host, self.host)
        return f"http://{authority(host, self.port)}"

    def _follower_tokens(self) -> tuple[AccessToken, ...]:
        return () if self.classroom is None else (self.classroom.follower,)

    @property
    def follower_url(self) -> str | None:
        """The link the class opens in a ``--present`` lab (None otherwise)."""
        if self.classroom is None:
            return None
        return f"{self._local_address()}/?{self.classroom.follower.query()}"

    @property
    def followers(self) -> dict[int, FollowerView]:
        """client id → the tabs following the presenter (a snapshot)."""
        with self._lock:
            return {cid: tab.follower for cid, tab in self._tabs.items() if tab.follower}

    def presenter_session(self) -> LessonSession | None:
        """The session the followers mirror: the newest presenter tab's (None if none)."""
        tab = self._presenter_tab
        return None if tab is None or tab.departed else tab.session

    @property
    def sessions(self) -> dict[int, LessonSession]:
        """client id → live session (a snapshot)."""
        with self._lock:
            return {cid: tab.session for cid, tab in self._tabs.items() if tab.session is not None}

    def _model(self, model_file: str) -> mujoco.MjModel:
        """A compiled model, once per file (read only: every simulation copies it)."""
        with self._models_lock:
            model = self._models.get(model_file)
            if model is None:
                model = self._models[model_file] = load_model(model_file)
            return model

    def _tab(self, client_id: int) -> _Tab:
        with self._lock:
            return self._tabs.setdefault(client_id, _Tab())

    def _forget(self, client_id: int) -> None:
        with self._lock:
            self._tabs.pop(client_id, None)

    # -- a tab's lifecycle (viser's thread pool) --------------------------------------------------

    def _on_connect(self, client: viser.ClientHandle) -> None:
        tab = self._tab(client.client_id)
        with tab.lock:
            tab.connected = True
            if tab.departed or self._stopping:
                self._forget(client.client_id)
                return
        if self.classroom is None and not self._admit(tab):
            _show_full(client, self.max_sessions)
            return
        # Before anything of the lesson: the page listens before it shows the lesson. (A script
        # never reports; it is simply never released.)
        self.visibility.watch(client)
        query = self._page_query(client)  # the tab's lock is free meanwhile: it may depart
        link = read_link(query or "", self.lessons, self.default_lesson)
        with tab.lock:
            if tab.departed or self._stopping:
                self._forget(client.client_id)
                return
            tab.token = self.token
            connected_with = connect_query(self.viser, client.client_id)  # a script's query
            if self.classroom is not None:
                tab.role = self.classroom.role_of(query, connected_with)
                if tab.role != "presenter":
                    tab.token = self.classroom.follower
                if tab.role != "follower" and not self._admit(tab):
                    _show_full(client, self.max_sessions)
                    return
            first = link.lesson
            presented = self.presenter_session()
            if tab.role == "follower" and presented is not None:
                first = presented.lesson.name
            titles = {name: entry.title for name, entry in self.lessons.items()}
            tab.projector = wants_projector(connected_with if query is None else query)
            tab.frame = TabFrame(client, titles, first, lambda: self._switch(client), tab.projector)
            tab.link_updates = Coalesced(lambda: self._show_link(tab))
            if self.classroom is not None:
                self._join_class(tab, client)
            if tab.role != "follower":
                self._open(tab, client, link)

    # -- a --present lab's roles (see lab.server.classroom) ---------------------------------------

    def _join_class(self, tab: _Tab, client: viser.ClientHandle) -> None:
        """Give a new tab of a ``--present`` lab its part (``tab.lock`` held)."""
        assert tab.frame is not None
        if tab.role == "presenter":
            self._presenter_tab = tab
            tab.class_panel = ClassPanel(tab.frame, self.roster)
            LOGGER.info("tab %s presents", client.client_id)
            return
        self.roster.join(client.client_id, tab.role)
        add_name_field(client, self.roster)
        if tab.role == "follower":
            tab.follower = FollowerView(
                tab.frame,
                self.presenter_session,
                lambda: self._try_it(client),
                self.executor,
                self.progress_queues,
                self.frame_rate_hz,
            )

    def _try_it(self, client: viser.ClientHandle) -> None:
        """A follower's "Try it myself": a sandbox of its own from the presenter's lesson and
        values (viser's thread pool)."""
        with self._lock:
            tab = self._tabs.get(client.client_id)
        if tab is None:
            return
        with tab.lock:
            follower = tab.follower
            if follower is None or tab.departed or self._stopping:
                return
            if not self._admit(tab):
                _notify(
                    client,
                    f"The lab is full ({self.max_sessions} sessions)",
                    "Every place has a live arm; keep following, and try again in a minute.",
                    "yellow",
                )
                return
            tab.follower = None
            follower.close()
            follower.release()
            presented = self.presenter_session()
            link = (
                Link(self.default_lesson)
                if presented is None
                else Link(presented.lesson.name, params_as_dict(presented.params))
            )
            tab.role = "sandbox"
            self.roster.set_role(client.client_id, "sandbox")
            self._open(tab, client, link)

    # -- a hidden tab gives its arm back (see lab.server.visibility) ------------------------------

    def _on_visibility(self, client_id: int, hidden: bool) -> None:
        """A tab's page was hidden or shown (a thread of its own)."""
        with self._lock:
            tab = self._tabs.get(client_id)
        if tab is None:
            return
        with tab.lock:
            if tab.hidden_timer is not None:
                tab.hidden_timer.cancel()
                tab.hidden_timer = None
            if hidden and tab.session is not None:
                tab.hidden_timer = threading.Timer(
                    self.release_hidden_after_s, self._release, (client_id,)
                )
                tab.hidden_timer.daemon = True
                tab.hidden_timer.start()
        if not hidden:
            self._restore(client_id)

    def _release(self, client_id: int) -> None:
        """The tab has been hidden for ``release_hidden_after_s``: close its session, keep its
        lesson and values, free its place."""
        with self._lock:
            tab = self._tabs.get(client_id)
        if tab is None:
            return
        with tab.lock:
            tab.hidden_timer = None
            session = tab.session
            if session is None or tab.departed or self._stopping:
                return
            tab.kept = Link(session.lesson.name, params_as_dict(session.params))
            _drop_session(tab)
            with self._lock:
                tab.admitted = False
            if tab.frame is not None:
                tab.frame.status.content = (
                    f"This tab was hidden for {self.release_hidden_after_s:g} s, so its arm was "
                    "stopped to leave the machine to the others; it starts again, with your "
                    "values, when the tab is shown."
                )
        LOGGER.info("tab %s hidden: its session was released", client_id)

    def _restore(self, client_id: int) -> None:
        """A released tab is shown again: its lesson starts anew with the values it had."""
        with self._lock:
            tab = self._tabs.get(client_id)
        if tab is None or tab.frame is None:
            return
        with tab.lock:
            if tab.kept is None or tab.session is not None or tab.departed or self._stopping:
                return
            if not self._admit(tab):
                tab.frame.status.content = (
                    f"The lab is full ({self.max_sessions} sessions) since this tab was hidden; "
                    "reload the page in a minute."
                )
                return
            link, tab.kept = tab.kept, None
            self._open(tab, tab.frame.client, link)
            if tab.session is not None:
                tab.session.tab.controls.notify(
                    "**Welcome back.** The arm was stopped while this tab was hidden; it started "
                    "again with your values."
                )
        LOGGER.info("tab %s shown again: its session was restored", client_id)

    def _admit(self, tab: _Tab) -> bool:
        """Give ``tab`` one of the ``max_sessions`` places, if one is free."""
        with self._lock:
            if sum(other.admitted for other in self._tabs.values()) >= self.max_sessions:
                return False
            tab.admitted = True
            return True

    def _page_query(self, client: viser.ClientHandle) -> str | None:
        """The query of the tab's page address (a browser's: others have none to tell)."""
        if not is_browser(self.viser, client.client_id):
            return None
        return self.page_links.wait(self.page_links.ask(client), LINK_WAIT_S)

    def _open_late_link(self, client_id: int, query: str) -> None:
        """A page address that came after the tab opened the default lesson: open what it
        asks for (its own thread)."""
        link = read_link(query, self.lessons, self.default_lesson)
        with self._lock:
            tab = self._tabs.get(client_id)
        if tab is None or tab.frame is None or link == Link(self.default_lesson):
            return  # the address asks for nothing: the tab has what it wants
        if tab.follower is not None or tab.role == "presenter":
            return  # a follower follows; a presenter's role was decided without the address
        with tab.lock:
            if tab.departed or self._stopping or tab.frame is None:
                return
            tab.frame.show_picked(self.lessons[link.lesson])
            self._replace(tab, tab.frame.client, link.lesson, link)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        tab = self._tab(client.client_id)
        tab.departed = True  # a build in progress closes what it built
        with tab.lock:
            session, tab.session = tab.session, None
            if tab.connected:
                self._forget(client.client_id)
        self.page_links.forget(client.client_id)
        self.visibility.forget(client.client_id)
        with tab.lock:
            if tab.hidden_timer is not None:
                tab.hidden_timer.cancel()
            follower, tab.follower = tab.follower, None
            if self._presenter_tab is tab:
                self._presenter_tab = None
        self.roster.leave(client.client_id)
        if follower is not None:
            follower.close()
        if tab.class_panel is not None:
            tab.class_panel.close()
        if tab.link_updates is not None:
            tab.link_updates.cancel()
        if tab.frame is not None:
            tab.frame.close()
        if session is not None:
            session.close()

    def _open(self, tab: _Tab, client: viser.ClientHandle, link: Link) -> None:
        """Build the tab's session of ``link.lesson`` with its values in its frame (``tab.lock``
        held); close it at once if the tab left or the server began stopping meanwhile. Tell
        the tab what the link asked for that could not be used."""
        assert tab.frame is not None
        session = self._build(tab, tab.frame, link)
        if session is not None and (tab.departed or self._stopping):
            session.close()
            session = None
        tab.session = session
        if session is None:
            return
        self._show_link(tab)
        self.roster.set_lesson(client.client_id, session.lesson.name)
        if link.notes:
            text = " ".join(link.notes)
            session.tab.controls.notify(f"**From the link:** {text}")
            _notify(
                client,
                "Some of the link's values were not used as given",
                text,
                "yellow",
                auto_close_seconds=None,  # it stays until closed: the student should read it
            )

    def _show_link(self, tab: _Tab) -> None:
        """Put the tab's current setup in its address bar and under its picker."""
        with tab.link_lock:
            session, frame = tab.session, tab.frame
            if session is None or frame is None:
                return
            query = link_query(session.lesson, session.params)
            if tab.projector:
                query = f"{query}&{PROJECTOR_KEY}=1"
            if tab.token is not None:  # the link reopens the lab even without its cookie
                query = f"{query}&{tab.token.query()}"
            try:
                frame.show_link(query)
                run_script(frame.client, replace_url_script(query))
            except Exception:  # the connection is closed; nobody to show it to
                LOGGER.debug("could not show tab %s its link", frame.client.client_id)

    def _build(self, tab: _Tab, frame: TabFrame, link: Link) -> LessonSession | None:
        client, lesson_name = frame.client, link.lesson
        lesson = self.lessons[lesson_name]
        try:
            params = link.params(self.lessons)
            return LessonSession(
                frame,
                lesson,
                self._model(lesson.model_file_for(params)),
                executor=self.executor,
                progress_queues=self.progress_queues,
                frame_rate_hz=self.frame_rate_hz,
                params=params,
                on_params=lambda _: tab.link_updates() if tab.link_updates else None,
                on_model_change=lambda new: self._rebuild(tab, client, new),
                on_report=(
                    None
                    if self.classroom is None
                    else lambda report: self.roster.record(
                        client.client_id, lesson_name, report.run
                    )
                ),
            )
        except Exception:  # a bug: log it, tell the tab, keep serving the others
            LOGGER.exception("tab %s: could not open the lesson %s", client.client_id, lesson_name)
            _notify(client, "Could not open the lesson", "See the server log; reload the page.")
            return None

    def _rebuild(self, tab: _Tab, client: viser.ClientHandle, params: Any) -> None:
        """The tab's settings now need another model (a ``plant`` parameter): rebuild its
        session on it with those settings (a thread of its own: the old session closes)."""

        def rebuild() -> None:
            with tab.lock:
                session = tab.session
                if session is None or tab.departed or self._stopping:
                    return
                name = session.lesson.name
                self._replace(tab, client, name, Link(name, params_as_dict(params)))

        threading.Thread(target=rebuild, name=f"rebuild-{client.client_id}", daemon=True).start()

    def _switch(self, client: viser.ClientHandle) -> None:
        """Open the lesson the tab's picker shows (viser's thread pool). One switch at a time
        per tab; picks made meanwhile are served by the switch that runs after, which opens
        the newest."""
        with self._lock:  # a pick queued just before the tab left finds no tab: nothing to do
            tab = self._tabs.get(client.client_id)
        if tab is None or tab.frame is None or tab.follower is not None:
            return  # (a follower's picker is greyed out: a pick it sends anyway is refused)
        with tab.lock:
            lesson_name = tab.frame.picked_lesson()
            current = None if tab.session is None else tab.session.lesson.name
            if tab.departed or self._stopping or lesson_name in (None, current):
                return
            if tab.kept is not None:  # released while hidden: it needs its place back first
                if not self._admit(tab):
                    return
                tab.kept = None
            self._replace(tab, client, lesson_name)

    def _replace(
        self,
        tab: _Tab,
        client: viser.ClientHandle,
        lesson_name: str,
        link: Link | None = None,
    ) -> None:
        """Close the tab's session and open ``lesson_name`` in its place, with the values of
        ``link`` (default: the lesson's defaults; ``tab.lock`` held)."""
        _drop_session(tab)
        self._open(tab, client, link if link is not None else Link(lesson_name))

    # -- supervision -------------------------------------------------------------------------------

    def _supervise(self) -> None:
        """Restart the session of a tab whose simulation thread died of an error; give the
        memory of closed sessions back to the system (see :mod:`lab.server.memory`)."""
        seen: set[int] = set()  # tabs seen since the last trim
        last_trim_s = time.monotonic()
        while not self._supervisor_stop.wait(SUPERVISE_PERIOD_S):
            for client_id, session in self.sessions.items():
                if session.failed:
                    self._restart(client_id, session)
            with self._lock:
                tabs = set(self._tabs)
            if seen - tabs and time.monotonic() - last_trim_s > TRIM_PERIOD_S:
                release_freed_memory()  # some tab has gone since the last trim
                last_trim_s = time.monotonic()
                seen = set()
            seen |= tabs

    def _restart(self, client_id: int, session: LessonSession) -> None:
        with self._lock:
            tab = self._tabs.get(client_id)
        if tab is None:
            return
        with tab.lock:
            if tab.session is not session or tab.departed or self._stopping:
                return
            now = time.monotonic()
            tab.restarts_s = [t for t in tab.restarts_s if now - t < RESTART_WINDOW_S]
            lesson = session.lesson
            if len(tab.restarts_s) >= MAX_RESTARTS:
                LOGGER.error(
                    "tab %s: the %s simulation failed again; not restarting it",
                    client_id,
                    lesson.name,
                )
                tab.session = None
                session.close()
                _notify(
                    session.client,
                    "The simulation stopped",
                    "It failed repeatedly after an "
                    "internal error (see the server log). Reload the page to start again.",
                )
                return
            tab.restarts_s.append(now)
            LOGGER.error(
                "tab %s: the %s simulation stopped after an error; restarting it",
                client_id,
                lesson.name,
            )
            self._replace(tab, session.client, lesson.name)
            _notify(
                session.client,
                "The simulation was restarted",
                "It stopped after an internal error (see the server log); the lesson "
                "started again with its default settings.",
            )

    # -- stopping ----------------------------------------------------------------------------------

    def stop(self) -> None:
        """Stop every session, the render processes and the server, within a few seconds.

        The render processes go first: a report worker waiting on a long job is then released
        at once instead of holding up its session's close.
        """
        with self._lock:
            self._stopping = True
            tabs = list(self._tabs.values())
        self._supervisor_stop.set()
        if isinstance(self.executor, RenderPool):
            self.executor.shutdown(wait=True, cancel_futures=True, timeout_s=STOP_RENDER_TIMEOUT_S)
        else:
            self.executor.shutdown(wait=True, cancel_futures=True)
        for tab in tabs:
            if tab.frame is not None:
                tab.frame.close()
            if tab.follower is not None:
                tab.follower.close()
            if tab.class_panel is not None:
                tab.class_panel.close()
        sessions = [session for session in map(_take_session, tabs) if session is not None]
        closers = [threading.Thread(target=session.close, daemon=True) for session in sessions]
        for closer in closers:
            closer.start()
        deadline = time.monotonic() + STOP_SESSIONS_TIMEOUT_S
        for closer in closers:
            closer.join(max(0.0, deadline - time.monotonic()))
        self.viser.stop()
        self.progress_queues.shutdown()
        self._supervisor.join(1.0)


def _drop_session(tab: _Tab) -> None:
    """Close the tab's session, if any, for another in its frame (``tab.lock`` held): a late
    report of it is dropped, its own widgets go, the frame stays."""
    old, tab.session = tab.session, None
    if old is not None:
        old.close(report_timeout_s=0.0)
        old.release()


def _show_full(client: viser.ClientHandle, max_sessions: int) -> None:
    """What a tab beyond ``max_sessions`` sees instead of a lesson."""
    try:
        client.gui.add_markdown(
            f"## The lab is full ({max_sessions} sessions)\n\n"
            "Every place of this lab has a live arm in another tab. Close one of them, or "
            "reload this page in a minute."
        )
    except Exception:  # the tab has gone already
        LOGGER.debug("could not tell tab %s the lab is full", client.client_id)
    LOGGER.warning("tab %s refused: the lab is full (%d sessions)", client.client_id, max_sessions)


def _take_session(tab: _Tab) -> LessonSession | None:
    """The tab's session, taken away (a tab whose session is still being built is left to
    close it itself: it sees the server stopping)."""
    if not tab.lock.acquire(timeout=STOP_SESSIONS_TIMEOUT_S):
        return None
    try:
        session, tab.session = tab.session, None
        return session
    finally:
        tab.lock.release()


def _notify(
    client: viser.ClientHandle,
    title: str,
    body: str,
    color: Literal["red", "yellow"] = "red",
    auto_close_seconds: float | None = 12.0,
) -> None:
    """A notification in the tab, red unless told (best effort: the tab may be gone)."""
    try:
        client.add_notification(title, body, color=color, auto_close_seconds=auto_close_seconds)
    except Exception:  # the connection is closed; nobody to tell
        LOGGER.debug("could not notify tab %s", client.client_id, exc_info=True)


def _raise_keyboard_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def serve(
    lesson_name: str | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    allowed_origins: Sequence[str] = (),
    token: str | None = None,
    max_sessions: int = DEFAULT_MAX_SESSIONS,
    present: bool = False,
) -> None:
    """Run the lab until Ctrl-C or SIGTERM (``robot-lab serve``). A lab on a non-loopback
    address always has a token (``token``, or a fresh one), and prints the link with it; a
    ``present`` lab prints the presenter's link and the class's (see
    :mod:`lab.server.classroom`)."""
    from lessons import DEFAULT_LESSON, LESSONS, get_lesson

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    # websockets logs every refused handshake at INFO ("connection rejected (403 Forbidden)"),
    # next to the lab's own line saying why.
    logging.getLogger("websockets").setLevel(logging.WARNING)
    # A tab's last frame can be queued between its disconnect and its session's close; viser
    # drops it with a warning that means nothing to the person running the lab.
    warnings.filterwarnings("ignore", message="Queued a .* on a closed connection")
    name = lesson_name or DEFAULT_LESSON
    get_lesson(name)  # an unknown lesson is a clear error before anything starts
    if token is None and not is_loopback(host):
        token = new_token()
    print("Robot Control Lab: starting…", flush=True)
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    server: LabServer | None = None
    try:  # from the start: a Ctrl-C while the server starts up must stop it cleanly too
        with _viser_banner_hidden():
            server = LabServer(
                LESSONS,
                name,
                host=host,
                port=port,
                allowed_origins=allowed_origins,
                token=token,
                max_sessions=max_sessions,
                present=present,
            )
        suffix = "" if server.token is None else f"/?{server.token.query()}"
        if server.classroom is not None:
            suffix = f"/?{server.classroom.follower.query()}"
        if not is_loopback(host):
            print(
                f"Robot Control Lab: listening on {authority(host, server.port)} for the "
                "network: only a link with the token opens it (keep it to your class).",
                file=sys.stderr,
                flush=True,
            )
        if host in LOCAL_NAME_OF_WILDCARD:
            print(
                f"Robot Control Lab: from other machines: http://<this machine's address>:"
                f"{server.port}{suffix}",
                flush=True,
            )
        if server.classroom is not None:
            print(
                f"Robot Control Lab: the class opens {server.follower_url} (they follow you; "
                "'Try it myself' gives them their own arm).",
                flush=True,
            )
            print(
                f"Robot Control Lab: you present from {server.url} (keep this link to "
                "yourself: it drives what the class sees; add &projector=1 for large text "
                "and a large arm, on either link). Ctrl-C stops.",
                flush=True,
            )
        else:
            print(
                f"Robot Control Lab: open {server.url} in a browser (lesson: {name}). "
                "Ctrl-C stops.",
                flush=True,
            )
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("\nRobot Control Lab: stopping…", flush=True)
    finally:
        if server is not None:
            # Stopping is bounded (a few seconds); a second Ctrl-C must not cut it short and
            # leave the render process behind.
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            with _viser_banner_hidden():
                server.stop()
            print("Robot Control Lab: stopped.", flush=True)


@contextlib.contextmanager
def _viser_banner_hidden() -> Iterator[None]:
    """viser prints its own panel (with ``http://:::8080`` for ``--host ::``) and "Server
    stopped" even when not verbose; the lab prints the URL to open itself. For the CLI, which
    owns the process's stdout."""
    with contextlib.redirect_stdout(io.StringIO()):
        yield
