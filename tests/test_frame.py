"""The tab frame's sizing: the window's CSS width from two canvas sizes in device pixels, and
the report panel's width from it. The canvas sizes are the ones Chromium reported (viser 1.1.1)
for the windows named, with the controls (380 px and their 4 px divider) docked."""

from __future__ import annotations

import pytest

from lab.server.frame import (
    CONTROL_PANEL_FOOTPRINT_PX,
    REPORT_PANEL_MAX_WIDTH_PX,
    REPORT_PANEL_WIDTH_PX,
    report_panel_width_px,
    window_width_px,
)


@pytest.mark.parametrize(
    ("window", "pixel_ratio", "full", "narrowed"),
    [
        (1366, 1.0, (1366, 768), (982, 768)),
        (1920, 1.0, (1920, 1080), (1536, 1080)),
        (1366, 2.0, (2732, 1536), (1964, 1536)),
        (1280, 1.5, (1920, 1080), (1344, 1080)),
    ],
)
def test_the_window_width_is_measured_in_css_pixels_whatever_the_pixel_ratio(
    window: int, pixel_ratio: float, full: tuple[int, int], narrowed: tuple[int, int]
) -> None:
    measured = window_width_px(full, narrowed, CONTROL_PANEL_FOOTPRINT_PX)
    assert measured == pytest.approx(window, abs=1.0), (
        f"a {window} px window at pixel ratio {pixel_ratio} measured as {measured}"
    )


def test_a_pixel_ratio_lowered_between_the_two_sizes_does_not_change_the_measure() -> None:
    # viser lowers the canvas resolution on a slow machine (to 0.75× here): same window.
    measured = window_width_px((1920, 1080), (1152, 810), CONTROL_PANEL_FOOTPRINT_PX)
    assert measured == pytest.approx(1920, abs=1.0)


@pytest.mark.parametrize(
    "narrowed",
    [(1366, 768), (1400, 768), (1360, 768), (0, 768), (982, 0), (float("nan"), 768)],
)
def test_a_canvas_not_narrowed_by_the_controls_measures_nothing(
    narrowed: tuple[float, float],
) -> None:
    assert window_width_px((1366, 768), narrowed, CONTROL_PANEL_FOOTPRINT_PX) is None


def test_the_report_panel_takes_forty_percent_of_the_window_within_its_limits() -> None:
    assert report_panel_width_px(1920) == 768
    assert report_panel_width_px(1366) == REPORT_PANEL_WIDTH_PX, "never narrower than 560 px"
    assert report_panel_width_px(3840) == REPORT_PANEL_MAX_WIDTH_PX, "never wider than 840 px"
    assert report_panel_width_px(None) == REPORT_PANEL_WIDTH_PX, "unknown window: 560 px"
