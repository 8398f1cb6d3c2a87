"""A figure built once and blitted looks as if it had been drawn in full."""

from __future__ import annotations

import gc
import weakref

import numpy as np
import pytest
from helpers import count_full_draws, differing_px
from matplotlib.figure import Figure

from lab.lesson import run_lesson
from lab.plots.render import BlittedFigure, figure_to_rgb, new_figure, register_blitter
from lessons import LESSONS

#: Pixels a blitted image may differ by from a full draw: where a curve crosses the axes' frame,
#: blitting draws the curve over the frame, a full draw the frame over the curve.
FRAME_CROSSING_PX = 40


def _figure() -> tuple[Figure, BlittedFigure, object, object]:
    figure = new_figure()
    figure.set_layout_engine(None)
    axes = figure.subplots()
    axes.set_xlim(0.0, 1.0)
    axes.set_ylim(-1.5, 1.5)
    axes.set_xlabel("time [s]")
    axes.grid(True)
    (line,) = axes.plot([], [], color="C1")
    text = axes.text(0.05, 0.9, "", transform=axes.transAxes)
    blitted = BlittedFigure(figure, [line, text])
    register_blitter(figure, blitted)
    return figure, blitted, line, text


def _full_draw(t: np.ndarray, y: np.ndarray, label: str, ylim: tuple[float, float]) -> np.ndarray:
    figure = new_figure()
    figure.set_layout_engine(None)
    axes = figure.subplots()
    axes.set_xlim(0.0, 1.0)
    axes.set_ylim(*ylim)
    axes.set_xlabel("time [s]")
    axes.grid(True)
    axes.plot(t, y, color="C1")
    axes.text(0.05, 0.9, label, transform=axes.transAxes)
    return figure_to_rgb(figure)


def test_a_blitted_update_is_a_full_draw_but_where_a_curve_crosses_the_frame_of_the_same_figure() -> (
    None
):
    figure, blitted, line, text = _figure()
    t = np.linspace(0.0, 1.0, 200)
    for k, frequency in enumerate((1.0, 2.0, 3.0)):
        line.set_data(t, np.sin(2 * np.pi * frequency * t))  # type: ignore[attr-defined]
        text.set_text(f"f = {frequency:g} Hz")  # type: ignore[attr-defined]
        image = figure_to_rgb(figure)
        expected = _full_draw(
            t, np.sin(2 * np.pi * frequency * t), f"f = {frequency:g} Hz", (-1.5, 1.5)
        )
        differing = differing_px(image, expected)
        assert differing <= FRAME_CROSSING_PX, f"update {k}: {differing} px differ from a full draw"


def test_the_background_is_drawn_again_only_when_the_view_changes() -> None:
    figure, blitted, line, _ = _figure()
    draws = count_full_draws(figure)
    t = np.linspace(0.0, 1.0, 50)
    for amplitude in (0.5, 0.8, 1.0):
        line.set_data(t, amplitude * t)  # type: ignore[attr-defined]
        figure_to_rgb(figure)
    assert len(draws) == 1, "one background for three runs in the same view"
    figure.axes[0].set_ylim(-3.0, 3.0)
    blitted.view = (-3.0, 3.0)
    image = figure_to_rgb(figure)
    assert len(draws) == 2, "a new view draws its background once"
    assert differing_px(image, _full_draw(t, 1.0 * t, "", (-3.0, 3.0))) <= FRAME_CROSSING_PX


@pytest.mark.parametrize("name", list(LESSONS))
def test_a_report_figure_that_is_dropped_is_freed_with_its_artists_and_background(
    name: str,
) -> None:
    lesson = LESSONS[name]
    run = run_lesson(lesson, lesson.params_type())
    figure = new_figure()
    lesson.draw_report(figure, run)  # builds its artists, may register a blitter
    figure_to_rgb(figure)  # keeps a background
    dropped = weakref.ref(figure)
    del figure
    gc.collect()
    assert dropped() is None, f"{name}: a download's figure must not outlive its download"
