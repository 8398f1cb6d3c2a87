"""``lab.tuning.ultimate_gain``: the P-only gain search on textbook plants whose Ku and Tu are
known in closed form (see :mod:`tuning_plants`)."""

from __future__ import annotations

import pytest
from tuning_plants import PLANT_IDS, TEXTBOOK_PLANTS, percent_off, s

from lab.tuning import (
    TuningError,
    UltimateGainSearch,
    ultimate_gain_search,
)


@pytest.fixture(scope="module")
def cubic_search() -> UltimateGainSearch:
    return ultimate_gain_search(1 / (s + 1) ** 3, 1.0, 100.0)


@pytest.mark.parametrize(("name", "plant", "delay_s", "ku", "tu"), TEXTBOOK_PLANTS, ids=PLANT_IDS)
def test_ultimate_gain_search_lands_within_5_percent_of_ku_and_tu(
    cubic_search: UltimateGainSearch,
    name: str,
    plant: object,
    delay_s: float,
    ku: float,
    tu: float,
) -> None:
    result = (
        cubic_search
        if name == "1/(s+1)^3"
        else ultimate_gain_search(plant, 1.0, 100.0, delay_s=delay_s)
    )
    assert abs(percent_off(result.ku, ku)) < 5, (
        f"{name}: the search's Ku = {result.ku:.4g} should be within 5 % of {ku:.4g}"
    )
    assert abs(percent_off(result.tu, tu)) < 5, (
        f"{name}: the search's Tu = {result.tu:.4g} s should be within 5 % of {tu:.4g} s"
    )


def test_ultimate_gain_search_raises_kp_geometrically_then_brackets_ku(
    cubic_search: UltimateGainSearch,
) -> None:
    trials = cubic_search.trials
    first_growing = next(i for i, trial in enumerate(trials) if trial.grows)
    gains = [trial.kp for trial in trials[: first_growing + 1]]
    assert gains == pytest.approx([1.5**i for i in range(len(gains))]), (
        f"until an oscillation grows, each Kp is 1.5× the last: {gains}"
    )
    for trial in (t for t in trials if abs(t.kp / 8.0 - 1) > 0.01):  # sampling shifts Ku a hair
        assert (trial.kp < 8.0) == (trial.peak_ratio < 1.0), (
            f"below Ku = 8 the swings decay, above it they grow: Kp = {trial.kp:.4g} "
            f"gave a peak ratio {trial.peak_ratio:.4g} per cycle"
        )
    ratios = [trial.peak_ratio for trial in sorted(trials, key=lambda t: t.kp)]
    assert ratios == sorted(ratios), f"the peak ratio should rise with Kp: {ratios}"


def test_ultimate_gain_search_raises_when_p_control_never_oscillates() -> None:
    with pytest.raises(TuningError) as raised:
        ultimate_gain_search(1 / (s + 1), 1.0, 20.0, duration_s=5.0)
    message = str(raised.value)
    assert "no sustained oscillation up to kp_max = 20" in message, message
    assert "raise kp_max" in message, f"the message should say what to change: {message}"


def test_ultimate_gain_search_raises_when_kp_start_is_already_unstable() -> None:
    with pytest.raises(TuningError, match="kp_start = 20"):
        ultimate_gain_search(1 / (s + 1) ** 3, 20.0, 100.0, duration_s=10.0)


@pytest.mark.parametrize(
    ("args", "kwargs", "named"),
    [
        ((0.0, 10.0), {}, "kp_start = 0.0"),
        ((5.0, 2.0), {}, "kp_max = 2"),
        ((1.0, 10.0), {"growth": 1.0}, "growth = 1.0"),
        ((1.0, 10.0), {"step": 0.0}, "step = 0.0"),
        ((1.0, 10.0), {"ratio_tolerance": -0.1}, "ratio_tolerance = -0.1"),
    ],
)
def test_ultimate_gain_search_refuses_bad_arguments_naming_them(
    args: tuple[float, float], kwargs: dict[str, float], named: str
) -> None:
    with pytest.raises(TuningError) as raised:
        ultimate_gain_search(1 / (s + 1) ** 3, *args, **kwargs)  # type: ignore[arg-type]
    assert named in str(raised.value), f"the message should name {named!r}: {raised.value}"
