"""The live lab inside a notebook cell: ``show("pid_terms", kp=40)``.

On the student's own machine (no JupyterHub), :func:`show` starts the lab once per kernel in a
background process (``python -m lab serve`` on 127.0.0.1), waits until it answers HTTP, and
returns an ``IPython.display.IFrame`` of a link that opens the lesson with the given parameters
(``?lesson=pid_terms&kp=40``, see :mod:`lab.links`). Later calls reuse that lab; :func:`stop`
ends it, and so does the kernel's exit.

Under JupyterHub (``JUPYTERHUB_SERVICE_PREFIX`` is set, e.g. ``/user/alice/``) the browser
cannot reach the kernel's 127.0.0.1, so the frame opens the lab that jupyter-server-proxy runs
behind the hub's login at ``<prefix>robot-lab/`` (see :mod:`lab.jupyter`) and no process is
started here. The generic ``<prefix>proxy/<port>/`` route is not used: it passes the browser's
``Host`` on, which the lab refuses as not naming it (:mod:`lab.server.origin`).

IPython is imported only by :func:`show`; nothing here imports viser or pyplot.
"""

from __future__ import annotations

import atexit
import os
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from lab.errors import LabError

#: How long a starting lab may take to answer HTTP [s] (importing MuJoCo and the lessons and
#: building the first page takes 3–10 s on a loaded 2-core machine).
START_TIMEOUT_S = 60.0
#: How long a stopping lab may take before it is killed [s] (its own stop is bounded by a few).
STOP_TIMEOUT_S = 10.0
#: Period of the readiness polls [s].
POLL_PERIOD_S = 0.2
#: The environment variable JupyterHub sets to the user's server prefix, e.g. ``/user/alice/``.
HUB_PREFIX_VARIABLE = "JUPYTERHUB_SERVICE_PREFIX"
#: The folder that holds the ``lab`` and ``lessons`` packages this kernel imported.
PACKAGE_ROOT = Path(__file__).resolve().parents[1]


@dataclass
class BackgroundLab:
    """A lab this kernel started: ``python -m lab serve`` on 127.0.0.1:``port``.

    Attributes:
        process: The lab's process.
        port: Its TCP port.
        log: The file its output goes to (read back when it fails to start).
    """

    process: subprocess.Popen[bytes]
    port: int
    log: IO[bytes]

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def running(self) -> bool:
        return self.process.poll() is None

    def output(self) -> str:
        """The last lines the lab printed."""
        self.log.flush()
        self.log.seek(0)
        return "\n".join(self.log.read().decode(errors="replace").splitlines()[-15:])

    def stop(self) -> None:
        """End the lab: SIGTERM (it stops cleanly), then SIGKILL after :data:`STOP_TIMEOUT_S`."""
        if self.running():
            self.process.terminate()
            try:
                self.process.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(STOP_TIMEOUT_S)
        self.log.close()


@dataclass
class _KernelLab:
    """The one lab a kernel runs (module state on purpose: a second ``show`` must find it)."""

    lab: BackgroundLab | None = None
    exit_hook: bool = False

    def ensure(self, port: int | None) -> BackgroundLab:
        lab = self.lab
        if lab is not None and lab.running() and port in (None, lab.port):
            return lab
        self.stop()
        self.lab = start_lab(port)
        if not self.exit_hook:
            atexit.register(self.stop)
            self.exit_hook = True
        return self.lab

    def stop(self) -> None:
        if self.lab is not None:
            self.lab.stop()
            self.lab = None


_KERNEL_LAB = _KernelLab()


def show(
    lesson: str = "pid_terms",
    *,
    width: int | str = "100%",
    height: int | str = 720,
    port: int | None = None,
    **params: Any,
) -> Any:
    """The live lab in a notebook cell, open in ``lesson`` with ``params`` set.

    Args:
        lesson: The lesson's name (see ``robot-lab lessons``).
        width: Frame width [px], or a CSS length such as ``"100%"``.
        height: Frame height [px], or a CSS length.
        port: Port of the kernel's lab; None picks a free one. A running lab is reused
            unless another port is asked for (it is then stopped and started there).
        **params: Parameter values, e.g. ``kp=40, gravity_compensation=True``; each must be in
            its range (``robot-lab run LESSON --list-params``).

    Returns:
        An ``IPython.display.IFrame``: the cell shows the lab when it is the cell's last line.

    Raises:
        LabError: For an unknown lesson or parameter, a value out of range, IPython missing, or
            a lab that did not start.
    """
    IFrame = _iframe_class()
    query = lesson_query(lesson, params)
    prefix = os.environ.get(HUB_PREFIX_VARIABLE)
    if prefix:
        return IFrame(hub_url(prefix, query), width=width, height=height)
    lab = _KERNEL_LAB.ensure(port)
    return IFrame(f"{lab.url}?{query}", width=width, height=height)


