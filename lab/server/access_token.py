"""A lab on the network is opened with a token, as Jupyter's is.

A lab bound to a non-loopback address can be reached by anyone on the network; the Host and
Origin checks (:mod:`lab.server.origin`) keep foreign *pages* out but not a person who types
the address. So such a lab has a secret token (generated, or given with ``--token``) and
prints the link that carries it, ``http://HOST:PORT/?token=…``.

How a request shows the token:

* ``?token=…`` in its query (the printed link; a script's websocket URL), or
* the lab's cookie: the page opened with the token gets it back as an ``HttpOnly``,
  ``SameSite=Strict`` cookie, so that the page's scripts, styles and websocket — which viser's
  client opens without the page's query — carry it. The cookie's name holds the port: two labs
  on one machine keep their own.

Every other HTTP request and websocket handshake is refused (403) before viser sees it. Tokens
are compared in constant time.
"""

from __future__ import annotations

import hmac
import secrets
from dataclasses import dataclass
from http.cookies import CookieError, SimpleCookie
from urllib.parse import parse_qs

from lab.errors import LabError
from lab.links import TOKEN_KEY

#: Bytes of randomness in a generated token (32 URL-safe characters).
TOKEN_BYTES = 24
#: The shortest token ``--token`` accepts (characters): a short one can be guessed.
MIN_TOKEN_CHARS = 16
#: The query parameter that carries the token.
QUERY_KEY = TOKEN_KEY
_ALLOWED = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_.~")


def new_token() -> str:
    """A fresh random token (URL-safe)."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def check_token(token: str) -> str:
    """``token`` if it is usable in a URL and long enough; else a :class:`LabError` saying why
    (the value itself is not repeated: it is a secret)."""
    if len(token) < MIN_TOKEN_CHARS:
        raise LabError(
            f"--token is {len(token)} characters; use at least {MIN_TOKEN_CHARS} "
            "(or leave it out and the lab makes one)"
        )
    if not set(token) <= _ALLOWED:
        raise LabError("--token may hold only letters, digits and - _ . ~ (it goes in a URL)")
    return token


@dataclass(frozen=True)
class AccessToken:
    """The token a lab on ``port`` asks for.

    Attributes:
        value: The secret.
        port: The lab's port (names its cookie).
    """

    value: str
    port: int

    @property
    def cookie_name(self) -> str:
        return f"robot_lab_token_{self.port}"

    def query(self) -> str:
        """``token=…``: what a link to the lab carries."""
        return f"{QUERY_KEY}={self.value}"

    def in_query(self, query: str) -> bool:
        """Whether a request's query string carries the token."""
        return any(self._matches(value) for value in parse_qs(query).get(QUERY_KEY, []))

    def in_cookies(self, cookie_headers: list[str]) -> bool:
        """Whether any ``Cookie`` header carries the lab's cookie with the token."""
        for header in cookie_headers:
            cookies: SimpleCookie = SimpleCookie()
            try:
                cookies.load(header)
            except CookieError:
                continue
            morsel = cookies.get(self.cookie_name)
            if morsel is not None and self._matches(morsel.value):
                return True
        return False

    def set_cookie(self) -> str:
        """The ``Set-Cookie`` value that lets the page opened with the token keep it."""
        return f"{self.cookie_name}={self.value}; Path=/; HttpOnly; SameSite=Strict"

    def _matches(self, candidate: str) -> bool:
        return hmac.compare_digest(candidate.encode(), self.value.encode())


def token_refusal(token: AccessToken, query: str, cookie_headers: list[str]) -> str | None:
    """Why a request is refused for want of the token, or None if it shows it."""
    if token.in_query(query) or token.in_cookies(cookie_headers):
        return None
    return "this lab needs its token: open the link printed where the lab was started"
