"""Tests for lab.analysis.step_metrics: agreement with control.step_info, closed forms."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from lab.analysis import StepMetrics, step_metrics
from lab.errors import LabError

ZETAS = (0.1, 0.3, 0.7, 1.0, 2.0)


def second_order(zeta: float, wn: float = 2.0) -> ct.TransferFunction:
    """wn² / (s² + 2 ζ wn s + wn²): unit DC gain."""
    return ct.tf([wn**2], [1.0, 2.0 * zeta * wn, wn**2])


def first_order_step(tau_s: float, duration_s: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Samples of 1 - exp(-t/tau), the unit step response of 1 / (tau s + 1)."""
    t_s = np.linspace(0.0, duration_s, n)
    return t_s, 1.0 - np.exp(-t_s / tau_s)


def delayed_step(zeta: float, t_s: np.ndarray, step_time_s: float) -> np.ndarray:
    """Unit step response of second_order(zeta) starting at step_time_s, 0 before it."""
    after = t_s >= step_time_s
    _, response = ct.step_response(second_order(zeta), T=t_s[after] - step_time_s)
    y = np.zeros_like(t_s)
    y[after] = response
    return y


def assert_agrees_with_step_info(
    t_s: np.ndarray, y: np.ndarray, reference: float, step_time_s: float = 0.0
) -> StepMetrics:
    """Checks step_metrics against control.step_info on the step actually made."""
    metrics = step_metrics(t_s, y, reference, step_time_s=step_time_s)
    after = t_s >= step_time_s
    y_initial = y[after][0]
    info = ct.step_info(
        y[after] - y_initial, T=t_s[after] - step_time_s, yfinal=metrics.final_value - y_initial
    )
    dt_s = float(np.max(np.diff(t_s)))
    for ours, theirs, name in (
        (metrics.rise_time_s, info["RiseTime"], "rise time"),
        (metrics.settling_time_s, info["SettlingTime"], "settling time"),
        (metrics.peak_time_s, info["PeakTime"], "peak time"),
    ):
        assert abs(ours - theirs) <= dt_s, (
            f"{name} should match control.step_info within one sample ({dt_s:.4g} s): "
            f"ours {ours:.6g} s, step_info {theirs:.6g} s"
        )
    for ours, theirs, name in (
        (metrics.overshoot_pct, info["Overshoot"], "overshoot"),
        (metrics.undershoot_pct, info["Undershoot"], "undershoot"),
    ):
        assert ours == pytest.approx(theirs, rel=1e-6, abs=1e-9), (
            f"{name} should match control.step_info: ours {ours:.6g} %, step_info {theirs:.6g} %"
        )
    return metrics


@pytest.mark.parametrize("zeta", ZETAS)
def test_second_order_metrics_agree_with_step_info(zeta: float) -> None:
    t_s, y = ct.step_response(second_order(zeta))
    assert_agrees_with_step_info(np.asarray(t_s), np.asarray(y), reference=1.0)


def test_step_from_nonzero_start_after_a_delay_agrees_with_step_info() -> None:
    t_s = np.linspace(0.0, 12.0, 2401)
    step_time_s, start, target = 2.0, 0.5, 1.7
    y = start + (target - start) * delayed_step(0.3, t_s, step_time_s)
    metrics = assert_agrees_with_step_info(t_s, y, target, step_time_s=step_time_s)
    assert metrics.initial_value == pytest.approx(start), (
        f"the step starts from y = {start}, not {metrics.initial_value:.4g}"
    )


def test_samples_before_the_step_are_ignored() -> None:
    t_s = np.linspace(0.0, 12.0, 2401)
    step_time_s = 2.0
    y = delayed_step(0.7, t_s, step_time_s)
    clean = step_metrics(t_s, y, 1.0, step_time_s=step_time_s)
    y[t_s < step_time_s] = 50.0  # a wild spike before the step must not count as overshoot
    spiky = step_metrics(t_s, y, 1.0, step_time_s=step_time_s, y_initial=0.0)
    assert spiky == clean, "samples before step_time_s should not change any metric"


def test_negative_step_agrees_with_step_info_and_mirrors_the_positive_step() -> None:
    t_s, response = ct.step_response(second_order(0.3), T=np.linspace(0.0, 20.0, 4001))
    t_s, response = np.asarray(t_s), np.asarray(response)
    down = 2.0 - 3.0 * response  # from 2.0 down to -1.0
    metrics = assert_agrees_with_step_info(t_s, down, reference=-1.0)
    up = step_metrics(t_s, 3.0 * response, 3.0)
    assert metrics.step_size == pytest.approx(-3.0, rel=1e-3), "the step made is 2 → -1, i.e. -3"
    assert metrics.rise_time_s == up.rise_time_s, "a step down should rise as fast as a step up"
    assert metrics.overshoot_pct == pytest.approx(up.overshoot_pct, rel=1e-9), (
        f"overshoot below -1 should equal the mirrored overshoot: "
        f"{metrics.overshoot_pct:.4g} % vs {up.overshoot_pct:.4g} %"
    )
    assert metrics.overshoot_pct > 0, "a zeta = 0.3 step down passes below its target"


