"""A minimal viser protocol client, for tests and benchmarks: a "browser" without a browser.

It speaks viser's wire format (msgpack, zstd-compressed, binary buffers appended) over a
websocket, records every message the server sends, and can send what a browser sends, such as
a slider's new value — including values a real slider would never send (NaN, 1e9, a string).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import msgspec
import viser
import viser._messages as messages
import zstandard
from websockets.sync.client import ClientConnection, connect

Predicate = Callable[[dict[str, Any]], bool]


def decode_frame(frame: bytes, binary: bool = False) -> list[dict[str, Any]]:
    """The messages of one server frame: binary payloads left as placeholders
    (``{"__binary_index": k, "dtype": …}``), or with ``binary`` replaced by their bytes."""
    inner_size = int.from_bytes(frame[0:8], "little")
    compressed_size = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        frame[16 : 16 + compressed_size], max_output_size=inner_size
    )
    payload = msgspec.msgpack.decode(inner)
    messages = list(payload["messages"])
    if not binary:
        return messages
    buffers, offset = [], 16 + compressed_size
    for length in payload.get("binaryBufferLengths", ()):
        offset += (8 - offset % 8) % 8  # each buffer starts 8-byte aligned
        buffers.append(bytes(frame[offset : offset + length]))
        offset += length
    return [_with_buffers(message, buffers) for message in messages]


def _with_buffers(value: Any, buffers: list[bytes]) -> Any:
    if isinstance(value, dict):
        if "__binary_index" in value:
            return buffers[value["__binary_index"]]
        return {key: _with_buffers(item, buffers) for key, item in value.items()}
    if isinstance(value, list):
        return [_with_buffers(item, buffers) for item in value]
    return value


def first_camera_message() -> messages.ViewerCameraMessage:
    """A plausible first camera pose, as a 1200 × 800 browser canvas sends it."""
    return messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(1.0, -2.0, 1.5),
        fov=1.0,
        near=0.01,
        far=100.0,
        image_height=800,
        image_width=1200,
        look_at=(0.0, 0.0, 0.8),
        up_direction=(0.0, 0.0, 1.0),
    )


class ProtocolClient:
    """One connected "tab". Use as a context manager or call :meth:`close`.

    Attributes:
        received: Every message received so far, in order, each with ``_received_s``
            (``time.perf_counter()`` at arrival).
    """

    def __init__(
        self,
        url: str,
        timeout_s: float = 10.0,
        origin: str | None = None,
        binary: bool = False,
    ) -> None:
        """Connect to the lab at ``url``; with ``origin``, send it as a browser does (the lab
        then asks the "page" for its address: see :mod:`lab.server.page_link`); with
        ``binary``, keep the bytes of the messages' arrays (see :func:`decode_frame`)."""
        self._binary = binary
        self._connection: ClientConnection = connect(
            url.replace("http://", "ws://"),
            origin=origin,  # type: ignore[arg-type]
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            max_size=None,
            open_timeout=timeout_s,
        )
        self.received: list[dict[str, Any]] = []
        self._condition = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()
        # viser counts a client as connected once its first camera pose arrives (a browser
        # sends one as soon as it has drawn the first frame).
        self.send(first_camera_message())

    def _read(self) -> None:
        try:
            for frame in self._connection:
                if not isinstance(frame, bytes):
                    continue
                now = time.perf_counter()
                decoded = decode_frame(frame, self._binary)
                with self._condition:
                    for message in decoded:
                        message["_received_s"] = now
                        self.received.append(message)
                    self._condition.notify_all()
        except Exception:  # connection closed
            pass
        finally:
            with self._condition:
                self._closed = True
                self._condition.notify_all()

    def messages(self, type_name: str | None = None) -> list[dict[str, Any]]:
        """A snapshot of the received messages, optionally of one type only."""
        with self._condition:
            return [m for m in self.received if type_name is None or m.get("type") == type_name]

    def wait_for(
        self, predicate: Predicate, timeout_s: float = 10.0, start: int = 0
    ) -> dict[str, Any]:
        """The first message from index ``start`` on that satisfies ``predicate``.

        Raises:
            TimeoutError: naming how long it waited.
        """
        deadline = time.perf_counter() + timeout_s
        with self._condition:
            while True:
                for message in self.received[start:]:
                    if predicate(message):
                        return message
                remaining = deadline - time.perf_counter()
                if remaining <= 0 or self._closed:
                    raise TimeoutError(f"no matching message within {timeout_s} s")
                self._condition.wait(remaining)

    def gui_uuid(self, label_prefix: str, timeout_s: float = 10.0) -> str:
        """The uuid of the GUI element whose label starts with ``label_prefix``."""
        message = self.wait_for(
            lambda m: str((m.get("props") or {}).get("label") or "").startswith(label_prefix),
            timeout_s,
        )
        return str(message["uuid"])

    def send_gui_value(self, uuid: str, value: Any) -> None:
        """Send what a browser sends when a widget's value changes (no validation here)."""
        self.send(messages.GuiUpdateMessage(uuid, {"value": value}))

    def drag_gizmo(self, name: str, positions: list[tuple[float, float, float]]) -> None:
        """Drag the transform control ``name`` through ``positions`` [m], as a browser does:
        drag start, one update per position, drag end."""
        self.start_drag(name)
        for position in positions:
            self.move_gizmo(name, position)
        self.end_drag(name)

    def start_drag(self, name: str) -> None:
        self.send(messages.TransformControlsDragStartMessage(name, self._owner_of(name)))

    def end_drag(self, name: str) -> None:
        self.send(messages.TransformControlsDragEndMessage(name, self._owner_of(name)))

    def move_gizmo(self, name: str, position: tuple[float, float, float]) -> None:
        """One transform-control update (no validation here: NaN goes out as NaN)."""
        self.send(
            messages.TransformControlsUpdateMessage(
                name, (1.0, 0.0, 0.0, 0.0), position, self._owner_of(name)
            )
        )

    def _owner_of(self, name: str) -> str:
        """The scope (owner) viser stamped on the node ``name``; a browser echoes it back."""
        message = self.wait_for(
            lambda m: m.get("type") == "TransformControlsMessage" and m.get("name") == name
        )
        return str(message.get("owner", ""))

    def click_button(self, uuid: str, value: str | None = None) -> None:
        """What a browser sends when a button (or one of a button group's buttons) is clicked."""
        if value is None:
            self.send(messages.GuiUpdateMessage(uuid, {"value": True}))
        else:
            self.send(messages.GuiUpdateMessage(uuid, {"value": value}))

    def send(self, message: Any) -> None:
        self._connection.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def close(self) -> None:
        self._connection.close()
        self._thread.join(timeout=2.0)

    def __enter__(self) -> ProtocolClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
