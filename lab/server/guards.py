"""Guards installed on one running viser server: every place the lab reaches into viser.

viser offers no hook for any of these, so each reaches one internal, on the lab's own server
only (nothing global is patched: another viser server in the process is untouched). A viser
release that moves one of them makes :func:`install` raise — the lab refuses to start rather
than run unguarded — and tests/test_server.py exercises each over a real socket.

1. **Thread-safe wake-ups** (``AsyncMessageBuffer.message_event``). viser's ``push`` calls
   ``asyncio.Event.set()`` from whichever thread queues a message. ``set()`` iterates the
   event's waiters while the event loop adds and removes them: a session thread (or a
   session being built) dies of ``RuntimeError: deque mutated during iteration``, and the
   waiter it resolves is resolved off its loop. Each buffer's event is replaced by one whose
   ``set()`` from another thread is handed to the loop (viser also schedules one there).
2. **Host, Origin and token** (the websockets server's ``process_request`` hook, which viser
   uses to serve its page): every HTTP request and websocket handshake is checked first by an
   :class:`~lab.server.origin.OriginPolicy` and, on a lab with a token, for the token
   (:mod:`lab.server.access_token`); a refusal is a 403 and one log line. A page opened with
   the token gets its cookie.
3. **The lab's own HTTP routes**: a request whose path ends in one of ``routes`` (after the
   Host and Origin checks) is answered by its handler, with the request's query, on viser's
   loop (:mod:`lab.server.page_link`: a tab reporting its page's address).
4. **Incoming frames** (each accepted connection's ``recv``): a frame that
   :func:`~lab.server.inbound.frame_refusal` refuses is dropped with one short log line, so
   viser never converts a wrong-typed value and a malformed frame never drops the tab.
"""

from __future__ import annotations

import asyncio
import contextlib
import http
import logging
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import viser
from websockets.asyncio.server import Server, ServerConnection
from websockets.http11 import Request, Response

from lab.errors import LabError
from lab.server.access_token import AccessToken, token_refusal
from lab.server.inbound import Widget, frame_refusal, shown
from lab.server.origin import OriginPolicy

LOGGER = logging.getLogger("lab.server")

#: Refused frames logged per connection; after that one line says the rest are not.
LOGGED_REFUSALS_PER_TAB = 20
#: How long installing may wait for viser's event loop [s].
INSTALL_TIMEOUT_S = 5.0

#: A route's handler: the request's query in, the response's status out (on viser's loop).
Route = Callable[[str], http.HTTPStatus]


class LoopSafeEvent(asyncio.Event):
    """An ``asyncio.Event`` whose :meth:`set` may be called from any thread.

    On its loop's thread it sets at once; from another thread the set is scheduled on the
    loop, which is the only thread that touches the waiters — unless ``deferred()`` says the
    wake-up will come anyway (a message buffer inside an atomic block is woken by its end:
    waking it for every message of a frame would only spin the loop).
    """

    def __init__(
        self, loop: asyncio.AbstractEventLoop, deferred: Callable[[], bool] = lambda: False
    ) -> None:
        super().__init__()
        self._owner_loop = loop
        self._deferred = deferred

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self._owner_loop:
            super().set()
            return
        if self._deferred():
            return
        # A closed loop (the server has stopped) has nobody waiting.
        with contextlib.suppress(RuntimeError):
            self._owner_loop.call_soon_threadsafe(super().set)


def install(
    server: viser.ViserServer,
    policy: OriginPolicy,
    routes: Mapping[str, Route] | None = None,
    token: AccessToken | Sequence[AccessToken] | None = None,
) -> None:
    """Install the guards on a freshly started ``server``, and the lab's ``routes`` (path →
    handler; a path matches the end of a request's path, so a proxy may serve the lab under a
    prefix). With ``token`` (or several: a presenter's and its followers'), every request must
    show one of them.

    Raises:
        LabError: if this viser does not have the internals the guards need.
    """
    websock = server._websock_server
    loop = websock._background_event_loop
    if loop is None:
        raise LabError("the viser server has no event loop; cannot install the lab's guards")
    websock.on_client_connect(_make_client_buffer_safe)
    tokens = () if token is None else (token,) if isinstance(token, AccessToken) else tuple(token)
    future = asyncio.run_coroutine_threadsafe(
        _install_on_loop(server, policy, dict(routes or {}), tokens), loop
    )
    try:
        future.result(INSTALL_TIMEOUT_S)
    except TimeoutError:
        raise LabError("viser's event loop did not answer; cannot install the guards") from None
    # A tab that connected in the instant before the guards were in place reconnects through them.
    websock.disconnect_all_clients()


