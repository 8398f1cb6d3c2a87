"""The min–max envelope that thins a report's long traces: every bucket's extremes kept, in
time order, and the picture at the axes' resolution what the full trace draws."""

from __future__ import annotations

import numpy as np

from lab.plots.envelope import min_max_envelope
from lab.plots.render import figure_to_rgb, new_figure


def chattering_trace() -> tuple[np.ndarray, np.ndarray]:
    """6 s at 1 kHz: a slow wave, a band of chattering from 2 s and one spike at 4.321 s."""
    t = np.arange(6000) * 0.001
    y = np.sin(2 * np.pi * 0.5 * t) + np.where(t > 2.0, 0.2 * (-1.0) ** np.arange(6000), 0.0)
    y[4321] = 3.0
    return t, y


def test_every_buckets_extremes_are_kept_in_time_order() -> None:
    t, y = chattering_trace()
    t_thin, y_thin = min_max_envelope(t, y, 1000)
    assert len(y_thin) <= 1000 + 2 and np.all(np.diff(t_thin) >= 0)
    assert y_thin.max() == y.max() == 3.0 and y_thin.min() == y.min()
    size = -(-len(y) // 500)
    for start in range(0, len(y), size):
        bucket = y[start : start + size]
        inside = (t_thin >= t[start]) & (t_thin <= t[min(start + size, len(y)) - 1])
        assert set(y_thin[inside]) == {bucket.min(), bucket.max()}, f"bucket at {start}"
    np.testing.assert_array_equal(np.interp(t_thin, t, y), y_thin), "samples of the trace itself"


def test_a_short_trace_is_kept_as_it_is() -> None:
    t, y = np.arange(5.0), np.arange(5.0) ** 2
    t_thin, y_thin = min_max_envelope(t, y, 10)
    np.testing.assert_array_equal(y_thin, y)
    np.testing.assert_array_equal(t_thin, t)


def test_the_thinned_trace_draws_the_picture_of_the_full_one() -> None:
    t, y = chattering_trace()
    images = []
    for thinned in (False, True):
        figure = new_figure()
        axes = figure.add_subplot()
        axes.plot(*(min_max_envelope(t, y) if thinned else (t, y)), color="k", linewidth=1.0)
        axes.set_xlim(0, 6)
        axes.set_ylim(-1.5, 3.2)
        images.append(figure_to_rgb(figure).astype(int))
    dark = [np.any(image < 128, axis=2) for image in images]
    differing = np.count_nonzero(dark[0] != dark[1])
    # Measured 2.6 %: anti-aliased edges of the chattering band, where a column's few drawn
    # segments shade a pixel a little differently from its many.
    assert differing < 0.05 * np.count_nonzero(dark[0]), f"{differing} of {dark[0].sum()} px"