def test_noisy_response_agrees_with_step_info() -> None:
    t_s, response = ct.step_response(second_order(0.5), T=np.linspace(0.0, 15.0, 3001))
    noise = 0.002 * np.random.default_rng(7).standard_normal(len(t_s))
    assert_agrees_with_step_info(np.asarray(t_s), np.asarray(response) + noise, reference=1.0)


def test_first_order_metrics_agree_with_step_info() -> None:
    t_s, y = first_order_step(tau_s=0.5, duration_s=5.0, n=1001)
    assert_agrees_with_step_info(t_s, y, reference=1.0)


@pytest.mark.parametrize("zeta", (0.1, 0.3, 0.5, 0.7))
def test_second_order_overshoot_matches_closed_form(zeta: float) -> None:
    wn = 2.0
    t_s, y = ct.step_response(second_order(zeta, wn), T=np.linspace(0.0, 40.0 / (zeta * wn), 20001))
    expected_pct = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    metrics = step_metrics(np.asarray(t_s), np.asarray(y), 1.0)
    assert metrics.overshoot_pct == pytest.approx(expected_pct, rel=0.005), (
        f"zeta = {zeta}: overshoot should be 100·exp(-ζπ/√(1-ζ²)) = {expected_pct:.3f} %, "
        f"measured {metrics.overshoot_pct:.3f} %"
    )


def test_first_order_rise_time_is_tau_ln_9() -> None:
    tau_s, n = 0.5, 2001
    t_s, y = first_order_step(tau_s, duration_s=10 * tau_s, n=n)
    dt_s = t_s[1] - t_s[0]
    metrics = step_metrics(t_s, y, 1.0)
    expected_s = tau_s * math.log(9.0)
    assert abs(metrics.rise_time_s - expected_s) <= dt_s, (
        f"a first-order lag rises 10 %→90 % in tau·ln 9 = {expected_s:.4f} s; "
        f"measured {metrics.rise_time_s:.4f} s (sample period {dt_s:.4f} s)"
    )


def test_first_order_iae_is_tau_times_step() -> None:
    tau_s, step = 0.3, 2.5
    t_s, response = first_order_step(tau_s, duration_s=15 * tau_s, n=3001)
    metrics = step_metrics(t_s, step * response, step)
    assert metrics.iae == pytest.approx(tau_s * step, rel=0.01), (
        f"∫|r - y| dt of a first-order step is tau·step = {tau_s * step:.4f}; "
        f"measured {metrics.iae:.4f}"
    )


def test_response_settling_at_ninety_percent_has_steady_state_error_one_tenth() -> None:
    t_s, response = first_order_step(tau_s=0.2, duration_s=6.0, n=1201)
    metrics = step_metrics(t_s, 0.9 * response, 1.0)
    assert metrics.steady_state_error == pytest.approx(0.1, abs=1e-6), (
        f"y settles at 0.9 for a reference of 1.0, so the error should be 0.1, "
        f"not {metrics.steady_state_error:.6f}"
    )
    assert metrics.final_value == pytest.approx(0.9, abs=1e-6)


def test_final_value_averages_out_noise_in_the_last_samples() -> None:
    t_s, response = first_order_step(tau_s=0.2, duration_s=10.0, n=5001)
    noisy = response + 0.01 * np.random.default_rng(3).standard_normal(len(t_s))
    metrics = step_metrics(t_s, noisy, 1.0)
    # 250 samples in the last 5 %: the mean's standard error is 0.01 / √250 ≈ 0.0006.
    assert abs(metrics.final_value - 1.0) < 0.003, (
        f"the final value should be the mean of the last 5 %, close to 1.0 despite noise "
        f"of 0.01; got {metrics.final_value:.4f} (last sample {noisy[-1]:.4f})"
    )


def test_peak_abs_input_is_the_largest_magnitude_of_u() -> None:
    t_s, y = first_order_step(tau_s=0.5, duration_s=5.0, n=501)
    u = np.column_stack([np.sin(3.0 * t_s), -4.2 * np.exp(-t_s)])  # two joints' torques
    metrics = step_metrics(t_s, y, 1.0, u=u)
    assert metrics.peak_abs_input == pytest.approx(4.2), (
        f"peak |u| is 4.2 N·m (the second joint at t = 0), not {metrics.peak_abs_input:.4g}"
    )
    assert math.isnan(step_metrics(t_s, y, 1.0).peak_abs_input), "no u given: peak input is nan"


def test_undamped_oscillation_never_settles() -> None:
    t_s, y = ct.step_response(second_order(0.0), T=np.linspace(0.0, 20.0, 2001))
    metrics = step_metrics(np.asarray(t_s), np.asarray(y), 1.0)
    assert math.isnan(metrics.settling_time_s), (
        f"a zeta = 0 response oscillates forever; settling time should be nan, "
        f"not {metrics.settling_time_s:.4g} s"
    )


