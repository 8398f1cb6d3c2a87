"""The recorded trace of a run, sampled once per control period."""

from __future__ import annotations

import collections
import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np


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
        table = np.hstack([self.t_s[:, None], *(values for _, values in named)])
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(header)
        writer.writerows([f"{value:.9g}" for value in row] for row in table)
        return buffer.getvalue()


class TraceRecorder:
    """Append-only storage for a :class:`Trace`.

    A sample is kept as a tuple of references (O(1), ~0.2 µs, at 1 kHz per session) and stacked
    into arrays only when :meth:`trace` is called. With ``max_samples`` only the newest samples
    are kept (a live session's rolling window).
    """

    FIELDS = ("q", "q_measured", "q_ref", "qd", "tau", "tau_command", "tau_external")

    def __init__(self, n_joints: int, max_samples: int | None = None, n_sensors: int = 0) -> None:
        self.n_joints = n_joints
        self.n_sensors = n_sensors
        self._rows: collections.deque[tuple[float, tuple[object, ...], Mapping[str, np.ndarray]]]
        self._rows = collections.deque(maxlen=max_samples)

    def __len__(self) -> int:
        return len(self._rows)

    def append(
        self,
        t_s: float,
        values: tuple[object, ...],
        terms: Mapping[str, np.ndarray],
    ) -> None:
        """Add one sample: the values named in ``FIELDS`` (arrays or lists the caller will not
        mutate afterwards), in that order, then the sensor readings if ``n_sensors`` > 0, and
        the controller's terms."""
        self._rows.append((t_s, values, terms))

    def clear(self) -> None:
        self._rows.clear()

    def trace(self) -> Trace:
        """Everything recorded so far, stacked into arrays."""
        rows = list(self._rows)
        n, count = self.n_joints, len(rows)
        t_s = np.fromiter((row[0] for row in rows), dtype=float, count=count)
        columns = {
            name: np.array([row[1][k] for row in rows], dtype=float).reshape(count, n)
            for k, name in enumerate(self.FIELDS)
        }
        names: dict[str, None] = {}
        for row in rows:
            names.update(dict.fromkeys(row[2]))
        zero = np.zeros(n)
        terms = {
            name: np.array([row[2].get(name, zero) for row in rows], dtype=float).reshape(count, n)
            for name in names
        }
        width = self.n_sensors
        sensors = (
            np.array([row[1][len(self.FIELDS)] for row in rows], dtype=float).reshape(count, width)
            if width
            else np.zeros((count, 0))
        )
        return Trace(t_s=t_s, terms=terms, sensors=sensors, **columns)
