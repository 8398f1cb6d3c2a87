"""The Bode and Nyquist charts draw what they claim: units on every axis, the margins where
they are read, measured points split by coherence, the −1 point."""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.collections import LineCollection

from lab.analysis.chirp import FrequencyResponseEstimate
from lab.analysis.frequency_response import LoopModel, PidModel, joint_model, loop_margins
from lab.controllers.pid import PidGains
from lab.plots import figure_to_rgb, new_figure
from lab.plots.bode import (
    BodeCurve,
    bode_layout,
    draw_bode_figure,
    draw_nyquist,
    heading,
    unwrapped_phase_deg,
)
from lab.tuning import JointPlant

LOOP = LoopModel(
    joint_model(JointPlant(0.5, 0.01, 0.005)), PidModel(PidGains(40.0, 20.0, 2.0), 50.0)
)
MARGINS = loop_margins(LOOP)
GRID_HZ = np.geomspace(0.05, 200.0, 400)
CURVE = BodeCurve(GRID_HZ, LOOP.open_loop(2 * np.pi * GRID_HZ), "model")


def measured(good: list[bool]) -> FrequencyResponseEstimate:
    """The model's own values at a few frequencies, some flagged poor."""
    f = np.geomspace(1.0, 100.0, len(good))
    values = LOOP.open_loop(2 * np.pi * f)
    nan = np.full(len(f), np.nan, dtype=complex)
    coherence = np.where(good, 0.99, 0.5)
    return FrequencyResponseEstimate(f, values, nan, nan, nan, coherence, np.ones(len(f), bool))


@pytest.fixture(scope="module")
def bode():  # type: ignore[no-untyped-def]
    figure = new_figure()
    magnitude, phase = draw_bode_figure(
        figure, [CURVE], MARGINS, measured([True, True, False, True, False]), title="L"
    )
    return figure, magnitude, phase


def test_the_bode_axes_are_labelled_with_units_on_a_log_frequency_axis(bode) -> None:  # type: ignore[no-untyped-def]
    figure, magnitude, phase = bode
    assert magnitude.get_ylabel() == "magnitude [dB]"
    assert phase.get_ylabel() == "phase [deg]"
    assert phase.get_xlabel() == "frequency [Hz]"
    assert magnitude.get_xscale() == "log" and phase.get_xscale() == "log"
    assert figure_to_rgb(figure).shape == (500, 800, 3), "rasterised at the report size"


def bar(axes, x: float) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """The (low, high) of the vertical bar drawn at x."""
    for collection in axes.collections:
        if isinstance(collection, LineCollection):
            (x0, y0), (x1, y1) = collection.get_segments()[0]
            if math.isclose(x0, x, rel_tol=1e-9):
                return min(y0, y1), max(y0, y1)
    raise AssertionError(f"no bar at {x:.4g} Hz")


def test_the_gain_margin_is_a_bar_from_the_curve_to_0_db_at_the_phase_crossover(bode) -> None:  # type: ignore[no-untyped-def]
    _, magnitude, _ = bode
    low, high = bar(magnitude, MARGINS.phase_crossover_hz)
    gain_db = 20 * math.log10(abs(LOOP.open_loop(np.array([MARGINS.phase_crossover_rad_s]))[0]))
    assert (low, high) == pytest.approx((gain_db, 0.0), abs=1e-6)
    texts = " ".join(t.get_text() for t in magnitude.texts)
    assert f"GM {MARGINS.gain_margin_db:.1f} dB" in texts, texts


def test_the_phase_margin_is_a_bar_from_minus_180_to_the_curve_at_the_gain_crossover(bode) -> None:  # type: ignore[no-untyped-def]
    _, _, phase = bode
    low, high = bar(phase, MARGINS.gain_crossover_hz)
    assert high - low == pytest.approx(MARGINS.phase_margin_deg, abs=1e-6)
    wrapped = (low + 360) % 360 - 180  # 0 when low ≡ −180° (mod 360°)
    assert wrapped == pytest.approx(0.0, abs=1e-3), f"the bar starts at {low}°"
    texts = " ".join(t.get_text() for t in phase.texts)
    assert f"PM {MARGINS.phase_margin_deg:.1f}°" in texts, texts


def test_measured_points_are_split_by_coherence_and_sit_on_the_models_phase_branch(bode) -> None:  # type: ignore[no-untyped-def]
    _, magnitude, phase = bode
    lines = {line.get_label(): line for line in phase.lines}
    good, poor = lines["chirp (good)"], lines["chirp (flagged)"]
    assert len(good.get_xdata()) == 3 and len(poor.get_xdata()) == 2
    assert good.get_markerfacecolor() != "none" and poor.get_markerfacecolor() == "none"
    model = np.interp(
        np.log(good.get_xdata()), np.log(GRID_HZ), unwrapped_phase_deg(CURVE.response)
    )
    assert np.allclose(good.get_ydata(), model, atol=1.0), "the points are the model's values"
    assert "chirp (good)" in {line.get_label() for line in magnitude.lines}


def test_the_unwrapped_phase_starts_between_minus_360_and_0_degrees() -> None:
    phase = unwrapped_phase_deg(np.exp(1j * np.linspace(0.5, -8.0, 50)))
    assert -360 < phase[0] <= 0 and np.all(np.abs(np.diff(phase)) < 180)


def test_the_nyquist_chart_marks_the_minus_1_point_with_labelled_axes() -> None:
    figure = new_figure()
    axes = figure.subplots()
    draw_nyquist(axes, CURVE.response, measured([True, False]))
    minus_one = [line for line in axes.lines if line.get_label() == "−1"]
    assert len(minus_one) == 1 and np.asarray(minus_one[0].get_xydata()).tolist() == [[-1.0, 0.0]]
    assert axes.get_xlabel() == "Re L" and axes.get_ylabel() == "Im L"
    labels = {line.get_label() for line in axes.lines}
    assert {"model L(jω)", "chirp (good)", "chirp (flagged)"} <= labels
    assert figure_to_rgb(figure).shape == (500, 800, 3)


def test_the_layout_gives_a_figure_its_axes_back_emptied_when_drawn_again() -> None:
    figure = new_figure()
    first = bode_layout(figure, "step")
    first["step"].plot([0, 1], [0, 1])
    heading(first["magnitude"], "old")
    again = bode_layout(figure, "step")
    assert again == first and len(figure.axes) == 3, "the same three axes"
    assert not again["step"].lines and not again["magnitude"].texts, "emptied"
    assert set(bode_layout(figure, "nyquist")) == {"magnitude", "phase", "nyquist"}
