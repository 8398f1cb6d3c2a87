"""Links that reopen the lab in a lesson with given parameter values: ``?lesson=pid_terms&kp=40``.

A link is untrusted input (anyone can write one): :func:`read_link` never fails and never
evaluates anything. A number is parsed with ``float`` and clamped into its range by
:func:`lab.parameters.coerce_value`, as a value from a slider is; a true/false or an option is
matched against its spec; everything else is ignored. Each entry that is ignored or clamped
gives one note naming the value and what was expected, with units.

:func:`link_query` is the reverse: the lesson and only the parameters that differ from the
lesson's defaults, so a link stays short and reads as what was changed (a parameter left at its
default follows the lesson's default). ``read_link(link_query(...))`` gives the same values.

viser's own page options (``darkMode``, ``initialCameraPosition``, …) may share the query: they
are left alone, without a note.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qsl, urlencode

from lab.errors import ParameterError
from lab.lesson import Lesson
from lab.parameters import ParamSpec, coerce_value, param_specs, params_as_dict, parse_value

#: The query key naming the lesson.
LESSON_KEY = "lesson"
#: The query key of a networked lab's access token (:mod:`lab.server.access_token`): never a
#: parameter, never a note.
TOKEN_KEY = "token"
#: The query key of the projector layout (``?projector=1``, :mod:`lab.server.frame`): a flag of
#: the tab, never a parameter, never a note.
PROJECTOR_KEY = "projector"
#: Query keys viser's page reads itself (viser 1.1.1, client/src): never a note.
VISER_KEYS = frozenset(
    {
        "websocket",
        "playbackPath",
        "darkMode",
        "showStats",
        "fixedDpr",
        "logCamera",
        "hideViserLogo",
        "dummyWindowDimensions",
        "dummyWindowTitle",
        "forceOrbitOriginTool",
        "initialCameraPosition",
        "initialCameraLookAt",
        "initialCameraUp",
        "initialCameraFov",
        "initialCameraNear",
        "initialCameraFar",
    }
)
#: A query longer than this is not read at all [characters].
MAX_QUERY_CHARS = 4000
#: At most this many characters of an untrusted name or value are quoted in a note.
SHOWN_CHARS = 40


@dataclass(frozen=True)
class Link:
    """What a link asks for, made safe.

    Attributes:
        lesson: The lesson to open (the default one when the link names none or an unknown one).
        values: Parameter name → the value to use (valid, clamped into range).
        notes: One sentence per entry that was ignored or clamped.
    """

    lesson: str
    values: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def params(self, lessons: Mapping[str, Lesson[Any, Any]]) -> Any:
        """The lesson's parameters with the link's values."""
        return dataclasses.replace(lessons[self.lesson].default_params(), **self.values)


def shown(text: str) -> str:
    """An untrusted name or value as a note quotes it: cut short, and only characters that mean
    nothing to markdown or HTML (anything else is ``?``), in backticks."""
    cut = text[:SHOWN_CHARS] + ("…" if len(text) > SHOWN_CHARS else "")
    safe = "".join(c if c.isalnum() or c in " .,+-_…" else "?" for c in cut)
    return f"`{safe}`"


def read_link(query: str, lessons: Mapping[str, Lesson[Any, Any]], default_lesson: str) -> Link:
    """The lesson and values a page's query (``lesson=pid_terms&kp=40``, with or without the
    leading ``?``) asks for, with a note for each entry ignored or clamped."""
    if len(query) > MAX_QUERY_CHARS:
        return Link(
            default_lesson,
            notes=(f"The link is too long (over {MAX_QUERY_CHARS} characters); it was ignored.",),
        )
    entries: dict[str, str] = {}
    notes: list[str] = []
    for key, text in parse_qsl(query.removeprefix("?"), keep_blank_values=True):
        if key in VISER_KEYS or key in (TOKEN_KEY, PROJECTOR_KEY):
            continue
        if key in entries:
            notes.append(f"{shown(key)} is given more than once; the last value is used.")
        entries[key] = text
    name = entries.pop(LESSON_KEY, default_lesson)
    if name not in lessons:
        notes.append(
            f"There is no lesson {shown(name)}; {lessons[default_lesson].title} opened instead"
            + (" and the link's parameters were ignored." if entries else ".")
        )
        return Link(default_lesson, notes=tuple(notes))
    specs = {spec.name: spec for spec in param_specs(lessons[name].params_type)}
    values: dict[str, Any] = {}
    for key, text in entries.items():
        spec = specs.get(key)
        if spec is None:
            notes.append(f"{lessons[name].title} has no parameter {shown(key)}; it was ignored.")
            continue
        value, note = _read_value(spec, text)
        if value is not None:
            values[key] = value
        if note is not None:
            notes.append(note)
    return Link(name, values, tuple(notes))


def _read_value(spec: ParamSpec, text: str) -> tuple[Any | None, str | None]:
    """(the value to use or None, the note or None) for ``text`` given for ``spec``."""
    ignored = f"{spec.name} = {shown(text)} was ignored"
    if spec.kind != "float":
        try:
            return parse_value(spec, text), None
        except ParameterError:
            return None, f"{ignored}: valid values are {spec.range_text}."
    try:
        number = float(text)
    except ValueError:
        return None, f"{ignored}: not a number (valid: {spec.range_text})."
    safe = coerce_value(spec, number)
    if safe is None:  # NaN or ±inf
        return None, f"{ignored}: not a finite number (valid: {spec.range_text})."
    if safe != number:
        unit = f" {spec.unit}" if spec.unit else ""
        if spec.whole and spec.low <= number <= spec.high:
            return safe, f"{spec.name} = {shown(text)} is a count; {safe:g}{unit} is used."
        return safe, (
            f"{spec.name} = {shown(text)} is outside {spec.range_text}; {safe:g}{unit} is used."
        )
    return safe, None


def wants_projector(query: str | None) -> bool:
    """Whether a page's query asks for the projector layout (``projector=1``/``true``)."""
    values = [v for k, v in parse_qsl((query or "").removeprefix("?")) if k == PROJECTOR_KEY]
    return bool(values) and values[-1].lower() in ("1", "true", "yes", "on")


def link_query(lesson: Lesson[Any, Any], params: Any) -> str:
    """The query (without ``?``) that reopens ``lesson`` with ``params``: the lesson's name and
    each parameter that differs from its default."""
    defaults = params_as_dict(lesson.default_params())
    pairs = [(LESSON_KEY, lesson.name)]
    for spec in param_specs(lesson.params_type):
        value = getattr(params, spec.name)
        if value != defaults[spec.name]:
            pairs.append((spec.name, _value_text(value)))
    return urlencode(pairs)


def _value_text(value: Any) -> str:
    """A value as a link writes it: ``true``/``false``, an option, or the shortest number that
    reads back as the same float."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        short = f"{value:g}"
        return short if float(short) == value else repr(value)
    return str(value)
