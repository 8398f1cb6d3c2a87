"""Cartesian impedance control of a torque-controlled arm (Franka, KUKA iiwa style).

Plain impedance (``inertia_shaping=False``, Hogan 1985)::

    F = K_d (x_d − x) + B_d (ẋ_d − ẋ),        τ = Jᵀ F + g(q)

With the arm's own dynamics ``Λ(q) ẍ + μ(q, q̇) = F + F_ext`` (g cancelled), the closed loop is

    Λ(q) ẍ + μ + (B_d + B_arm) (ẋ − ẋ_d) + K_d (x − x_d) = F_ext,     B_arm = J⁻ᵀ b J⁻¹

so the stiffness is the one asked for, but the **apparent inertia is the arm's own
Λ(q) = (J M⁻¹ Jᵀ)⁻¹** — configuration dependent and not diagonal in general — and the arm's
joint damping b adds B_arm at the tip (for arm2 at q = (0.6, 0.9): Λ ≈ diag(2.9, 0.48) kg,
B_arm,xx ≈ 2.5 N·s/m). The damping ratio along an axis where Λ is nearly diagonal is thus
ζ ≈ (B_d + B_arm) / (2 √(K_d Λ)), with Λ taken where the tip oscillates (the 17 mm deflection
of a 5 N push along x raises Λ_xx by 9 %). μ is velocity-quadratic (negligible in slow
motion); joint friction, unknown to the model, acts on the tip as a force J⁻ᵀ τ_friction that
only K_d resists: the arm can stick short of x_d by up to |J⁻ᵀ τ_friction| / K_d. No force sensor
is needed, and no ẍ_d is fed forward (a moving target lags by Λ ẍ_d / K_d).

Inertia shaping (``inertia_shaping=True``, the operational-space form of Siciliano et al.,
*Robotics*, §9.3, with a wrist force sensor): with e = x_d − x and the measured external force
F_ext (world, from the wrist sensor: minus its reading, rotated to world)::

    a = ẍ_d + M_d⁻¹ (K_d e + B_d ė + F_ext)              desired task acceleration
    F = Λ (a − J̇ q̇) + Λ J M⁻¹ c − F_ext                  ⇔  τ = M J⁻¹ (a − J̇ q̇) + c + g − Jᵀ F_ext
      = Λ M_d⁻¹ (K_d e + B_d ė) + (Λ M_d⁻¹ − I) F_ext + Λ ẍ_d + μ

where c(q, q̇) is the nominal model's Coriolis/centrifugal torque plus its joint viscous damping
b q̇ (MuJoCo's RNE and ``dof_damping``). This makes the closed loop exactly
``M_d ë' + B_d ė' + K_d e' = F_ext`` with e' = x − x_d: the **apparent inertia is M_d**
(diagonal, per task axis), and the damping ratio per axis is ζ = B_d / (2 √(K_d M_d)).
The F_ext term vanishes only if M_d = Λ, which a diagonal M_d can match only where Λ is
diagonal: the sensorless law can give no inertia but the arm's own. The exactness is up to the
model: the sensor delay and noise, the actuator lag, the torque limit, unmodelled joint friction.
Near a singularity J⁻¹ blows up; keep away from the stretched-out arm with shaping on.

Only the task axes (world x and z for the planar arm) are controlled; ``x_d_m`` is a world
3-vector whose other components are ignored. The joint reference of the simulation
(``observation.q_ref``) is ignored: the target is ``x_d_m``, settable live.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lab.controllers.base import Command, Observation, Terms
from lab.errors import LabError
from lab.kinematics import TaskSpace


@dataclass(frozen=True)
class CartesianImpedance:
    """The target behaviour of the tip, per task axis (world x, z): ``M_d ë + B_d ė + K_d e = F``.

    Attributes:
        stiffness_n_m: K_d per task axis [N/m], ≥ 0.
        damping_n_s_m: B_d per task axis [N·s/m], ≥ 0.
        mass_kg: M_d per task axis [kg], > 0: the apparent inertia under inertia shaping and
            the admittance controller's virtual mass (unused by plain impedance).
    """

    stiffness_n_m: tuple[float, float]
    damping_n_s_m: tuple[float, float]
    mass_kg: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        for name, low, strict in (
            ("stiffness_n_m", 0.0, False),
            ("damping_n_s_m", 0.0, False),
            ("mass_kg", 0.0, True),
        ):
            values = getattr(self, name)
            if len(values) == 0 or not all(math.isfinite(v) for v in values):
                raise LabError(f"{name} must be finite values per task axis, got {values}")
            if any((v <= low) if strict else (v < low) for v in values):
                relation = ">" if strict else ">="
                raise LabError(f"{name} must be {relation} {low} per task axis, got {values}")
        if not len(self.stiffness_n_m) == len(self.damping_n_s_m) == len(self.mass_kg):
            raise LabError(
                "stiffness_n_m, damping_n_s_m and mass_kg need one value per task axis each, got "
                f"{self.stiffness_n_m}, {self.damping_n_s_m}, {self.mass_kg}"
            )

    def damping_ratio(self, mass_kg: tuple[float, ...] | None = None) -> tuple[float, ...]:
        """ζ = B_d / (2 √(K_d M)) per axis, with M = ``mass_kg`` (default M_d); inf if K_d = 0."""
        masses = self.mass_kg if mass_kg is None else mass_kg
        return tuple(
            b / (2.0 * math.sqrt(k * m)) if k > 0 else math.inf
            for k, b, m in zip(self.stiffness_n_m, self.damping_n_s_m, masses, strict=True)
        )

    @classmethod
    def critically_damped(
        cls, stiffness_n_m: tuple[float, float], mass_kg: tuple[float, float], zeta: float = 1.0
    ) -> CartesianImpedance:
        """K_d and M_d given, B_d = 2 ζ √(K_d M_d) per axis."""
        damping = tuple(
            2.0 * zeta * math.sqrt(k * m) for k, m in zip(stiffness_n_m, mass_kg, strict=True)
        )
        return cls(stiffness_n_m, (damping[0], damping[1]), mass_kg)


def external_force_from_sensor(
    task: TaskSpace, sensors: np.ndarray, address: int, sensor_site: str
) -> np.ndarray:
    """The external force on the tip [N], world (3,): minus the wrist reading, rotated to world.

    The wrist body is massless, so the force sensor reads exactly minus the force the
    environment applies, in the sensor site's frame. ``task`` must be updated at the measured q.
    """
    return -(task.site_rotation(sensor_site) @ sensors[address : address + 3])


def sensor_address(model: mujoco.MjModel, sensor: str) -> tuple[int, str]:
    """(sensordata address, site name) of a 3-axis force sensor of the model."""
    try:
        entry = model.sensor(sensor)
    except KeyError:
        raise LabError(f"the model has no sensor {sensor!r}") from None
    if int(entry.dim[0]) != 3 or int(entry.objtype[0]) != int(mujoco.mjtObj.mjOBJ_SITE):
        raise LabError(f"sensor {sensor!r} is not a 3-axis sensor at a site")
    return int(entry.adr[0]), str(model.site(int(entry.objid[0])).name)


#: The command terms of plain impedance, in the order :class:`Terms` keeps them.
_PLAIN_TERMS = ("stiffness", "damping", "gravity")


def low_pass_alpha(dt_s: float, cutoff_hz: float) -> float:
    """Exact-discretisation factor of a first-order low-pass: α = 1 − exp(−2π f_c h);
    1 (no filtering) for ``cutoff_hz = inf``."""
    if not cutoff_hz > 0:
        raise LabError(f"force_filter_hz must be > 0 Hz (inf = no filter), got {cutoff_hz}")
    return 1.0 if math.isinf(cutoff_hz) else 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt_s)


class ImpedanceController:
    """Cartesian impedance on the task axes (see the module docstring for both laws).

    Attributes (settable live, read every period):
        impedance: K_d, B_d (and M_d with inertia shaping).
        x_d_m: Target position [m], world (3,).
        xd_d_m_s: Target velocity ẋ_d [m/s], world (3,) (default zero).
        xdd_d_m_s2: Target acceleration ẍ_d [m/s²], world (3,) (inertia shaping only).
        inertia_shaping: Which law.
        force_filter_hz: Low-pass on the sensed force for inertia shaping [Hz] (inf = none).

    Attributes (read-only, refreshed every period):
        force_command_n: The task force F commanded last period [N], world (3,).
        measured_force_n: The (filtered) external force from the wrist sensor [N], world (3,);
            zero without inertia shaping (the plain law does not use the sensor).
        position_m / velocity_m_s: Tip position [m] and velocity [m/s] from the measured joints.
        task: The :class:`TaskSpace` at the measured state (Λ, J, M, g for plots).

    Command terms [N·m] (they add up to τ): ``"stiffness"`` Jᵀ(S K_d e), ``"damping"``
    Jᵀ(S B_d ė) with S = I (plain) or Λ M_d⁻¹ (shaping); with shaping also ``"force_feedback"``
    Jᵀ(Λ M_d⁻¹ − I) F_ext and ``"inertial"`` Jᵀ(Λ ẍ_d + μ); ``"gravity"`` g(q).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        impedance: CartesianImpedance,
        x_d_m: np.ndarray,
        dt_s: float,
        *,
        site: str = "ee",
        inertia_shaping: bool = False,
        sensor: str = "ee_force",
        force_filter_hz: float = math.inf,
    ) -> None:
        if not dt_s > 0:
            raise LabError(f"dt_s must be > 0 s, got {dt_s}")
        self._task = TaskSpace(model, site)
        self._axes = list(self._task.axes)
        self._joint_damping = np.array(self._task.model.dof_damping)
        # The plain law's own evaluation of x, J and g(q) on the TaskSpace's (nominal) model,
        # on a data of its own kept at rest (qvel = 0, so RNE gives g): the mass matrix the
        # TaskSpace also computes is not needed there (see _plain).
        self._model = self._task.model
        self._data = mujoco.MjData(self._model)
        self._qpos = self._data.qpos
        self._site_id = int(self._model.site(site).id)
        self._site_position = self._data.site_xpos[self._site_id]
        self._jacobian_full = np.zeros((3, self._task.n_joints))
        self._gravity = np.zeros(self._task.n_joints)
        self._velocity = np.zeros(3)
        #: The measured (q, q̇) the TaskSpace has yet to be updated at (the plain law's path).
        self._task_pending: tuple[np.ndarray, np.ndarray] | None = None
        self.dt_s = dt_s
        self.impedance = impedance
        self.x_d_m = np.array(x_d_m, dtype=float)
        if self.x_d_m.shape != (3,):
            raise LabError(f"x_d_m must be a world 3-vector [m], got shape {self.x_d_m.shape}")
        self.xd_d_m_s = np.zeros(3)
        self.xdd_d_m_s2 = np.zeros(3)
        self.inertia_shaping = inertia_shaping
        self.force_filter_hz = force_filter_hz
        low_pass_alpha(dt_s, force_filter_hz)
        self._sensor_address, self._sensor_site = (0, site)
        self._has_sensor = sensor in [model.sensor(i).name for i in range(model.nsensor)]
        if self._has_sensor:
            self._sensor_address, self._sensor_site = sensor_address(model, sensor)
        elif inertia_shaping:
            raise LabError(
                f"inertia shaping needs the force sensor {sensor!r}, which the model lacks"
            )
        self.force_command_n = np.zeros(3)
        self.measured_force_n = np.zeros(3)
        self.reset()

    def reset(self) -> None:
        """Forget the force filter and the last command."""
        self.force_command_n[:] = 0.0
        self.measured_force_n[:] = 0.0
        self._filter_started = False

    @property
    def task(self) -> TaskSpace:
        """The :class:`TaskSpace` at the last measured state (J, M, Λ, g for plots and tests).

        The plain law computes only what it needs each period (x, J, g: :meth:`_plain`); the
        TaskSpace is brought to that state when read, with the same MuJoCo calls, so it holds
        the very same numbers.
        """
        pending = self._task_pending
        if pending is not None:
            self._task_pending = None
            self._task.update(*pending)
        return self._task

    @property
    def position_m(self) -> np.ndarray:
        """Tip position from the measured q [m], world (3,) (a copy)."""
        return self.task.position_m.copy()

    @property
    def velocity_m_s(self) -> np.ndarray:
        """Tip velocity J q̇ from the measured q̇ [m/s], world (3,) (a copy)."""
        return self.task.velocity_m_s.copy()

    def compute(self, observation: Observation) -> Command:
        axes, impedance = self._axes, self.impedance
        if len(impedance.stiffness_n_m) != len(axes):
            raise LabError(f"impedance needs {len(axes)} values per field, got {impedance}")
        if not self.inertia_shaping:
            return self._plain(observation)
        self._task_pending = None
        task = self._task
        task.update(observation.q, observation.qd)
        stiffness = np.asarray(impedance.stiffness_n_m)
        damping = np.asarray(impedance.damping_n_s_m)
        error = self.x_d_m[axes] - task.position_m[axes]
        error_rate = self.xd_d_m_s[axes] - task.velocity_m_s[axes]
        return self._shaped(
            observation, stiffness * error, damping * error_rate, task.gravity_nm.copy()
        )

    def _plain(self, observation: Observation) -> Command:
        """τ = Jᵀ (K_d e + B_d ė) + g, in plain floats: on two task axes and two joints numpy's
        per-call overhead is most of the cost, and this runs 1000×/s.

        x, J and g come from the MuJoCo calls :meth:`TaskSpace.update` makes, less the mass
        matrix (mj_crb, mj_fullM) and the TaskSpace's copies: 16 → 8 µs a period for arm2
        (measured); ẋ = J q̇ is the same ``np.dot`` (a sum in floats would round differently).
        """
        model, data, impedance = self._model, self._data, self.impedance
        self._qpos[:] = observation.q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, self._jacobian_full, None, self._site_id)
        # RNE at q̇ = 0 (this data's qvel stays zero), q̈ = 0: exactly g(q).
        mujoco.mj_rne(model, data, 0, self._gravity)
        np.dot(self._jacobian_full, observation.qd, out=self._velocity)
        self._task_pending = (observation.q.copy(), observation.qd.copy())
        position, velocity = self._site_position.tolist(), self._velocity.tolist()
        x_d, xd_d = self.x_d_m.tolist(), self.xd_d_m_s.tolist()
        jacobian_full = self._jacobian_full.tolist()  # one row per world axis
        gravity = self._gravity.tolist()
        n = len(gravity)
        tau_k, tau_b, tau = [0.0] * n, [0.0] * n, [0.0] * n
        command = self.force_command_n
        command[:] = 0.0
        for axis, k, b in zip(
            self._axes, impedance.stiffness_n_m, impedance.damping_n_s_m, strict=True
        ):
            row = jacobian_full[axis]
            force_k = k * (x_d[axis] - position[axis])
            force_b = b * (xd_d[axis] - velocity[axis])
            force = force_k + force_b
            command[axis] = force
            for j in range(n):
                tau_k[j] += row[j] * force_k
                tau_b[j] += row[j] * force_b
                tau[j] += row[j] * force
        terms = Terms(_PLAIN_TERMS, tau_k + tau_b + gravity, n)
        return Command(np.array([t + g for t, g in zip(tau, gravity, strict=True)]), terms)

    def _shaped(
        self,
        observation: Observation,
        force_k: np.ndarray,
        force_b: np.ndarray,
        gravity: np.ndarray,
    ) -> Command:
        """The inertia-shaping law (module docstring), with the measured external force."""
        if not self._has_sensor:
            raise LabError("inertia shaping needs a wrist force sensor, which the model lacks")
        task, axes = self._task, self._axes
        external = self._filtered_external_force(observation)[axes]
        inertia = task.task_inertia_kg
        shaping = inertia / np.asarray(self.impedance.mass_kg)  # Λ M_d⁻¹ (M_d diagonal)
        jacobian_t = task.jacobian.T
        # c(q, q̇) of the nominal model: Coriolis/centrifugal plus its joint viscous damping b q̇
        # (friction loss is not in the nominal model: the unmodelled effect).
        coriolis = (
            task.coriolis_gravity_nm() - task.gravity_nm + self._joint_damping * observation.qd
        )
        # μ = Λ (J M⁻¹ c − J̇ q̇)
        mu = inertia @ (
            task.jacobian @ (task.mass_matrix_inverse @ coriolis) - task.jacobian_dot_qd()
        )
        inertial = inertia @ self.xdd_d_m_s2[axes] + mu
        force_feedback = shaping @ external - external
        shaped_k, shaped_b = shaping @ force_k, shaping @ force_b
        force = shaped_k + shaped_b + force_feedback + inertial
        self.force_command_n[:] = 0.0
        self.force_command_n[axes] = force
        terms = {
            "stiffness": jacobian_t @ shaped_k,
            "damping": jacobian_t @ shaped_b,
            "force_feedback": jacobian_t @ force_feedback,
            "inertial": jacobian_t @ inertial,
            "gravity": gravity,
        }
        return Command(jacobian_t @ force + gravity, terms)

    def _filtered_external_force(self, observation: Observation) -> np.ndarray:
        raw = external_force_from_sensor(
            self._task, observation.sensors, self._sensor_address, self._sensor_site
        )
        alpha = low_pass_alpha(self.dt_s, self.force_filter_hz)
        if not self._filter_started:
            self.measured_force_n[:] = raw
            self._filter_started = True
        else:
            self.measured_force_n += alpha * (raw - self.measured_force_n)
        return self.measured_force_n
