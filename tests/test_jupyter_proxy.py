"""The lab behind Jupyter: a real ``jupyter server`` with jupyter-server-proxy starts the lab at
``/robot-lab/`` on the first request and proxies its page and websocket, behind Jupyter's login.

One server for the module (its first request starts the lab: 5–15 s on 2 loaded cores); every
process is ended when the module is done.
"""

from __future__ import annotations

import contextlib
import http.cookiejar
import os
import re
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from lab.jupyter import SERVER_NAME, setup_proxy
from lab.notebook import free_port

pytest.importorskip("jupyter_server")
pytest.importorskip("jupyter_server_proxy")

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "a-token-for-this-test-only"
#: Bound on the server's start, and on the first request (which starts the lab) [s].
START_TIMEOUT_S = 45.0


@dataclass(frozen=True)
class Jupyter:
    """A running Jupyter Server: its base URL (``http://127.0.0.1:PORT/``)."""

    url: str

    @property
    def lab(self) -> str:
        return f"{self.url}{SERVER_NAME}/"

    @property
    def websocket(self) -> str:
        return self.lab.replace("http://", "ws://")


class _NoRedirects(urllib.request.HTTPRedirectHandler):
    def redirect_request(self, *args: object, **kwargs: object) -> None:
        return None


def _get(url: str, headers: dict[str, str] | None = None, timeout_s: float = 10.0) -> tuple:
    """(status, Location header, body) of a GET that follows no redirect."""
    opener = urllib.request.build_opener(_NoRedirects)
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with opener.open(request, timeout=timeout_s) as response:
            return response.status, response.headers.get("Location"), response.read()
    except urllib.error.HTTPError as error:
        return error.code, error.headers.get("Location"), error.read()


def _registered_by_entry_point() -> bool:
    """Whether this tree is installed, so that jupyter-server-proxy finds the lab by itself."""
    return any(
        point.value == "lab.jupyter:setup_proxy"
        for point in entry_points(group="jupyter_serverproxy_servers", name=SERVER_NAME)
    )


@pytest.fixture(scope="module")
def jupyter(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Jupyter]:
    home = tmp_path_factory.mktemp("jupyter")
    config = home / "jupyter_server_config.py"
    # In a source checkout the entry point is not installed: the same configuration, by hand.
    config.write_text(
        ""
        if _registered_by_entry_point()
        else "from lab.jupyter import setup_proxy\n"
        f"c.ServerProxy.servers = {{{SERVER_NAME!r}: setup_proxy()}}\n"
    )
    port = free_port()
    env = {key: value for key, value in os.environ.items() if not key.startswith("JUPYTERHUB_")}
    env.update(
        PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")])),
        JUPYTER_CONFIG_DIR=str(home / "config"),
        JUPYTER_DATA_DIR=str(home / "data"),
        JUPYTER_RUNTIME_DIR=str(home / "runtime"),
        OPENBLAS_NUM_THREADS="1",
    )
    command = [
        sys.executable,
        "-m",
        "jupyter_server",
        f"--config={config}",
        "--ServerApp.ip=127.0.0.1",
        f"--ServerApp.port={port}",
        "--ServerApp.port_retries=0",
        "--ServerApp.open_browser=False",
        f"--ServerApp.root_dir={home}",
        f"--IdentityProvider.token={TOKEN}",
    ]
    if os.geteuid() == 0:  # CI containers run as root, which Jupyter refuses unless told
        command.append("--allow-root")
    log = (home / "server.log").open("wb")
    server = subprocess.Popen(
        command, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
    )
    try:
        url = f"http://127.0.0.1:{port}/"
        _wait_for_status(url, server, home / "server.log")
        yield Jupyter(url)
    finally:
        _end_process_group(server)
        log.close()


def _wait_for_status(url: str, server: subprocess.Popen[bytes], log: Path) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        assert server.poll() is None, f"jupyter server exited:\n{log.read_text()[-3000:]}"
        try:
            if _get(f"{url}api/status", {"Authorization": f"token {TOKEN}"}, 2.0)[0] == 200:
                return
        except OSError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"jupyter server did not answer in {START_TIMEOUT_S} s")


def _end_process_group(server: subprocess.Popen[bytes]) -> None:
    """SIGTERM (Jupyter stops the lab it started), then SIGKILL to the whole group."""
    if server.poll() is None:
        server.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            server.wait(15)
    with contextlib.suppress(
        ProcessLookupError
    ):  # anything left of its group: the lab, its renderer
        os.killpg(server.pid, signal.SIGKILL)
    server.wait(5)


