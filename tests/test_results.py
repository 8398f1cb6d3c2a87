"""``lab.results``: one serializer from typed results to the JSON ``robot-lab run --json`` prints."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pytest

from lab.analysis.step_metrics import StepMetrics
from lab.errors import LabError
from lab.results import flattened, json_value, omitted, renamed, to_json

#: JSON key → StepMetrics attribute, as a lesson names its step (see lab.lesson.STEP_METRIC_KEYS).
STEP_KEYS = {
    "rise_time_s": "rise_time_s",
    "overshoot_pct": "overshoot_pct",
    "steady_state_error_rad": "steady_state_error",
    "peak_torque_nm": "peak_abs_input",
}


class Pair(NamedTuple):
    low: float
    high: float


@dataclass(frozen=True)
class Row:
    behaviour: str
    losses: int


@dataclass(frozen=True)
class Nested:
    gain: float
    pair: Pair
    rows: dict[str, Row] = field(default_factory=dict)


def test_plain_values_numpy_scalars_and_arrays_become_json_numbers_and_lists() -> None:
    value = {
        "int": np.int64(3),
        "float": np.float32(0.5),
        "bool": np.bool_(True),
        "array": np.array([[1.0, 2.0], [3.0, 4.0]]),
        "tuple": (1, "a", None),
    }
    assert to_json(value) == {
        "int": 3,
        "float": 0.5,
        "bool": True,
        "array": [[1.0, 2.0], [3.0, 4.0]],
        "tuple": [1, "a", None],
    }
    kinds = {key: type(item) for key, item in to_json(value).items()}
    assert kinds["int"] is int and kinds["float"] is float and kinds["bool"] is bool, kinds


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, np.float64("nan"), np.inf])
def test_nan_and_infinities_become_null_also_inside_lists_and_arrays(bad: float) -> None:
    assert to_json(bad) is None
    assert to_json([1.0, bad]) == [1.0, None]
    assert to_json(np.array([bad, 2.0])) == [None, 2.0]
    json.dumps(to_json({"x": bad}), allow_nan=False)  # strict JSON


def test_dataclasses_and_named_tuples_become_objects_recursively_in_field_order() -> None:
    nested = Nested(1.5, Pair(0.1, 0.2), {"wall": Row("stable", 2)})
    assert to_json(nested) == {
        "gain": 1.5,
        "pair": {"low": 0.1, "high": 0.2},
        "rows": {"wall": {"behaviour": "stable", "losses": 2}},
    }
    assert list(to_json(nested)) == ["gain", "pair", "rows"], "keys in field order"


@dataclass(frozen=True)
class Shaped:
    first: float
    step: StepMetrics = field(metadata=flattened({**STEP_KEYS, "final_angle_rad": "final_value"}))
    pair: Pair = field(metadata=flattened(prefix="pair_"))
    row: Row = field(metadata=flattened())
    table: dict[str, Row] = field(default_factory=dict, metadata=renamed("comparison"))
    trace: np.ndarray = field(default_factory=lambda: np.zeros(3), metadata=omitted())
    last: float = 0.0


def step_of(**values: float) -> StepMetrics:
    return dataclasses.replace(StepMetrics.not_measured(), **values)


def test_flattened_sub_results_write_their_keys_into_the_parent_in_place() -> None:
    step = step_of(rise_time_s=0.1, steady_state_error=0.01, peak_abs_input=5.0, final_value=1.0)
    shaped = Shaped(7.0, step, Pair(1.0, 2.0), Row("stable", 0), {"a": Row("chattering", 3)})
    assert list(to_json(shaped)) == [
        "first",
        *STEP_KEYS,
        "final_angle_rad",
        "pair_low",
        "pair_high",
        "behaviour",
        "losses",
        "comparison",
        "last",
    ], "flattened keys stand where the field stands; the omitted trace is not there"
    shown = to_json(shaped)
    assert shown["steady_state_error_rad"] == 0.01 and shown["peak_torque_nm"] == 5.0, (
        "the step keys are read from StepMetrics' attributes under the lessons' names"
    )
    assert shown["overshoot_pct"] is None, "a NaN step metric is null"
    assert shown["final_angle_rad"] == 1.0
    assert shown["comparison"] == {"a": {"behaviour": "chattering", "losses": 3}}


def test_a_missing_sub_result_flattened_by_keys_writes_null_under_each_key() -> None:
    @dataclass(frozen=True)
    class Maybe:
        step: StepMetrics | None = field(metadata=flattened(STEP_KEYS))

    assert to_json(Maybe(None)) == dict.fromkeys(STEP_KEYS)


def test_two_fields_writing_one_key_is_an_error_naming_the_key() -> None:
    @dataclass(frozen=True)
    class Clash:
        behaviour: str
        row: Row = field(metadata=flattened())

    with pytest.raises(LabError, match="'behaviour'"):
        to_json(Clash("stable", Row("chattering", 1)))


def test_flattening_a_value_that_is_not_an_object_is_an_error() -> None:
    @dataclass(frozen=True)
    class Flat:
        values: list[float] = field(metadata=flattened(prefix="v_"))

    with pytest.raises(LabError, match="'values' is flattened"):
        to_json(Flat([1.0]))


def test_keys_and_a_prefix_together_are_refused() -> None:
    with pytest.raises(LabError, match="either keys or a prefix"):
        flattened({"a": "b"}, prefix="x_")


@pytest.mark.parametrize("value", [1 + 2j, np.complex128(1j), object()])
def test_a_value_without_a_json_form_is_an_error_naming_it(value: object) -> None:
    with pytest.raises(LabError, match="JSON form"):
        to_json(value)


def test_json_value_reads_a_metric_by_its_json_key_and_dots_walk_into_nested_objects() -> None:
    shaped = Shaped(7.0, step_of(overshoot_pct=12.5), Pair(1.0, 2.0), Row("stable", 0))
    shaped = dataclasses.replace(shaped, table={"impedance": Row("stable", 4)})
    assert json_value(shaped, "overshoot_pct") == 12.5, "a flattened key, as --json prints it"
    assert json_value(shaped, "pair_high") == 2.0
    assert json_value(shaped, "comparison.impedance.losses") == 4
    assert json_value(shaped, "rise_time_s") is None, "NaN reads as null"


def test_json_value_of_an_unknown_key_names_the_keys_there_are() -> None:
    shaped = Shaped(7.0, StepMetrics.not_measured(), Pair(1.0, 2.0), Row("stable", 0))
    with pytest.raises(LabError, match=r"'overshot_pct'.*overshoot_pct"):
        json_value(shaped, "overshot_pct")
    with pytest.raises(LabError, match="not an object"):
        json_value(shaped, "first.deeper")
