"""The live scope as the server sends it: what reaches the page's chart, and when."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import numpy as np

from lab.lesson import JOINT_SCOPE
from lab.server.panels.scope import SCOPE_REBUILD_S, SCOPE_REFRESH_S, ScopePanel, axis_range


class _Chart:
    """A chart handle that records every property the server assigns."""

    sent: list[str]
    scales: dict[str, Any]

    def __init__(self) -> None:
        object.__setattr__(self, "sent", [])

    def __setattr__(self, name: str, value: Any) -> None:
        self.sent.append(name)
        object.__setattr__(self, name, value)


class _Client:
    @contextlib.contextmanager
    def atomic(self) -> Iterator[None]:
        yield


class _Simulation:
    """Just what the joint scope samples: a joint holding still at 0.5 rad with 3 N·m."""

    def __init__(self) -> None:
        self.time_s = 0.0
        self.qpos_index = slice(0, 1)
        self.tau_nm = np.array([3.0])

        class _Data:
            qpos = np.array([0.5])

        class _Reference:
            def position_rad(self, t_s: float) -> np.ndarray:
                return np.array([0.5])

        self.data = _Data()
        self.reference = _Reference()


def _steady_scope(seconds: float) -> tuple[ScopePanel, _Chart]:
    chart = _Chart()
    panel = ScopePanel(_Client(), chart, JOINT_SCOPE)  # type: ignore[arg-type]
    simulation = _Simulation()
    for k in range(int(seconds / SCOPE_REFRESH_S)):
        simulation.time_s = k * SCOPE_REFRESH_S
        panel.sample(simulation)  # type: ignore[arg-type]
        panel.refresh(simulation.time_s)
    return panel, chart


def test_steady_data_still_sends_the_scales_again_so_a_chart_built_too_early_gets_its_ticks() -> (
    None
):
    _, chart = _steady_scope(4 * SCOPE_REBUILD_S)
    refreshes = chart.sent.count("data")
    sends = chart.sent.count("scales") - 1  # the first is the set-up
    assert refreshes > 30, "the data went out at the refresh rate"
    # Once when the data first arrives, then once per rebuild period, never every refresh.
    assert 4 <= sends <= 6, f"the scales were sent {sends} times in {4 * SCOPE_REBUILD_S} s"


def test_the_axes_keep_a_steady_signal_at_its_minimum_span_and_not_blown_up() -> None:
    panel, chart = _steady_scope(2.0)
    low, high = chart.scales["left"]["range"]
    assert high - low >= JOINT_SCOPE.left_min_span
    assert low <= np.degrees(0.5) <= high
    assert chart.scales["x"]["range"] == (-6.0, 0.0)


def test_an_axis_holds_while_its_data_fits_and_fills_it_and_moves_when_the_data_leaves() -> None:
    current = axis_range(0.0, 10.0, 1.0, None)
    assert current[0] <= 0.0 and current[1] >= 10.0
    assert axis_range(2.0, 9.0, 1.0, current) == current, "the data still fills the axis"
    moved = axis_range(20.0, 30.0, 1.0, current)
    assert moved[0] <= 20.0 and moved[1] >= 30.0
    narrowed = axis_range(5.0, 5.1, 1.0, current)
    assert narrowed[1] - narrowed[0] < (current[1] - current[0]) / 2, "a shrunken signal narrows"
    assert narrowed[1] - narrowed[0] >= 1.0, "but not below the minimum span"