def test_the_lab_opens_behind_jupyter_for_a_user_with_the_token(jupyter: Jupyter) -> None:
    status, _, body = _get(
        f"{jupyter.lab}?lesson=pid_terms&kp=40",
        {"Authorization": f"token {TOKEN}"},
        timeout_s=START_TIMEOUT_S,
    )
    assert status == 200, f"the proxied lab should answer 200, got {status}: {body[:300]!r}"
    assert b'<div id="root">' in body, "the page should be viser's client"


def test_without_the_token_jupyter_refuses_the_lab(jupyter: Jupyter) -> None:
    status, location, _ = _get(jupyter.lab)
    assert status in (302, 403), f"an anonymous request must not reach the lab, got {status}"
    if status == 302:
        assert location is not None and "/login" in location, f"redirected to {location}"
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    with pytest.raises(InvalidStatus, match="403"):
        connect(jupyter.websocket, open_timeout=START_TIMEOUT_S).close()


def test_a_tab_through_the_proxy_receives_the_lessons_controls(jupyter: Jupyter) -> None:
    from lab.server.protocol_client import ProtocolClient

    with ProtocolClient(f"{jupyter.websocket}?token={TOKEN}", timeout_s=START_TIMEOUT_S) as tab:
        assert tab.gui_uuid("Kp", timeout_s=30.0), "the pid_terms sliders should arrive"


def _login_cookie(jupyter: Jupyter) -> str:
    """The ``Cookie`` header of a browser logged in with the token."""
    jar = http.cookiejar.CookieJar()
    opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(jar))
    opener.open(f"{jupyter.url}api/status?token={TOKEN}", timeout=10).close()
    cookie = "; ".join(f"{c.name}={c.value}" for c in jar)
    assert cookie, "logging in with the token should set Jupyter's cookie"
    return cookie


def test_a_link_opens_its_lesson_and_values_through_the_prefix(jupyter: Jupyter) -> None:
    """The page's script reports its address to ``robot-lab/link`` relative to the page, with
    the student's cookie, as a browser does: under the prefix, that reaches the lab too."""
    from lab.server.protocol_client import ProtocolClient

    with ProtocolClient(f"{jupyter.websocket}?token={TOKEN}", timeout_s=START_TIMEOUT_S) as tab:
        script = tab.wait_for(
            lambda m: m.get("type") == "RunJavascriptMessage" and "robot-lab/link" in m["source"],
            timeout_s=30.0,
        )["source"]
        match = re.search(r'token: "([^"]+)"', script)
        assert match is not None, f"the page-link script should carry its tab's token: {script}"
        fields = urllib.parse.urlencode(
            {"token": match.group(1), "query": "?lesson=pid_terms&kp=40"}
        )
        status, _, body = _get(
            f"{jupyter.lab}robot-lab/link?{fields}", {"Cookie": _login_cookie(jupyter)}
        )
        assert status == 204, f"the lab should take the page's address, got {status}: {body!r}"
        tab.wait_for(
            lambda m: (
                m.get("type") == "GuiSliderMessage"
                and str(m["props"]["label"]).startswith("Kp [")
                and m.get("value") == 40.0
            ),
            timeout_s=30.0,
        )


def test_a_page_from_another_site_cannot_use_the_students_login(jupyter: Jupyter) -> None:
    """The proxy tells the lab each request is its own (see lab.jupyter), so Jupyter's origin
    check is what keeps another site's script out: with the student's cookie, a page from the
    notebook's own origin gets through and one from elsewhere is refused."""
    import viser
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    options = {
        "additional_headers": {"Cookie": _login_cookie(jupyter)},
        "subprotocols": [f"viser-v{viser.__version__}"],
        "open_timeout": START_TIMEOUT_S,
    }
    connect(jupyter.websocket, origin=jupyter.url.rstrip("/"), **options).close()  # type: ignore[arg-type]
    with pytest.raises(InvalidStatus, match="403"):
        connect(jupyter.websocket, origin="https://evil.example", **options).close()  # type: ignore[arg-type]


def test_pyproject_registers_the_lab_with_jupyter_server_proxy() -> None:
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    points = project["entry-points"]["jupyter_serverproxy_servers"]
    assert points == {SERVER_NAME: "lab.jupyter:setup_proxy"}
    assert any(
        requirement.startswith("jupyter-server-proxy")
        for requirement in project["optional-dependencies"]["jupyter"]
    )


def test_jupyter_server_proxy_accepts_the_labs_configuration() -> None:
    from jupyter_server_proxy.config import ServerProcess

    process = ServerProcess(name=SERVER_NAME, **setup_proxy())
    assert process.launcher_entry.title == "Robot Control Lab"
    assert process.launcher_entry.path_info == f"{SERVER_NAME}/"
    assert "--host" in process.command and "127.0.0.1" in process.command
    assert process.command[process.command.index("--port") + 1] == "{port}"
