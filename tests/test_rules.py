"""``lab.tuning.rules``: the tuning tables (Ziegler–Nichols, Tyreus–Luyben, Cohen–Coon) against
their published formulas, and their refusals of bad input."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from lab.tuning import (
    ControllerType,
    PidTuning,
    TuningError,
    cohen_coon,
    tyreus_luyben,
    ziegler_nichols,
    ziegler_nichols_step,
)

KU, TU = 8.0, 3.6


@pytest.mark.parametrize(
    ("controller", "kp", "ti", "td"),
    [
        ("p", 0.5 * KU, math.inf, 0.0),
        ("pi", 0.45 * KU, TU / 1.2, 0.0),
        ("pid", 0.6 * KU, TU / 2, TU / 8),
    ],
)
def test_ziegler_nichols_table_matches_the_closed_loop_formulas(
    controller: ControllerType, kp: float, ti: float, td: float
) -> None:
    tuning = ziegler_nichols(KU, TU, controller)
    assert (tuning.gains.kp, tuning.ti_s, tuning.td_s) == pytest.approx((kp, ti, td), rel=1e-15), (
        f"ZN {controller.upper()} with Ku = {KU}, Tu = {TU} s should give Kp = {kp:g}, "
        f"Ti = {ti:g} s, Td = {td:g} s; got {tuning}"
    )
    assert (tuning.rule, tuning.controller) == ("ziegler_nichols", controller)


@pytest.mark.parametrize(("controller", "td"), [("pi", 0.0), ("pid", TU / 6.3)], ids=["pi", "pid"])
def test_tyreus_luyben_table_matches_its_formulas(controller: ControllerType, td: float) -> None:
    tuning = tyreus_luyben(KU, TU, controller)
    expected = (KU / 3.2, 2.2 * TU, td)
    assert (tuning.gains.kp, tuning.ti_s, tuning.td_s) == pytest.approx(expected, rel=1e-15), (
        f"TL {controller.upper()} should give Kp = Ku/3.2, Ti = 2.2 Tu, Td = {td:g} s; got {tuning}"
    )


K_PLANT, L_PLANT, T_PLANT = 2.0, 1.0, 4.0  # r = L/T = 0.25


@pytest.mark.parametrize(
    ("controller", "kp", "ti", "td"),
    [
        ("p", 4.0 / 2.0, math.inf, 0.0),  # T/(K L) = 2
        ("pi", 0.9 * 2.0, 1.0 / 0.3, 0.0),
        ("pid", 1.2 * 2.0, 2.0, 0.5),
    ],
)
def test_ziegler_nichols_step_table_matches_the_reaction_curve_formulas(
    controller: ControllerType, kp: float, ti: float, td: float
) -> None:
    tuning = ziegler_nichols_step(K_PLANT, L_PLANT, T_PLANT, controller)
    assert (tuning.gains.kp, tuning.ti_s, tuning.td_s) == pytest.approx((kp, ti, td), rel=1e-15), (
        f"ZN step-response {controller.upper()} for K = 2, L = 1 s, T = 4 s should give "
        f"Kp = {kp:g}, Ti = {ti:g} s, Td = {td:g} s; got {tuning}"
    )


@pytest.mark.parametrize(
    ("controller", "kp", "ti", "td"),
    [
        # Worked by hand for K = 2, L = 1, T = 4 (r = 0.25, (1/K)(T/L) = 2):
        ("p", 2 * (1 + 0.25 / 3), math.inf, 0.0),  # 2.16667
        ("pi", 2 * (0.9 + 0.25 / 12), 30.75 / 14.0, 0.0),  # 1.84167, Ti = 2.19643
        ("pid", 2 * (4 / 3 + 0.25 / 4), 33.5 / 15.0, 4 / 11.5),  # 2.79167, 2.23333, 0.347826
    ],
)
def test_cohen_coon_table_matches_the_textbook_formulas_in_r(
    controller: ControllerType, kp: float, ti: float, td: float
) -> None:
    tuning = cohen_coon(K_PLANT, L_PLANT, T_PLANT, controller)
    assert (tuning.gains.kp, tuning.ti_s, tuning.td_s) == pytest.approx((kp, ti, td), rel=1e-12), (
        f"Cohen–Coon {controller.upper()} for K = 2, L = 1 s, T = 4 s should give Kp = {kp:.6g}, "
        f"Ti = {ti:.6g} s, Td = {td:.6g} s; got {tuning}"
    )


ALL_TUNINGS = [
    *(ziegler_nichols(KU, TU, c) for c in ("p", "pi", "pid")),
    *(tyreus_luyben(KU, TU, c) for c in ("pi", "pid")),
    *(ziegler_nichols_step(K_PLANT, L_PLANT, T_PLANT, c) for c in ("p", "pi", "pid")),
    *(cohen_coon(K_PLANT, L_PLANT, T_PLANT, c) for c in ("p", "pi", "pid")),
]


@pytest.mark.parametrize("tuning", ALL_TUNINGS, ids=lambda t: f"{t.rule}-{t.controller}")
def test_every_rule_gives_ki_equal_kp_over_ti_and_kd_equal_kp_times_td(tuning: PidTuning) -> None:
    gains = tuning.gains
    expected_ki = 0.0 if tuning.controller == "p" else gains.kp / tuning.ti_s
    assert gains.ki == expected_ki, (
        f"{tuning.rule}: ki should be kp/Ti = {expected_ki}, got {gains.ki}"
    )
    assert gains.kd == gains.kp * tuning.td_s, f"{tuning.rule}: kd should be kp·Td, got {gains.kd}"
    if tuning.controller != "pid":
        assert gains.kd == 0.0 and tuning.td_s == 0.0, f"{tuning.controller} has no D term"
    if tuning.controller == "p":
        assert math.isinf(tuning.ti_s) and gains.ki == 0.0, "P-only has no integral term (Ti = inf)"


def test_tyreus_luyben_is_ziegler_nichols_detuned() -> None:
    zn, tl = ziegler_nichols(KU, TU, "pid"), tyreus_luyben(KU, TU, "pid")
    assert tl.gains.kp == pytest.approx(zn.gains.kp / 1.92), "TL Kp = Ku/3.2 = ZN's 0.6 Ku / 1.92"
    assert tl.ti_s == pytest.approx(4.4 * zn.ti_s), "TL Ti = 2.2 Tu = 4.4 × ZN's Tu/2"
    assert tl.gains.ki < zn.gains.ki / 8, "TL's integral action is over 8× weaker than ZN's"


def test_cohen_coon_tends_to_ziegler_nichols_step_for_small_dead_time() -> None:
    # As r = L/T → 0, CC's P and PI gains become ZN's T/(K L) and 0.9 T/(K L).
    controllers: tuple[ControllerType, ...] = ("p", "pi")
    for controller in controllers:
        cc = cohen_coon(1.0, 1e-4, 1.0, controller)
        zn = ziegler_nichols_step(1.0, 1e-4, 1.0, controller)
        assert cc.gains.kp == pytest.approx(zn.gains.kp, rel=1e-4), (
            f"for L/T = 1e-4, Cohen–Coon {controller.upper()} Kp should approach ZN's: "
            f"{cc.gains.kp:.6g} vs {zn.gains.kp:.6g}"
        )


@pytest.mark.parametrize(
    ("call", "named"),
    [
        (lambda: ziegler_nichols(0.0, 1.0), "ku = 0.0"),
        (lambda: ziegler_nichols(-2.0, 1.0), "ku = -2.0"),
        (lambda: ziegler_nichols(math.nan, 1.0), "ku = nan"),
        (lambda: ziegler_nichols(1.0, math.inf), "tu = inf"),
        (lambda: ziegler_nichols(1.0, -1.0, "pi"), "tu = -1.0"),
        (lambda: ziegler_nichols(1.0, 1.0, "pd"), "controller = 'pd'"),  # type: ignore[arg-type]
        (lambda: tyreus_luyben(1.0, 1.0, "p"), "controller = 'p'"),
        (lambda: tyreus_luyben(0.0, 1.0), "ku = 0.0"),
        (lambda: ziegler_nichols_step(-1.0, 1.0, 1.0), "K = -1.0"),
        (lambda: ziegler_nichols_step(1.0, 0.0, 1.0), "L = 0.0"),
        (lambda: cohen_coon(1.0, 1.0, 0.0), "T = 0.0"),
        (lambda: cohen_coon(1.0, 1.0, 1.0, "PID"), "controller = 'PID'"),  # type: ignore[arg-type]
        (lambda: cohen_coon(True, 1.0, 1.0), "K = True"),
    ],
)
def test_a_rule_refuses_bad_input_naming_the_value(call: Callable[[], object], named: str) -> None:
    with pytest.raises(TuningError) as raised:
        call()
    assert named in str(raised.value), f"the message should name {named!r}: {raised.value}"
    assert "expected" in str(raised.value), (
        f"the message should say what was expected: {raised.value}"
    )