def stop() -> None:
    """End the lab :func:`show` started (nothing happens if none runs)."""
    _KERNEL_LAB.stop()


def running_lab() -> BackgroundLab | None:
    """The lab :func:`show` started, if it still runs."""
    lab = _KERNEL_LAB.lab
    return lab if lab is not None and lab.running() else None


def hub_url(prefix: str, query: str) -> str:
    """The lab behind JupyterHub's login: ``<prefix>robot-lab/?<query>`` (``prefix`` is
    ``JUPYTERHUB_SERVICE_PREFIX``, e.g. ``/user/alice/``)."""
    from lab.jupyter import SERVER_NAME

    base = "/" + "".join(f"{part}/" for part in prefix.split("/") if part)
    return f"{base}{SERVER_NAME}/?{query}"


def lesson_query(lesson_name: str, params: Mapping[str, Any]) -> str:
    """The link query opening ``lesson_name`` with ``params``, each checked strictly (an unknown
    name or an out-of-range value is an error here, not a note on the page)."""
    import dataclasses

    from lab.links import link_query
    from lab.parameters import parse_value, spec_named
    from lessons import get_lesson

    chosen = get_lesson(lesson_name)
    values = {
        name: parse_value(spec_named(chosen.params_type, name), _value_text(value))
        for name, value in params.items()
    }
    return link_query(chosen, dataclasses.replace(chosen.default_params(), **values))


def _value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _iframe_class() -> Any:
    try:
        from IPython.display import IFrame
    except ImportError:
        raise LabError(
            "lab.notebook.show needs IPython (it runs in a notebook); install it with "
            'pip install "robot-control-lab[jupyter]" or pip install ipython'
        ) from None
    return IFrame


def start_lab(port: int | None = None, timeout_s: float = START_TIMEOUT_S) -> BackgroundLab:
    """Start ``python -m lab serve`` on 127.0.0.1:``port`` (None: a free port) with this
    kernel's Python and packages, and wait until it answers HTTP.

    Raises:
        LabError: If it exits or does not answer within ``timeout_s``, with its last output.
    """
    port = free_port() if port is None else port
    log = tempfile.TemporaryFile()  # noqa: SIM115 (open as long as the lab runs; closed by stop)
    command = [sys.executable, "-m", "lab", "serve", "--host", "127.0.0.1", "--port", str(port)]
    process = subprocess.Popen(
        command,
        stdin=subprocess.DEVNULL,
        stdout=log,
        stderr=subprocess.STDOUT,
        env=_child_environment(),
        start_new_session=True,  # a Ctrl-C (kernel interrupt) in the notebook is not the lab's
    )
    lab = BackgroundLab(process, port, log)
    try:
        _wait_until_answering(lab, timeout_s)
    except LabError as error:
        output = lab.output()
        lab.stop()
        raise LabError(f"{error}; it printed:\n{output}") from None
    except BaseException:  # a Ctrl-C while waiting must not leave the lab behind
        lab.stop()
        raise
    return lab


def _wait_until_answering(lab: BackgroundLab, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not lab.running():
            raise LabError(f"the lab on port {lab.port} exited with code {lab.process.returncode}")
        try:
            with urllib.request.urlopen(lab.url, timeout=2.0) as response:
                if response.status == 200:
                    return
        except (urllib.error.URLError, OSError):
            pass
        time.sleep(POLL_PERIOD_S)
    raise LabError(f"the lab on port {lab.port} did not answer within {timeout_s:g} s")


def _child_environment() -> dict[str, str]:
    """This process's environment, with the folder of the ``lab`` package this kernel runs
    first on ``PYTHONPATH`` (a source checkout or an installed package alike)."""
    env = dict(os.environ)
    paths = [str(PACKAGE_ROOT), *filter(None, env.get("PYTHONPATH", "").split(os.pathsep))]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])
