"""The page address of each browser tab: what its query asks for, and keeping it in step.

viser (1.1.1) never tells the server a page's address: its page opens the websocket at the
page's URL with the query cut off (``client/src/App.tsx``, ``getDefaultServerFromUrl``), and the
HTTP request for the page comes before, and apart from, the tab's connection. So the server asks
each browser tab for it: when the tab connects it is sent a one-line script (viser's
``RunJavascriptMessage``, which viser itself uses to load plotly) that requests
``robot-lab/link?token=…&query=…`` beside the page, with the page's own ``location.search``.
The lab's HTTP hook (:mod:`lab.server.guards`, after its Host and Origin checks) hands that
request to :meth:`PageLinks.answer`; the token, random and for one tab only, says which tab it
is. The query is untrusted text, read only by :func:`lab.links.read_link`.

Back the other way, a second script keeps the address bar on the tab's current setup
(``history.replaceState``, no reload), so a reload reopens it; viser's own page options in the
query (``darkMode``, …) are kept.

Only a browser is asked: a browser always sends ``Origin`` with its websocket handshake, a
script (a test's protocol client, a benchmark) need not, and would never answer.
"""

from __future__ import annotations

import http
import json
import logging
import math
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from urllib.parse import parse_qs

import viser
import viser._messages as viser_messages

from lab.links import MAX_QUERY_CHARS, VISER_KEYS

LOGGER = logging.getLogger("lab.server")

#: Where a tab's script reports the page's query, relative to the page.
ROUTE = "robot-lab/link"
#: The address bar is rewritten at most once per this period while values change [s] (Chrome
#: throttles, with a console message, a page that rewrites it too often: 200 times in 10 s).
ADDRESS_PERIOD_S = 0.25
#: A request line longer than this is not read [characters] (the token, the key names and a
#: query of MAX_QUERY_CHARS written out with %-escapes).
MAX_REQUEST_CHARS = 4 * MAX_QUERY_CHARS

LateLink = Callable[[int, str], None]


def report_script(token: str) -> str:
    """The script that sends the page's query back, tagged with the tab's ``token``."""
    return (
        f"fetch({json.dumps(ROUTE)} + '?' + new URLSearchParams("
        f"{{token: {json.dumps(token)}, query: window.location.search}}), "
        "{cache: 'no-store'}).catch(() => {});"
    )


def replace_url_script(query: str) -> str:
    """The script that puts ``query`` (``lesson=…&kp=…``) into the address bar, keeping viser's
    own page options and the fragment, without a reload."""
    return (
        "(() => {"
        f" const out = new URLSearchParams({json.dumps(query)});"
        f" const viserKeys = {json.dumps(sorted(VISER_KEYS))};"
        " for (const [key, value] of new URLSearchParams(window.location.search))"
        " if (viserKeys.includes(key)) out.append(key, value);"
        " window.history.replaceState(window.history.state, '',"
        " '?' + out.toString() + window.location.hash);"
        " })();"
    )


def run_script(client: viser.ClientHandle, source: str) -> None:
    """Run ``source`` in the tab (viser has no public call for it; see the module's text)."""
    connection = getattr(client, "_websock_connection", None)
    if connection is not None:  # (a viser without it: the address is simply not kept)
        connection.queue_message(viser_messages.RunJavascriptMessage(source=source))


def is_browser(server: viser.ViserServer, client_id: int) -> bool:
    """Whether the tab's websocket handshake came with an ``Origin`` (every browser sends one)."""
    # A viser without these internals: no tab is asked, links are off, nothing else changes.
    websock = getattr(server, "_websock_server", None)
    connection = getattr(websock, "_live_connections", {}).get(client_id)
    request = getattr(connection, "request", None)
    return request is not None and request.headers.get("Origin") is not None


