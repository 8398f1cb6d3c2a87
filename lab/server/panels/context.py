"""What the panels of one tab act through: the tab, its lesson, its parameters, the render
process and the tab's stop flag."""

from __future__ import annotations

import threading
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import viser

from lab.lesson import Lesson
from lab.server.report import ProgressQueues


@dataclass(frozen=True)
class TabContext:
    """What the panels of one tab act through.

    Attributes:
        client: The tab.
        lesson: Its lesson.
        model: The lesson's compiled model.
        params: ``() -> the tab's current parameters``.
        executor: The render process.
        progress_queues: Where long jobs' progress comes back from.
        stop: Set when the tab closes.
        text_scale: How much larger than normal the tab's images draw their text (the
            projector layout's, :data:`lab.server.frame.PROJECTOR_TEXT_SCALE`).
    """

    client: viser.ClientHandle
    lesson: Lesson[Any, Any]
    model: Any
    params: Callable[[], Any]
    executor: Executor
    progress_queues: ProgressQueues
    stop: threading.Event
    text_scale: float = 1.0
