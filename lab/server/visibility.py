"""Whether a browser tab is in view: a tab hidden for long gives its live arm back.

Every tab's simulation runs at real time whether anyone watches or not; in a classroom half the
tabs are behind another window at any moment. So each browser tab is sent a one-line script
(as :mod:`lab.server.page_link` sends its own) that reports the page's ``visibilitychange``
events to ``robot-lab/visibility?token=…&hidden=0|1`` beside the page; the token, random and
for one tab only, says which tab it is. The lab's HTTP hook hands the request (after the Host,
Origin and access-token checks) to :meth:`VisibilityReports.answer`, which calls back on a
thread of its own. A tab hidden for :data:`RELEASE_AFTER_S` has its session closed (its thread
ends, its place among ``max_sessions`` is free); when it is shown again, its lesson starts anew
with the values it had (see :class:`lab.server.app.LabServer`).
"""

from __future__ import annotations

import http
import json
import secrets
import threading
from collections.abc import Callable
from urllib.parse import parse_qs

import viser

from lab.server.page_link import run_script

#: Where a tab's script reports the page's visibility, relative to the page.
ROUTE = "robot-lab/visibility"
#: A tab hidden this long gives its live arm back [s].
RELEASE_AFTER_S = 60.0
#: The longest request query read [characters] (a token and one flag).
MAX_REQUEST_CHARS = 200

#: ``(client id, hidden)``, called on a thread of its own for every report.
OnVisibility = Callable[[int, bool], None]


def visibility_script(token: str) -> str:
    """The script that reports each change of the page's visibility, tagged with ``token``
    (``keepalive``: a report sent while the page is being hidden still goes out)."""
    return (
        "document.addEventListener('visibilitychange', () => fetch("
        f"{json.dumps(ROUTE)} + '?' + new URLSearchParams("
        f"{{token: {json.dumps(token)}, hidden: document.hidden ? '1' : '0'}}), "
        "{cache: 'no-store', keepalive: true}).catch(() => {}));"
    )


class VisibilityReports:
    """The tabs watched and their reports.

    Args:
        on_change: Called with (client id, hidden) for each report of a watched tab.
    """

    def __init__(self, on_change: OnVisibility) -> None:
        self._on_change = on_change
        self._lock = threading.Lock()
        self._tokens: dict[str, int] = {}

    def watch(self, client: viser.ClientHandle) -> str:
        """Send the tab the script that reports its visibility; returns the tab's token."""
        token = secrets.token_urlsafe(18)
        with self._lock:
            self._tokens[token] = client.client_id
        run_script(client, visibility_script(token))
        return token

    def forget(self, client_id: int) -> None:
        """The tab is gone: its reports are refused."""
        with self._lock:
            for token in [t for t, c in self._tokens.items() if c == client_id]:
                del self._tokens[token]

    def answer(self, request_query: str) -> http.HTTPStatus:
        """Take a tab's report (viser's event loop: never blocks; the callback runs on its own
        thread)."""
        if len(request_query) > MAX_REQUEST_CHARS:
            return http.HTTPStatus.REQUEST_URI_TOO_LONG
        fields = parse_qs(request_query, keep_blank_values=True)
        tokens, flags = fields.get("token", []), fields.get("hidden", [])
        if len(tokens) != 1 or len(flags) != 1 or flags[0] not in ("0", "1"):
            return http.HTTPStatus.BAD_REQUEST
        with self._lock:
            client_id = self._tokens.get(tokens[0])
        if client_id is None:
            return http.HTTPStatus.NOT_FOUND
        threading.Thread(
            target=self._on_change, args=(client_id, flags[0] == "1"), daemon=True
        ).start()
        return http.HTTPStatus.NO_CONTENT
