"""``lab.tuning.relay``: the Åström–Hägglund relay experiment on textbook plants whose Ku and Tu
are known in closed form (see :mod:`tuning_plants`)."""

from __future__ import annotations

import math

import control
import pytest
from tuning_plants import LOADED_JOINT, PLANT_IDS, TEXTBOOK_PLANTS, percent_off, s

from lab.tuning import (
    RelayResult,
    TuningError,
    relay_experiment,
)


@pytest.fixture(scope="module")
def textbook_relays() -> dict[str, RelayResult]:
    return {
        name: relay_experiment(plant, 1.0, delay_s=delay_s)
        for name, plant, delay_s, _, _ in TEXTBOOK_PLANTS
    }


@pytest.mark.parametrize(("name", "plant", "delay_s", "ku", "tu"), TEXTBOOK_PLANTS, ids=PLANT_IDS)
def test_relay_lands_within_10_percent_of_ku_and_5_percent_of_tu(
    textbook_relays: dict[str, RelayResult],
    name: str,
    plant: object,
    delay_s: float,
    ku: float,
    tu: float,
) -> None:
    """The describing function keeps only the first harmonic, so the relay's Ku is a few per
    cent off (−3 % on 1/(s+1)³, +3 % on e^{-s}/(s+1)) and its Tu 2–4 %."""
    result = textbook_relays[name]
    assert abs(percent_off(result.ku, ku)) < 10, (
        f"{name}: relay Ku = {result.ku:.4g} should be within 10 % of {ku:.4g} "
        f"({percent_off(result.ku, ku):+.1f} %)"
    )
    assert abs(percent_off(result.tu, tu)) < 5, (
        f"{name}: relay Tu = {result.tu:.4g} s should be within 5 % of {tu:.4g} s "
        f"({percent_off(result.tu, tu):+.1f} %)"
    )


def test_relay_ku_is_the_describing_function_formula(
    textbook_relays: dict[str, RelayResult],
) -> None:
    for name, result in textbook_relays.items():
        d, a = result.relay_amplitude, result.amplitude
        assert result.ku == pytest.approx(4 * d / (math.pi * a), rel=1e-12), (
            f"{name}: Ku = 4d/(πa) with d = {d}, a = {a:.6g}"
        )
        assert result.ku_peak == pytest.approx(4 * d / (math.pi * result.peak_amplitude)), name
    hysteresis = relay_experiment(1 / (s + 1) ** 3, 1.0, 0.003)
    a, epsilon = hysteresis.amplitude, hysteresis.hysteresis
    assert hysteresis.ku == pytest.approx(
        4 / (math.pi * math.sqrt(a**2 - epsilon**2)), rel=1e-12
    ), "with hysteresis ε the estimate is Ku = 4d / (π √(a² − ε²))"


def test_the_peak_amplitude_reads_ku_low_where_the_output_is_not_sinusoidal(
    textbook_relays: dict[str, RelayResult],
) -> None:
    result = textbook_relays["e^-s/(s+1)"]
    ku = TEXTBOOK_PLANTS[2][3]
    assert percent_off(result.ku_peak, ku) < -8 < percent_off(result.ku, ku), (
        "on e^-s/(s+1) the output is nearly a triangle wave: Ku from its peak should be > 8 % low "
        f"({percent_off(result.ku_peak, ku):+.1f} %), from its first harmonic much closer "
        f"({percent_off(result.ku, ku):+.1f} %)"
    )


def test_the_relay_limit_cycle_scales_with_the_amplitude_on_a_linear_plant(
    textbook_relays: dict[str, RelayResult],
) -> None:
    single = textbook_relays["1/(s+1)^3"]
    double = relay_experiment(1 / (s + 1) ** 3, 2.0)
    assert double.amplitude == pytest.approx(2 * single.amplitude, rel=1e-9), (
        "a linear plant's limit cycle doubles with d"
    )
    assert (double.ku, double.tu) == pytest.approx((single.ku, single.tu), rel=1e-9), (
        "so Ku and Tu do not depend on d"
    )


def test_hysteresis_slows_the_limit_cycle_and_lowers_ku(
    textbook_relays: dict[str, RelayResult],
) -> None:
    plain = textbook_relays["1/(s+1)^3"]
    results = [relay_experiment(1 / (s + 1) ** 3, 1.0, epsilon) for epsilon in (0.002, 0.005)]
    periods = [plain.tu, *(r.tu for r in results)]
    gains = [plain.ku, *(r.ku for r in results)]
    assert periods == sorted(periods) and gains == sorted(gains, reverse=True), (
        "hysteresis finds a point past −180°: the period should grow and Ku drop as ε rises; "
        f"Tu = {[round(p, 4) for p in periods]} s, Ku = {[round(k, 4) for k in gains]}"
    )


def test_a_relay_on_a_first_order_lag_chatters_and_is_refused() -> None:
    with pytest.raises(TuningError) as raised:
        relay_experiment(1 / (s + 1), 1.0, duration_s=5.0)
    message = str(raised.value)
    assert "chatters at the sample rate" in message and "d = 1" in message, message
    assert "add delay or lag" in message, f"the message should say what to change: {message}"


def test_a_relay_whose_cycle_stays_inside_its_hysteresis_is_refused() -> None:
    with pytest.raises(TuningError, match="inside the hysteresis band"):
        relay_experiment(1 / (s + 1), 1.0, 0.05, duration_s=5.0)


def test_a_relay_that_never_switches_names_what_was_tried_and_what_to_change() -> None:
    with pytest.raises(TuningError) as raised:
        relay_experiment(0.1 / (s + 1) ** 3, 1.0, 0.5, duration_s=20.0)
    message = str(raised.value)
    for part in ("no limit cycle after 20 s", "d = 1", "ε = 0.5", "raise the amplitude"):
        assert part in message, f"the message should contain {part!r}: {message}"


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [
        ({"plant": 1 / (s + 1) ** 3, "amplitude": 0.0}, "amplitude = 0.0"),
        ({"plant": 1 / (s + 1) ** 3, "amplitude": 1.0, "hysteresis": -0.1}, "hysteresis = -0.1"),
        ({"plant": 1 / (s + 1) ** 3, "amplitude": 1.0, "cycles": 0}, "cycles = 0"),
        ({"plant": 1 / (s + 1) ** 3, "amplitude": 1.0, "dt_s": 0.0}, "dt_s = 0.0"),
        (
            {"plant": 1 / (s + 1), "amplitude": 1.0, "delay_s": 0.0125, "dt_s": 0.01},
            "delay_s = 0.0125",
        ),
        ({"plant": "1/(s+1)", "amplitude": 1.0}, "plant is a str"),
        ({"plant": control.tf([1], [1, 1], 0.1), "amplitude": 1.0}, "discrete-time"),
        ({"plant": (s + 2) / (s + 1), "amplitude": 1.0}, "direct feedthrough D = 1"),
        ({"plant": control.rss(2, 2, 1), "amplitude": 1.0}, "2 outputs"),
        ({"plant": LOADED_JOINT, "amplitude": 0.1, "delay_s": 0.01}, "delay_s = 0.01"),
        ({"plant": LOADED_JOINT, "amplitude": 0.1, "dt_s": 0.0015}, "dt_s = 0.0015"),
    ],
)
def test_the_relay_refuses_bad_arguments_naming_them(kwargs: dict[str, object], named: str) -> None:
    with pytest.raises(TuningError) as raised:
        relay_experiment(**kwargs)  # type: ignore[arg-type]
    assert named in str(raised.value), f"the message should name {named!r}: {raised.value}"
