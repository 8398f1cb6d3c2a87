"""A site moving round a circle or along a line, as joint trajectories (resolved once at
construction by :func:`~lab.trajectories.resolve.resolve_task_path`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from lab.errors import LabError
from lab.kinematics import TaskSpace
from lab.trajectories.checks import finite_array, finite_number, positive_number
from lab.trajectories.quintic import quintic_blend
from lab.trajectories.resolve import resolve_task_path
from lab.trajectories.spline import JointSpline


def _check_in_task_axes(directions: Sequence[np.ndarray], axes: tuple[int, ...], what: str) -> None:
    """The path must move on the task axes only (off them it would be tracked as a projection)."""
    off = [axis for axis in (0, 1, 2) if axis not in axes]
    if any(abs(float(direction[axis])) > 1e-9 for direction in directions for axis in off):
        raise LabError(f"{what} leaves the task axes {axes}: it would not be tracked on axes {off}")


def _plane_axes(normal: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit normal n and in-plane axes (u, v) of :class:`TaskSpaceCircle` (read-only)."""
    n = finite_array(normal, "normal", (3,))
    length = float(np.linalg.norm(n))
    if length < 1e-9:
        raise LabError(f"normal must be a non-zero vector, got {n.tolist()}")
    n = n / length
    reference = np.array([1.0, 0.0, 0.0])
    if np.linalg.norm(np.cross(n, reference)) < 1e-6:  # the plane is normal to x: start on z
        reference = np.array([0.0, 0.0, 1.0])
    u = reference - (reference @ n) * n
    u /= np.linalg.norm(u)
    axes = (n, u, np.cross(n, u))
    for axis in axes:
        axis.flags.writeable = False
    return axes


def _circle_angle(
    t_s: float, period_s: float, revolutions: int, smooth: bool
) -> tuple[float, float, float]:
    """θ, θ̇, θ̈ of :class:`TaskSpaceCircle`'s time law at t [s] after its start."""
    omega = 2 * math.pi / period_s
    if not smooth:
        end_s = revolutions * period_s
        if t_s < 0.0 or t_s > end_s:
            return (0.0 if t_s < 0.0 else omega * end_s), 0.0, 0.0
        return omega * t_s, omega, 0.0
    ramp = 2 * period_s  # one revolution at a speed blended from 0 to ω takes two periods
    cruise_end = ramp + (revolutions - 2) * period_s
    down = (t_s - cruise_end) / ramp
    s_up, ds_up, _, integral_up = quintic_blend(t_s / ramp)
    s_down, ds_down, _, integral_down = quintic_blend(down)
    cruise = min(max(t_s - ramp, 0.0), cruise_end - ramp)
    down = min(max(down, 0.0), 1.0)
    angle = omega * (ramp * integral_up + cruise + ramp * (down - integral_down))
    return angle, omega * (s_up - s_down), omega / ramp * (ds_up - ds_down)


