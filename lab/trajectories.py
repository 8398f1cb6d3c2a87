"""Joint trajectories a controller tracks: a rest-to-rest quintic, a sum of sines, and a site
moving along a circle or a line in task space, turned into joint space once at construction.

Every trajectory here satisfies :class:`lab.sim.reference.Reference` (``position_rad``,
``velocity_rad_s``, ``acceleration_rad_s2`` of a time [s], each an array of shape (n,)), so it
can be passed as ``Simulation(..., reference=trajectory)`` and fed forward by a computed-torque
controller. Each call is a few µs (it runs 1000×/s): coefficients are computed once.

Task-space paths are resolved through the Jacobian, not by finite differences::

    x(q) = x_d(t)       (inverse kinematics on a time grid, warm-started point after point)
    q̇_d = J⁺ ẋ_d,       J⁺ = Jᵀ (J Jᵀ)⁻¹             (the minimum-norm joint velocity)
    q̈_d = J⁺ (ẍ_d − J̇ q̇_d) + (I − J⁺ J) J̇ᵀ (J Jᵀ)⁻¹ ẋ_d

For a non-redundant arm (J square, arm2 on the x–z plane) the last term vanishes and q̈_d is
the textbook J⁻¹ (ẍ_d − J̇ q̇_d). For a redundant arm (arm7: 7 joints, 3 task axes) it is the
part of q̈_d in J's null space that keeps q̇_d minimum-norm as J turns: without it q̈_d would
still give the right tool acceleration but would not be the derivative of q̇_d. Between grid
points (q, q̇, q̈) are interpolated by a piecewise quintic Hermite polynomial, so the three stay
exactly consistent (the velocity is the derivative of the position).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeAlias

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from lab.errors import LabError
from lab.kinematics import TaskSpace, inverse_kinematics

#: The minimum-norm Jacobian inverse refuses σ_min / σ_max below this (a singular pose).
_SINGULAR_RATIO = 1e-3


def _vector(value: ArrayLike, name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """A finite float array (a read-only copy), or a LabError naming ``name`` and its value."""
    array = np.array(value, dtype=float)
    if shape is not None and array.shape != shape:
        raise LabError(f"{name} must have shape {shape}, got {array.shape}: {value!r}")
    if not np.all(np.isfinite(array)):
        raise LabError(f"{name} must be finite, got {array.tolist()}")
    array.flags.writeable = False
    return array


def _positive(value: float, name: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise LabError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


# -- joint space ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Quintic:
    """Rest-to-rest point to point: q(t) = q₀ + (q₁ − q₀) s(τ), τ = (t − t₀) / T clipped to [0, 1],

        s(τ) = 10 τ³ − 15 τ⁴ + 6 τ⁵,   ṡ = 30 τ² (1 − τ)² / T,   s̈ = 60 τ (1 − τ)(1 − 2τ) / T²

    so velocity and acceleration are zero at both ends; q₀ is held before t₀, q₁ after t₀ + T.

    Attributes:
        start_rad: q₀ [rad], shape (n,).
        end_rad: q₁ [rad], shape (n,).
        duration_s: T [s], > 0.
        start_time_s: t₀ [s].
    """

    start_rad: np.ndarray
    end_rad: np.ndarray
    duration_s: float
    start_time_s: float = 0.0
    _delta: np.ndarray = field(init=False, repr=False)
    _zero: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        start = _vector(self.start_rad, "start_rad")
        if start.ndim != 1 or start.size == 0:
            raise LabError(f"start_rad must have shape (n,), got {start.shape}")
        end = _vector(self.end_rad, "end_rad", start.shape)
        _positive(self.duration_s, "duration_s")
        if not math.isfinite(self.start_time_s):
            raise LabError(f"start_time_s must be finite, got {self.start_time_s!r}")
        object.__setattr__(self, "start_rad", start)
        object.__setattr__(self, "end_rad", end)
        object.__setattr__(self, "_delta", end - start)
        zero = np.zeros_like(start)
        zero.flags.writeable = False
        object.__setattr__(self, "_zero", zero)

    @property
    def peak_velocity_rad_s(self) -> np.ndarray:
        """max |q̇| = 15/8 · |Δq| / T [rad/s], shape (n,), reached at τ = 1/2."""
        return 15.0 / 8.0 * np.abs(self._delta) / self.duration_s

    @property
    def peak_acceleration_rad_s2(self) -> np.ndarray:
        """max |q̈| = 10/√3 · |Δq| / T² [rad/s²], shape (n,), reached at τ = 1/2 ∓ √3/6."""
        return 10.0 / math.sqrt(3.0) * np.abs(self._delta) / self.duration_s**2

    def _tau(self, t_s: float) -> float:
        return (t_s - self.start_time_s) / self.duration_s

    def position_rad(self, t_s: float) -> np.ndarray:
        """q(t) [rad], shape (n,)."""
        tau = self._tau(t_s)
        if tau <= 0.0:
            return self.start_rad
        if tau >= 1.0:
            return self.end_rad
        return self.start_rad + self._delta * (tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau)))

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇(t) [rad/s], shape (n,)."""
        tau = self._tau(t_s)
        if tau <= 0.0 or tau >= 1.0:
            return self._zero
        return self._delta * (30.0 * (tau * (1.0 - tau)) ** 2 / self.duration_s)

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈(t) [rad/s²], shape (n,)."""
        tau = self._tau(t_s)
        if tau <= 0.0 or tau >= 1.0:
            return self._zero
        scale = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / self.duration_s**2
        return self._delta * scale


@dataclass(frozen=True, eq=False)
class Sines:
    """A sum of K sines per joint about a centre (an excitation, or a smooth periodic target)::

        q_j(t) = c_j + Σ_k a_jk sin(2π f_k t + φ_jk)

    It does not start at rest (q̇(0) = Σ_k 2π f_k a_jk cos φ_jk); a lesson that needs a gentle
    start ramps in from a :class:`Quintic`, or picks φ = ±π/2 for a zero initial velocity.

    Attributes:
        centre_rad: c [rad], shape (n,).
        amplitudes_rad: a [rad], shape (n, K).
        frequencies_hz: f [Hz], shape (K,), each > 0.
        phases_rad: φ [rad], shape (n, K); None means all zero.
    """

    centre_rad: np.ndarray
    amplitudes_rad: np.ndarray
    frequencies_hz: np.ndarray
    phases_rad: np.ndarray | None = None
    _omega: np.ndarray = field(init=False, repr=False)
    _phases: np.ndarray = field(init=False, repr=False)
    _rates: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        centre = _vector(self.centre_rad, "centre_rad")
        if centre.ndim != 1 or centre.size == 0:
            raise LabError(f"centre_rad must have shape (n,), got {centre.shape}")
        frequencies = _vector(np.atleast_1d(self.frequencies_hz), "frequencies_hz")
        if frequencies.ndim != 1 or not np.all(frequencies > 0):
            raise LabError(f"frequencies_hz must be a (K,) array of values > 0, got {frequencies}")
        shape = (centre.size, frequencies.size)
        amplitudes = _vector(self.amplitudes_rad, "amplitudes_rad", shape)
        phases = _vector(
            np.zeros(shape) if self.phases_rad is None else self.phases_rad, "phases_rad", shape
        )
        omega = 2.0 * math.pi * frequencies
        for name, value in (
            ("centre_rad", centre),
            ("amplitudes_rad", amplitudes),
            ("frequencies_hz", frequencies),
            ("phases_rad", phases),
            ("_omega", omega),
            ("_phases", phases),
            ("_rates", (amplitudes * omega, -amplitudes * omega**2)),
        ):
            object.__setattr__(self, name, value)

    def _angles(self, t_s: float) -> np.ndarray:
        return self._omega * t_s + self._phases  # (n, K)

    def position_rad(self, t_s: float) -> np.ndarray:
        """q(t) [rad], shape (n,)."""
        return self.centre_rad + (self.amplitudes_rad * np.sin(self._angles(t_s))).sum(axis=1)

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇(t) = Σ_k 2π f_k a_jk cos(2π f_k t + φ_jk) [rad/s], shape (n,)."""
        return (self._rates[0] * np.cos(self._angles(t_s))).sum(axis=1)

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈(t) = −Σ_k (2π f_k)² a_jk sin(2π f_k t + φ_jk) [rad/s²], shape (n,)."""
        return (self._rates[1] * np.sin(self._angles(t_s))).sum(axis=1)


class JointSpline:
    """The piecewise quintic Hermite polynomial through knots (t_k, q_k, q̇_k, q̈_k).

    On each interval [t_k, t_k+1], h = t_k+1 − t_k, it is the one quintic in s = (t − t_k)/h
    matching q, q̇, q̈ at both knots, so q, q̇ and q̈ are continuous and the velocity is exactly
    the derivative of the position. It interpolates a smooth q(t) with an error of order
    h⁶ max|q⁽⁶⁾| / 46080. Before the first knot it holds q_0 at rest, after the last q_N (at
    rest: give q̇ = q̈ = 0 at the end knots for a reference without a jump).

    Args:
        times_s: Knot times [s], shape (N + 1,), increasing.
        q_rad: Positions [rad], shape (N + 1, n).
        qd_rad_s: Velocities [rad/s], shape (N + 1, n).
        qdd_rad_s2: Accelerations [rad/s²], shape (N + 1, n).
    """

    def __init__(
        self, times_s: ArrayLike, q_rad: ArrayLike, qd_rad_s: ArrayLike, qdd_rad_s2: ArrayLike
    ) -> None:
        times = _vector(times_s, "times_s")
        if times.ndim != 1 or times.size < 2 or not np.all(np.diff(times) > 0):
            raise LabError(f"times_s must be at least two increasing times, got {times}")
        q = _vector(q_rad, "q_rad")
        if q.ndim != 2 or q.shape[0] != times.size:
            raise LabError(f"q_rad must have shape ({times.size}, n), got {q.shape}")
        qd = _vector(qd_rad_s, "qd_rad_s", q.shape)
        qdd = _vector(qdd_rad_s2, "qdd_rad_s2", q.shape)
        h = np.diff(times)[:, None]
        p0, p1 = q[:-1], q[1:]
        v0, v1 = qd[:-1] * h, qd[1:] * h
        a0, a1 = qdd[:-1] * h**2, qdd[1:] * h**2
        dp = p1 - p0
        # Monomial coefficients in s of each interval's quintic, shape (N, 6, n).
        c = np.stack(
            [
                p0,
                v0,
                a0 / 2,
                10 * dp - 6 * v0 - 4 * v1 - (3 * a0 - a1) / 2,
                -15 * dp + 8 * v0 + 7 * v1 + (3 * a0 - 2 * a1) / 2,
                6 * dp - 3 * (v0 + v1) - (a0 - a1) / 2,
            ],
            axis=1,
        )
        h3 = h[:, :, None]
        self._position = c
        self._velocity = c[:, 1:] * np.arange(1, 6)[None, :, None] / h3
        self._acceleration = c[:, 2:] * np.array([2, 6, 12, 20])[None, :, None] / h3**2
        self._times = times.tolist()
        self._h = h[:, 0].tolist()
        self.times_s, self.q_rad, self.qd_rad_s, self.qdd_rad_s2 = times, q, qd, qdd
        self._first, self._last = q[0], q[-1]
        self._zero = np.zeros(q.shape[1])
        self._zero.flags.writeable = False

    @property
    def n_joints(self) -> int:
        return int(self.q_rad.shape[1])

    def _where(self, t_s: float) -> tuple[int, float]:
        """The interval k holding t and s = (t − t_k)/h in [0, 1]; k = −1 before the first knot,
        N after the last."""
        times = self._times
        if t_s < times[0]:
            return -1, 0.0
        if t_s > times[-1]:
            return len(times) - 1, 0.0
        k = min(bisect.bisect_right(times, t_s) - 1, len(self._h) - 1)
        return k, (t_s - times[k]) / self._h[k]

    def position_rad(self, t_s: float) -> np.ndarray:
        """q(t) [rad], shape (n,)."""
        k, s = self._where(t_s)
        if k < 0:
            return self._first
        if k >= len(self._h):
            return self._last
        return np.array([1.0, s, s * s, s**3, s**4, s**5]) @ self._position[k]

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        """q̇(t) [rad/s], shape (n,)."""
        k, s = self._where(t_s)
        if k < 0 or k >= len(self._h):
            return self._zero
        return np.array([1.0, s, s * s, s**3, s**4]) @ self._velocity[k]

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        """q̈(t) [rad/s²], shape (n,)."""
        k, s = self._where(t_s)
        if k < 0 or k >= len(self._h):
            return self._zero
        return np.array([1.0, s, s * s, s**3]) @ self._acceleration[k]


# -- task space ----------------------------------------------------------------------------------


#: A site's desired path, world frame: times t [s], shape (N,) → x_d [m], ẋ_d [m/s] and
#: ẍ_d [m/s²], each of shape (N, 3).
TaskPath: TypeAlias = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


class _JacobianDot:
    """J̇ of a site on a private MjData of the task's model (MuJoCo's ``mj_jacDot``)."""

    def __init__(self, task: TaskSpace) -> None:
        self._model = task.model
        self._data = mujoco.MjData(self._model)
        self._site = int(self._model.site(task.site).id)
        self._body = int(self._model.site_bodyid[self._site])
        self._rows = list(task.axes)
        self._full = np.zeros((3, self._model.nv))

    def task_rows(self, q_rad: np.ndarray, qd_rad_s: np.ndarray) -> np.ndarray:
        """J̇(q, q̇) on the task axes [m/rad/s], shape (len(axes), n)."""
        model, data = self._model, self._data
        data.qpos[:], data.qvel[:] = q_rad, qd_rad_s
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        point = data.site_xpos[self._site]
        mujoco.mj_jacDot(model, data, self._full, None, point, self._body)
        return self._full[self._rows]


def resolve_task_path(
    task: TaskSpace,
    path: TaskPath,
    times_s: ArrayLike,
    q_guess_rad: ArrayLike,
    name: str = "the path",
) -> JointSpline:
    """The joint trajectory that moves ``task``'s site along ``path`` (see the module docstring),
    solved at ``times_s`` and interpolated in between.

    The first point is solved by inverse kinematics from ``q_guess_rad`` (which picks the
    branch). Each next one is predicted by integrating q̇ = J⁺(q) ẋ_d(t) over the interval (one
    classical Runge–Kutta step), then corrected onto the path by inverse kinematics. The
    correction moves q only along J's row space, so for a redundant arm the grid follows the
    minimum-norm motion to the integrator's O(h⁵) per step; a cruder prediction (a Taylor step
    q + h q̇ + h²/2 q̈) leaves O(h³) null-space kinks between the grid points, which show as
    q̇ leaving the minimum-norm solution between them by ~1e-4 of itself.

    Raises:
        LabError: naming ``name``, the time and the point, where the site cannot reach the path,
            where the arm is singular (J loses rank: q̇ would grow without bound), or where a
            limited joint would leave its range.
    """
    axes = list(task.axes)
    times = _vector(times_s, "times_s")
    q = _vector(q_guess_rad, "q_guess_rad", (task.n_joints,)).copy()
    x, xd, xdd = (values[:, axes] for values in path(times))
    xd_middle = path((times[:-1] + times[1:]) / 2)[1][:, axes]
    jacobian_dot = _JacobianDot(task)
    q_all, qd_all, qdd_all = (np.zeros((times.size, task.n_joints)) for _ in range(3))
    identity = np.eye(task.n_joints)

    def joint_velocity(q_rad: np.ndarray, velocity_m_s: np.ndarray) -> np.ndarray:
        task.update_kinematics(q_rad)
        jacobian = task.jacobian
        return jacobian.T @ np.linalg.solve(jacobian @ jacobian.T, velocity_m_s)

    for k, t_s in enumerate(times.tolist()):
        if k:
            h, q, k1 = t_s - times[k - 1], q_all[k - 1], qd_all[k - 1]
            k2 = joint_velocity(q + h / 2 * k1, xd_middle[k - 1])
            k3 = joint_velocity(q + h / 2 * k2, xd_middle[k - 1])
            k4 = joint_velocity(q + h * k3, xd[k])
            q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        try:
            q = inverse_kinematics(task, x[k], q, max_iterations=200)
        except LabError as error:
            raise LabError(f"{name} is out of reach at t = {t_s:.4g} s: {error}") from None
        jacobian = task.jacobian.copy()
        singular = np.linalg.svd(jacobian, compute_uv=False)
        if singular[-1] < _SINGULAR_RATIO * singular[0]:
            raise LabError(
                f"{name} passes through a singular pose at t = {t_s:.4g} s, x = "
                f"{np.round(x[k], 4).tolist()} m on axes {task.axes} "
                f"(σ_min/σ_max of J = {singular[-1] / singular[0]:.2g})"
            )
        gram = jacobian @ jacobian.T
        y = np.linalg.solve(gram, xd[k])
        qd = jacobian.T @ y
        jdot = jacobian_dot.task_rows(q, qd)
        qdd = jacobian.T @ np.linalg.solve(gram, xdd[k] - jdot @ qd)
        null_projector = identity - jacobian.T @ np.linalg.solve(gram, jacobian)
        q_all[k], qd_all[k], qdd_all[k] = q, qd, qdd + null_projector @ (jdot.T @ y)
    _check_joint_ranges(task.model, times, q_all, name)
    return JointSpline(times, q_all, qd_all, qdd_all)


def _check_joint_ranges(
    model: mujoco.MjModel, times_s: np.ndarray, q_rad: np.ndarray, name: str
) -> None:
    for joint in range(model.njnt):
        if not model.jnt_limited[joint]:
            continue
        low, high = model.jnt_range[joint]
        angles = q_rad[:, int(model.jnt_qposadr[joint])]
        outside = np.flatnonzero((angles < low) | (angles > high))
        if outside.size:
            k = int(outside[0])
            raise LabError(
                f"{name} needs joint {model.joint(joint).name!r} at {angles[k]:.3f} rad at t = "
                f"{times_s[k]:.4g} s, outside its range [{low:.4g}, {high:.4g}] rad"
            )


def _check_in_task_axes(directions: Sequence[np.ndarray], axes: tuple[int, ...], what: str) -> None:
    """The path must move on the task axes only (off them it would be tracked as a projection)."""
    off = [axis for axis in (0, 1, 2) if axis not in axes]
    if any(abs(float(direction[axis])) > 1e-9 for direction in directions for axis in off):
        raise LabError(f"{what} leaves the task axes {axes}: it would not be tracked on axes {off}")


def _blend(tau: float) -> tuple[float, float, float, float]:
    """The quintic blend s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ at τ clamped to [0, 1], its derivative
    ds/dτ, second derivative d²s/dτ² and integral ∫₀^τ s."""
    tau = 0.0 if tau < 0.0 else (1.0 if tau > 1.0 else tau)
    return (
        tau**3 * (10 + tau * (-15 + 6 * tau)),
        30 * (tau * (1 - tau)) ** 2,
        60 * tau * (1 - tau) * (1 - 2 * tau),
        tau**4 * (2.5 + tau * (-3 + tau)),
    )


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
    s_up, ds_up, _, integral_up = _blend(t_s / ramp)
    s_down, ds_down, _, integral_down = _blend(down)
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

    Joint space (see the module docstring): inverse kinematics on a grid of
    ``samples_per_period`` points per period, aligned with the time law's phases, J⁺ for q̇ and
    q̈, and a quintic Hermite interpolation in between. At the default 100 points per period the
    site leaves the circle by less than 1e-9 m between grid points (arm2 and arm7; the
    interpolation error falls as h⁶). For a redundant arm the minimum-norm J⁺ moves the elbow
    as little as each instant allows, but nothing steers it: the joint motion is not
    periodic (after a revolution the site is back, the joints are not quite), and the elbow
    drifts a little each revolution; joints that would leave their MJCF range raise.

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
        self.centre_m = _vector(centre_m, "centre_m", (3,))
        self.radius_m = _positive(radius_m, "radius_m")
        self.period_s = _positive(period_s, "period_s")
        normal_vector = _vector(normal, "normal", (3,))
        length = float(np.linalg.norm(normal_vector))
        if length < 1e-9:
            raise LabError(f"normal must be a non-zero vector, got {normal_vector.tolist()}")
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
        if not math.isfinite(start_time_s):
            raise LabError(f"start_time_s must be finite, got {start_time_s!r}")
        self.normal = normal_vector / length
        reference = np.array([1.0, 0.0, 0.0])
        if np.linalg.norm(np.cross(self.normal, reference)) < 1e-6:
            reference = np.array([0.0, 0.0, 1.0])
        u = reference - (reference @ self.normal) * self.normal
        self.axis_u = u / np.linalg.norm(u)
        self.axis_v = np.cross(self.normal, self.axis_u)
        _check_in_task_axes(
            [self.axis_u, self.axis_v], tuple(axes), f"a circle with normal {self.normal.tolist()}"
        )
        self.revolutions, self.smooth, self.start_time_s = revolutions, smooth, float(start_time_s)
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
        self.start_m = _vector(start_m, "start_m", (3,))
        self.end_m = _vector(end_m, "end_m", (3,))
        self.duration_s = _positive(duration_s, "duration_s")
        if not (isinstance(samples, int) and samples >= 8):
            raise LabError(f"samples must be a whole number >= 8, got {samples!r}")
        if not math.isfinite(start_time_s):
            raise LabError(f"start_time_s must be finite, got {start_time_s!r}")
        self.start_time_s = float(start_time_s)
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
        s, ds, dds, _ = _blend((t_s - self.start_time_s) / period)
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
