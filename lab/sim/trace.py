"""The recorded trace of a run, sampled once per control period."""

from __future__ import annotations

import collections
import csv
import io
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NoReturn

import numpy as np

from lab.controllers.base import Signal, SignalValue, Terms
from lab.errors import LabError


@dataclass(frozen=True)
class Trace:
    """Samples of one run, one row per control period (N rows, n joints).

    Attributes:
        t_s: Time [s], shape (N,).
        q: True joint angles [rad], shape (N, n).
        q_measured: What the controller saw [rad], shape (N, n) (delay and noise included).
        q_ref: Reference [rad], shape (N, n).
        qd: True joint velocities [rad/s], shape (N, n).
        tau: Torque applied by the motor [N·m], shape (N, n) (after saturation and lag).
        tau_command: Torque the controller commanded [N·m], shape (N, n).
        tau_external: External disturbance torque [N·m], shape (N, n).
        terms: Each controller term's contribution [N·m], name → shape (N, n).
        sensors: The model's true ``sensordata`` each period (before delay and noise), shape
            (N, nsensordata); (N, 0) if the model has no sensors.
        signals: The controller's declared signals (see :class:`~lab.controllers.base.Signal`),
            name → shape (N, size), in each signal's unit; NaN in periods whose controller did
            not declare it. Empty if the controller declares none.
        signal_units: The unit of each signal in ``signals``, name → unit (e.g. ``"rad/s"``).
    """

    t_s: np.ndarray
    q: np.ndarray
    q_measured: np.ndarray
    q_ref: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tau_command: np.ndarray
    tau_external: np.ndarray
    terms: Mapping[str, np.ndarray]
    sensors: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    signals: Mapping[str, np.ndarray] = field(default_factory=dict)
    signal_units: Mapping[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)

    def to_csv(self) -> str:
        """The trace as CSV text, one row per sample, a header naming each column and its unit."""
        n = self.q.shape[1]
        named = [
            ("q_rad", self.q),
            ("q_measured_rad", self.q_measured),
            ("q_ref_rad", self.q_ref),
            ("qd_rad_s", self.qd),
            ("tau_nm", self.tau),
            ("tau_command_nm", self.tau_command),
            ("tau_external_nm", self.tau_external),
            *((f"{term}_nm", values) for term, values in self.terms.items()),
        ]
        header = ["t_s"]
        for name, _ in named:
            header.extend([name] if n == 1 else [f"{name}[{j}]" for j in range(n)])
        if self.sensors.shape[1]:
            named.append(("sensor", self.sensors))
            header.extend(f"sensor[{k}]" for k in range(self.sensors.shape[1]))
        for name, values in self.signals.items():
            column = _column_name(name, self.signal_units.get(name, ""))
            named.append((column, values))
            width = values.shape[1]
            header.extend([column] if width == 1 else [f"{column}[{k}]" for k in range(width)])
        table = np.hstack([self.t_s[:, None], *(values for _, values in named)])
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(header)
        writer.writerows([f"{value:.9g}" for value in row] for row in table)
        return buffer.getvalue()


def _column_name(name: str, unit: str) -> str:
    """``name_unit`` in the style of the fixed columns: ``rad/s`` → ``rad_s``, ``N·m`` → ``nm``;
    no suffix for a dimensionless ``"1"`` or an empty unit."""
    slug = re.sub(r"[^0-9a-z]+", "_", unit.lower().replace("·", "")).strip("_")
    return name if slug in ("", "1") else f"{name}_{slug}"


@dataclass(frozen=True)
class _Layout:
    """The columns of a row: the fixed fields, then these terms (n each), then these signals."""

    term_names: tuple[str, ...]
    signals: tuple[Signal, ...]


@dataclass
class _Segment:
    """Rows recorded under one layout, packed into blocks of shape (rows, width)."""

    layout: _Layout
    width: int
    blocks: collections.deque[np.ndarray] = field(default_factory=collections.deque)
    rows: int = 0


#: Rows packed into one numpy block.
_BLOCK_ROWS = 1024


