"""A lab with a token (as every lab on the network has): no token, no page and no websocket;
the link with it opens the lab and leaves a cookie the page's websocket carries; a lab that
is full says so to the next tab and keeps the others running."""

from __future__ import annotations

import http.client
import logging
import socket
import subprocess
import sys
from collections.abc import Iterator

import pytest
import viser
from helpers import wait_until
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from lab.errors import LabError
from lab.links import read_link
from lab.server.access_token import (
    MIN_TOKEN_CHARS,
    AccessToken,
    check_token,
    new_token,
    token_refusal,
)
from lab.server.app import LabServer
from lab.server.protocol_client import ProtocolClient
from lessons import LESSONS

TOKEN = "s3cret-token-for-the-tests"
SUBPROTOCOL = f"viser-v{viser.__version__}"


@pytest.fixture(scope="module")
def server() -> Iterator[LabServer]:
    lab = LabServer(LESSONS, "pid_terms", port=0, render_processes=0, token=TOKEN)
    yield lab
    lab.stop()


def get(server: LabServer, path: str, cookie: str | None = None) -> http.client.HTTPResponse:
    connection = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    headers = {"Cookie": cookie} if cookie is not None else {}
    connection.request("GET", path, headers=headers)
    response = connection.getresponse()
    response.read()
    connection.close()
    return response


def handshake(server: LabServer, query: str = "", cookie: str | None = None) -> int:
    """The status of a websocket handshake (101: accepted)."""
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=10)
    headers = {"Cookie": cookie} if cookie is not None else None
    try:
        with connect(
            f"ws://127.0.0.1:{server.port}/{query}",
            sock=sock,
            additional_headers=headers,
            subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
            open_timeout=10,
        ):
            return 101
    except InvalidStatus as error:
        return error.response.status_code
    finally:
        sock.close()


def test_without_the_token_the_page_and_the_websocket_are_refused(
    server: LabServer, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING, logger="lab.server"):
        assert get(server, "/").status == 403
        assert get(server, "/?token=wrong-token-of-the-same-size").status == 403
        assert get(server, "/", cookie=f"robot_lab_token_{server.port}=wrong").status == 403
        assert handshake(server) == 403
        assert handshake(server, "?token=wrong") == 403
    refusals = [r.getMessage() for r in caplog.records if "refused" in r.getMessage()]
    assert len(refusals) == 5 and all("needs its token" in line for line in refusals), refusals
    assert not any("wrong" in line for line in refusals), "no token, right or wrong, is logged"


def test_the_link_with_the_token_opens_the_page_and_leaves_its_cookie(server: LabServer) -> None:
    response = get(server, f"/?token={TOKEN}")
    assert response.status == 200
    cookie = response.getheader("Set-Cookie") or ""
    assert cookie.startswith(f"robot_lab_token_{server.port}={TOKEN};")
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    name_value = cookie.split(";", 1)[0]
    assert get(server, "/", cookie=name_value).status == 200, "the page's next requests"
    assert handshake(server, cookie=f"other=1; {name_value}") == 101, "viser's websocket"
    assert handshake(server, f"?token={TOKEN}") == 101, "a script's websocket URL"


def test_a_tab_through_the_labs_url_gets_a_live_session(server: LabServer) -> None:
    assert server.url == f"http://127.0.0.1:{server.port}/?token={TOKEN}"
    before = set(server.sessions)
    client = ProtocolClient(server.url)
    try:
        wait_until(lambda: len(set(server.sessions) - before) == 1, what="the tab's session")
    finally:
        client.close()


def test_a_lab_without_a_token_asks_for_none() -> None:
    lab = LabServer(LESSONS, "pid_terms", port=0, render_processes=0)
    try:
        assert lab.token is None and "token" not in lab.url
        assert get(lab, "/").status == 200
    finally:
        lab.stop()


def test_the_token_is_compared_whole_and_its_cookie_is_per_port() -> None:
    token = AccessToken("abcdefghijklmnopqrstuvwxyz", 8080)
    assert token_refusal(token, "token=abcdefghijklmnopqrstuvwxyz", []) is None
    assert token_refusal(token, "lesson=lqr&token=abcdefghijklmnopqrstuvwxyz", []) is None
    assert token_refusal(token, "token=abcdefghijklmnopqrstuvwxy", []) is not None, "a prefix"
    assert token_refusal(token, "", ["robot_lab_token_8080=abcdefghijklmnopqrstuvwxyz"]) is None
    assert token_refusal(token, "", ["robot_lab_token_8081=abcdefghijklmnopqrstuvwxyz"]), (
        "another lab's cookie on the same machine"
    )
    assert token_refusal(token, "", ['robot_lab_token_8080="unterminated']) is not None


def test_a_generated_token_is_long_and_url_safe_and_a_short_given_one_is_refused() -> None:
    tokens = {new_token() for _ in range(20)}
    assert len(tokens) == 20 and all(check_token(token) == token for token in tokens)
    with pytest.raises(LabError, match=f"--token is 5 characters; use at least {MIN_TOKEN_CHARS}"):
        check_token("short")
    with pytest.raises(LabError, match="only letters, digits"):
        check_token("a token with spaces in it")
    with pytest.raises(LabError, match="--token is 5 characters"):
        LabServer(LESSONS, "pid_terms", port=0, render_processes=0, token="short")


def test_the_token_in_a_link_is_no_parameter_and_no_note() -> None:
    link = read_link(f"lesson=lqr&token={TOKEN}", LESSONS, "pid_terms")
    assert link.lesson == "lqr" and link.values == {} and link.notes == ()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--token", "short"], "--token is 5 characters"),
        (["--max-sessions", "0"], "--max-sessions 0: at least 1 tab must fit"),
        (["--max-sessions", "many"], "--max-sessions 'many' is not a whole number"),
    ],
)
def test_bad_serve_options_exit_2_with_one_line(arguments: list[str], message: str) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "lab", "serve", "--port", "0", *arguments],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], done.stderr


# -- a full lab ------------------------------------------------------------------------------------


def test_the_tab_beyond_max_sessions_is_told_the_lab_is_full_and_the_others_run_on() -> None:
    lab = LabServer(LESSONS, "pid_terms", port=0, render_processes=0, max_sessions=2)
    clients = []
    try:
        for _ in range(2):
            clients.append(ProtocolClient(lab.url))
        wait_until(lambda: len(lab.sessions) == 2, what="two sessions")
        sessions = list(lab.sessions.values())
        third = ProtocolClient(lab.url)
        clients.append(third)
        third.wait_for(
            lambda m: "The lab is full (2 sessions)" in str((m.get("props") or {}).get("_markdown"))
        )
        assert len(lab.sessions) == 2, "no session for the third tab"
        frames = [session.stats.frames for session in sessions]
        wait_until(
            lambda: all(s.stats.frames > f + 5 for s, f in zip(sessions, frames, strict=True)),
            what="both sessions to run on",
        )
        clients.pop(0).close()
        wait_until(lambda: len(lab.sessions) == 1, what="the first tab to go")
        clients.append(ProtocolClient(lab.url))
        wait_until(lambda: len(lab.sessions) == 2, what="a place for a new tab")
    finally:
        for client in clients:
            client.close()
        lab.stop()


def test_max_sessions_below_one_is_refused() -> None:
    with pytest.raises(LabError, match="max_sessions=0: at least 1 tab must fit"):
        LabServer(LESSONS, "pid_terms", port=0, render_processes=0, max_sessions=0)
