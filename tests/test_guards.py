"""The guards on a real lab server: foreign pages are refused, garbage never reaches viser."""

from __future__ import annotations

import http.client
import logging
import socket
from collections.abc import Iterator

import msgspec
import pytest
import viser
from helpers import open_tab, wait_until
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from lab.server.app import LabServer
from lab.server.protocol_client import ProtocolClient
from lab.server.session import LessonSession
from lessons import LESSONS

SUBPROTOCOL = f"viser-v{viser.__version__}"


def http_get(server: LabServer, host: str | None = None) -> int:
    """The status of ``GET /`` with the given Host header (default: the server's own)."""
    connection = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    try:
        headers = {"Host": host} if host is not None else {}
        connection.request("GET", "/", headers=headers)
        return connection.getresponse().status
    finally:
        connection.close()


def handshake(server: LabServer, origin: str | None = None, host: str | None = None) -> int:
    """The HTTP status of a websocket handshake (101: accepted) from ``origin`` to ``host``."""
    uri = f"ws://{host or f'127.0.0.1:{server.port}'}"
    sock = socket.create_connection(("127.0.0.1", server.port), timeout=10)
    try:
        with connect(
            uri,
            sock=sock,
            origin=origin,  # type: ignore[arg-type]
            subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
            open_timeout=10,
        ):
            return 101
    except InvalidStatus as error:
        return error.response.status_code
    finally:
        sock.close()


@pytest.fixture
def tab(server: LabServer) -> Iterator[tuple[ProtocolClient, LessonSession]]:
    client, session = open_tab(server)
    yield client, session
    client.close()
    wait_until(lambda: session.client.client_id not in server.sessions, what="the session to close")


# -- Host and Origin ---------------------------------------------------------------------------


def test_the_page_is_served_under_the_labs_own_names(server: LabServer) -> None:
    for host in (f"127.0.0.1:{server.port}", f"localhost:{server.port}", f"[::1]:{server.port}"):
        assert http_get(server, host) == 200, f"GET / with Host {host}"


def test_a_foreign_host_gets_403_for_the_page_and_the_websocket(
    server: LabServer, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING, logger="lab.server"):
        assert http_get(server, f"evil.example:{server.port}") == 403, "DNS rebinding"
        assert handshake(server, host=f"evil.example:{server.port}") == 403
    refusals = [r.getMessage() for r in caplog.records if "refused" in r.getMessage()]
    assert len(refusals) == 2 and all("evil.example" in line for line in refusals), refusals
    assert all("\n" not in line and len(line) < 200 for line in refusals), "one short line each"


@pytest.mark.parametrize("origin", ["http://evil.example", "null", "http://127.0.0.1:1"])
def test_a_websocket_from_a_foreign_or_null_origin_is_refused(
    server: LabServer, origin: str
) -> None:
    assert handshake(server, origin=origin) == 403, f"Origin {origin}"


def test_the_labs_own_page_and_a_client_without_origin_may_connect(server: LabServer) -> None:
    assert handshake(server, origin=f"http://127.0.0.1:{server.port}") == 101
    assert handshake(server, origin=f"http://localhost:{server.port}") == 101
    assert handshake(server, origin=None) == 101, "a script or test client sends no Origin"


def test_an_allowed_origin_may_connect_and_others_still_not() -> None:
    lab_server = LabServer(
        LESSONS,
        "pid_terms",
        port=0,
        render_processes=0,
        allowed_origins=("https://lab.example.edu",),
    )
    try:
        assert handshake(lab_server, origin="https://lab.example.edu") == 101
        assert (
            handshake(lab_server, origin="https://lab.example.edu", host="lab.example.edu") == 101
        )
        assert handshake(lab_server, origin="https://other.example.edu") == 403
    finally:
        lab_server.stop()


def test_a_refused_page_never_gets_a_session(server: LabServer) -> None:
    before = set(server.sessions)
    assert handshake(server, origin="http://evil.example") == 403
    assert set(server.sessions) == before


# -- incoming frames ---------------------------------------------------------------------------


GARBAGE = [
    b"\xc1\xc1\xc1",  # not msgpack
    msgspec.msgpack.encode({"type": "NoSuchMessage", "x": 1}),
    msgspec.msgpack.encode([1, 2, 3]),
    msgspec.msgpack.encode(
        {
            "type": "TransformControlsUpdateMessage",
            "name": "/x",
            "wxyz": [1, 0, 0, 0],
            "position": "abc",
            "owner": "",
        }
    ),
    msgspec.msgpack.encode(
        {
            "type": "TransformControlsUpdateMessage",
            "name": "/x",
            "wxyz": [1, 0, 0, 0],
            "position": None,
            "owner": "",
        }
    ),
]


def test_malformed_frames_are_ignored_without_dropping_the_tab(
    tab: tuple[ProtocolClient, LessonSession], caplog: pytest.LogCaptureFixture
) -> None:
    client, session = tab
    kp = client.gui_uuid("Kp")
    with caplog.at_level(logging.WARNING, logger="lab.server"):
        for frame in GARBAGE:
            client._connection.send(frame)
        client._connection.send("a text frame")
        client.send_gui_value(kp, 42.0)
        wait_until(lambda: session.params.kp == 42.0, what="a valid value after the garbage")
    ignored = [r.getMessage() for r in caplog.records if "ignored a message" in r.getMessage()]
    assert len(ignored) == len(GARBAGE) + 1, f"one line per ignored frame: {ignored}"
    assert not [r for r in caplog.records if r.exc_info], "no tracebacks"


@pytest.mark.parametrize(
    ("label", "value"),
    [("Kp", "150.0"), ("Kp", True), ("Kp", None), ("gravity", "false"), ("gravity", 1)],
)
def test_a_value_of_the_wrong_type_is_refused_before_viser_converts_it(
    tab: tuple[ProtocolClient, LessonSession],
    caplog: pytest.LogCaptureFixture,
    label: str,
    value: object,
) -> None:
    client, session = tab
    before = session.params
    with caplog.at_level(logging.WARNING, logger="lab.server"):
        client.send_gui_value(client.gui_uuid(label), value)
        client.send_gui_value(client.gui_uuid("Kd"), 2.5)  # a marker that goes through
        wait_until(lambda: session.params.kd == 2.5, what="the marker value")
    assert session.params.kp == before.kp
    assert session.params.gravity_compensation == before.gravity_compensation
    ignored = [r.getMessage() for r in caplog.records if "ignored a message" in r.getMessage()]
    assert len(ignored) == 1 and label in ignored[0], ignored


def test_a_huge_string_is_refused_in_one_short_log_line(
    tab: tuple[ProtocolClient, LessonSession],
    caplog: pytest.LogCaptureFixture,
    capfd: pytest.CaptureFixture[str],
) -> None:
    client, session = tab
    capfd.readouterr()
    with caplog.at_level(logging.DEBUG):
        client.send_gui_value(client.gui_uuid("Kp"), "x" * 5_000_000)
        client.send_gui_value(client.gui_uuid("Kd"), 1.5)
        wait_until(lambda: session.params.kd == 1.5, what="the marker value")
    printed = capfd.readouterr()
    logged = sum(len(record.getMessage()) for record in caplog.records)
    logged += len(printed.err) + len(printed.out)
    assert logged < 2_000, f"{logged} characters of log for one refused message"