class TaskSpaceCircle(JointSpline):
    """The joint trajectory that moves a site round a circle, at a steady speed in between a
    gentle start and stop::

        x_d(t) = c + r (cos θ(t) u + sin θ(t) v),   (u, v, n) right-handed, θ(t₀) = 0

    u is the unit projection of world +x onto the circle's plane (of +z if the normal is along
    x); seen from the tip of the normal n the site goes round counter-clockwise (arm2, n = −y:
    counter-clockwise with x to the right and z up, from θ = 0 at c + r x̂).

    Time law (``smooth``): the first revolution takes two periods while θ̇ rises from 0 to
    ω = 2π / ``period_s`` along the quintic blend θ̇ = ω s(τ), τ = (t − t₀) / 2P (so θ̈ = 0 at
    both of its ends and the reference starts at rest with q̈ = 0, continuous in q, q̇, q̈); the
    last revolution mirrors it; in between θ̇ = ω. Then the site rests at θ = 2π·revolutions,
    back where it started. Without ``smooth``, θ = ω (t − t₀) for ``revolutions`` periods, and
    q̇ jumps at both ends.

    Joint space (see :mod:`lab.trajectories`): inverse kinematics on a grid of
    ``samples_per_period`` points per period, aligned with the time law's phases, J⁺ for q̇ and
    q̈, and a quintic Hermite interpolation in between. Measured on arm2 and arm7 (the tests'
    circles, r = 0.1–0.15 m): between grid points the site stays on the circle to 1e-10 m at
    the default 100 points per period (the inverse kinematics' tolerance), 1e-9 m at 50 and
    5e-8 m at 25 (the interpolation error falls as h⁶). Building a 4 s-period circle (5
    periods with the ramps: 501 grid points) takes 0.1–0.3 s on the lab's 2-core machine.
    Singular poses and joint ranges are checked at the grid points only.

    For a redundant arm (arm7: 7 joints, 3 task axes) J⁺ is the minimum-norm inverse: each
    instant the joints move as little as the tool's motion allows, and nothing steers the
    remaining freedom (the elbow). So the joint motion is not periodic: after a revolution the
    tool is back but the joints are not (the tests' arm7 circle ends its three revolutions with
    joints up to 0.08 rad from where they started), and a longer run drifts further.

    Args:
        model: The arm (copied: changes after construction are not seen).
        centre_m: c, world [m], shape (3,).
        radius_m: r [m], > 0.
        period_s: P [s], > 0: one revolution at the steady speed.
        q_guess_rad: Where inverse kinematics starts for the first point [rad], shape (n,): it
            picks the branch (e.g. arm2's elbow up or down).
        normal: n, the plane's normal (normalised here), shape (3,).
        site: The site that follows the circle.
        axes: The task axes (world indices); the circle's plane must be spanned by them.
        revolutions: How many times round, ≥ 1 (≥ 2 with ``smooth``).
        smooth: Start and stop at rest (above); False: at full speed.
        start_time_s: t₀ [s]; before it the site rests at θ = 0.
        samples_per_period: Grid points per period, ≥ 8.

    Raises:
        LabError: for a bad argument (named with its value), and naming the centre and radius
            if the circle leaves the reach of the arm, passes a singular pose, or needs a joint
            outside its range.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        centre_m: ArrayLike,
        radius_m: float,
        period_s: float,
        q_guess_rad: ArrayLike,
        *,
        normal: ArrayLike = (0.0, -1.0, 0.0),
        site: str = "ee",
        axes: tuple[int, ...] = (0, 2),
        revolutions: int = 3,
        smooth: bool = True,
        start_time_s: float = 0.0,
        samples_per_period: int = 100,
    ) -> None:
        self.centre_m = finite_array(centre_m, "centre_m", (3,))
        self.radius_m = positive_number(radius_m, "radius_m")
        self.period_s = positive_number(period_s, "period_s")
        if not (isinstance(revolutions, int) and revolutions >= (2 if smooth else 1)):
            raise LabError(
                f"revolutions must be a whole number >= {2 if smooth else 1}"
                f"{' (smooth: one to speed up, one to slow down)' if smooth else ''}, "
                f"got {revolutions!r}"
            )
        if not (isinstance(samples_per_period, int) and samples_per_period >= 8):
            raise LabError(
                f"samples_per_period must be a whole number >= 8, got {samples_per_period!r}"
            )
        self.normal, self.axis_u, self.axis_v = _plane_axes(normal)
        _check_in_task_axes(
            [self.axis_u, self.axis_v], tuple(axes), f"a circle with normal {self.normal.tolist()}"
        )
        self.revolutions, self.smooth = revolutions, smooth
        self.start_time_s = finite_number(start_time_s, "start_time_s")
        self.duration_s = self.period_s * (revolutions + 2 if smooth else revolutions)
        count = samples_per_period * (revolutions + 2 if smooth else revolutions)
        times = self.start_time_s + np.arange(count + 1) * (self.duration_s / count)
        task = TaskSpace(model, site, tuple(axes))
        name = f"the circle with centre {self.centre_m.tolist()} m and radius {self.radius_m} m"
        spline = resolve_task_path(task, self._circle, times, q_guess_rad, name)
        super().__init__(spline.times_s, spline.q_rad, spline.qd_rad_s, spline.qdd_rad_s2)

    def angle_rad(self, t_s: float) -> tuple[float, float, float]:
        """The time law: θ(t) [rad], θ̇(t) [rad/s], θ̈(t) [rad/s²]."""
        return _circle_angle(t_s - self.start_time_s, self.period_s, self.revolutions, self.smooth)

    def _circle(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, ẋ_d, ẍ_d [m, m/s, m/s²] at times t, each of shape (len(t), 3)."""
        theta, speed, acceleration = np.array([self.angle_rad(t) for t in t_s.tolist()]).T
        radial = np.outer(np.cos(theta), self.axis_u) + np.outer(np.sin(theta), self.axis_v)
        tangent = np.outer(-np.sin(theta), self.axis_u) + np.outer(np.cos(theta), self.axis_v)
        r = self.radius_m
        return (
            self.centre_m + r * radial,
            r * speed[:, None] * tangent,
            r * (acceleration[:, None] * tangent - (speed**2)[:, None] * radial),
        )

    def _frame(self, theta: float) -> tuple[np.ndarray, np.ndarray]:
        """The unit radial and tangent vectors at θ, world, shape (3,) each."""
        cos, sin = math.cos(theta), math.sin(theta)
        return cos * self.axis_u + sin * self.axis_v, cos * self.axis_v - sin * self.axis_u

    def task_position_m(self, t_s: float) -> np.ndarray:
        """x_d(t), the point on the circle [m], world, shape (3,)."""
        radial, _ = self._frame(self.angle_rad(t_s)[0])
        return self.centre_m + self.radius_m * radial

    def task_velocity_m_s(self, t_s: float) -> np.ndarray:
        """ẋ_d(t) [m/s], world, shape (3,)."""
        theta, speed, _ = self.angle_rad(t_s)
        return (self.radius_m * speed) * self._frame(theta)[1]

    def task_acceleration_m_s2(self, t_s: float) -> np.ndarray:
        """ẍ_d(t) [m/s²], world, shape (3,): tangential r θ̈ plus centripetal r θ̇²."""
        theta, speed, acceleration = self.angle_rad(t_s)
        radial, tangent = self._frame(theta)
        return self.radius_m * (acceleration * tangent - speed * speed * radial)


