"""One presenter frame's scene messages, computed once and sent to every follower.

Every follower of a session draws the same arm from the same frame: mjviser turning the
bodies' poses into batched mesh transforms and viser casting them into messages is the same
work for each, and with 29 followers it was most of the server's time (a ``py-spy --gil``
profile of benchmarks/classroom.py: 53 % of the GIL in ``update_from_mjdata``, once per
follower). So one follower of the session, its *lead*, draws each new frame with its own view
while the messages its connection queues are recorded; the others send copies of those
messages, stamped with their own scene owner (viser routes a scene message by it).

viser sends a node's property only when it changed (for the lead's own handles), so a recorded
frame holds what changed since the lead's previous one. Every message is therefore kept, the
newest per node and kind of change, with a version: a follower is sent what changed since the
version it last saw, so one that skipped frames, or joined late, ends up with the same scene.
When the lead leaves, the next follower to draw leads (its own handles' last values are then
what it was last sent, which they may not show: a rare change that viser then leaves unsent is
corrected by the next one).
"""

from __future__ import annotations

import copy
import threading
import weakref
from collections.abc import Callable
from typing import Any

import viser
import viser._messages as viser_messages


def _key(message: Any) -> tuple[str, ...]:
    """What a newer message replaces: one entry per node and kind of change."""
    name = str(getattr(message, "name", ""))
    if isinstance(message, viser_messages.SceneNodeUpdateMessage):
        return (name, "update", *sorted(message.updates))
    if type(message).__name__.startswith(("Set", "Remove")):
        return (name, type(message).__name__)
    return (name, "node")  # a node (re)created: its add message


class SharedScene:
    """The scene messages of one session's followers (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._lead: object | None = None
        self._frame: object | None = None
        self._kept: dict[tuple[str, ...], tuple[int, Any]] = {}
        self._version = 0

    def draw(
        self,
        follower: object,
        frame: object,
        client: viser.ClientHandle,
        draw_own: Callable[[], None],
        seen_version: int,
    ) -> int:
        """Bring ``client``'s scene (``follower``'s) up to the newest frame: the lead draws a
        new ``frame`` (a presenter's ``ShownFrame``) with ``draw_own``, recording what it
        sends; any other follower is sent copies of what changed since ``seen_version`` (call
        it every frame: the lead may draw a frame after another follower first saw it).

        Returns:
            The version the client has seen now (pass it back next time).
        """
        with self._lock:
            if self._lead is None:
                self._lead = follower
            if self._lead is follower:
                if frame is not self._frame:
                    self._frame = frame
                    for message in _record(client, draw_own):
                        self._keep(message)
                return self._version
            missed = sorted(
                (entry for entry in self._kept.values() if entry[0] > seen_version),
                key=lambda entry: entry[0],
            )
            version = self._version
        if not missed:
            return version
        owner = str(client.client_id)
        connection = client._websock_connection  # (see the module's text)
        with client.atomic():
            for _, message in missed:
                connection.queue_message(_for(message, owner))
        return version

    def leave(self, follower: object) -> None:
        """``follower`` draws no more (its tab left, or follows another session)."""
        with self._lock:
            if self._lead is follower:
                self._lead = None

    def _keep(self, message: Any) -> None:
        self._version += 1
        key = _key(message)
        if isinstance(message, viser_messages.RemoveSceneNodeMessage):
            name = key[0]
            self._kept = {k: v for k, v in self._kept.items() if k[0] != name}
        self._kept[key] = (self._version, message)


def _for(message: Any, owner: str) -> Any:
    """A copy of ``message`` for the scene of another client."""
    mine = copy.copy(message)
    if hasattr(mine, "owner"):
        mine.owner = owner
    return mine


def _record(client: viser.ClientHandle, draw: Callable[[], None]) -> list[Any]:
    """Run ``draw`` (on this thread), returning the scene messages it queued for ``client``."""
    connection = client._websock_connection
    me = threading.current_thread()
    original = connection.queue_message
    recorded: list[Any] = []

    def tap(message: Any) -> None:
        if threading.current_thread() is me and hasattr(message, "owner"):
            recorded.append(message)
        original(message)

    connection.queue_message = tap  # type: ignore[method-assign]
    try:
        draw()
    finally:
        del connection.queue_message  # the class's method again
    return recorded


_SHARED: weakref.WeakKeyDictionary[Any, SharedScene] = weakref.WeakKeyDictionary()
_SHARED_LOCK = threading.Lock()


def shared_scene(session: Any) -> SharedScene:
    """The shared scene of ``session`` (made on first use; gone with the session)."""
    with _SHARED_LOCK:
        scene = _SHARED.get(session)
        if scene is None:
            scene = _SHARED[session] = SharedScene()
        return scene
