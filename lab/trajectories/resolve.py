"""A site's task-space path turned into a joint trajectory: inverse kinematics on a time grid,
the minimum-norm Jacobian inverse for q̇ and q̈ (see :mod:`lab.trajectories`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeAlias

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from lab.errors import LabError
from lab.kinematics import TaskSpace, inverse_kinematics
from lab.trajectories.checks import finite_array
from lab.trajectories.spline import JointSpline

#: The minimum-norm Jacobian inverse refuses σ_min / σ_max below this (a singular pose).
SINGULAR_RATIO = 1e-3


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
    times = finite_array(times_s, "times_s")
    q = finite_array(q_guess_rad, "q_guess_rad", (task.n_joints,)).copy()
    x, xd, xdd = (values[:, axes] for values in path(times))
    xd_middle = path((times[:-1] + times[1:]) / 2)[1][:, axes]
    jacobian_dot = _JacobianDot(task)
    q_all, qd_all, qdd_all = (np.zeros((times.size, task.n_joints)) for _ in range(3))
    identity = np.eye(task.n_joints)

    def joint_velocity(q_rad: np.ndarray, velocity_m_s: np.ndarray) -> np.ndarray:
        task.update_kinematics(q_rad)
        jacobian = task.jacobian
        return jacobian.T @ (_symmetric_inverse(jacobian @ jacobian.T) @ velocity_m_s)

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
        if singular[-1] < SINGULAR_RATIO * singular[0]:
            raise LabError(
                f"{name} passes through a singular pose at t = {t_s:.4g} s, x = "
                f"{np.round(x[k], 4).tolist()} m on axes {task.axes} "
                f"(σ_min/σ_max of J = {singular[-1] / singular[0]:.2g})"
            )
        gram_inverse = _symmetric_inverse(jacobian @ jacobian.T)
        y = gram_inverse @ xd[k]
        qd = jacobian.T @ y
        jdot = jacobian_dot.task_rows(q, qd)
        qdd = jacobian.T @ (gram_inverse @ (xdd[k] - jdot @ qd))
        null_projector = identity - jacobian.T @ gram_inverse @ jacobian
        q_all[k], qd_all[k], qdd_all[k] = q, qd, qdd + null_projector @ (jdot.T @ y)
    _check_joint_ranges(task.model, times, q_all, name)
    return JointSpline(times, q_all, qd_all, qdd_all)


def _symmetric_inverse(matrix: np.ndarray) -> np.ndarray:
    """The inverse of a regular symmetric (J Jᵀ) matrix; 2×2 and 3×3 by their adjugate in plain
    floats (~5× cheaper than ``np.linalg.inv`` on such small matrices, and it runs ~4000 times
    to build a circle)."""
    if matrix.shape == (2, 2):
        a, b, d = float(matrix[0, 0]), float(matrix[0, 1]), float(matrix[1, 1])
        return np.array([[d, -b], [-b, a]]) / (a * d - b * b)
    if matrix.shape == (3, 3):
        (a, b, c), (_, d, e), (_, _, f) = matrix.tolist()
        adjugate = [d * f - e * e, c * e - b * f, b * e - c * d]
        adjugate += [adjugate[1], a * f - c * c, b * c - a * e]
        adjugate += [adjugate[2], adjugate[5], a * d - b * b]
        determinant = a * adjugate[0] + b * adjugate[1] + c * adjugate[2]
        return np.array(adjugate).reshape(3, 3) / determinant
    return np.linalg.inv(matrix)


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
