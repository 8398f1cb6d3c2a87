"""Pacing decisions for the live loop, as pure functions of a clock (tested with a fake one).

The simulation thread of a session wakes once per frame. Each time it asks the pacer how many
control periods to simulate so that simulation time keeps up with the wall clock, and it pushes
one scene update. If the machine cannot keep up, the pacer caps the work per frame and lets the
simulation fall behind the wall clock instead of piling up debt (no "spiral of death").
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")


@dataclass
class RealTimePacer:
    """Keeps a simulation at real time, one frame at a time.

    Attributes:
        dt_s: Control period [s] (one ``Simulation.step``).
        frame_period_s: Wall time between frames [s] (1/30 s: a 30 Hz scene).
        max_lag_frames: How many frames of work one frame may do to catch up. Six (0.2 s of
            simulation at 30 Hz) lets a loop slowed to ~13 Hz by ten tabs on one GIL still keep
            real time (benchmark 3: sim/wall 0.82 with three, 0.99 with six, in one run).
    """

    dt_s: float
    frame_period_s: float = 1.0 / 30.0
    max_lag_frames: float = 6.0
    _origin_wall_s: float | None = None
    _steps_done: int = 0
    dropped_s: float = 0.0

    def restart(self, now_s: float) -> None:
        """Call when the simulation is reset or resumed: simulation time 0 is wall time ``now_s``."""
        self._origin_wall_s = now_s
        self._steps_done = 0

    def steps_due(self, now_s: float) -> int:
        """How many control periods to simulate now; at most ``max_lag_frames`` frames' worth.

        Work beyond the cap is dropped (counted in ``dropped_s``): the simulation then runs
        slower than real time rather than ever further behind.
        """
        if self._origin_wall_s is None:
            self.restart(now_s)
        assert self._origin_wall_s is not None
        target = math.floor((now_s - self._origin_wall_s) / self.dt_s + 1e-9)
        due = target - self._steps_done
        cap = max(1, int(round(self.max_lag_frames * self.frame_period_s / self.dt_s)))
        if due > cap:
            dropped = due - cap
            self.dropped_s += dropped * self.dt_s
            self._origin_wall_s += dropped * self.dt_s
            due = cap
        due = max(due, 0)
        self._steps_done += due
        return due

    def next_frame_s(self, now_s: float) -> float:
        """When the next frame should start: on a fixed grid (origin + k·period), so that late
        wake-ups do not add up (scheduling "now + period" runs a 30 Hz loop at ~28 Hz). A frame
        that is more than one period late is skipped rather than crammed in."""
        if self._origin_wall_s is None:
            self.restart(now_s)
        assert self._origin_wall_s is not None
        k = math.floor((now_s - self._origin_wall_s) / self.frame_period_s) + 1
        return self._origin_wall_s + k * self.frame_period_s


@dataclass
class RealTimeMeter:
    """The real-time factor of a live loop (simulated ÷ wall time), smoothed over about a second.

    Attributes:
        factor: The newest estimate (NaN before the second frame).
    """

    factor: float = math.nan
    _last_wall_s: float = math.nan

    def frame(self, simulated_s: float, now_s: float) -> None:
        """A frame advanced the simulation by ``simulated_s`` [s]; ``now_s`` is its wall time."""
        wall_s = now_s - self._last_wall_s
        self._last_wall_s = now_s
        if not 0.0 < wall_s < 1.0:  # the first frame, or a stall: no rate to read
            return
        factor = simulated_s / wall_s
        self.factor = (
            factor if math.isnan(self.factor) else self.factor + wall_s * (factor - self.factor)
        )


class LatestValue(Generic[T]):
    """A one-slot mailbox: ``put`` overwrites, ``take`` waits for a value and empties the slot.

    This is latest-value-wins coalescing: during a slider drag only the newest value is worked
    on; values that arrived meanwhile are skipped, so the final plot is never seconds late.
    """

    def __init__(self) -> None:
        self._condition = threading.Condition()
        self._value: T | None = None
        self._has_value = False
        self._closed = False

    def put(self, value: T) -> None:
        with self._condition:
            self._value = value
            self._has_value = True
            self._condition.notify()

    def take(self, timeout_s: float | None = None) -> T | None:
        """The newest value, or None on timeout or after :meth:`close`."""
        with self._condition:
            if not self._condition.wait_for(lambda: self._has_value or self._closed, timeout_s):
                return None
            if self._closed and not self._has_value:
                return None
            value, self._value, self._has_value = self._value, None, False
            return value

    def close(self) -> None:
        with self._condition:
            self._closed = True
            self._condition.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed
