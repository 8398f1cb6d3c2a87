"""What the arm's tip can touch: free space, a wall of a chosen stiffness, a soft spring pad.

The surface is the ``wall_box`` geom of ``assets/arm2.xml``, moved to the requested x and given
a contact softness that makes it a spring K [N/m] and a damper B [N·s/m] in series with nothing
(a Kelvin–Voigt surface, one-sided: it pushes, never pulls).

MuJoCo's soft contact is specified at the *acceleration* level. With ``solref = (−k, −b)``
(direct stiffness and damping) and a constant impedance ``solimp = (d, d, …)``, a contact at
penetration p and rate ṗ gets the reference acceleration −(k p + b ṗ)/d and the regulariser
R = (1 − d)/d · Â, where Â is MuJoCo's approximation of the inverse mass the contact sees
(``body_invweight0`` of the two bodies, computed once at the model's reference pose). At rest
the contact force is then exactly

    F = (k p + b ṗ) / ((1 − d) Â)       so      k = K (1 − d) Â,   b = B (1 − d) Â

gives a surface of stiffness K [N/m] and damping B [N·s/m], whatever the arm's pose. The
impedance d sets how much *extra* inertia the contact appears to have while it moves: the
penetration obeys ``(Λ + d / ((1 − d) Â)) p̈ = F_ext − K p − B ṗ``, Λ the tip's own mass along
the normal. With MuJoCo's default d ≈ 0.9–0.95 that added mass is 12–25 kg against Λ ≈ 0.5 kg
and a contact rings 5–7× slower than the spring would; :data:`CONTACT_IMPEDANCE` = 0.01 adds
14 g, so the wall is the physical spring the lesson claims (the tests measure both the static
stiffness and the ringing frequency √(K/Λ)).

The surface is frictionless (condim 1, the wall's priority wins the contact's parameters): it
pushes only along its normal, world −x.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from lab.errors import LabError
from lab.kinematics import TaskSpace, inverse_kinematics

EnvironmentKind = Literal["free", "wall", "spring"]
ENVIRONMENT_KINDS: tuple[EnvironmentKind, ...] = ("free", "wall", "spring")

#: MuJoCo's contact impedance d used for the surface (constant over the penetration).
CONTACT_IMPEDANCE = 0.01
#: Where the wall sits in free space (as in arm2.xml): out of the arm's reach [m].
FREE_WALL_X_M = 2.0
#: Name of the surface geom and its body in arm2.xml, and of the arm's tip geom.
WALL_GEOM, WALL_BODY, TIP_GEOM = "wall_box", "wall", "tip"
#: Colours of the surface: a grey wall, a green spring pad (RGBA 0–1).
WALL_RGBA = (0.55, 0.62, 0.7, 1.0)
SPRING_RGBA = (0.3, 0.72, 0.42, 1.0)
#: Where the inverse kinematics of :func:`joint_angles_at` starts: the elbow-bent branch [rad].
ELBOW_BENT_GUESS_RAD = np.array([1.2, -1.0])


@dataclass(frozen=True)
class Environment:
    """The surface in front of the arm.

    Attributes:
        kind: ``"free"`` (no surface within reach), ``"wall"`` or ``"spring"`` (a soft pad:
            the same mechanism, shown green, meant for low stiffness and little damping).
        surface_x_m: World x of the surface the tip touches (the wall's near face) [m].
        stiffness_n_m: K of the surface [N/m], > 0.
        damping_n_s_m: B of the surface [N·s/m], ≥ 0.
    """

    kind: EnvironmentKind = "free"
    surface_x_m: float = 0.7
    stiffness_n_m: float = 3.0e4
    damping_n_s_m: float = 20.0

    def __post_init__(self) -> None:
        if self.kind not in ENVIRONMENT_KINDS:
            raise LabError(
                f"environment kind must be one of {ENVIRONMENT_KINDS}, got {self.kind!r}"
            )
        if not (math.isfinite(self.stiffness_n_m) and self.stiffness_n_m > 0):
            raise LabError(
                f"stiffness_n_m must be a finite value > 0 N/m, got {self.stiffness_n_m}"
            )
        if not (math.isfinite(self.damping_n_s_m) and self.damping_n_s_m >= 0):
            raise LabError(
                f"damping_n_s_m must be a finite value >= 0 N·s/m, got {self.damping_n_s_m}"
            )
        if not math.isfinite(self.surface_x_m):
            raise LabError(f"surface_x_m must be finite [m], got {self.surface_x_m}")

    @property
    def has_surface(self) -> bool:
        return self.kind != "free"


def damping_for_ratio(stiffness_n_m: float, mass_kg: float, damping_ratio: float) -> float:
    """B = 2 ζ √(K m) [N·s/m]: the surface damping that gives a mass m on it the ratio ζ."""
    return 2.0 * damping_ratio * math.sqrt(stiffness_n_m * mass_kg)


def contact_inverse_mass(model: mujoco.MjModel) -> float:
    """Â [1/kg]: MuJoCo's approximate inverse mass of a tip–wall contact (``body_invweight0``)."""
    tip_body = int(model.geom_bodyid[_geom_id(model, TIP_GEOM)])
    wall_body = int(model.geom_bodyid[_geom_id(model, WALL_GEOM)])
    return float(model.body_invweight0[tip_body, 0] + model.body_invweight0[wall_body, 0])


def contact_softness(
    model: mujoco.MjModel, stiffness_n_m: float, damping_n_s_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """(solref, solimp) that make the tip–wall contact a spring K and damper B (module docstring).

    Returns:
        solref (2,) = (−k, −b) and solimp (5,) = (d, d, width, midpoint, power).
    """
    scale = (1.0 - CONTACT_IMPEDANCE) * contact_inverse_mass(model)
    solref = np.array([-stiffness_n_m * scale, -damping_n_s_m * scale])
    d = CONTACT_IMPEDANCE
    return solref, np.array([d, d, 0.001, 0.5, 2.0])


def apply_environment(model: mujoco.MjModel, environment: Environment) -> None:
    """Change ``model`` in place (a running Simulation's own ``simulation.model``, live): move
    the wall and set its softness; the next ``mj_step`` sees it."""
    geom = _geom_id(model, WALL_GEOM)
    body = int(model.geom_bodyid[geom])
    half_thickness = float(model.geom_size[geom, 0])
    x = environment.surface_x_m + half_thickness if environment.has_surface else FREE_WALL_X_M
    model.body_pos[body, 0] = x
    solref, solimp = contact_softness(model, environment.stiffness_n_m, environment.damping_n_s_m)
    model.geom_solref[geom] = solref
    model.geom_solimp[geom] = solimp
    model.geom_condim[geom] = 1
    model.geom_priority[geom] = max(int(model.geom_priority[_geom_id(model, TIP_GEOM)]) + 1, 1)
    model.geom_rgba[geom] = SPRING_RGBA if environment.kind == "spring" else WALL_RGBA


def contact_force_n(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The force the environment applies on the tip [N], world frame, shape (3,).

    Sums ``mj_contactForce`` over the tip's contacts, rotated from each contact frame to world
    (MuJoCo's contact force acts on geom 2 along the frame's normal, geom 1 gets minus it).
    """
    tip = _geom_id(model, TIP_GEOM)
    total = np.zeros(3)
    wrench = np.zeros(6)
    for index in range(int(data.ncon)):
        contact = data.contact[index]
        if tip not in (contact.geom1, contact.geom2):
            continue
        mujoco.mj_contactForce(model, data, index, wrench)
        world = contact.frame.reshape(3, 3).T @ wrench[:3]
        total += world if contact.geom2 == tip else -world
    return total


def penetration_m(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """How deep the tip is in the surface [m] (0 when not touching)."""
    tip = _geom_id(model, TIP_GEOM)
    depths = [
        -float(data.contact[i].dist)
        for i in range(int(data.ncon))
        if tip in (data.contact[i].geom1, data.contact[i].geom2)
    ]
    return max([0.0, *depths])


@dataclass(frozen=True)
class StiffnessProbe:
    """A surface's static stiffness measured with MuJoCo.

    Attributes:
        stiffness_n_m: ΔF / Δp between the two loads [N/m].
        forces_n: The normal contact forces at the two loads [N].
        penetrations_m: The penetrations at the two loads [m].
    """

    stiffness_n_m: float
    forces_n: tuple[float, float]
    penetrations_m: tuple[float, float]


#: The probe presses the tip with these forces [N] and waits this long at each [s].
PROBE_FORCES_N = (5.0, 15.0)
PROBE_SETTLE_S = 1.5
#: Tip height of the probe [m] and joint damping that settles it quickly [N·m·s/rad].
PROBE_HEIGHT_M = 0.8
PROBE_JOINT_DAMPING = 5.0


def measure_stiffness(model: mujoco.MjModel, environment: Environment) -> StiffnessProbe:
    """Press the tip on the surface with two constant forces and measure the penetration.

    Runs MuJoCo itself on a private copy of ``model`` (gravity off, the joints damped so the
    tip settles): the stiffness is the slope ΔF/Δp, so any offset cancels.
    """
    if not environment.has_surface:
        raise LabError("free space has no surface whose stiffness could be measured")
    probe = copy.deepcopy(model)
    apply_environment(probe, environment)
    probe.opt.gravity[:] = 0.0
    probe.dof_damping[:] = PROBE_JOINT_DAMPING
    probe.dof_frictionloss[:] = 0.0
    data = mujoco.MjData(probe)
    body = int(probe.geom_bodyid[_geom_id(probe, TIP_GEOM)])
    radius = float(probe.geom_size[_geom_id(probe, TIP_GEOM), 0])
    data.qpos[:] = joint_angles_at(probe, environment.surface_x_m - radius - 0.005, PROBE_HEIGHT_M)
    mujoco.mj_forward(probe, data)
    forces, depths = [], []
    for push_n in PROBE_FORCES_N:
        data.xfrc_applied[body, :3] = (push_n, 0.0, 0.0)
        for _ in range(int(round(PROBE_SETTLE_S / probe.opt.timestep))):
            mujoco.mj_step(probe, data)
        forces.append(-float(contact_force_n(probe, data)[0]))
        depths.append(penetration_m(probe, data))
    if not depths[1] > depths[0]:
        raise LabError(f"the probe did not press into the surface (penetrations {depths} m)")
    stiffness = (forces[1] - forces[0]) / (depths[1] - depths[0])
    return StiffnessProbe(stiffness, (forces[0], forces[1]), (depths[0], depths[1]))


def joint_angles_at(model: mujoco.MjModel, x_m: float, z_m: float) -> np.ndarray:
    """Joint angles (elbow bent, q2 < 0) putting the ee site at world (x, z) [rad]:
    :func:`lab.kinematics.inverse_kinematics` from an elbow-bent guess; a LabError if the point
    is out of reach."""
    return inverse_kinematics(TaskSpace(model), np.array([x_m, 0.0, z_m]), ELBOW_BENT_GUESS_RAD)


def _geom_id(model: mujoco.MjModel, name: str) -> int:
    try:
        return int(model.geom(name).id)
    except KeyError:
        raise LabError(f"the model has no geom {name!r} (expected assets/arm2.xml)") from None
