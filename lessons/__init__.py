"""The lessons, a module or package each: LESSONS is the registry the server and the CLI read."""

from __future__ import annotations

from typing import Any

from lab.errors import LabError
from lab.lesson import Lesson
from lessons import (
    adaptive_arm,
    computed_torque,
    frequency_response,
    impedance_admittance,
    lqr,
    lqr_arm2,
    mpc,
    mpc_swing_up,
    mrac,
    pid_terms,
    pole_placement,
    ziegler_nichols,
)

#: Lesson name → lesson, in teaching order. The first is the default.
LESSONS: dict[str, Lesson[Any, Any]] = {
    lesson.name: lesson
    for lesson in (
        pid_terms.LESSON,
        ziegler_nichols.LESSON,
        pole_placement.LESSON,
        lqr.LESSON,
        lqr_arm2.LESSON,
        computed_torque.ARM2_LESSON,
        computed_torque.ARM7_LESSON,
        mpc.LESSON,
        mpc_swing_up.LESSON,
        mrac.LESSON,
        adaptive_arm.LESSON,
        impedance_admittance.LESSON,
        frequency_response.LESSON,
    )
}

DEFAULT_LESSON = "pid_terms"


def get_lesson(name: str) -> Lesson[Any, Any]:
    """The lesson called ``name``; an unknown name is a :class:`LabError` listing the known ones."""
    try:
        return LESSONS[name]
    except KeyError:
        raise LabError(f"unknown lesson {name!r}; available: {', '.join(LESSONS)}") from None
