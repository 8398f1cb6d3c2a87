"""Task-space kinematics and dynamics of a site, and inverse kinematics, from MuJoCo itself.

For an arm ``M(q) q̈ + c(q, q̇) + g(q) = τ + Jᵀ F_ext`` and a site at ``x(q)`` (world), on the
task axes (for the planar arm2: world x and z, indices 0 and 2)::

    ẋ = J(q) q̇,       J = ∂x/∂q                    rows = task axes, columns = joints
    Λ(q) = (J M⁻¹ Jᵀ)⁻¹                              task-space (apparent) inertia [kg]
    Λ ẍ + μ(q, q̇) + Λ J M⁻¹ g = Jᵀ⁺ τ + F_ext,      μ = Λ (J M⁻¹ c − J̇ q̇)

Λ is the mass a hand pushing the tip feels when the joints are free (τ = g): along a
direction u it is ``1 / (uᵀ Λ⁻¹ u)``; it depends on the configuration and is not diagonal in
general. Everything is evaluated on a private ``MjData`` of a private copy of the model given
at construction (the controller's *nominal* model): friction or a payload added to the
simulated model later is unknown here, as it is to a real robot's model.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from lab.errors import LabError

#: Below this determinant of J M⁻¹ Jᵀ (relative to its trace squared) Λ is a pseudo-inverse.
_SINGULAR_TOLERANCE = 1e-9
#: Inverse kinematics gives up improving once its damping λ² passes this [m²].
_MAX_DAMPING_M2 = 1e3


class TaskSpace:
    """FK, Jacobian, mass matrix, gravity and task-space inertia of a site, from MuJoCo on a
    private MjData of the (nominal) model.

    Call :meth:`update` with the joint state, then read the attributes (views that the next
    :meth:`update` overwrites: copy them to keep them).

    Attributes:
        position_m: Site position [m], world, shape (3,).
        velocity_m_s: Site linear velocity J_full q̇ [m/s], world, shape (3,) (zero if
            :meth:`update` got no q̇).
        jacobian: ∂x/∂q on the task axes [m/rad], shape (len(axes), n).
        jacobian_full: ∂x/∂q of all three world axes [m/rad], shape (3, n).
        mass_matrix: Joint-space inertia M(q) [kg·m²], shape (n, n).
        gravity_nm: Gravity torque g(q) [N·m], shape (n,) (the torque that holds the arm still).
        q_rad: The joint angles of the last update [rad], shape (n,).
        axes: The task axes (indices into a world 3-vector).
    """

    def __init__(
        self, model: mujoco.MjModel, site: str = "ee", axes: tuple[int, ...] = (0, 2)
    ) -> None:
        if not axes or any(axis not in (0, 1, 2) for axis in axes) or len(set(axes)) != len(axes):
            raise LabError(f"axes must be distinct world axes among 0, 1, 2, got {axes}")
        self._model = copy.deepcopy(model)
        self._data = mujoco.MjData(self._model)
        try:
            self._site = int(self._model.site(site).id)
        except KeyError:
            raise LabError(f"the model has no site {site!r}") from None
        if self._model.nq != self._model.nv:
            raise LabError(
                f"TaskSpace needs hinge/slide joints only (nq = nv), got nq = {self._model.nq}"
            )
        n = int(self._model.nv)
        self._body = int(self._model.site_bodyid[self._site])
        self._site_ids: dict[str, int] = {site: self._site}
        self.site = site
        self.axes = tuple(axes)
        self.n_joints = n
        self._axes_index = list(self.axes)
        self.jacobian_full = np.zeros((3, n))
        self.jacobian = np.zeros((len(axes), n))
        self.mass_matrix = np.zeros((n, n))
        self.gravity_nm = np.zeros(n)
        self.velocity_m_s = np.zeros(3)
        self.position_m = self._data.site_xpos[self._site]
        self.q_rad = np.zeros(n)
        self._qd = np.zeros(n)
        self._bias = np.zeros(n)
        self._jacobian_dot = np.zeros((3, n))
        self._task_inertia: np.ndarray | None = None
        self._mass_inverse: np.ndarray | None = None
        self.update(np.zeros(n))

    @property
    def model(self) -> mujoco.MjModel:
        """The private (nominal) model."""
        return self._model

    def update(self, q_rad: np.ndarray, qd_rad_s: np.ndarray | None = None) -> None:
        """Evaluate everything at q (and q̇ for the velocity); ~10 µs for the 2-link arm."""
        model, data = self._model, self._data
        self.update_kinematics(q_rad)
        mujoco.mj_crb(model, data)
        mujoco.mj_fullM(model, data, self.mass_matrix)
        self._mass_inverse = None
        # RNE at q̇ = 0 (the private qvel is kept at zero), q̈ = 0: exactly g(q).
        mujoco.mj_rne(model, data, 0, self.gravity_nm)
        if qd_rad_s is None:
            self._qd[:] = 0.0
            self.velocity_m_s[:] = 0.0
        else:
            self._qd[:] = qd_rad_s
            np.dot(self.jacobian_full, self._qd, out=self.velocity_m_s)
        self._task_inertia = None

    def update_kinematics(self, q_rad: np.ndarray) -> None:
        """Only position and Jacobian at q (what inverse kinematics needs); the dynamics
        attributes keep their previous values until the next :meth:`update`."""
        model, data = self._model, self._data
        data.qpos[:] = q_rad
        self.q_rad[:] = q_rad
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, self.jacobian_full, None, self._site)
        self.jacobian[:] = self.jacobian_full[self._axes_index]
        self._task_inertia = None

    @property
    def task_position_m(self) -> np.ndarray:
        """The site position on the task axes [m], shape (len(axes),) (a copy)."""
        return self.position_m[self._axes_index]

    @property
    def task_velocity_m_s(self) -> np.ndarray:
        """The site velocity on the task axes [m/s], shape (len(axes),) (a copy)."""
        return self.velocity_m_s[self._axes_index]

    @property
    def mass_matrix_inverse(self) -> np.ndarray:
        """M(q)⁻¹ [1/(kg·m²)], shape (n, n), computed once per update."""
        if self._mass_inverse is None:
            self._mass_inverse = np.linalg.inv(self.mass_matrix)
        return self._mass_inverse

    @property
    def task_inertia_kg(self) -> np.ndarray:
        """Λ = (J M⁻¹ Jᵀ)⁻¹ [kg], shape (len(axes), len(axes)); pseudo-inverse at a singularity
        (where the arm offers no resistance along the lost direction it is infinite)."""
        if self._task_inertia is None:
            jacobian = self.jacobian
            mobility = jacobian @ self.mass_matrix_inverse @ jacobian.T
            scale = float(np.trace(mobility)) ** 2
            if mobility.shape == (2, 2):  # closed-form 2×2 inverse (runs 1000×/s)
                a, b, c, d = mobility[0, 0], mobility[0, 1], mobility[1, 0], mobility[1, 1]
                determinant = a * d - b * c
                if abs(determinant) > _SINGULAR_TOLERANCE * scale:
                    self._task_inertia = np.array([[d, -b], [-c, a]]) / determinant
            elif np.linalg.svd(mobility, compute_uv=False)[-1] ** 2 > _SINGULAR_TOLERANCE * scale:
                self._task_inertia = np.linalg.inv(mobility)
            if self._task_inertia is None:
                self._task_inertia = np.linalg.pinv(mobility)
        return self._task_inertia

    def coriolis_gravity_nm(self) -> np.ndarray:
        """c(q, q̇) + g(q) [N·m], shape (n,), at the last update's q and q̇ (MuJoCo's RNE)."""
        self._set_velocity(self._qd)
        mujoco.mj_rne(self._model, self._data, 0, self._bias)
        self._set_velocity(None)
        return self._bias.copy()

    def jacobian_dot_qd(self) -> np.ndarray:
        """J̇ q̇ on the task axes [m/s²], shape (len(axes),): the tip acceleration at q̈ = 0."""
        model, data = self._model, self._data
        self._set_velocity(self._qd)
        point = data.site_xpos[self._site]
        mujoco.mj_jacDot(model, data, self._jacobian_dot, None, point, self._body)
        self._set_velocity(None)
        return (self._jacobian_dot @ self._qd)[self._axes_index]

    def _set_velocity(self, qd: np.ndarray | None) -> None:
        """Put q̇ into the private data (None: back to rest) with its body velocities.

        The private data is otherwise kept at rest, so that the RNE in :meth:`update` is
        exactly g(q): MuJoCo's RNE reads the body velocities ``cvel``, not ``qvel``.
        """
        if qd is None:
            self._data.qvel[:] = 0.0
        else:
            self._data.qvel[:] = qd
        mujoco.mj_comVel(self._model, self._data)

    def site_rotation(self, site: str) -> np.ndarray:
        """World rotation matrix of any site at the last update's q, shape (3, 3) (a copy)."""
        index = self._site_ids.get(site)
        if index is None:
            try:
                index = self._site_ids[site] = int(self._model.site(site).id)
            except KeyError:
                raise LabError(f"the model has no site {site!r}") from None
        return self._data.site_xmat[index].reshape(3, 3).copy()


