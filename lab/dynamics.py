"""Rigid-body dynamics of an arm from MuJoCo itself, and the believed models a controller uses.

For an arm of n hinge (or slide) joints MuJoCo's equations of motion are::

    M(q) q̈ + C(q, q̇) q̇ + g(q) = τ + τ_passive + τ_constraint

with M(q) the joint-space inertia (the joints' armature included on its diagonal), C(q, q̇) q̇
the Coriolis and centrifugal torques, g(q) the gravity torque, τ_passive the joint damping (and
springs) and τ_constraint the contacts and limits. :class:`RigidBodyDynamics` evaluates M, C q̇
and g — the *rigid-body* part — on a private copy of a model: the controller's believed model.
Joint damping, friction loss, joint limits and contacts are **not** in it: a plant that has them
differs from the model by exactly those forces (for the lab's arms: the joint damping).

:func:`believed_model` and :func:`with_payload` make the two classic model errors: every moving
link's mass and inertia off by a stated percentage, and a point mass at the tool.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from lab.errors import LabError


class RigidBodyDynamics:
    """M(q), C(q, q̇) q̇ and g(q) of a MuJoCo model, on a private copy and a private MjData.

    The copy is taken at construction (or handed over, ``copy_model=False``): what the model is
    changed to afterwards (a payload on the simulated arm) is unknown here, as it is to a real
    robot's controller. Call
    :meth:`update` with the joint state, then read the attributes: they are arrays that the next
    :meth:`update` overwrites (copy them to keep them).

    Cost (measured on the lab's 2-core machine, MuJoCo 4.1, best of 30 interleaved runs): one
    update with q̇ takes ~8 µs for arm7 and ~11 µs for arm2, against ~5 µs and ~6 µs for one raw
    ``mj_step`` of the same model — 1.7× and 1.9× a physics step —, ~6 µs and ~9 µs without q̇
    (1.3× and 1.4×). Almost all of it is the Python cost of the MuJoCo calls: ``mj_kinematics``,
    ``mj_comPos``, ``mj_crb``, ``mj_fullM``, then ``mj_comVel`` + ``mj_rne`` at q̇ = 0 for g and
    again at q̇ for the bias (skipped without q̇). No collision, constraint or sensor stage runs.

    Attributes:
        mass_matrix: M(q) [kg·m²], shape (n, n), symmetric positive definite. It is MuJoCo's
            ``M`` (``qM``), which **includes the joints' armature** (the reflected rotor
            inertia) on its diagonal: M = M_links(q) + diag(armature).
        gravity_nm: g(q) [N·m], shape (n,): the torque that holds the arm still at q.
        bias_nm: C(q, q̇) q̇ + g(q) [N·m], shape (n,): MuJoCo's ``qfrc_bias``.
        velocity_terms_nm: C(q, q̇) q̇ [N·m], shape (n,) (= ``bias_nm − gravity_nm``).
        q_rad: The joint angles of the last update [rad], shape (n,).
        qd_rad_s: The joint velocities of the last update [rad/s], shape (n,).
        n_joints: n.
    """

    def __init__(self, model: mujoco.MjModel, *, copy_model: bool = True) -> None:
        """Args:
        model: The arm (the controller's belief of it).
        copy_model: False takes ``model`` itself as the private copy: for a model nobody
            else holds or changes, e.g. a fresh :func:`believed_model` (a copy of the lab's
            arms costs 2–4 ms: they carry 5 MB of textures).
        """
        if model.nq != model.nv:
            raise LabError(
                f"RigidBodyDynamics needs hinge/slide joints only (nq = nv), got nq = "
                f"{model.nq}, nv = {model.nv}"
            )
        self._model = copy.deepcopy(model) if copy_model else model
        self._data = mujoco.MjData(self._model)
        n = int(self._model.nv)
        self.n_joints = n
        # Views into the private MjData, cached: each MjData attribute access costs ~1 µs.
        self._qpos, self._qvel = self._data.qpos, self._data.qvel
        self.mass_matrix = np.zeros((n, n))
        self.gravity_nm = np.zeros(n)
        self.bias_nm = np.zeros(n)
        self.velocity_terms_nm = np.zeros(n)
        # The private qpos itself (update writes q there): one copy a period fewer.
        self.q_rad = self._qpos
        self.qd_rad_s = np.zeros(n)
        self._plus, self._minus = np.zeros(n), np.zeros(n)
        self.update(np.zeros(n))

    @property
    def model(self) -> mujoco.MjModel:
        """The private (believed) model."""
        return self._model

    def update(self, q_rad: np.ndarray, qd_rad_s: np.ndarray | None = None) -> None:
        """Evaluate M, g and the bias at (q, q̇); q̇ = None means at rest (C q̇ = 0, cheaper).

        Args:
            q_rad: Joint angles [rad], shape (n,).
            qd_rad_s: Joint velocities [rad/s], shape (n,), or None.
        """
        model, data, qvel = self._model, self._data, self._qvel
        self._qpos[:] = q_rad  # self.q_rad is a view of it
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_crb(model, data)
        mujoco.mj_fullM(model, data, self.mass_matrix)
        # MuJoCo's RNE reads the body velocities (cvel, cdof_dot) that mj_comVel makes from
        # qvel: at q̇ = 0 and q̈ = 0 it is exactly g(q), at q̇ it is C(q, q̇) q̇ + g(q).
        qvel.fill(0.0)  # ~3× cheaper than qvel[:] = 0.0
        mujoco.mj_comVel(model, data)
        mujoco.mj_rne(model, data, 0, self.gravity_nm)
        if qd_rad_s is None:
            self.qd_rad_s.fill(0.0)
            self.bias_nm[:] = self.gravity_nm
            self.velocity_terms_nm.fill(0.0)
            return
        self.qd_rad_s[:] = qd_rad_s
        qvel[:] = qd_rad_s  # _velocity_bias, inlined: it runs 1000×/s
        mujoco.mj_comVel(model, data)
        mujoco.mj_rne(model, data, 0, self.bias_nm)
        np.subtract(self.bias_nm, self.gravity_nm, out=self.velocity_terms_nm)

    def coriolis_nm(self, v_rad_s: np.ndarray) -> np.ndarray:
        """C(q, q̇) v [N·m], shape (n,), at the last update's q and q̇, with C the Christoffel
        form (the one for which Ṁ − 2C is skew-symmetric).

        The Coriolis torque c(q̇) = C(q, q̇) q̇ is a quadratic form in q̇, c_i = Γ_ijk q̇_j q̇_k
        with Γ_ijk (the Christoffel symbols) symmetric in j and k, so its bilinear form
        Γ_ijk q̇_j v_k = C(q, q̇) v is recovered exactly from two RNE passes (polarization)::

            C(q, q̇) v = [c(q̇ + v) − c(q̇ − v)] / 4     (the gravity torque cancels)

        Args:
            v_rad_s: The velocity C multiplies [rad/s], shape (n,), e.g. q̇_d.
        """
        plus, minus = self._plus, self._minus  # scratch buffers: PD+ calls this 1000×/s
        qd = self.qd_rad_s
        self._velocity_bias(qd + v_rad_s, plus)
        self._velocity_bias(qd - v_rad_s, minus)
        return (plus - minus) * 0.25

    def inverse_dynamics_nm(self, qdd_rad_s2: np.ndarray) -> np.ndarray:
        """M(q) q̈ + C(q, q̇) q̇ + g(q) [N·m], shape (n,): the rigid-body torque for q̈ at the last
        update's state (no damping, friction or contact forces)."""
        return self.mass_matrix @ qdd_rad_s2 + self.bias_nm

    def _velocity_bias(self, qd_rad_s: np.ndarray, out: np.ndarray) -> None:
        """C(q, q̇) q̇ + g(q) at the current positions and the given q̇, into ``out``."""
        self._qvel[:] = qd_rad_s
        mujoco.mj_comVel(self._model, self._data)
        mujoco.mj_rne(self._model, self._data, 0, out)


def believed_model(
    model: mujoco.MjModel,
    mass_error_pct: float = 0.0,
    payload_kg: float = 0.0,
    site: str = "ee",
) -> mujoco.MjModel:
    """A copy of ``model`` with a stated model error: what a controller believes the arm is.

    Every moving link's mass and rotational inertia are scaled by (1 + ``mass_error_pct``/100)
    (centres of mass unchanged; the joints' armature, a motor property, is not scaled), then a
    point mass ``payload_kg`` is put at ``site`` (see :func:`with_payload`). With the defaults
    it is an exact copy.

    Args:
        model: The nominal model (not modified).
        mass_error_pct: Error of every moving link's mass and inertia [%], > −100.
        payload_kg: A point mass at ``site`` [kg], ≥ 0.
        site: Where the payload sits.

    Raises:
        LabError: If ``mass_error_pct`` ≤ −100 % or is not finite, or ``payload_kg`` < 0.
    """
    if not (math.isfinite(mass_error_pct) and mass_error_pct > -100.0):
        raise LabError(f"mass_error_pct must be a finite percentage > -100 %, got {mass_error_pct}")
    _check_payload(payload_kg)
    believed = copy.deepcopy(model)
    if mass_error_pct != 0.0:
        moving = believed.body_weldid != 0  # bodies welded to the world never move
        scale = 1.0 + mass_error_pct / 100.0
        believed.body_mass[moving] *= scale
        believed.body_inertia[moving] *= scale
        _refresh_constants(believed)
    if payload_kg != 0.0:
        return with_payload(believed, payload_kg, site)
    return believed


def with_payload(model: mujoco.MjModel, payload_kg: float, site: str = "ee") -> mujoco.MjModel:
    """A copy of ``model`` with a point mass ``payload_kg`` at ``site``, merged into the site's
    body (the body count is unchanged).

    The body's mass m, centre of mass c and inertia I_c (about c; MuJoCo keeps it as principal
    moments ``body_inertia`` in the frame ``body_iquat``) become, for a point mass m_p at p::

        m' = m + m_p,    c' = (m c + m_p p) / m'
        I' = R diag(I) Rᵀ + m S(c − c') + m_p S(p − c'),    S(r) = |r|² 1 − r rᵀ

    (the parallel-axis theorem), and I' is diagonalized again into principal moments and a new
    ``body_iquat``.

    Args:
        model: The model (not modified).
        payload_kg: Mass of the point [kg], ≥ 0 (0 gives an exact copy).
        site: Name of the site the point sits at; its body must move.

    Raises:
        LabError: If ``payload_kg`` is negative or not finite, the model has no such site, or
            the site is on a body fixed to the world or on one MuJoCo compiled as 'simple'.
    """
    _check_payload(payload_kg)
    loaded = copy.deepcopy(model)
    try:
        site_id = int(loaded.site(site).id)
    except KeyError:
        raise LabError(f"the model has no site {site!r} to put a payload at") from None
    body = int(loaded.site_bodyid[site_id])
    name = loaded.body(body).name
    if loaded.body_weldid[body] == 0:
        raise LabError(
            f"site {site!r} is on a body fixed to the world: a payload there never moves"
        )
    if loaded.body_simple[body]:
        # MuJoCo keeps a 'simple' body's joint-space inertia diagonal and its sparsity pattern
        # fixed at compile time: a payload off its centre of mass cannot be added after it.
        raise LabError(
            f"site {site!r} is on body {name!r}, which MuJoCo compiled as 'simple' (its inertia "
            f'stays diagonal): mark it <body simple="false"> in the MJCF to carry a payload'
        )
    if payload_kg == 0.0:
        return loaded
    mass, com, inertia = merged_point_mass(
        float(loaded.body_mass[body]),
        loaded.body_ipos[body],
        principal_to_full_inertia(loaded.body_inertia[body], loaded.body_iquat[body]),
        payload_kg,
        loaded.site_pos[site_id],
    )
    moments, quat = full_to_principal_inertia(inertia)
    loaded.body_mass[body] = mass
    loaded.body_ipos[body] = com
    loaded.body_inertia[body] = moments
    loaded.body_iquat[body] = quat
    # mj_setConst also re-derives body_sameframe (whether the inertia frame is the body frame),
    # which the moved, rotated inertia frame usually no longer is.
    _refresh_constants(loaded)
    return loaded


def merged_point_mass(
    mass_kg: float,
    com_m: np.ndarray,
    inertia_kg_m2: np.ndarray,
    point_kg: float,
    point_m: np.ndarray,
) -> tuple[float, np.ndarray, np.ndarray]:
    """A rigid body plus a point mass, in the body's frame (parallel-axis theorem).

    Args:
        mass_kg: The body's mass m [kg].
        com_m: Its centre of mass c [m], shape (3,).
        inertia_kg_m2: Its full inertia about c [kg·m²], shape (3, 3).
        point_kg: The point's mass m_p [kg].
        point_m: The point's position p [m], shape (3,).

    Returns:
        (m', c', I') — mass [kg], centre of mass [m] (3,), full inertia about c' [kg·m²] (3, 3).
    """
    total = mass_kg + point_kg
    com = np.asarray(com_m, dtype=float)
    point = np.asarray(point_m, dtype=float)
    new_com = (mass_kg * com + point_kg * point) / total
    inertia = (
        np.asarray(inertia_kg_m2, dtype=float)
        + mass_kg * _parallel_axis(com - new_com)
        + point_kg * _parallel_axis(point - new_com)
    )
    return total, new_com, inertia


def principal_to_full_inertia(moments_kg_m2: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """R diag(moments) Rᵀ [kg·m²], shape (3, 3), with R the rotation of ``quat_wxyz``."""
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, np.asarray(quat_wxyz, dtype=float))
    rotation_matrix = rotation.reshape(3, 3)
    return rotation_matrix @ np.diag(moments_kg_m2) @ rotation_matrix.T


def full_to_principal_inertia(inertia_kg_m2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments [kg·m²] (3,) and the frame's quaternion (wxyz) (4,) of a full inertia."""
    moments, axes = np.linalg.eigh(0.5 * (inertia_kg_m2 + inertia_kg_m2.T))
    if np.linalg.det(axes) < 0:  # a rotation, not a reflection
        axes[:, 2] = -axes[:, 2]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).reshape(9))
    return np.maximum(moments, 0.0), quat


def _parallel_axis(offset_m: np.ndarray) -> np.ndarray:
    """S(r) = |r|² 1 − r rᵀ [m²]: a unit point mass's inertia about a point at −r from it."""
    return float(offset_m @ offset_m) * np.eye(3) - np.outer(offset_m, offset_m)


def _check_payload(payload_kg: float) -> None:
    if not (math.isfinite(payload_kg) and payload_kg >= 0.0):
        raise LabError(f"payload_kg must be a finite mass >= 0 kg, got {payload_kg}")


def _refresh_constants(model: mujoco.MjModel) -> None:
    """Recompute what the compiler derives from the masses and inertial frames (subtree masses,
    a simple body's constant inertia ``dof_M0``, ``body_sameframe``, invweights)."""
    mujoco.mj_setConst(model, mujoco.MjData(model))