async def _install_on_loop(
    server: viser.ViserServer,
    policy: OriginPolicy,
    routes: dict[str, Route],
    tokens: tuple[AccessToken, ...],
) -> None:
    """On viser's loop, so that no handshake or wake-up interleaves with the swap."""
    websockets_server = _websockets_server()
    original = websockets_server.process_request
    widget_lookup = _WidgetLookup(server)

    def process_request(connection: ServerConnection, request: Request) -> Any:
        path, _, query = request.path.partition("?")
        refusal = _request_refusal(policy, request)
        if refusal is None and tokens:
            cookies = request.headers.get_all("Cookie")
            refusals = [token_refusal(token, query, cookies) for token in tokens]
            refusal = None if None in refusals else refusals[0]
        if refusal is not None:
            kind = "websocket" if _is_upgrade(request) else "HTTP"
            LOGGER.warning("refused a %s request for %s: %s", kind, shown(path), refusal)
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"Forbidden: {refusal}\n")
        if _is_upgrade(request):
            _guard_frames(connection, widget_lookup)
            return None if original is None else original(connection, request)
        for route, handler in routes.items():
            if path.endswith(f"/{route}"):
                return connection.respond(handler(query), "")
        response = None if original is None else original(connection, request)
        if isinstance(response, Response):
            for token in tokens:
                if token.in_query(query):
                    response.headers["Set-Cookie"] = token.set_cookie()
        return response

    websockets_server.process_request = process_request
    _make_buffer_safe(server._websock_server._broadcast_buffer)


def _websockets_server() -> Server:
    """The websockets server viser runs, from the frame of the coroutine that serves it.

    viser keeps no reference to it: ``start_server()`` holds it as a local of its
    ``async with serve(...)`` block for the server's lifetime. Runs on viser's loop.
    """
    for task in asyncio.all_tasks():
        frame = getattr(task.get_coro(), "cr_frame", None)
        if frame is None:
            continue
        for value in frame.f_locals.values():
            if isinstance(value, Server):
                return value
    raise LabError(
        f"cannot find viser {viser.__version__}'s websockets server; the lab cannot check "
        "Host and Origin headers with this viser version"
    )


def _make_buffer_safe(buffer: Any) -> None:
    """Swap a message buffer's wake-up event for a thread-safe one (on the loop)."""
    old = buffer.message_event
    new = LoopSafeEvent(buffer.event_loop, deferred=lambda: buffer.atomic_counter > 0)
    if old.is_set():
        new.set()
    buffer.message_event = new
    old.set()  # whoever waits on the old event wakes, looks again and then waits on the new one


async def _make_client_buffer_safe(connection: Any) -> None:
    """A new tab's own buffer (viser calls this on its loop, before its sender starts)."""
    _make_buffer_safe(connection._state.message_buffer)


def _is_upgrade(request: Request) -> bool:
    return str(request.headers.get("Upgrade", "")).lower() == "websocket"


def _request_refusal(policy: OriginPolicy, request: Request) -> str | None:
    headers = request.headers
    hosts, origins = headers.get_all("Host"), headers.get_all("Origin")
    if len(hosts) > 1 or len(origins) > 1:
        return "more than one Host or Origin header"
    return policy.refusal(hosts[0] if hosts else None, origins[0] if origins else None)


class _WidgetLookup:
    """uuid → :class:`Widget` for the tab on one connection (its own and the shared GUI)."""

    def __init__(self, server: viser.ViserServer) -> None:
        self._server = server

    def for_connection(self, connection: ServerConnection) -> Callable[[str], Widget | None]:
        def widget_of(uuid: str) -> Widget | None:
            client = self._client_of(connection)
            apis = [self._server.gui] + ([client.gui] if client is not None else [])
            for api in apis:
                handle = api._gui_input_handle_from_uuid.get(uuid)
                if handle is not None:
                    return _widget(handle)
            return None

        return widget_of

    def client_id(self, connection: ServerConnection) -> int | None:
        live = self._server._websock_server._live_connections
        return next((cid for cid, conn in tuple(live.items()) if conn is connection), None)

    def _client_of(self, connection: ServerConnection) -> viser.ClientHandle | None:
        client_id = self.client_id(connection)
        return None if client_id is None else self._server.get_clients().get(client_id)


def _widget(handle: Any) -> Widget:
    state = handle._impl
    options = getattr(state.props, "options", None)
    label = getattr(state.props, "label", None) or state.uuid
    return Widget(
        label=str(label),
        value=state.value,
        options=tuple(options) if options is not None else None,
        is_button=bool(state.is_button),
    )


def _guard_frames(connection: ServerConnection, lookup: _WidgetLookup) -> None:
    """Make ``connection.recv`` skip (and log) the frames :func:`frame_refusal` refuses."""
    receive = connection.recv
    widget_of = lookup.for_connection(connection)
    refused = 0

    async def recv(*args: Any, **kwargs: Any) -> Any:
        nonlocal refused
        while True:
            frame = await receive(*args, **kwargs)
            refusal = frame_refusal(frame, widget_of)
            if refusal is None:
                return frame
            refused += 1
            if refused <= LOGGED_REFUSALS_PER_TAB:
                tab = lookup.client_id(connection)
                LOGGER.warning("ignored a message from tab %s: %s", tab, refusal)
                if refused == LOGGED_REFUSALS_PER_TAB:
                    LOGGER.warning("tab %s: further ignored messages are not logged", tab)

    connection.recv = recv  # type: ignore[method-assign]
