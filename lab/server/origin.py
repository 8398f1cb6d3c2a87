"""Which pages may drive the lab: the ``Host`` and ``Origin`` of every HTTP request and handshake.

A lab on 127.0.0.1 is still reachable from any web page the student opens: the page's script
can open ``ws://127.0.0.1:8080`` (browsers allow cross-origin websockets and send the page's
``Origin``), and a name the attacker controls can be re-pointed at 127.0.0.1 after the page
has loaded (DNS rebinding: the browser then sends ``Host: evil.example``). So every request
must name the lab itself in ``Host``, and every ``Origin`` must be the lab's own page or one
the user allowed (``--allow-origin``, e.g. a proxy in front of the lab).

A request without ``Origin`` is accepted: browsers always send one on a websocket handshake,
so a missing ``Origin`` is a script or a test client, which could send any header it likes
anyway. ``Origin: null`` (sandboxed frames, ``file://`` pages) is refused.
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass
from urllib.parse import urlsplit

from lab.errors import LabError

#: Names of this machine's loopback interface.
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
#: Addresses that bind every interface.
WILDCARD_HOSTS = ("0.0.0.0", "::", "")
_DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


def authority(host: str, port: int) -> str:
    """``host:port`` as it appears in a URL (an IPv6 address in brackets), lower case."""
    host = host.lower()
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def parse_origin(text: str) -> str:
    """``scheme://host:port`` (lower case, the port always written) of an origin.

    Raises:
        LabError: for anything that is not an http(s) origin without a path.
    """
    expected = "expected an origin such as https://lab.example.edu (scheme://host[:port])"
    try:
        parts = urlsplit(text.strip())
        port = parts.port
    except ValueError:
        raise LabError(f"origin {text!r}: {expected}") from None
    if (
        parts.scheme not in ("http", "https")
        or not parts.hostname
        or parts.path not in ("", "/")
        or parts.query
        or parts.fragment
        or parts.username is not None
    ):
        raise LabError(f"origin {text!r}: {expected}")
    port = port if port is not None else _DEFAULT_PORTS[parts.scheme]
    return f"{parts.scheme}://{authority(parts.hostname, port)}"


def _split_host_header(value: str) -> tuple[str, tuple[int, ...]] | None:
    """(host, the ports it may mean) of a ``Host`` header, or None if it does not parse.

    Without a port, a ``Host`` means the scheme's default port, which a server behind a TLS
    proxy cannot tell: 80 or 443.
    """
    try:
        parts = urlsplit(f"//{value.strip()}")
        port = parts.port
    except ValueError:
        return None
    if not parts.hostname or parts.path or parts.username is not None:
        return None
    return parts.hostname, (port,) if port is not None else (80, 443)


def _is_ip_address(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class OriginPolicy:
    """The ``Host`` and ``Origin`` values a lab server accepts.

    Attributes:
        own_hosts: ``host:port`` authorities that name this server.
        allowed_origins: Origins accepted besides the server's own (normalized).
        any_address: Also accept any IP address with the server's port as ``Host`` (a server
            bound to every interface is reachable by each of its addresses). An IP address
            cannot be re-pointed by DNS, so this keeps the rebinding protection.
        port: The server's port.
    """

    own_hosts: frozenset[str]
    allowed_origins: frozenset[str]
    any_address: bool
    port: int

    @classmethod
    def for_server(
        cls, bound_host: str, port: int, allowed_origins: tuple[str, ...] = ()
    ) -> OriginPolicy:
        """The policy of a server bound to ``bound_host``:``port``.

        Own names: the loopback names, the bound host, and for a server bound to every
        interface this machine's host name (also as ``NAME.local``, as mDNS announces it; no
        DNS lookup: that can hang offline); plus the host of each allowed origin (a proxy may
        pass its own name on).
        """
        origins = frozenset(parse_origin(origin) for origin in allowed_origins)
        names = {*LOOPBACK_NAMES}
        wildcard = bound_host in WILDCARD_HOSTS
        if wildcard:
            hostname = socket.gethostname()
            names.update({hostname, f"{hostname}.local"})
        else:
            names.add(bound_host)
        hosts = {authority(name, port) for name in names if name}
        hosts.update(origin.split("://", 1)[1] for origin in origins)
        return cls(frozenset(hosts), origins, wildcard, port)

    def host_accepted(self, host_header: str | None) -> bool:
        """Whether a request's ``Host`` names this server."""
        parsed = _split_host_header(host_header) if host_header is not None else None
        if parsed is None:
            return False
        host, ports = parsed
        if any(authority(host, port) in self.own_hosts for port in ports):
            return True
        return self.any_address and self.port in ports and _is_ip_address(host)

    def origin_accepted(self, origin_header: str | None, host_header: str | None) -> bool:
        """Whether a page from ``origin_header`` may use the server (None: not a browser)."""
        if origin_header is None:
            return True
        try:
            origin = parse_origin(origin_header)
        except LabError:
            return False  # "null", or anything else that is not an http(s) origin
        if origin in self.allowed_origins:
            return True
        origin_host = origin.split("://", 1)[1]
        if origin_host in self.own_hosts:
            return True
        # The lab's own page under an address it accepts as Host (a server on every interface,
        # opened by one of its IP addresses): same origin as the request itself.
        parsed = _split_host_header(host_header or "")
        return (
            parsed is not None
            and self.host_accepted(host_header)
            and any(origin_host == authority(parsed[0], port) for port in parsed[1])
        )

    def refusal(self, host_header: str | None, origin_header: str | None) -> str | None:
        """Why a request with these headers is refused, or None if it is accepted."""
        if not self.host_accepted(host_header):
            return f"Host {_shown(host_header)} does not name this lab"
        if not self.origin_accepted(origin_header, host_header):
            return f"Origin {_shown(origin_header)} is not allowed (see --allow-origin)"
        return None


def _shown(value: str | None, limit: int = 80) -> str:
    """A header value for a one-line log message."""
    if value is None:
        return "(missing)"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"