def test_zero_step_gives_nan_shape_metrics_but_measures_the_error() -> None:
    t_s = np.linspace(0.0, 2.0, 201)
    metrics = step_metrics(t_s, np.full_like(t_s, 0.4), 0.5)
    for name in ("rise_time_s", "overshoot_pct", "settling_time_s", "peak_time_s"):
        assert math.isnan(getattr(metrics, name)), f"with no step made, {name} should be nan"
    assert metrics.steady_state_error == pytest.approx(0.1), "y stays at 0.4 below 0.5: error 0.1"
    assert metrics.iae == pytest.approx(0.1 * 2.0), "|0.5 - 0.4| for 2 s integrates to 0.2"


def test_nan_in_y_raises_lab_error_naming_nan() -> None:
    t_s, y = first_order_step(tau_s=0.5, duration_s=5.0, n=501)
    y[300] = np.nan
    with pytest.raises(LabError, match=r"y contains NaN at sample 300 \(t = 3 s\)"):
        step_metrics(t_s, y, 1.0)


def test_mismatched_lengths_raise_lab_error_naming_the_shape() -> None:
    t_s, y = first_order_step(tau_s=0.5, duration_s=5.0, n=501)
    with pytest.raises(LabError, match=r"y has shape \(500,\); expected \(501,\)"):
        step_metrics(t_s, y[:-1], 1.0)


# -- settled: the values read from the final window are final ------------------------------------


def ringing_step(zeta: float, wn: float, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The closed-form unit step of wn² / (s² + 2 ζ wn s + wn²), ζ < 1, sampled at 1 kHz."""
    t_s = np.arange(0.0, duration_s, 0.001)
    wd = wn * math.sqrt(1 - zeta**2)
    phase = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t_s) * np.sin(wd * t_s + phase) / math.sqrt(1 - zeta**2)
    return t_s, y


def test_a_ringing_step_recorded_until_it_is_still_is_settled() -> None:
    zeta, wn = 0.12, 18.0  # the envelope e^(−ζ wn t) is 1e-9 of the step after 10 s
    t_s, y = ringing_step(zeta, wn, 10.0)
    metrics = step_metrics(t_s, y, 1.0)
    assert metrics.settled, (
        f"after {10 * zeta * wn:.0f} time constants of its envelope the step is still: settled"
    )


def test_a_step_cut_while_it_rings_inside_the_2_percent_band_is_not_settled() -> None:
    zeta, wn = 0.12, 18.0
    duration_s = 2.8  # the envelope, e^(−ζ wn t)/√(1 − ζ²), is 0.24 % of the step then
    t_s, y = ringing_step(zeta, wn, duration_s)
    envelope = math.exp(-zeta * wn * duration_s) / math.sqrt(1 - zeta**2)
    assert 0.002 < envelope < 0.02, "this case rings inside the 2 % band, beyond a tenth of it"
    metrics = step_metrics(t_s, y, 1.0)
    final_start_s = 0.95 * float(t_s[-1])
    assert metrics.settling_time_s < final_start_s, (
        "it has entered the 2 % band before the final window: the band alone calls it settled"
    )
    assert not metrics.settled, (
        f"it still rings by {envelope:.2%} of the step, more than a tenth of the 2 % band, so "
        f"the final value read from it is not final: not settled"
    )


def test_a_first_order_lag_cut_at_three_time_constants_is_not_settled() -> None:
    t_s, y = first_order_step(1.0, 3.0, 3001)  # 5 % of the step still to go
    metrics = step_metrics(t_s, y, 1.0)
    assert not metrics.settled, "a lag 5 % short of its final value has not settled"


def test_a_first_order_lag_recorded_for_twenty_time_constants_is_settled() -> None:
    t_s, y = first_order_step(0.5, 10.0, 10001)
    assert step_metrics(t_s, y, 1.0).settled, "e^(−20) of the step left to go: settled"


def test_undamped_oscillation_zero_step_and_not_measured_are_not_settled() -> None:
    t_s, y = ct.step_response(second_order(0.0), T=np.linspace(0.0, 20.0, 2001))
    assert not step_metrics(np.asarray(t_s), np.asarray(y), 1.0).settled, "ζ = 0 never settles"
    flat = np.linspace(0.0, 2.0, 201)
    assert not step_metrics(flat, np.full_like(flat, 0.4), 0.5).settled, "no step, nothing settled"
    assert not StepMetrics.not_measured().settled, "a run not measured has not settled"


def test_a_value_not_measured_reads_as_a_dash_not_nan() -> None:
    from lab.plots.step_response import value_text

    assert value_text(12.345, ".1f", "%") == "12.3 %"
    assert value_text(float("nan"), ".1f", "%") == "—"
    assert value_text(-0.00012, "+.4f", "rad") == "-0.0001 rad"
