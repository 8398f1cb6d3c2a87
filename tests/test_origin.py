"""Which Host and Origin values a lab server accepts (the policy itself; over HTTP and websockets
in test_guards.py)."""

from __future__ import annotations

import pytest

from lab.errors import LabError
from lab.server.origin import OriginPolicy, parse_origin

PORT = 8080
LOOPBACK = OriginPolicy.for_server("127.0.0.1", PORT)


@pytest.mark.parametrize(
    "host", ["127.0.0.1:8080", "localhost:8080", "LOCALHOST:8080", "[::1]:8080"]
)
def test_the_loopback_names_with_the_servers_port_are_its_own_hosts(host: str) -> None:
    assert LOOPBACK.refusal(host, None) is None, f"Host {host} names this lab"


@pytest.mark.parametrize(
    "host",
    [
        "evil.example:8080",  # DNS rebinding: a name the attacker points at 127.0.0.1
        "evil.example",
        "127.0.0.1:9999",  # another port: another server
        "localhost",  # no port means port 80 (or 443)
        "127.0.0.1:8080/path",
        "user@127.0.0.1:8080",
        "",
        None,
    ],
)
def test_any_other_host_is_refused_and_named(host: str | None) -> None:
    refusal = LOOPBACK.refusal(host, None)
    assert refusal is not None and "Host" in refusal, f"Host {host!r} should be refused"


@pytest.mark.parametrize(
    "origin",
    [
        "http://127.0.0.1:8080",
        "http://localhost:8080",
        "https://localhost:8080",
        "http://[::1]:8080",
    ],
)
def test_the_labs_own_page_is_an_accepted_origin(origin: str) -> None:
    assert LOOPBACK.refusal("127.0.0.1:8080", origin) is None, f"{origin} is the lab's own page"


@pytest.mark.parametrize(
    "origin",
    [
        "http://evil.example",
        "null",  # sandboxed frames and file:// pages
        "http://127.0.0.1:9999",  # another server on this machine
        "file://",
        "chrome-extension://abcdef",
        "",
    ],
)
def test_a_foreign_or_null_origin_is_refused_and_named(origin: str) -> None:
    refusal = LOOPBACK.refusal("127.0.0.1:8080", origin)
    assert refusal is not None and "Origin" in refusal and "--allow-origin" in refusal


def test_a_request_without_origin_is_accepted_as_a_non_browser_client() -> None:
    assert LOOPBACK.refusal("127.0.0.1:8080", None) is None


def test_an_allowed_origin_is_accepted_and_its_host_too() -> None:
    policy = OriginPolicy.for_server("127.0.0.1", PORT, ("https://lab.example.edu",))
    assert policy.refusal("127.0.0.1:8080", "https://lab.example.edu") is None
    assert policy.refusal("127.0.0.1:8080", "https://LAB.example.edu:443") is None
    assert policy.refusal("lab.example.edu", "https://lab.example.edu") is None, (
        "a proxy that passes its own name on as Host"
    )
    assert policy.refusal("127.0.0.1:8080", "http://lab.example.edu") is not None, (
        "http:// is another origin than https://"
    )


def test_a_lan_host_adds_its_own_name_but_not_other_addresses() -> None:
    policy = OriginPolicy.for_server("192.168.1.10", PORT)
    assert policy.refusal("192.168.1.10:8080", "http://192.168.1.10:8080") is None
    assert policy.refusal("192.168.1.11:8080", None) is not None


def test_a_server_on_every_interface_accepts_each_address_but_only_its_own_page() -> None:
    policy = OriginPolicy.for_server("0.0.0.0", PORT)
    assert policy.refusal("10.0.0.7:8080", "http://10.0.0.7:8080") is None
    assert policy.refusal("10.0.0.7:8080", "http://10.0.0.5:8080") is not None, (
        "a page served by another machine on the same port"
    )
    assert policy.refusal("evil.example:8080", None) is not None, "names are still checked"


@pytest.mark.parametrize(
    ("text", "normalized"),
    [
        ("https://lab.example.edu", "https://lab.example.edu:443"),
        ("http://Lab.Example.edu:8000/", "http://lab.example.edu:8000"),
        ("http://[::1]:8080", "http://[::1]:8080"),
    ],
)
def test_origins_are_normalized_with_their_port(text: str, normalized: str) -> None:
    assert parse_origin(text) == normalized


@pytest.mark.parametrize(
    "text",
    ["lab.example.edu", "ftp://x", "https://x/path", "https://x?q", "null", "*", "http://:80"],
)
def test_a_malformed_allowed_origin_is_a_lab_error_naming_it(text: str) -> None:
    with pytest.raises(LabError, match="expected an origin such as"):
        OriginPolicy.for_server("127.0.0.1", PORT, (text,))
