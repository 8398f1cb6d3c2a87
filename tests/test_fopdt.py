"""``lab.tuning.fopdt``: first-order-plus-dead-time fits by least squares and by the tangent
construction, against steps whose K, L and T are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.tuning import (
    FopdtModel,
    TuningError,
    fit_fopdt,
    ziegler_nichols_step,
)

T_GRID = np.arange(0.0, 15.0, 0.01)


@pytest.mark.parametrize("u_step", [0.5, -2.0])
def test_least_squares_reproduces_a_fopdt_step_within_5_percent(u_step: float) -> None:
    truth = FopdtModel(K=2.0, L=0.5, T=1.5)
    y = truth.response(T_GRID, u_step, step_time_s=1.0, y_initial=0.3)
    fit = fit_fopdt(T_GRID, y, u_step, step_time_s=1.0)
    assert fit.least_squares == pytest.approx(truth, rel=0.05), (
        f"least squares on an exact FOPDT step should give K, L, T = {tuple(truth)}; "
        f"got {tuple(fit.least_squares)}"
    )
    assert fit.y_initial == pytest.approx(0.3), "y0 is the mean before the step"
    assert ziegler_nichols_step(*fit.least_squares).gains.kp == pytest.approx(
        1.2 * 1.5 / (2 * 0.5), rel=0.05
    )


def test_the_tangent_construction_on_a_fopdt_step_is_within_2_percent() -> None:
    truth = FopdtModel(K=2.0, L=0.5, T=1.5)
    fit = fit_fopdt(T_GRID, truth.response(T_GRID), 1.0)
    assert fit.tangent == pytest.approx(truth, rel=0.02), (
        "on a true FOPDT the steepest tangent is at t = L and is exact but for the sampling: "
        f"expected {tuple(truth)} within 2 %, got {tuple(fit.tangent)}"
    )


def test_the_tangent_construction_on_an_overdamped_second_order_plant_gives_its_closed_form() -> (
    None
):
    """2/((s+1)(s+2)): y = 1 − 2e^{−t} + e^{−2t} is steepest at t = ln 2 (slope 1/2, y = 1/4), so
    the tangent gives L = ln 2 − 1/2 ≈ 0.193 s and T = 1/slope = 2 s. Least squares fits the
    curve instead (K ≈ 1.00, L ≈ 0.32 s, T ≈ 1.24 s here), with a smaller residual."""
    y = 1 - 2 * np.exp(-T_GRID) + np.exp(-2 * T_GRID)
    fit = fit_fopdt(T_GRID, y, 1.0)
    expected = (1.0, math.log(2) - 0.5, 2.0)
    assert tuple(fit.tangent) == pytest.approx(expected, rel=0.01), (
        f"the tangent construction should give K, L, T = {expected}; got {tuple(fit.tangent)}"
    )
    assert fit.rms_error_least_squares < fit.rms_error_tangent / 3, (
        "least squares minimises the residual the tangent only approximates: "
        f"rms {fit.rms_error_least_squares:.3g} vs {fit.rms_error_tangent:.3g}"
    )
    assert 0 < fit.least_squares.L < fit.least_squares.T, f"a plausible fit: {fit.least_squares}"


@pytest.mark.parametrize(
    ("t_s", "y", "u_step", "named"),
    [
        (T_GRID, np.ones(len(T_GRID)), 1.0, "did not move"),
        (T_GRID, FopdtModel(1, 1, 1).response(T_GRID), 0.0, "u_step = 0.0"),
        (T_GRID[:5], FopdtModel(1, 1, 1).response(T_GRID[:5]), 1.0, "5 samples after the step"),
        (T_GRID, FopdtModel(1, 1, 1).response(T_GRID)[:-1], 1.0, "one length"),
        (T_GRID[::-1], FopdtModel(1, 1, 1).response(T_GRID), 1.0, "not strictly increasing"),
        (T_GRID, np.full(len(T_GRID), np.nan), 1.0, "y is not finite at sample 0"),
    ],
)
def test_fit_fopdt_refuses_bad_input_naming_it(
    t_s: np.ndarray, y: np.ndarray, u_step: float, named: str
) -> None:
    with pytest.raises(TuningError) as raised:
        fit_fopdt(t_s, y, u_step)
    assert named in str(raised.value), f"the message should contain {named!r}: {raised.value}"
