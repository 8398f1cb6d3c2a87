"""What the browser's Push button does to a lesson's arm, declared by the lesson.

A push is either a torque pulse on one joint (:class:`JointPush`) or a Cartesian force on a
site (:class:`SitePush`, in the directions the lesson declares: the x–z plane of a planar arm or
all of space for a 3D one). Its strength, duration and direction are parameters like a lesson's
own: each declaration builds a frozen parameter dataclass (:attr:`JointPush.params_type`) whose
fields carry their ranges, so the server shows them with the same widgets and validates them with
the same :func:`lab.parameters.coerce_value` as every other value from a browser.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

from lab.errors import LabError
from lab.parameters import choice, slider
from lab.sim.disturbances import Push, SiteForce

Direction = tuple[float, float, float]

#: Push directions of an arm that moves in the world's x–z plane.
PLANE_XZ_DIRECTIONS: tuple[tuple[str, Direction], ...] = (
    ("+x (away)", (1.0, 0.0, 0.0)),
    ("−x (back)", (-1.0, 0.0, 0.0)),
    ("+z (up)", (0.0, 0.0, 1.0)),
    ("−z (down)", (0.0, 0.0, -1.0)),
)
#: Push directions of an arm that moves in 3D.
SPACE_DIRECTIONS: tuple[tuple[str, Direction], ...] = (
    *PLANE_XZ_DIRECTIONS[:2],
    ("+y (left)", (0.0, 1.0, 0.0)),
    ("−y (right)", (0.0, -1.0, 0.0)),
    *PLANE_XZ_DIRECTIONS[2:],
)

#: Heading of the push's widgets.
PUSH_GROUP = "Push"


@dataclass(frozen=True)
class JointPush:
    """The Push button applies a torque pulse ``τ`` [N·m] on one joint for ``duration_s``.

    Attributes:
        joint: Index of the pushed joint among the actuated joints (actuator order).
        low_nm: Weakest torque the slider offers [N·m] (negative pushes the other way).
        high_nm: Strongest torque [N·m].
        default_nm: The slider's start value [N·m].
        duration_s: How long the pulse lasts [s].
        arrow_site: Site whose position the arrow is drawn at (tangent to the joint's motion).
    """

    joint: int = 0
    low_nm: float = -20.0
    high_nm: float = 20.0
    default_nm: float = 5.0
    duration_s: float = 0.15
    arrow_site: str = "tip"

    def __post_init__(self) -> None:
        if not self.low_nm <= self.default_nm <= self.high_nm:
            raise LabError(
                f"a joint push's default {self.default_nm} N·m is outside "
                f"{self.low_nm:g} … {self.high_nm:g} N·m"
            )
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise LabError(f"a push lasts a finite time > 0 s, got {self.duration_s}")

    @property
    def params_type(self) -> type:
        """The push's parameters: ``torque_nm``."""
        return _joint_push_params(self.low_nm, self.high_nm, self.default_nm, self.duration_s)

    def disturbance(self, params: Any, time_s: float) -> Push:
        """The pulse the button starts at ``time_s`` with ``params`` (of :attr:`params_type`)."""
        return Push(time_s, float(params.torque_nm), self.duration_s, self.joint)

    def magnitude(self, params: Any) -> float:
        """How strong the push is [N·m]."""
        return abs(float(params.torque_nm))


@dataclass(frozen=True)
class SitePush:
    """The Push button applies a force ``F`` [N] at a site along a named direction.

    Attributes:
        site: The pushed site (an end effector).
        directions: The directions offered, name → unit vector (world frame).
        high_n: Strongest force the slider offers [N].
        default_n: The slider's start value [N].
        default_duration_s: How long the force is held by default [s].
        duration_range_s: (shortest, longest) duration [s].
    """

    site: str = "ee"
    directions: tuple[tuple[str, Direction], ...] = PLANE_XZ_DIRECTIONS
    high_n: float = 100.0
    default_n: float = 20.0
    default_duration_s: float = 1.0
    duration_range_s: tuple[float, float] = (0.05, 5.0)

    def __post_init__(self) -> None:
        if not self.directions:
            raise LabError("a site push needs at least one direction")
        for name, vector in self.directions:
            if not math.isclose(math.hypot(*vector), 1.0, rel_tol=1e-9):
                raise LabError(f"push direction {name!r} must be a unit vector, got {vector}")
        if not 0.0 <= self.default_n <= self.high_n:
            raise LabError(f"a site push's default {self.default_n} N is outside 0 … {self.high_n}")

    @property
    def params_type(self) -> type:
        """The push's parameters: ``force_n``, ``direction`` and ``duration_s``."""
        return _site_push_params(
            self.high_n,
            self.default_n,
            tuple(name for name, _ in self.directions),
            self.default_duration_s,
            self.duration_range_s,
        )

    def disturbance(self, params: Any, time_s: float) -> SiteForce:
        """The force the button starts at ``time_s`` with ``params`` (of :attr:`params_type`)."""
        unit = dict(self.directions).get(params.direction)
        if unit is None:
            names = ", ".join(name for name, _ in self.directions)
            raise LabError(f"unknown push direction {params.direction!r}; valid: {names}")
        force = float(params.force_n)
        return SiteForce(
            time_s,
            (force * unit[0], force * unit[1], force * unit[2]),
            params.duration_s,
            self.site,
        )

    def magnitude(self, params: Any) -> float:
        """How strong the push is [N]."""
        return abs(float(params.force_n))

    @property
    def axes(self) -> tuple[bool, bool, bool]:
        """The world axes along which this push acts (the hand gizmo moves along these)."""
        x, y, z = (any(vector[k] != 0.0 for _, vector in self.directions) for k in range(3))
        return (x, y, z)


LessonPush = JointPush | SitePush


@functools.cache
def _joint_push_params(low: float, high: float, default: float, duration_s: float) -> type:
    return dataclasses.make_dataclass(
        "JointPushParams",
        [
            (
                "torque_nm",
                float,
                slider(
                    default,
                    low=low,
                    high=high,
                    step=0.5,
                    unit="N·m",
                    label="push",
                    help=f"Torque of the Push button, held for {duration_s * 1000:.0f} ms",
                    group=PUSH_GROUP,
                ),
            )
        ],
        frozen=True,
    )


@functools.cache
def _site_push_params(
    high_n: float,
    default_n: float,
    directions: tuple[str, ...],
    default_duration_s: float,
    duration_range_s: tuple[float, float],
) -> type:
    low_s, high_s = duration_range_s
    return dataclasses.make_dataclass(
        "SitePushParams",
        [
            (
                "force_n",
                float,
                slider(
                    default_n,
                    low=0.0,
                    high=high_n,
                    step=1.0,
                    unit="N",
                    label="push force",
                    help="Force of the Push button on the end effector (or drag the hand gizmo)",
                    group=PUSH_GROUP,
                ),
            ),
            (
                "direction",
                str,
                choice(
                    directions[0],
                    directions,
                    label="push direction",
                    help="World direction of the push",
                    group=PUSH_GROUP,
                ),
            ),
            (
                "duration_s",
                float,
                slider(
                    default_duration_s,
                    low=low_s,
                    high=high_s,
                    step=0.05,
                    unit="s",
                    label="push duration",
                    help="How long the Push button's force is held",
                    group=PUSH_GROUP,
                ),
            ),
        ],
        frozen=True,
    )
