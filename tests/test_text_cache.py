"""The report canvas pastes each text's recorded glyphs instead of rasterising them again, and its
images are the same, pixel for pixel, as matplotlib's own Agg canvas draws."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from lab.lesson import run_lesson
from lab.parameters import param_specs
from lab.plots import text_cache
from lab.plots.render import all_artists_drawn, new_figure
from lab.plots.text_cache import TextCachingCanvasAgg, TextCachingRendererAgg
from lessons import LESSONS


def _full_draw(figure: Figure) -> np.ndarray:
    with all_artists_drawn(figure):
        figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba()).copy()  # type: ignore[attr-defined]


def _other_params(lesson: Any) -> Any:
    """The lesson's defaults with its first numeric parameter moved to 70 % of its range."""
    params = lesson.params_type()
    spec = next(s for s in param_specs(lesson.params_type) if s.kind == "float")
    value = spec.low + 0.7 * (spec.high - spec.low)
    return dataclasses.replace(params, **{spec.name: round(value) if spec.whole else value})


@pytest.mark.parametrize("name", list(LESSONS))
def test_a_lessons_report_on_the_caching_canvas_equals_matplotlibs_own_draw(name: str) -> None:
    lesson = LESSONS[name]
    runs = [run_lesson(lesson, lesson.params_type()), run_lesson(lesson, _other_params(lesson))]
    cached, plain = new_figure(), new_figure()
    FigureCanvasAgg(plain)
    assert isinstance(cached.canvas, TextCachingCanvasAgg)
    # Drawn twice (the second draw pastes what the first recorded), then after another run
    # whose texts partly sit elsewhere: every image is matplotlib's.
    for run, draws in zip(runs, (2, 1), strict=True):
        lesson.draw_report(cached, run)
        lesson.draw_report(plain, run)
        expected = _full_draw(plain)
        for _ in range(draws):
            assert np.array_equal(_full_draw(cached), expected)


def _figure_with(texts: list[tuple[str, str]], canvas_type: type = TextCachingCanvasAgg) -> Figure:
    figure = Figure(figsize=(3, 1), dpi=100)
    canvas_type(figure)
    for k, (text, color) in enumerate(texts):
        figure.text(0.05, 0.1 + 0.3 * k, text, color=color, fontsize=11)
    return figure


def test_one_recording_serves_a_text_drawn_in_another_colour() -> None:
    figure = _figure_with([("settling 0.42 s", "black")])
    _full_draw(figure)
    figure.texts[0].set_color("red")
    red = _full_draw(figure)
    expected = _full_draw(_figure_with([("settling 0.42 s", "red")], FigureCanvasAgg))
    assert np.array_equal(red, expected)
    assert np.any((red[..., 0] > 200) & (red[..., 1] < 80))  # it is red, not the black recorded


def test_mathtext_is_drawn_as_matplotlib_draws_it_and_not_recorded() -> None:
    texts = [(r"$\omega_n = 4\,$rad/s", "black"), ("plain", "blue")]
    figure = _figure_with(texts)
    for _ in range(2):
        assert np.array_equal(_full_draw(figure), _full_draw(_figure_with(texts, FigureCanvasAgg)))
    renderer = figure.canvas.get_renderer()
    assert isinstance(renderer, TextCachingRendererAgg)
    assert [key[0] for key in renderer._texts] == ["plain"]


def test_the_cache_starts_afresh_past_its_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(text_cache, "MAX_CACHED_TEXTS", 3)
    figure = _figure_with([("a", "black"), ("b", "black"), ("c", "black")])
    _full_draw(figure)
    renderer = figure.canvas.get_renderer()
    assert len(renderer._texts) == 3
    figure.texts[0].set_text("d")
    image = _full_draw(figure)
    assert len(renderer._texts) <= 3
    expected = _figure_with([("d", "black"), ("b", "black"), ("c", "black")], FigureCanvasAgg)
    assert np.array_equal(image, _full_draw(expected))