class TaskSpaceLine(JointSpline):
    """The joint trajectory that moves a site rest to rest along a straight line::

        x_d(t) = x₀ + (x₁ − x₀) s(τ),   τ = (t − t₀) / T,   s = 10τ³ − 15τ⁴ + 6τ⁵

    resolved into joint space as :class:`TaskSpaceCircle` is (inverse kinematics on a grid of
    ``samples`` intervals, q̇ = J⁺ ẋ, quintic Hermite interpolation); before t₀ and after
    t₀ + T it rests at the ends.

    Args:
        model: The arm (copied).
        start_m: x₀, world [m], shape (3,).
        end_m: x₁, world [m], shape (3,); x₁ − x₀ must lie on the task axes.
        duration_s: T [s], > 0.
        q_guess_rad: Where inverse kinematics starts for x₀ [rad], shape (n,).
        site: The site that follows the line.
        axes: The task axes (world indices).
        start_time_s: t₀ [s].
        samples: Grid intervals over T, ≥ 8.

    Raises:
        LabError: for a bad argument, and naming both ends if the line leaves the reach of the
            arm, passes a singular pose, or needs a joint outside its range.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        start_m: ArrayLike,
        end_m: ArrayLike,
        duration_s: float,
        q_guess_rad: ArrayLike,
        *,
        site: str = "ee",
        axes: tuple[int, ...] = (0, 2),
        start_time_s: float = 0.0,
        samples: int = 100,
    ) -> None:
        self.start_m = finite_array(start_m, "start_m", (3,))
        self.end_m = finite_array(end_m, "end_m", (3,))
        self.duration_s = positive_number(duration_s, "duration_s")
        if not (isinstance(samples, int) and samples >= 8):
            raise LabError(f"samples must be a whole number >= 8, got {samples!r}")
        self.start_time_s = finite_number(start_time_s, "start_time_s")
        _check_in_task_axes(
            [self.end_m - self.start_m],
            tuple(axes),
            f"the line from {self.start_m.tolist()} m to {self.end_m.tolist()} m",
        )
        times = self.start_time_s + np.linspace(0.0, self.duration_s, samples + 1)
        name = f"the line from {self.start_m.tolist()} m to {self.end_m.tolist()} m"
        task = TaskSpace(model, site, tuple(axes))
        spline = resolve_task_path(task, self._line, times, q_guess_rad, name)
        super().__init__(spline.times_s, spline.q_rad, spline.qd_rad_s, spline.qdd_rad_s2)

    def _profile(self, t_s: float) -> tuple[float, float, float]:
        """s, ṡ [1/s], s̈ [1/s²] of the quintic time law at t."""
        period = self.duration_s
        s, ds, dds, _ = quintic_blend((t_s - self.start_time_s) / period)
        return s, ds / period, dds / period**2

    def _line(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x_d, ẋ_d, ẍ_d [m, m/s, m/s²] at times t, each of shape (len(t), 3)."""
        s, ds, dds = np.array([self._profile(t) for t in t_s.tolist()]).T
        delta = self.end_m - self.start_m
        return self.start_m + np.outer(s, delta), np.outer(ds, delta), np.outer(dds, delta)

    def task_position_m(self, t_s: float) -> np.ndarray:
        """x_d(t), the point on the line [m], world, shape (3,)."""
        return self.start_m + self._profile(t_s)[0] * (self.end_m - self.start_m)

    def task_velocity_m_s(self, t_s: float) -> np.ndarray:
        """ẋ_d(t) [m/s], world, shape (3,)."""
        return self._profile(t_s)[1] * (self.end_m - self.start_m)

    def task_acceleration_m_s2(self, t_s: float) -> np.ndarray:
        """ẍ_d(t) [m/s²], world, shape (3,)."""
        return self._profile(t_s)[2] * (self.end_m - self.start_m)
