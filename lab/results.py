"""Typed results and their one JSON form.

A lesson's metrics are typed objects: a frozen dataclass whose fields may hold typed
sub-results (a :class:`~lab.analysis.step_metrics.StepMetrics`, a margins result, a comparison
row per controller). :func:`to_json` is the one place they become JSON, at the edge (``robot-lab
run --json``, an experiment's summary, a sweep reading a metric by name):

* a dataclass or a NamedTuple becomes an object of its fields, in order;
* a mapping an object (keys as strings), a list, tuple or numpy array a list;
* numpy scalars become Python numbers; NaN and ±inf become null (JSON has no NaN).

A dataclass field can shape its part of the parent's object through its metadata:

.. code-block:: python

    @dataclass(frozen=True)
    class Metrics:
        step: StepMetrics = field(metadata=flattened({"steady_state_error_rad": "steady_state_error"}))
        margins: LoopMargins = field(metadata=flattened(prefix="model_"))
        estimate: Estimate = field(metadata=renamed("chirp"))

``flattened(keys)`` puts the chosen attributes of the sub-result into the parent's object under
the given keys (JSON key → attribute, in that order; a None sub-result gives nulls), so a
sub-result can keep the names a script already reads; ``flattened()`` or ``flattened(prefix=)``
puts all of its keys there, prefixed. ``renamed(name)`` keeps the field nested under another key,
``omitted()`` leaves it out. Two fields writing one key is an error, never a silent overwrite.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from lab.errors import LabError

__all__ = ["flattened", "json_value", "omitted", "renamed", "to_json"]

#: The metadata key under which a field's JSON shape is stored.
JSON_METADATA = "json"


@dataclasses.dataclass(frozen=True)
class _Shape:
    """How one field appears in its parent's JSON object (see the module docstring)."""

    name: str | None = None
    keys: Mapping[str, str] | None = None
    prefix: str | None = None
    omit: bool = False


def flattened(keys: Mapping[str, str] | None = None, *, prefix: str = "") -> Mapping[str, Any]:
    """Field metadata: the sub-result's keys go into the parent's object.

    Args:
        keys: JSON key → attribute of the sub-result, in the order they appear; only these
            are written, and a None sub-result writes null under each. None: every key of the
            sub-result's own JSON object.
        prefix: Put before each key when ``keys`` is None (e.g. ``"stiff_wall_"``).
    """
    if keys is not None and prefix:
        raise LabError("flattened() takes either keys or a prefix, not both")
    frozen = None if keys is None else MappingProxyType(dict(keys))
    return {JSON_METADATA: _Shape(keys=frozen, prefix=prefix)}


def renamed(name: str) -> Mapping[str, Any]:
    """Field metadata: the field appears under ``name`` instead of its own name."""
    return {JSON_METADATA: _Shape(name=name)}


def omitted() -> Mapping[str, Any]:
    """Field metadata: the field is not part of the JSON (a trace or an array for the report)."""
    return {JSON_METADATA: _Shape(omit=True)}


def to_json(value: Any) -> Any:
    """``value`` as JSON-ready Python: dicts, lists, str, int, float, bool and None.

    Raises:
        LabError: For a value with no JSON form (a complex number, an arbitrary object), or two
            fields of one dataclass writing the same key.
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int | float | np.number | np.bool_):
        return _number(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _dataclass_object(value)
    if isinstance(value, tuple) and hasattr(value, "_fields"):  # a NamedTuple
        return {name: to_json(item) for name, item in zip(value._fields, value, strict=True)}
    if isinstance(value, Mapping):
        return {str(key): to_json(item) for key, item in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [to_json(item) for item in value]
    raise LabError(f"{value!r} ({type(value).__name__}) has no JSON form; expected a typed result")


def json_value(value: Any, key: str) -> Any:
    """The JSON value under ``key`` in ``to_json(value)``; dots walk into nested objects.

    This is how a metric is read by name (a sweep's ``overshoot_pct``, or
    ``comparison.impedance.measured_stiffness_n_m``): by the key ``robot-lab run --json``
    prints, whatever typed sub-result holds it.

    Raises:
        LabError: If a part of ``key`` is not there, naming the keys that are.
    """
    found = to_json(value)
    for part in key.split("."):
        if not isinstance(found, dict) or part not in found:
            known = ", ".join(found) if isinstance(found, dict) else "none (not an object)"
            raise LabError(f"no metric {key!r}: {part!r} is not a key here; keys: {known}")
        found = found[part]
    return found


def _number(value: Any) -> int | float | bool | None:
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, np.complexfloating):
        raise LabError(f"{value!r} is complex and has no JSON form; write it as [re, im]")
    number = float(value)
    return number if math.isfinite(number) else None


def _dataclass_object(value: Any) -> dict[str, Any]:
    result: dict[str, Any] = {}
    for field in dataclasses.fields(value):
        shape = field.metadata.get(JSON_METADATA, _Shape())
        if shape.omit:
            continue
        for key, item in _field_entries(field.name, getattr(value, field.name), shape):
            if key in result:
                raise LabError(
                    f"{type(value).__name__}: two fields write the JSON key {key!r} "
                    f"(the second is {field.name!r})"
                )
            result[key] = item
    return result


def _field_entries(name: str, value: Any, shape: _Shape) -> list[tuple[str, Any]]:
    """The (key, JSON value) pairs one field contributes to its parent's object."""
    if shape.keys is not None:
        if value is None:
            return [(key, None) for key in shape.keys]
        return [(key, to_json(getattr(value, attribute))) for key, attribute in shape.keys.items()]
    if shape.prefix is not None:
        inner = to_json(value)
        if not isinstance(inner, dict):
            raise LabError(f"field {name!r} is flattened but its JSON is not an object: {inner!r}")
        return [(shape.prefix + key, item) for key, item in inner.items()]
    return [(shape.name or name, to_json(value))]
