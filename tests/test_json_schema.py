"""``robot-lab run LESSON --json`` keeps its keys: scripts that read them keep working.

Every lesson runs once, in process, exactly as ``robot-lab run LESSON --json`` runs it (its
default parameters with its ``headless_defaults``, its default duration), and the printed object's
*shape* — its keys in order, their nesting, and each value's kind ("number/null", "bool",
"string", a list of one kind, an object) — must equal the one pinned in
``tests/data/json_keys.json``. Numbers may change; names, nesting and kinds may not.

The pinned file was written from the code before metrics became typed results. To pin a
deliberate change of the output, regenerate it from the repository root (``-m``, so that this
checkout's ``lab`` is the one imported) and review the diff::

    python -m tests.test_json_schema --write
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import sys
from pathlib import Path
from typing import Any

import pytest

from lab.cli import main
from lessons import LESSONS

PINNED = Path(__file__).parent / "data" / "json_keys.json"
NUMBER = "number/null"  # NaN prints as null, so a number and a null are one kind


def shape(value: Any) -> Any:
    """The kind of a JSON value: a string for a scalar, ``{"list": item shape}`` for a list
    (None when empty), ``{"object": {key: shape}}`` for an object, keys in order."""
    if isinstance(value, bool):
        return "bool"
    if value is None or isinstance(value, int | float):
        return NUMBER
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        items = [shape(item) for item in value]
        if any(item != items[0] for item in items):
            raise AssertionError(f"a list mixes kinds, which this pin cannot describe: {items}")
        return {"list": items[0] if items else None}
    if isinstance(value, dict):
        return {"object": {key: shape(inner) for key, inner in value.items()}}
    raise AssertionError(f"{value!r} is not a JSON value")


def _reject_nan(constant: str) -> float:
    raise AssertionError(f"--json printed {constant}, which is not JSON: a NaN should be null")


def printed(name: str) -> dict[str, Any]:
    """What ``robot-lab run NAME --json`` prints, parsed strictly (no NaN/Infinity)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["run", name, "--json"])
    assert code == 0, f"`robot-lab run {name} --json` should succeed:\n{err.getvalue()}"
    lines = out.getvalue().strip().splitlines()
    assert len(lines) == 1, f"--json should print one line, got {len(lines)}"
    return dict(json.loads(lines[0], parse_constant=_reject_nan))


@pytest.fixture(scope="module")
def run_json() -> Any:
    """One run per lesson, shared by this module's tests."""
    return functools.cache(printed)


@pytest.fixture(scope="module")
def pinned() -> dict[str, Any]:
    return dict(json.loads(PINNED.read_text(encoding="utf-8"))["lessons"])


def first_difference(expected: Any, actual: Any, path: str = "") -> str | None:
    """Where two shapes first differ, in words; None if they are equal (key order included)."""
    if isinstance(expected, dict) and isinstance(actual, dict) and expected.keys() == actual.keys():
        if "object" in expected and list(expected["object"]) != list(actual["object"]):
            wanted, got = list(expected["object"]), list(actual["object"])
            missing = [key for key in wanted if key not in got]
            extra = [key for key in got if key not in wanted]
            if missing or extra:
                return f"at {path or 'the top'}: missing keys {missing}, new keys {extra}"
            return f"at {path or 'the top'}: the keys' order changed from {wanted} to {got}"
        for kind, inner in expected.items():
            if kind == "object":
                for key in inner:
                    found = first_difference(inner[key], actual[kind][key], f"{path}.{key}")
                    if found:
                        return found
            else:
                found = first_difference(inner, actual[kind], f"{path}[]")
                if found:
                    return found
        return None
    if expected != actual:
        return f"at {path or 'the top'}: expected {expected}, got {actual}"
    return None


def test_every_lesson_has_a_pinned_shape(pinned: dict[str, Any]) -> None:
    assert list(pinned) == list(LESSONS), (
        f"the pin should list every lesson in teaching order: {list(pinned)} vs {list(LESSONS)}"
    )


@pytest.mark.parametrize("name", list(LESSONS))
def test_run_json_prints_the_pinned_keys_nesting_and_kinds(
    name: str, run_json: Any, pinned: dict[str, Any]
) -> None:
    difference = first_difference(pinned[name], shape(run_json(name)))
    assert difference is None, (
        f"`robot-lab run {name} --json` changed shape {difference}; scripts read these keys "
        "(regenerate tests/data/json_keys.json only for a deliberate change)"
    )


@pytest.mark.parametrize("name", list(LESSONS))
def test_run_json_starts_with_the_lesson_and_its_params_and_ends_with_the_outcome(
    name: str, run_json: Any
) -> None:
    keys = list(run_json(name))
    assert keys[:2] == ["lesson", "params"], f"{name}: lesson and params first, got {keys[:2]}"
    assert keys[-3:] == ["challenges", "diverged", "divergence_reason"], (
        f"{name}: the challenges and the divergence last, got {keys[-3:]}"
    )


#: Whether each lesson's default run ends settled: all come to rest but the Ziegler–Nichols
#: joint, whose slow loop is still rising at the end of its 10 s run.
SETTLED_BY_DEFAULT = {name: name != "ziegler_nichols" for name in LESSONS}


@pytest.mark.parametrize("name", list(LESSONS))
def test_run_json_says_whether_the_default_run_settled(name: str, run_json: Any) -> None:
    assert run_json(name)["settled"] is SETTLED_BY_DEFAULT[name], (
        f"{name}: settled should be {SETTLED_BY_DEFAULT[name]} for the default run"
    )


def write_pinned() -> None:
    """Run every lesson as ``robot-lab run --json`` does and pin the shapes it prints."""
    PINNED.parent.mkdir(exist_ok=True)
    lessons = {name: shape(printed(name)) for name in LESSONS}
    about = "shape of `robot-lab run LESSON --json`; written by `python -m tests.test_json_schema --write`"
    text = json.dumps({"about": about, "lessons": lessons}, indent=1, ensure_ascii=False)
    PINNED.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(f"usage: python -m tests.test_json_schema --write  (rewrites {PINNED})")
    write_pinned()