def connect_query(server: viser.ViserServer, client_id: int) -> str:
    """The query of the tab's websocket URL ("" for a browser's: viser's page opens it bare)."""
    websock = getattr(server, "_websock_server", None)
    connection = getattr(websock, "_live_connections", {}).get(client_id)
    request = getattr(connection, "request", None)
    path = getattr(request, "path", "") or ""
    return path.partition("?")[2]


@dataclass
class _Asked:
    client_id: int
    answered: threading.Event = field(default_factory=threading.Event)
    query: str | None = None
    waited: bool = False  # whoever waited has given up: an answer now is late


class PageLinks:
    """The tabs asked for their page's query, and their answers.

    Args:
        on_late: Called, on a thread of its own, with (client id, query) for an answer that
            came after :meth:`wait` gave up.
    """

    def __init__(self, on_late: LateLink) -> None:
        self._on_late = on_late
        self._lock = threading.Lock()
        self._asked: dict[str, _Asked] = {}

    def ask(self, client: viser.ClientHandle) -> str:
        """Send the tab the script that reports its page's query; returns the tab's token."""
        token = secrets.token_urlsafe(18)
        with self._lock:
            self._asked[token] = _Asked(client.client_id)
        run_script(client, report_script(token))
        return token

    def wait(self, token: str, timeout_s: float) -> str | None:
        """The query the tab reported (``""`` for none), or None if it has not within
        ``timeout_s`` (a later answer goes to ``on_late``)."""
        with self._lock:
            asked = self._asked.get(token)
        if asked is None:
            return None
        asked.answered.wait(timeout_s)
        with self._lock:
            asked.waited = True
            return asked.query

    def forget(self, client_id: int) -> None:
        """The tab is gone: whoever waits for it stops, and an answer from it is refused."""
        with self._lock:
            for token in [t for t, a in self._asked.items() if a.client_id == client_id]:
                self._asked.pop(token).answered.set()

    def answer(self, request_query: str) -> http.HTTPStatus:
        """Take a tab's report (the query of the request to :data:`ROUTE`; viser's event loop:
        never blocks)."""
        if len(request_query) > MAX_REQUEST_CHARS:
            return http.HTTPStatus.REQUEST_URI_TOO_LONG
        fields = parse_qs(request_query, keep_blank_values=True)
        tokens, queries = fields.get("token", []), fields.get("query", [])
        if len(tokens) != 1 or len(queries) != 1:
            return http.HTTPStatus.BAD_REQUEST
        with self._lock:
            asked = self._asked.get(tokens[0])
            if asked is None or asked.query is not None:
                return http.HTTPStatus.NOT_FOUND  # an unknown tab, or one that has answered
            asked.query = queries[0]
            late = asked.waited
        asked.answered.set()
        if late:
            threading.Thread(
                target=self._on_late, args=(asked.client_id, queries[0]), daemon=True
            ).start()
        return http.HTTPStatus.NO_CONTENT


class Coalesced:
    """Calls ``action`` at most once per ``period_s``: a call within the period after the last
    is put off to its end, and the calls put off meanwhile are served by that one (``action``
    reads the newest state itself). Thread-safe; the put-off call runs on a timer thread."""

    def __init__(self, action: Callable[[], None], period_s: float = ADDRESS_PERIOD_S) -> None:
        self._action = action
        self._period_s = period_s
        self._lock = threading.Lock()
        self._last_s = -math.inf
        self._timer: threading.Timer | None = None

    def __call__(self) -> None:
        with self._lock:
            if self._timer is not None:
                return  # the put-off call will serve this one
            wait_s = self._last_s + self._period_s - time.monotonic()
            if wait_s > 0:
                self._timer = threading.Timer(wait_s, self._run)
                self._timer.daemon = True
                self._timer.start()
                return
            self._last_s = time.monotonic()
        self._action()

    def _run(self) -> None:
        with self._lock:
            self._timer = None
            self._last_s = time.monotonic()
        self._action()

    def cancel(self) -> None:
        """Drop a put-off call (the tab is gone)."""
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
