"""The live scope: a lesson's :class:`~lab.lesson.LiveScope` sampled from the running arm and
drawn with uPlot.

It always shows the last ``window_s`` seconds, on a time axis of seconds before now (−6 … 0 s),
so a reset, a slow machine or a late first sample can never stretch it. The value axes are set
on the server with a minimum span per axis and only change when the data leaves them or has
shrunk well inside them: a 0.001 N·m wiggle is drawn as the wiggle it is, not blown up to full
height, and the chart is not rebuilt on every refresh.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from lab.lesson import LiveScope
from lab.server.widgets import UpdateGate
from lab.sim.simulation import Simulation

#: History shown [s], and the sampling period [s].
SCOPE_WINDOW_S = 6.0
SCOPE_SAMPLE_S = 0.01
#: The scope is redrawn at most this often [s].
SCOPE_REFRESH_S = 0.1
#: An axis is narrowed when its data spans less than this fraction of it.
SHRINK_BELOW = 0.25
#: The chart's scales are sent again at least this often [s], which makes the page build the
#: chart anew. A uPlot chart the page builds before its panel has a width draws no ticks and no
#: grid until its scales change (seen on about one page load in several, and once mid-run);
#: with steady data they never would. Each send rebuilds it at the panel's width.
SCOPE_REBUILD_S = 5.0


def axis_range(
    low: float, high: float, min_span: float, current: tuple[float, float] | None
) -> tuple[float, float]:
    """The value range an axis should show for data in [low, high].

    Keeps ``current`` while the data fits in it and fills more than :data:`SHRINK_BELOW` of it;
    otherwise a new range: the data with 10 % margins, at least ``min_span`` wide, rounded out to
    a tenth of its span.
    """
    if not (math.isfinite(low) and math.isfinite(high)):
        return current if current is not None else (-min_span / 2, min_span / 2)
    if current is not None:
        inside = current[0] <= low and high <= current[1]
        if inside and (high - low) >= SHRINK_BELOW * (current[1] - current[0]):
            return current
        if inside and (current[1] - current[0]) <= min_span * 1.0001:
            return current
    span = max(high - low, 0.0)
    middle = 0.5 * (low + high)
    half = max(0.6 * span, 0.5 * min_span)
    grid = 10 ** math.floor(math.log10(2 * half)) / 10
    return (math.floor((middle - half) / grid) * grid, math.ceil((middle + half) / grid) * grid)


class ScopePanel:
    """A lesson's live scope, drawn on the tab's scope chart (kept across lessons, see
    :mod:`lab.server.frame`).

    Args:
        client: The tab.
        chart: The tab's uPlot chart; it is set up for this lesson's series and axes.
        scope: What to plot (the lesson's declaration).
        current_scope: What to plot now (the lesson's ``scope_for`` of the tab's settings), or
            None for ``scope`` always. Read on the simulation thread at each sample: when it
            changes (another joint picked) the history is dropped and the chart set up anew.
    """

    def __init__(
        self,
        client: viser.ClientHandle,
        chart: Any,
        scope: LiveScope,
        current_scope: Callable[[], LiveScope] | None = None,
    ) -> None:
        self._client = client
        self._scope = scope
        self._current_scope = current_scope
        self._new_chart = False
        self._lock = threading.Lock()
        self._gate = UpdateGate()
        self._samples: deque[tuple[float, ...]] = deque(maxlen=int(SCOPE_WINDOW_S / SCOPE_SAMPLE_S))
        self._next_sample_t = 0.0
        self._last_refresh_s = -math.inf
        self._last_rebuild_s = -math.inf
        self._ranges: dict[str, tuple[float, float]] = {}
        self.handle = chart
        self._set_up_chart()

    def _set_up_chart(self) -> None:
        chart = self.handle
        with self._client.atomic():  # series and data of one length, in one message to the page
            chart.series = self._series()
            chart.axes = self._axes()
            chart.scales = self._scales()
            chart.data = tuple(np.zeros(2) for _ in range(len(self._scope.series) + 1))

    @property
    def scope(self) -> LiveScope:
        """What the scope plots now."""
        return self._scope

    def _series(self) -> tuple[dict[str, Any], ...]:
        series: list[dict[str, Any]] = [{"label": "t − now [s]"}]
        for trace in self._scope.series:
            entry: dict[str, Any] = {
                "label": trace.label,
                "stroke": trace.color,
                "width": 2 if trace.side == "left" and not trace.dashed else 1.5,
                "scale": trace.side,
            }
            if trace.dashed:
                entry["dash"] = (6.0, 4.0)
            series.append(entry)
        return tuple(series)

    def _axes(self) -> tuple[dict[str, Any], ...]:
        axes: list[dict[str, Any]] = [
            {"label": "time before now [s]"},
            {"scale": "left", "label": self._scope.left_label, "size": 60},
        ]
        if self._scope.right_label:
            axes.append(
                {
                    "scale": "right",
                    "side": 1,
                    "label": self._scope.right_label,
                    "grid": {"show": False},
                    "size": 60,
                }
            )
        return tuple(axes)

    def _scales(self) -> dict[str, Any]:
        scales: dict[str, Any] = {
            "x": {"time": False, "auto": False, "range": (-SCOPE_WINDOW_S, 0.0)}
        }
        for side in self._sides():
            low, high = self._ranges.get(
                side, (-0.5 * self._min_span(side), 0.5 * self._min_span(side))
            )
            scales[side] = {"auto": False, "range": (low, high)}
        return scales

    def _sides(self) -> tuple[str, ...]:
        return ("left", "right") if self._scope.right_label else ("left",)

    def _min_span(self, side: str) -> float:
        return self._scope.left_min_span if side == "left" else self._scope.right_min_span

    # -- the simulation thread ----------------------------------------------------------------

    def sample(self, simulation: Simulation) -> None:
        """Record the scope's values if a sample is due (call after every control period)."""
        t = simulation.time_s
        if t < self._next_sample_t:
            return
        self._follow_scope()
        values = self._scope.sample(simulation)
        with self._lock:
            self._samples.append((t, *values))
        self._next_sample_t = t + SCOPE_SAMPLE_S

    def clear(self) -> None:
        """Forget the history (the arm was reset: its clock restarted)."""
        with self._lock:
            self._samples.clear()
        self._next_sample_t = 0.0

    def mirror(self, samples: list[tuple[float, ...]]) -> None:
        """Hold ``samples`` (another tab's :attr:`samples`) in place of this scope's own: a
        following tab shows the scope it follows."""
        self._follow_scope()
        with self._lock:
            self._samples.clear()
            self._samples.extend(samples)

    def _follow_scope(self) -> None:
        """Take up the lesson's current scope if the settings changed it (another joint picked):
        the history is dropped and the chart set up anew at the next refresh."""
        if self._current_scope is None:
            return
        scope = self._current_scope()
        if scope != self._scope:
            with self._lock:
                self._scope = scope
                self._samples.clear()
                self._ranges = {}
                self._new_chart = True

    @property
    def samples(self) -> list[tuple[float, ...]]:
        """The samples held (time [s], then one value per series), oldest first (a copy)."""
        with self._lock:
            return list(self._samples)

    def refresh(self, now_s: float) -> bool:
        """Redraw if :data:`SCOPE_REFRESH_S` has passed since the last redraw (True if due)."""
        if now_s - self._last_refresh_s < SCOPE_REFRESH_S:
            return False
        self._last_refresh_s = now_s
        if self._new_chart:
            with self._gate.update() as is_open:
                if not is_open:
                    return False
                self._new_chart = False
                self._set_up_chart()
                self._last_rebuild_s = now_s
        samples = self.samples
        if len(samples) < 2:
            return True
        columns = np.asarray(samples, dtype=float).T
        columns[0] -= columns[0, -1]
        with self._gate.update() as is_open:
            if not is_open:
                return False
            if self._update_ranges(columns) or now_s - self._last_rebuild_s >= SCOPE_REBUILD_S:
                self.handle.scales = self._scales()
                self._last_rebuild_s = now_s
            # One compact array per series on the wire (rows of the transpose are strided views).
            self.handle.data = tuple(np.ascontiguousarray(column) for column in columns)
        return True

    def close(self) -> None:
        """The lesson is going: nothing more is drawn (the chart stays for the next one)."""
        self._gate.close()

    def _update_ranges(self, columns: np.ndarray) -> bool:
        changed = False
        for side in self._sides():
            rows = [k + 1 for k, s in enumerate(self._scope.series) if s.side == side]
            values = columns[rows] if rows else np.zeros((1, 1))
            finite = values[np.isfinite(values)]
            low, high = (
                (float(finite.min()), float(finite.max())) if finite.size else (math.nan,) * 2
            )
            current = self._ranges.get(side)
            new = axis_range(low, high, self._min_span(side), current)
            if new != current:
                self._ranges[side] = new
                changed = True
        return changed
