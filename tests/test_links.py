"""``lab.links``: a link's query made safe (every ignored or clamped entry noted) and the link
that reopens a lesson with its values."""

from __future__ import annotations

import dataclasses

import pytest

from lab.links import MAX_QUERY_CHARS, Link, link_query, read_link
from lab.parameters import param_specs
from lessons import LESSONS


def read(query: str) -> Link:
    return read_link(query, LESSONS, "pid_terms")


def test_a_link_names_the_lesson_and_its_values_and_gives_no_notes() -> None:
    link = read("?lesson=pid_terms&kp=40&kd=3&gravity_compensation=true")
    assert link == Link("pid_terms", {"kp": 40.0, "kd": 3.0, "gravity_compensation": True})
    params = link.params(LESSONS)
    assert (params.kp, params.kd, params.gravity_compensation) == (40.0, 3.0, True)
    assert params.ki == LESSONS["pid_terms"].default_params().ki, "the rest stay at defaults"


def test_an_empty_query_opens_the_default_lesson_at_its_defaults() -> None:
    assert read("") == Link("pid_terms")
    assert read("?") == Link("pid_terms")


def test_parameters_without_a_lesson_are_the_default_lessons() -> None:
    assert read("kp=60") == Link("pid_terms", {"kp": 60.0})


def test_a_choice_is_matched_against_its_options() -> None:
    link = read("lesson=ziegler_nichols&rule=tyreus_luyben")
    assert link == Link("ziegler_nichols", {"rule": "tyreus_luyben"})


def test_an_unknown_lesson_opens_the_default_one_and_ignores_its_parameters() -> None:
    link = read("lesson=flying_car&kp=40")
    assert (link.lesson, link.values) == ("pid_terms", {})
    (note,) = link.notes
    assert "no lesson `flying_car`" in note and "PID terms opened instead" in note
    assert "parameters were ignored" in note


def test_an_unknown_parameter_is_ignored_and_named() -> None:
    link = read("lesson=pid_terms&warp=9&kp=40")
    assert link.values == {"kp": 40.0}
    assert link.notes == ("PID terms has no parameter `warp`; it was ignored.",)


@pytest.mark.parametrize("text", ["forty", "", "4O", "1e", "0x10"])
def test_a_value_that_is_not_a_number_is_ignored_with_the_range_and_unit(text: str) -> None:
    link = read(f"lesson=pid_terms&kp={text}")
    assert link.values == {}
    (note,) = link.notes
    assert note.startswith("kp = `") and "not a number" in note
    assert "0 … 200 N·m/rad" in note


@pytest.mark.parametrize("text", ["nan", "inf", "-Infinity"])
def test_a_value_that_is_not_finite_is_ignored(text: str) -> None:
    link = read(f"kp={text}")
    assert link.values == {}
    (note,) = link.notes
    assert "not a finite number" in note and "0 … 200 N·m/rad" in note


@pytest.mark.parametrize(("text", "used"), [("500", 200.0), ("-3", 0.0), ("1e9", 200.0)])
def test_a_value_out_of_range_is_clamped_and_the_note_names_value_range_and_unit(
    text: str, used: float
) -> None:
    link = read(f"lesson=pid_terms&kp={text}")
    assert link.values == {"kp": used}
    assert link.notes == (f"kp = `{text}` is outside 0 … 200 N·m/rad; {used:g} N·m/rad is used.",)


def test_a_bad_true_or_false_and_a_bad_option_are_ignored_naming_the_valid_values() -> None:
    link = read("lesson=pid_terms&anti_windup=maybe")
    assert link.notes == ("anti_windup = `maybe` was ignored: valid values are true or false.",)
    link = read("lesson=ziegler_nichols&rule=guess")
    assert link.values == {}
    assert "zn_pid" in link.notes[0] and "`guess`" in link.notes[0]


def test_a_key_given_twice_uses_the_last_value_and_says_so() -> None:
    link = read("kp=10&kp=30")
    assert link.values == {"kp": 30.0}
    assert link.notes == ("`kp` is given more than once; the last value is used.",)


def test_viser_s_own_page_options_are_left_alone_without_a_note() -> None:
    assert read("darkMode&lesson=lqr&initialCameraFov=0.8") == Link("lqr")


def test_untrusted_text_is_quoted_short_and_harmless() -> None:
    link = read("lesson=pid_terms&kp=<img src=x onerror=alert(1)>" + "9" * 100)
    (note,) = link.notes
    assert "<" not in note and ">" not in note and "`?img src?x onerror?alert?1??999" in note
    assert len(note) < 160
    assert read("x" * (MAX_QUERY_CHARS + 1)).notes[0].startswith("The link is too long")


def test_a_link_holds_only_what_differs_from_the_lessons_defaults() -> None:
    lesson = LESSONS["pid_terms"]
    assert link_query(lesson, lesson.default_params()) == "lesson=pid_terms"
    params = dataclasses.replace(lesson.default_params(), kp=40.0, kd=3.0, anti_windup=True)
    assert link_query(lesson, params) == "lesson=pid_terms&kp=40&kd=3&anti_windup=true"


@pytest.mark.parametrize("name", list(LESSONS))
def test_every_lessons_link_reads_back_as_the_same_parameters(name: str) -> None:
    lesson = LESSONS[name]
    changed = {}
    for spec in param_specs(lesson.params_type):
        if spec.kind == "float" and spec.whole:  # a count: a whole number
            changed[spec.name] = float(round(spec.low + (spec.high - spec.low) / 3))
        elif spec.kind == "float":
            changed[spec.name] = spec.low + (spec.high - spec.low) / 3  # not a short decimal
        elif spec.kind == "bool":
            changed[spec.name] = not spec.default
        else:
            changed[spec.name] = spec.options[-1]
    params = dataclasses.replace(lesson.default_params(), **changed)
    link = read(link_query(lesson, params))
    assert link.notes == ()
    assert link.lesson == name
    assert link.params(LESSONS) == params
