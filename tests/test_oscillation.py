"""``lab.tuning.oscillation``: decay and growth ratios and the measured oscillation of signals
whose period, mean and amplitude are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.tuning import (
    decay_ratio,
    growth_ratio,
)
from lab.tuning.oscillation import measure_oscillation


def test_decay_ratio_of_a_damped_sinusoid_is_its_decay_per_period() -> None:
    sigma, omega = 0.3, 2.0
    t = np.arange(0.0, 30.0, 0.001)
    y = 1.0 - np.exp(-sigma * t) * np.cos(omega * t)
    expected = math.exp(-sigma * 2 * math.pi / omega)
    assert decay_ratio(y, 1.0, 0.0) == pytest.approx(expected, rel=1e-3), (
        f"successive overshoots of 1 − e^(−σt) cos ωt shrink by e^(−2πσ/ω) = {expected:.4f}"
    )
    assert math.isnan(decay_ratio(1 - np.exp(-t), 1.0, 0.0)), "no overshoot: no decay ratio"


@pytest.mark.parametrize("sigma", [-0.2, 0.0, 0.15])
def test_growth_ratio_of_an_exponential_sinusoid_about_an_offset(sigma: float) -> None:
    omega = 3.0
    t = np.arange(0.0, 20.0, 0.001)
    y = 0.7 + np.exp(sigma * t) * np.sin(omega * t)
    measured = growth_ratio(t, y)
    expected = math.exp(sigma * 2 * math.pi / omega)
    assert measured.ratio == pytest.approx(expected, rel=1e-3), (
        f"swings of e^(σt) sin ωt grow by e^(2πσ/ω) = {expected:.4f} per cycle, got {measured.ratio:.4f}"
    )
    assert measured.period_s == pytest.approx(2 * math.pi / omega, rel=1e-3), "period 2π/ω"


def test_measure_oscillation_of_a_sine() -> None:
    t = np.arange(0.0, 10.0, 0.001)
    y = 0.2 + 0.5 * np.sin(2 * math.pi * t / 1.25)
    oscillation = measure_oscillation(t, y, cycles=4)
    assert oscillation is not None, "a sine crosses its mean"
    got = (
        oscillation.period_s,
        oscillation.mean,
        oscillation.peak_amplitude,
        oscillation.first_harmonic_amplitude,
    )
    assert got == pytest.approx((1.25, 0.2, 0.5, 0.5), rel=1e-4, abs=1e-6), (
        f"0.2 + 0.5 sin(2πt/1.25): period 1.25 s, mean 0.2, amplitude 0.5 (both ways); got {got}"
    )
    assert oscillation.cycles == 4 and oscillation.period_spread < 1e-6
