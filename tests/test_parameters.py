"""``lab.parameters``: values are validated at the seam — leniently from the browser
(``coerce_value``), strictly from the command line (``parse_value``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from lab.errors import LabError, ParameterError
from lab.parameters import ParamSpec, choice, coerce_value, param_specs, parse_value, spec_named
from lessons.pid_terms import Params

# -- coerce_value: the lenient browser path ------------------------------------------------------

KP = spec_named(Params, "kp")  # 0 … 200 N·m/rad
GRAVITY = spec_named(Params, "gravity_compensation")


@dataclass(frozen=True)
class WithChoice:
    mode: str = choice("fast", ("fast", "gentle"), label="mode", help="How to move")


MODE = param_specs(WithChoice)[0]


@pytest.mark.parametrize(
    ("raw", "expected"),
    [(50, 50.0), (12.5, 12.5), (1e9, 200.0), (-3.0, 0.0), (200.0, 200.0), (-0.0, 0.0)],
)
def test_coerce_value_clamps_numbers_into_the_range(raw: float, expected: float) -> None:
    value = coerce_value(KP, raw)
    assert value == expected and isinstance(value, float), (
        f"a browser value of {raw} for kp ({KP.range_text}) should become {expected}, got {value!r}"
    )


@pytest.mark.parametrize("raw", [math.nan, math.inf, -math.inf, "50", None, True, False, [1.0]])
def test_coerce_value_refuses_unusable_numbers(raw: object) -> None:
    assert coerce_value(KP, raw) is None, f"{raw!r} is not a usable value for kp: expected None"


@pytest.mark.parametrize(
    ("raw", "expected"), [(True, True), (False, False), ("true", None), (1, None)]
)
def test_coerce_value_accepts_only_real_booleans_for_a_toggle(
    raw: object, expected: object
) -> None:
    assert coerce_value(GRAVITY, raw) is expected, f"{raw!r} for a toggle should give {expected}"


@pytest.mark.parametrize(("raw", "expected"), [("gentle", "gentle"), ("slow", None), (1, None)])
def test_coerce_value_accepts_only_a_listed_option_for_a_choice(
    raw: object, expected: object
) -> None:
    assert coerce_value(MODE, raw) == expected, f"{raw!r} for {MODE.options} should give {expected}"


# -- parse_value: the strict command-line path ---------------------------------------------------


@pytest.mark.parametrize(
    ("spec", "text", "expected"),
    [
        (KP, "40", 40.0),
        (KP, " 0 ", 0.0),
        (KP, "200", 200.0),
        (GRAVITY, "TRUE", True),
        (GRAVITY, "off", False),
        (MODE, "gentle", "gentle"),
    ],
)
def test_parse_value_accepts_valid_text(spec: ParamSpec, text: str, expected: object) -> None:
    assert parse_value(spec, text) == expected, f"{spec.name}={text!r} should parse to {expected!r}"


@pytest.mark.parametrize(
    ("spec", "text"),
    [
        (KP, "abc"),
        (KP, "200.5"),
        (KP, "-1"),
        (KP, "nan"),
        (KP, "inf"),
        (KP, ""),
        (GRAVITY, "maybe"),
        (MODE, "slow"),
    ],
)
def test_parse_value_raises_parameter_error_naming_name_value_and_range(
    spec: ParamSpec, text: str
) -> None:
    with pytest.raises(ParameterError) as raised:
        parse_value(spec, text)
    message = str(raised.value)
    for part in (spec.name, text, spec.range_text):
        assert part in message, f"the message should contain {part!r}: {message}"
    assert isinstance(raised.value, LabError), "a ParameterError is a LabError"


def test_every_default_parameter_lies_in_its_range_and_parses_back() -> None:
    for spec in param_specs(Params):
        text = str(spec.default).lower() if spec.kind == "bool" else str(spec.default)
        assert parse_value(spec, text) == spec.default, f"{spec.name}: default {spec.default}"
        if spec.kind == "float":
            assert spec.low <= spec.default <= spec.high, (
                f"{spec.name} default outside {spec.range_text}"
            )