class TraceRecorder:
    """Append-only storage for a :class:`Trace`, one row of floats per control period.

    A row goes onto a list of Python floats (well under a microsecond, at 1 kHz per session)
    and every ``_BLOCK_ROWS`` rows the list is packed into one numpy block, so that a long
    run keeps 8 bytes per value and :meth:`trace` only concatenates. A row's columns are the
    fixed fields, then the controller's terms, then its declared signals; when the terms' names
    or the signals change (a controller replaced mid-run) a new segment with its own columns
    begins. With ``max_samples`` only the newest samples are kept (a live session's rolling
    window).
    """

    FIELDS = ("q", "q_measured", "q_ref", "qd", "tau", "tau_command", "tau_external")

    def __init__(
        self,
        n_joints: int,
        max_samples: int | None = None,
        n_sensors: int = 0,
        signals: tuple[Signal, ...] = (),
    ) -> None:
        self.n_joints = n_joints
        self.n_sensors = n_sensors
        self.max_samples = max_samples
        #: Width of the fixed part of a row: t, the FIELDS, the sensors.
        self.fixed_width = 1 + len(self.FIELDS) * n_joints + n_sensors
        self._segments: list[_Segment] = []
        self._pending: list[float] = []
        self._pending_rows = 0
        self._start(_Layout((), signals))

    def __len__(self) -> int:
        rows = sum(segment.rows for segment in self._segments) + self._pending_rows
        return rows if self.max_samples is None else min(rows, self.max_samples)

    def set_signals(self, signals: tuple[Signal, ...]) -> None:
        """The signals the next rows carry (the controller's declaration, after a change)."""
        if signals != self._signals:
            self._start(_Layout(self._term_names, signals))

    def append(
        self,
        fixed: Sequence[float],
        terms: Mapping[str, np.ndarray],
        signals: Mapping[str, SignalValue],
    ) -> None:
        """Add one sample.

        Args:
            fixed: ``fixed_width`` floats: t [s], each of ``FIELDS`` (n values each, in that
                order), then the ``n_sensors`` sensor readings.
            terms: The controller's terms, name → n values [N·m].
            signals: The controller's signals, one entry per signal given to
                :meth:`set_signals`, each of its declared size.

        Raises:
            LabError: If the row's size differs from its columns' (a term or a signal changed
                size since the segment began).
        """
        pending, width, rows = self._pending, self._width, self._pending_rows
        pending += fixed
        if type(terms) is Terms and not self._signals and terms.names == self._term_names:
            # The most common row of all (a PID's: its Terms, no signals), without the loop.
            pending += terms.floats
        else:
            try:  # the common cases: the same terms as the last row, as Terms or n-value arrays
                if type(terms) is Terms and terms.names == self._term_names:
                    pending += terms.floats
                else:
                    for name in self._term_names:
                        pending += terms[name].tolist()
                    if len(terms) != len(self._term_names):
                        raise KeyError("new terms")
                for signal in self._signals:
                    value = signals[signal.name]
                    if type(value) is float:  # a controller written in plain floats (MRAC's)
                        pending.append(value)
                    elif type(value) is np.ndarray:
                        pending += value.tolist()
                    elif type(value) is list and all(type(v) is float for v in value):
                        pending += value
                    else:
                        pending += _floats(value)
            except (KeyError, AttributeError, TypeError):
                del pending[rows * width :]
                self._append_slowly(fixed, terms, signals)
                return
        rows += 1
        if len(pending) != rows * width:
            self._reject_row(rows, width, terms)
        self._pending_rows = rows
        if rows == _BLOCK_ROWS:
            self._pack()

    def _reject_row(self, rows: int, width: int, terms: Mapping[str, np.ndarray]) -> NoReturn:
        """Take back the pending row ``rows`` (of the wrong size) and raise."""
        pending = self._pending
        size = len(pending) - (rows - 1) * width
        del pending[(rows - 1) * width :]
        raise LabError(
            f"a recorded row has {size} values where its columns (terms {list(terms)}, "
            f"signals {[signal.name for signal in self._signals]}) take {width}: "
            f"a term or a signal changed size during the run"
        )

    def _append_slowly(
        self,
        fixed: Sequence[float],
        terms: Mapping[str, np.ndarray],
        signals: Mapping[str, SignalValue],
    ) -> None:
        """:meth:`append` for a row whose terms differ from the last row's (a new segment) or
        are not arrays (a list, a float)."""
        if tuple(terms) != self._term_names:
            self._start(_Layout(tuple(terms), self._signals))
        missing = [signal.name for signal in self._signals if signal.name not in signals]
        if missing:
            raise LabError(
                f"the controller declares the signal(s) {missing} but did not return them"
            )
        self.append(
            fixed,
            {name: _vector(values) for name, values in terms.items()},
            {signal.name: _vector(signals[signal.name]) for signal in self._signals},
        )

    def clear(self) -> None:
        layout = self._segment.layout
        self._segments.clear()
        self._pending.clear()
        self._pending_rows = 0
        self._start(layout)

    def trace(self) -> Trace:
        """Everything recorded so far, stacked into arrays."""
        self._pack()
        segments = [
            (segment.layout, _stacked(segment.blocks, segment.width)) for segment in self._segments
        ]
        if self.max_samples is not None:
            segments = _newest(segments, self.max_samples)
        table = _stacked([values[:, : self.fixed_width] for _, values in segments], 0)
        n, count = self.n_joints, len(table)
        table = table.reshape(count, self.fixed_width)
        columns = {
            name: table[:, 1 + k * n : 1 + (k + 1) * n].copy() for k, name in enumerate(self.FIELDS)
        }
        sensors = table[:, 1 + len(self.FIELDS) * n : self.fixed_width].copy()
        terms = self._term_columns(segments, count)
        signals, units = self._signal_columns(segments, count)
        return Trace(
            t_s=table[:, 0].copy(),
            terms=terms,
            sensors=sensors,
            signals=signals,
            signal_units=units,
            **columns,
        )

    # -- internals -------------------------------------------------------------------------------

    def _start(self, layout: _Layout) -> None:
        """Begin a segment with new columns (the current one, if empty, is replaced)."""
        self._pack()
        if self._segments and self._segments[-1].rows == 0:
            self._segments.pop()
        term_width = len(layout.term_names) * self.n_joints
        width = self.fixed_width + term_width + sum(signal.size for signal in layout.signals)
        self._segment = _Segment(layout, width)
        self._segments.append(self._segment)
        # Read by append() every period: kept as plain attributes.
        self._term_names, self._signals, self._width = layout.term_names, layout.signals, width

    def _pack(self) -> None:
        """Move the pending rows into a numpy block of the current segment."""
        if not self._pending_rows:
            return
        segment = self._segment
        # fromiter: ~40 % faster than np.array on a long list of floats (the same doubles).
        pending = self._pending
        block = np.fromiter(pending, dtype=float, count=len(pending))
        block = block.reshape(self._pending_rows, segment.width)
        segment.blocks.append(block)
        segment.rows += self._pending_rows
        self._pending.clear()
        self._pending_rows = 0
        if self.max_samples is not None:
            self._drop_old_blocks()

    def _drop_old_blocks(self) -> None:
        """Forget whole blocks (and segments) older than the newest ``max_samples`` rows."""
        assert self.max_samples is not None
        total = sum(segment.rows for segment in self._segments)
        while self._segments:
            oldest = self._segments[0]
            if not oldest.blocks:
                if oldest is self._segment:
                    return
                self._segments.pop(0)
                continue
            size = len(oldest.blocks[0])
            if total - size < self.max_samples:
                return
            oldest.blocks.popleft()
            oldest.rows -= size
            total -= size

    def _term_columns(
        self, segments: list[tuple[_Layout, np.ndarray]], count: int
    ) -> dict[str, np.ndarray]:
        """Each term's values over all segments; zero where a segment's controller had none."""
        n, offset = self.n_joints, self.fixed_width
        names = dict.fromkeys(name for layout, _ in segments for name in layout.term_names)
        terms: dict[str, np.ndarray] = {}
        for name in names:
            parts = []
            for layout, values in segments:
                if name in layout.term_names:
                    start = offset + layout.term_names.index(name) * n
                    parts.append(values[:, start : start + n])
                else:
                    parts.append(np.zeros((len(values), n)))
            terms[name] = _stacked(parts, n).reshape(count, n)
        return terms

    def _signal_columns(
        self, segments: list[tuple[_Layout, np.ndarray]], count: int
    ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """Each signal's values over all segments; NaN where a segment's controller had none."""
        latest: dict[str, Signal] = {}
        for layout, _ in segments:
            latest.update((signal.name, signal) for signal in layout.signals)
        signals: dict[str, np.ndarray] = {}
        for name, declared in latest.items():
            parts = []
            for layout, values in segments:
                start = self.fixed_width + len(layout.term_names) * self.n_joints
                for signal in layout.signals:
                    if signal == declared:
                        parts.append(values[:, start : start + signal.size])
                        break
                    start += signal.size
                else:
                    parts.append(np.full((len(values), declared.size), math.nan))
            signals[name] = _stacked(parts, declared.size).reshape(count, declared.size)
        return signals, {name: signal.unit for name, signal in latest.items()}


def _floats(value: SignalValue) -> list[float]:
    """A term's or a signal's value as a flat list of floats."""
    values: list[float] = _vector(value).tolist()
    return values


def _vector(value: SignalValue) -> np.ndarray:
    """A term's or a signal's value as a 1-D float array."""
    return np.asarray(value, dtype=float).ravel()


def _stacked(blocks: Sequence[np.ndarray], width: int) -> np.ndarray:
    """The blocks one under the other (a copy, so no block is shared); (0, width) if none."""
    if not blocks:
        return np.zeros((0, width))
    return np.concatenate(blocks) if len(blocks) > 1 else blocks[0].copy()


def _newest(
    segments: list[tuple[_Layout, np.ndarray]], max_samples: int
) -> list[tuple[_Layout, np.ndarray]]:
    """The segments cut to their newest ``max_samples`` rows in all."""
    kept: list[tuple[_Layout, np.ndarray]] = []
    remaining = max_samples
    for layout, values in reversed(segments):
        if remaining <= 0:
            break
        kept.append((layout, values[-remaining:]))
        remaining -= len(values)
    return kept[::-1]
