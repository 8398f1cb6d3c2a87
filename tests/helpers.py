"""Small helpers shared by the tests that wait on live threads."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

#: How long a browser test waits on anything the page must do first [s]. Software WebGL compiles
#: a scene's shaders on the page's thread: on a busy machine a page can stop answering for 20 s
#: and more (measured: 15-25 s for the impedance lesson), and keys typed meanwhile land after it.
PAGE_WAIT_S = 90.0
#: How long a test waits by default on a server thread (a session, frames, a report) [s]: what
#: takes 1 s on a quiet machine took over 10 s while other work loaded both cores.
SERVER_WAIT_S = 30.0


def wait_until(
    condition: Callable[[], bool], timeout_s: float = SERVER_WAIT_S, what: str = "condition"
) -> None:
    """Poll ``condition`` until it holds; fail naming ``what`` after ``timeout_s``."""
    deadline = time.perf_counter() + timeout_s
    while not condition():
        if time.perf_counter() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.02)


def open_tab(server: Any) -> tuple[Any, Any]:
    """Connect a protocol client to a running ``LabServer``: (the client, its new session)."""
    from lab.server.protocol_client import ProtocolClient

    before = set(server.sessions)
    client = ProtocolClient(server.url)
    wait_until(lambda: len(set(server.sessions) - before) == 1, what="the tab's session")
    (client_id,) = set(server.sessions) - before
    return client, server.sessions[client_id]


def counting_experiment_run(params, progress):  # type: ignore[no-untyped-def]
    """A stand-in experiment: reports progress in quarters and returns Kp doubled."""
    from lab.lesson import ExperimentResult

    for step in range(1, 5):
        time.sleep(0.05)
        progress(step / 4)
    return ExperimentResult(
        {"twice_kp": 2 * params.kp}, f"Kp doubled is **{2 * params.kp:g}**", data=params.kp
    )


def counting_experiment_draw(figure, result) -> None:  # type: ignore[no-untyped-def]
    axes = figure.subplots()
    axes.bar(["kp", "2 kp"], [result.data, 2 * result.data])


def imported(module_name: str) -> bool:
    """Whether this process has imported ``module_name`` (run in a render process)."""
    import sys

    return module_name in sys.modules


def differing_px(image: Any, expected: Any) -> int:
    """How many pixels of two (H, W, 3) images differ (in any channel)."""
    import numpy as np

    assert image.shape == expected.shape, f"{image.shape} vs {expected.shape}"
    return int(np.count_nonzero(np.any(image != expected, axis=2)))


def count_full_draws(figure: Any) -> list[int]:
    """A list that grows by one on every full draw of ``figure``'s canvas from now on."""
    draws: list[int] = []
    canvas = figure.canvas
    original = canvas.draw

    def counted_draw() -> None:
        draws.append(1)
        original()

    canvas.draw = counted_draw
    return draws


def full_draw_of_report(lesson: Any, run: Any, text_scale: float = 1.0) -> Any:
    """The report of ``run`` on a fresh figure, drawn in full (as for a download): (H, W, 3)."""
    import io

    import numpy as np
    from matplotlib.image import imread

    from lab.plots.render import figure_to_png, new_figure

    figure = new_figure(text_scale=text_scale)
    lesson.draw_report(figure, run)
    rgba = imread(io.BytesIO(figure_to_png(figure)))
    return np.round(rgba[..., :3] * 255).astype(np.uint8)


def differing_off_the_frames(figure: Any, image: Any, expected: Any, frame_px: int = 2) -> int:
    """:func:`differing_px` without the columns within ``frame_px`` of any axes' left or right
    frame (a blitted curve or limit line that starts on a frame is drawn over it; a full draw
    draws the frame over the curve)."""
    import numpy as np

    keep = np.ones(image.shape[1], dtype=bool)
    for axes in figure.axes:
        for x in (axes.bbox.x0, axes.bbox.x1):
            keep[max(0, round(x) - frame_px) : round(x) + frame_px + 1] = False
    return differing_px(image[:, keep], expected[:, keep])
