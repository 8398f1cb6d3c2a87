"""The planar 2-link arm's dynamics written linearly in its parameters: τ = Y(q, q̇, v, a) θ.

For two parallel hinges (the arm2 model: both about the world y axis, q = 0 hanging down) with
link lengths l1, l2 and gravity g, the rigid-body dynamics plus the joints' viscous damping are::

    M(q) a + C(q, q̇) v + g(q) + B v = Y(q, q̇, v, a) θ

    θ = (θ1, θ2, θ3, θ4, b1, b2)
      θ1 = J1 + m2 l1²            link 1's inertia about the shoulder, J1 = I1 + m1 lc1², plus
                                  link 2's mass carried at the elbow              [kg·m²]
      θ2 = J2 = I2 + m2 lc2²      link 2's inertia about the elbow                 [kg·m²]
      θ3 = m2 lc2                 link 2's first moment about the elbow            [kg·m]
      θ4 = m1 lc1 + m2 l1         link 1's first moment about the shoulder, with link 2's
                                  mass at the elbow                                [kg·m]
      b1, b2                      the joints' viscous damping                      [N·m·s/rad]

    M11 = θ1 + θ2 + 2 l1 θ3 cos q2,   M12 = M21 = θ2 + l1 θ3 cos q2,   M22 = θ2
    h = l1 θ3 sin q2,   C = [[−h q̇2, −h (q̇1 + q̇2)], [h q̇1, 0]]
    g1 = θ4 g sin q1 + θ3 g sin(q1 + q2),   g2 = θ3 g sin(q1 + q2)

(m_k, I_k, lc_k: link k's mass, inertia about its centre of mass and the distance of that centre
from the joint; a payload at the tool point is part of link 2: m2 → m2 + m_p, m2 lc2 → m2 lc2 +
m_p l2, J2 → J2 + m_p l2², so θ1..θ4 all grow with it.) C is the Christoffel form: with it
Ṁ − 2C = [[0, h (2 q̇1 + q̇2)], [−h (2 q̇1 + q̇2), 0]] is skew-symmetric, the property Slotine
and Li's stability proof needs. The damping multiplies v, not q̇: in Slotine–Li's law v = q̇_r, so
the closed loop gains (B + K_D) s of dissipation, and at v = q̇ the whole is MuJoCo's inverse
dynamics (``mj_inverse``: M q̈ + C q̇ + g + B q̇).

:func:`true_parameters` reads θ from a compiled model — each body's mass, centre of mass and
inertia, the joints' damping, the links' lengths — not from typed-in numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lab.errors import LabError

#: The parameters' names, in θ's order.
PARAMETER_NAMES = ("theta1_kg_m2", "theta2_kg_m2", "theta3_kg_m", "theta4_kg_m", "b1", "b2")
#: Their meanings, for a report.
PARAMETER_LABELS = (
    "θ1 = J1 + m2 l1² [kg·m²]",
    "θ2 = J2 [kg·m²]",
    "θ3 = m2 lc2 [kg·m]",
    "θ4 = m1 lc1 + m2 l1 [kg·m]",
    "b1 [N·m·s/rad]",
    "b2 [N·m·s/rad]",
)
#: Which parameters are inertial (a mass, a first moment or an inertia: > 0 for a real arm).
INERTIAL = np.array([True, True, True, True, False, False])
#: How far a link's centre of mass may sit off the link's line [m] for the parameter set to hold.
_OFF_LINE_TOLERANCE_M = 1e-9


@dataclass(frozen=True)
class PlanarArmGeometry:
    """What the regressor knows of the arm without any mass: its lengths and gravity.

    Attributes:
        l1_m: Shoulder-to-elbow length [m].
        l2_m: Elbow-to-tool length [m] (where a payload sits).
        gravity_m_s2: g [m/s²] (along −z).
    """

    l1_m: float
    l2_m: float
    gravity_m_s2: float


def regressor(
    geometry: PlanarArmGeometry,
    q_rad: np.ndarray,
    qd_rad_s: np.ndarray,
    v_rad_s: np.ndarray,
    a_rad_s2: np.ndarray,
) -> np.ndarray:
    """Y(q, q̇, v, a) [N·m per unit of each θ_i], shape (2, 6), with Y θ = M a + C(q, q̇) v + g + B v.

    Args:
        geometry: The arm's lengths and gravity.
        q_rad: Joint angles [rad], shape (2,).
        qd_rad_s: Joint velocities q̇ [rad/s], shape (2,) (C's argument).
        v_rad_s: The velocity C and B multiply [rad/s], shape (2,) (q̇_r in Slotine–Li).
        a_rad_s2: The acceleration M multiplies [rad/s²], shape (2,) (q̈_r in Slotine–Li).
    """
    q1, q2 = float(q_rad[0]), float(q_rad[1])
    qd1, qd2 = float(qd_rad_s[0]), float(qd_rad_s[1])
    v1, v2 = float(v_rad_s[0]), float(v_rad_s[1])
    a1, a2 = float(a_rad_s2[0]), float(a_rad_s2[1])
    return np.array(regressor_rows(geometry, q1, q2, qd1, qd2, v1, v2, a1, a2))


def regressor_rows(
    geometry: PlanarArmGeometry,
    q1: float,
    q2: float,
    qd1: float,
    qd2: float,
    v1: float,
    v2: float,
    a1: float,
    a2: float,
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """:func:`regressor` on plain floats, its two rows as tuples: what a controller running
    1000×/s calls (numpy on 2-vectors costs more than this algebra)."""
    l1, g = geometry.l1_m, geometry.gravity_m_s2
    c2, s2 = math.cos(q2), math.sin(q2)
    g12 = g * math.sin(q1 + q2)
    a12 = a1 + a2
    return (
        (
            a1,
            a12,
            l1 * (c2 * (2.0 * a1 + a2) - s2 * (qd2 * v1 + (qd1 + qd2) * v2)) + g12,
            g * math.sin(q1),
            v1,
            0.0,
        ),
        (0.0, a12, l1 * (c2 * a1 + s2 * qd1 * v1) + g12, 0.0, 0.0, v2),
    )


def mass_matrix(geometry: PlanarArmGeometry, theta: np.ndarray, q_rad: np.ndarray) -> np.ndarray:
    """M(q) [kg·m²], shape (2, 2), from θ (see the module docstring)."""
    coupling = geometry.l1_m * float(theta[2]) * math.cos(float(q_rad[1]))
    m22 = float(theta[1])
    m12 = m22 + coupling
    return np.array(((float(theta[0]) + m22 + 2.0 * coupling, m12), (m12, m22)))


def coriolis_matrix(
    geometry: PlanarArmGeometry, theta: np.ndarray, q_rad: np.ndarray, qd_rad_s: np.ndarray
) -> np.ndarray:
    """C(q, q̇) [kg·m²/s], shape (2, 2), the Christoffel form (Ṁ − 2C skew-symmetric)."""
    h = geometry.l1_m * float(theta[2]) * math.sin(float(q_rad[1]))
    qd1, qd2 = float(qd_rad_s[0]), float(qd_rad_s[1])
    return np.array(((-h * qd2, -h * (qd1 + qd2)), (h * qd1, 0.0)))


def mass_matrix_rate(
    geometry: PlanarArmGeometry, theta: np.ndarray, q_rad: np.ndarray, qd_rad_s: np.ndarray
) -> np.ndarray:
    """Ṁ(q, q̇) = ∂M/∂q2 · q̇2 [kg·m²/s], shape (2, 2)."""
    h = geometry.l1_m * float(theta[2]) * math.sin(float(q_rad[1]))
    qd2 = float(qd_rad_s[1])
    return np.array(((-2.0 * h * qd2, -h * qd2), (-h * qd2, 0.0)))


def planar_geometry(model: mujoco.MjModel, tool_site: str = "ee") -> PlanarArmGeometry:
    """The lengths and gravity of a planar 2-link arm, read from ``model``.

    l1 is the distance from the shoulder's anchor to the elbow's, l2 from the elbow's to
    ``tool_site``, both at q = 0 (in the arm's plane). Refused (LabError) unless the model has
    exactly two hinges, about the same axis, with gravity along −z.
    """
    _check_planar_two_link(model)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    shoulder, elbow = data.xanchor[0], data.xanchor[1]
    try:
        tool = data.site_xpos[int(model.site(tool_site).id)]
    except KeyError:
        raise LabError(f"the model has no site {tool_site!r} at its tool point") from None
    gravity = np.asarray(model.opt.gravity, dtype=float)
    if not np.allclose(gravity[:2], 0.0) or gravity[2] >= 0:
        raise LabError(f"the regressor assumes gravity along −z, got {gravity.tolist()}")
    return PlanarArmGeometry(
        l1_m=float(np.linalg.norm(elbow - shoulder)),
        l2_m=float(np.linalg.norm(tool - elbow)),
        gravity_m_s2=float(-gravity[2]),
    )


def true_parameters(model: mujoco.MjModel) -> np.ndarray:
    """θ [SI units of each, see the module docstring], shape (6,), computed from ``model``.

    Every body that moves with link 1 only counts into J1 and m1 lc1; every body that moves with
    link 2 (link 2, the wrist, a payload merged into one of them) into J2, m2 and m2 lc2 — each
    body's inertia about the joint axis by the parallel-axis theorem, I_yy + m (Δx² + Δz²) at
    q = 0, from MuJoCo's own ``xipos`` and ``ximat``. The damping is ``dof_damping``.

    Raises:
        LabError: If the model is not a planar 2-link arm (see :func:`planar_geometry`), has
            armature (it would add to M11 and M22 alone, outside this parameter set), or a
            centre of mass off its link's line (this set has no term for it).
    """
    geometry = planar_geometry(model)
    if np.any(model.dof_armature != 0.0):
        raise LabError(
            f"the 2-link parameter set has no armature term, the model has "
            f"{model.dof_armature.tolist()} kg·m²"
        )
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    axis = np.abs(data.xaxis[0])  # the hinges' common axis: world y for arm2
    tool = data.site_xpos[int(model.site("ee").id)]
    directions = (_unit(data.xanchor[1] - data.xanchor[0]), _unit(tool - data.xanchor[1]))
    sums = {1: np.zeros(3), 2: np.zeros(3)}  # per link: mass, first moment, inertia about joint
    for body in range(1, model.nbody):
        link = _link_of(model, body)
        if link == 0 or model.body_mass[body] == 0.0:
            continue
        mass = float(model.body_mass[body])
        anchor, down = data.xanchor[link - 1], directions[link - 1]
        offset = data.xipos[body] - anchor
        along = float(offset @ down)
        off_line = offset - along * down - float(offset @ axis) * axis
        if np.linalg.norm(off_line) > _OFF_LINE_TOLERANCE_M:
            raise LabError(
                f"body {model.body(body).name!r}'s centre of mass is "
                f"{np.linalg.norm(off_line):.3g} m off its link's line: the 2-link set needs it on"
            )
        rotation = data.ximat[body].reshape(3, 3)
        inertia = rotation @ np.diag(model.body_inertia[body]) @ rotation.T
        about_joint = float(axis @ inertia @ axis) + mass * along**2
        sums[link] += (mass, mass * along, about_joint)
    m2, first_moment2, j2 = sums[2]
    _, first_moment1, j1 = sums[1]
    l1 = geometry.l1_m
    damping = model.dof_damping
    return np.array(
        (j1 + m2 * l1**2, j2, first_moment2, first_moment1 + m2 * l1, damping[0], damping[1])
    )


def payload_parameters(geometry: PlanarArmGeometry, payload_kg: float) -> np.ndarray:
    """What a point mass m_p at the tool adds to θ, shape (6,): (m_p l1², m_p l2², m_p l2,
    m_p l1, 0, 0) (it rides on link 2 at l2 from the elbow)."""
    l1, l2 = geometry.l1_m, geometry.l2_m
    return payload_kg * np.array((l1**2, l2**2, l2, l1, 0.0, 0.0))


def _check_planar_two_link(model: mujoco.MjModel) -> None:
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    if model.njnt != 2 or any(int(kind) != hinge for kind in model.jnt_type):
        raise LabError(f"the 2-link regressor needs exactly two hinges, the model has {model.njnt}")
    if model.jnt_bodyid[1] == model.jnt_bodyid[0] or model.body_parentid[
        model.jnt_bodyid[1]
    ] != int(model.jnt_bodyid[0]):
        raise LabError("the 2-link regressor needs the elbow's body to be the shoulder's child")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    if abs(abs(float(data.xaxis[0] @ data.xaxis[1])) - 1.0) > 1e-12:
        raise LabError("the 2-link regressor needs the two hinges about the same axis")


def _link_of(model: mujoco.MjModel, body: int) -> int:
    """1 if ``body`` moves with the shoulder only, 2 if with the elbow, 0 if fixed."""
    shoulder, elbow = int(model.jnt_bodyid[0]), int(model.jnt_bodyid[1])
    while body != 0:
        if body == elbow:
            return 2
        if body == shoulder:
            return 1
        body = int(model.body_parentid[body])
    return 0


def _unit(vector: np.ndarray) -> np.ndarray:
    """``vector`` / |``vector``|: a link's direction at q = 0 (−z for arm2 hanging down)."""
    return np.asarray(vector / np.linalg.norm(vector))
