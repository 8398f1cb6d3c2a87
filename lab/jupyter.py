"""The lab as a jupyter-server-proxy server: ``<base_url>robot-lab/`` in JupyterLab or JupyterHub.

With ``pip install "robot-control-lab[jupyter]"`` the ``jupyter_serverproxy_servers`` entry point
``robot-lab`` calls :func:`setup_proxy`; jupyter-server-proxy then shows "Robot Control Lab" in
the launcher, starts ``robot-lab serve`` on 127.0.0.1 at a free port on the first request to
``<base_url>robot-lab/`` (e.g. ``/user/alice/robot-lab/`` under JupyterHub), and proxies the
page and its websocket there, behind Jupyter's own login: a request without the user's token or
cookie never reaches the lab.

viser's page works under that prefix as it is: its client is one HTML file with every script
inline, it opens its websocket at the page's own URL, and the lab's page-link script requests
``robot-lab/link`` relative to the page.

The proxy passes the browser's ``Host`` and ``Origin`` on (those of the Jupyter server), which
the lab would refuse as not naming it (see :mod:`lab.server.origin`): the proxy's requests
therefore name the lab itself. Jupyter checks the browser's ``Origin`` and login before it
proxies anything; the lab keeps checking every request that reaches it directly.
"""

from __future__ import annotations

import sys
from typing import Any

#: The path under the Jupyter base URL, and the name in the launcher's configuration.
SERVER_NAME = "robot-lab"
#: How long jupyter-server-proxy waits for a starting lab to answer [s] (importing MuJoCo and
#: the lessons takes 2–5 s on a loaded 2-core machine).
START_TIMEOUT_S = 60.0


def serve_command() -> list[str]:
    """``robot-lab serve`` on 127.0.0.1 at the port jupyter-server-proxy chooses (``{port}``),
    run by the Python that runs Jupyter (a ``robot-lab`` script need not be on its ``PATH``)."""
    return [sys.executable, "-m", "lab", "serve", "--host", "127.0.0.1", "--port", "{port}"]


def setup_proxy() -> dict[str, Any]:
    """The jupyter-server-proxy configuration of the lab (its ``ServerProcess`` traits)."""
    return {
        "command": serve_command(),
        "timeout": START_TIMEOUT_S,
        "absolute_url": False,
        "new_browser_tab": True,
        "request_headers_override": {
            "Host": "127.0.0.1:{port}",
            "Origin": "http://127.0.0.1:{port}",
        },
        "launcher_entry": {
            "enabled": True,
            "title": "Robot Control Lab",
            "path_info": f"{SERVER_NAME}/",
        },
    }
