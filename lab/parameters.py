"""Lesson parameters declared once: a frozen dataclass whose fields carry their slider specs.

A lesson writes::

    @dataclass(frozen=True)
    class Params:
        kp: float = slider(20.0, low=0.0, high=200.0, step=0.5, unit="N·m/rad", label="Kp",
                           help="Proportional gain")

and the server turns the specs into widgets, the CLI into ``--set kp=20`` flags, the tests into
cases. Two ways in for a value: :func:`parse_value` (strict: the CLI; out of range is an error) and
:func:`coerce_value` (lenient: the browser; out of range is clamped, garbage is refused).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from lab.errors import ParameterError

Kind = Literal["float", "bool", "choice"]


@dataclass(frozen=True)
class ParamSpec:
    """How one parameter is shown and validated.

    Attributes:
        name: Field name (the public headless name, e.g. ``kp``).
        label: Short label for a widget.
        kind: ``"float"``, ``"bool"`` or ``"choice"``.
        default: Default value.
        low: Lowest allowed value (floats).
        high: Highest allowed value (floats).
        step: Slider step (floats).
        unit: Unit, shown on every slider (``""`` for dimensionless).
        help: One sentence for a tooltip and ``--help``.
        options: Allowed values (choices).
        group: Heading the widget is shown under (e.g. "Controller", "Plant").
        whole: A count (a horizon's steps): a value between whole numbers is rounded to one.
    """

    name: str
    label: str
    kind: Kind
    default: Any
    low: float = 0.0
    high: float = 1.0
    step: float = 0.01
    unit: str = ""
    help: str = ""
    options: tuple[str, ...] = ()
    group: str = "Parameters"
    whole: bool = False

    @property
    def range_text(self) -> str:
        """The valid values, as a student reads them: ``0 … 200 N·m/rad``."""
        if self.kind == "float":
            unit = f" {self.unit}" if self.unit else ""
            return f"{self.low:g} … {self.high:g}{unit}"
        if self.kind == "bool":
            return "true or false"
        return " | ".join(self.options)

    @property
    def display_label(self) -> str:
        """The label with its unit in brackets, as shown next to a slider."""
        return f"{self.label} [{self.unit}]" if self.unit else self.label


def slider(
    default: float,
    *,
    low: float,
    high: float,
    step: float,
    unit: str,
    label: str,
    help: str,
    group: str = "Parameters",
    whole: bool = False,
) -> Any:
    """A float parameter shown as a slider (``whole``: a count, rounded to a whole number)."""
    spec = ParamSpec(
        "", label, "float", float(default), low, high, step, unit, help, group=group, whole=whole
    )
    return dataclasses.field(default=float(default), metadata={"spec": spec})


def toggle(default: bool, *, label: str, help: str, group: str = "Parameters") -> Any:
    """A boolean parameter shown as a checkbox."""
    spec = ParamSpec("", label, "bool", bool(default), help=help, group=group)
    return dataclasses.field(default=bool(default), metadata={"spec": spec})


def choice(
    default: str, options: tuple[str, ...], *, label: str, help: str, group: str = "Parameters"
) -> Any:
    """A parameter taking one of a few named values, shown as a dropdown."""
    spec = ParamSpec("", label, "choice", default, help=help, options=options, group=group)
    return dataclasses.field(default=default, metadata={"spec": spec})


def param_specs(params_type: type) -> tuple[ParamSpec, ...]:
    """The specs of every declared field of a parameter dataclass, in declaration order."""
    specs = []
    for field in dataclasses.fields(params_type):
        spec = field.metadata.get("spec")
        if spec is not None:
            specs.append(dataclasses.replace(spec, name=field.name))
    return tuple(specs)


def spec_named(params_type: type, name: str) -> ParamSpec:
    """The spec of parameter ``name``; an unknown name is a :class:`ParameterError` listing the valid ones."""
    for spec in param_specs(params_type):
        if spec.name == name:
            return spec
    names = ", ".join(spec.name for spec in param_specs(params_type))
    raise ParameterError(f"unknown parameter {name!r}; this lesson has: {names}")


_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}


def parse_value(spec: ParamSpec, text: str) -> Any:
    """Parse a command-line value strictly (out of range is an error, never clamped).

    Raises:
        ParameterError: naming the parameter, the value and the valid range.
    """
    if spec.kind == "bool":
        lowered = text.strip().lower()
        if lowered in _TRUE | _FALSE:
            return lowered in _TRUE
        raise ParameterError(f"{spec.name}={text}: not a boolean; valid: {spec.range_text}")
    if spec.kind == "choice":
        if text in spec.options:
            return text
        raise ParameterError(f"{spec.name}={text}: not an option; valid: {spec.range_text}")
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(
            f"{spec.name}={text}: not a number; valid: {spec.range_text}"
        ) from None
    if not math.isfinite(value) or not spec.low <= value <= spec.high:
        raise ParameterError(f"{spec.name}={text}: out of range; valid: {spec.range_text}")
    return value


def coerce_value(spec: ParamSpec, raw: object) -> Any | None:
    """Make a browser value safe: clamp numbers into range; None for anything unusable.

    A browser can send NaN, ±inf, huge numbers, strings or the wrong type (viser does not enforce
    a slider's min/max, and the browser sends out-of-range values while a user types).
    """
    if spec.kind == "bool":
        return raw if isinstance(raw, bool) else None
    if spec.kind == "choice":
        return raw if isinstance(raw, str) and raw in spec.options else None
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        return None
    value = float(raw)
    if not math.isfinite(value):
        return None
    if spec.whole:  # (a count typed or dragged between whole numbers: 40.6 steps → 41)
        value = float(round(value))
    return min(max(value, spec.low), spec.high)


def params_as_dict(params: object) -> dict[str, Any]:
    """The declared parameters and their values (JSON-ready)."""
    return {spec.name: getattr(params, spec.name) for spec in param_specs(type(params))}