def damped_pseudo_inverse_apply(
    jacobian: np.ndarray, vector: np.ndarray, damping: float
) -> np.ndarray:
    """Jᵀ (J Jᵀ + λ² I)⁻¹ v, shape (n,): the damped least-squares solution of J Δ = v
    (λ² = ``damping``; 0 gives the exact inverse of a square, regular J)."""
    gram = jacobian @ jacobian.T
    if gram.shape == (2, 2):  # the planar task: a closed-form 2×2 solve, ~5× cheaper
        a, b, c, d = gram[0, 0] + damping, gram[0, 1], gram[1, 0], gram[1, 1] + damping
        determinant = a * d - b * c
        v0, v1 = float(vector[0]), float(vector[1])
        solved = np.array([d * v0 - b * v1, a * v1 - c * v0]) / determinant
    else:
        solved = np.linalg.solve(gram + damping * np.eye(len(gram)), vector)
    return jacobian.T @ solved


def inverse_kinematics(
    task: TaskSpace,
    x_m: np.ndarray,
    q_guess_rad: np.ndarray,
    *,
    tolerance_m: float = 1e-10,
    max_iterations: int = 100,
    damping: float = 1e-6,
    max_step_rad: float = 0.5,
    strict: bool = True,
) -> np.ndarray:
    """Joint angles that put the site at ``x_m`` on the task axes, nearest ``q_guess_rad``.

    Levenberg–Marquardt (damped least squares) from the guess::

        Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ (x_target − x(q)),    |Δq| ≤ ``max_step_rad``

    with adaptive damping: a step that does not reduce the error is undone and λ² grows ×10; an
    accepted one shrinks λ² back towards ``damping``. Started near a solution it converges
    quadratically to that solution's branch (for the 2-link arm: the elbow-up or elbow-down
    solution the guess is on), so a controller warm-started from its previous answer needs one
    or two iterations per period. For an unreachable target it settles on the closest reachable
    point (the arm stretched towards it).

    Args:
        task: Whose model and site; its kinematics (position, Jacobian) are left at the
            returned q (call :meth:`TaskSpace.update` for the dynamics there).
        x_m: Target, world (3,) (only the task axes are used) or already on the task axes.
        q_guess_rad: Starting point [rad], shape (n,).
        tolerance_m: Stop when the task-space error is below this [m].
        max_iterations: At most this many evaluations of the forward kinematics.
        damping: The smallest λ² [m²].
        max_step_rad: Largest joint step per iteration [rad].
        strict: Raise :class:`LabError` if the target is not reached within ``tolerance_m``
            (an unreachable point); False returns the best q found.

    Returns:
        q [rad], shape (n,).
    """
    axes = list(task.axes)
    target = np.asarray(x_m, dtype=float)
    if target.shape == (3,):
        target = target[axes]
    if target.shape != (len(axes),):
        raise LabError(f"x_m must have shape (3,) or ({len(axes)},), got {np.shape(x_m)}")
    q = np.array(q_guess_rad, dtype=float)
    best_q, best_error, best_step = q.copy(), math.inf, np.zeros_like(q)
    lam = damping
    for _ in range(max_iterations):
        task.update_kinematics(q)
        residual = target - task.position_m[axes]
        error = math.sqrt(float(residual @ residual))
        if error < tolerance_m:
            return q
        if error < best_error:
            best_q[:], best_error = q, error
            lam = max(damping, lam * 0.1)
            best_step = damped_pseudo_inverse_apply(task.jacobian, residual, lam)
        else:  # worse: back to the best point with a more cautious step
            lam *= 10.0
            if lam > _MAX_DAMPING_M2:  # no step improves: the closest point is reached
                break
            task.update_kinematics(best_q)
            best_step = damped_pseudo_inverse_apply(
                task.jacobian, target - task.position_m[axes], lam
            )
        norm = math.sqrt(float(best_step @ best_step))
        q = best_q + (best_step if norm <= max_step_rad else best_step * (max_step_rad / norm))
    task.update_kinematics(best_q)
    if strict and best_error >= tolerance_m * 10:
        raise LabError(
            f"inverse kinematics did not reach x = {target.tolist()} m (residual "
            f"{best_error:.3g} m after {max_iterations} iterations): the point is probably out "
            "of reach"
        )
    return best_q
