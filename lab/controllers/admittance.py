"""Admittance control of a position-controlled arm with a wrist force sensor (UR, FANUC style).

Two loops, run every control period h:

* **Outer (admittance) loop**, per task axis, on the commanded pose x_c::

      M_d (ẍ_c − ẍ_d) + B_d (ẋ_c − ẋ_d) + K_d (x_c − x_d) = F_ext

  integrated by exact discretisation in the error e = x_c − x_d, which obeys
  ``M_d ë + B_d ė + K_d e = F_ext``: zero-order hold on F_ext over the period, the matrix
  exponential of the per-axis 2-state system (recomputed only when M_d, B_d or K_d change);
  x_d is carried over the period by its ẋ_d and ẍ_d, so a target moved with its velocity fed
  forward is followed without lag, while a jump of x_d with ẋ_d = 0 is smoothed by the
  virtual dynamics. F_ext is the external force on the tip in the world frame: minus the wrist sensor's
  reading (the wrist is massless: the sensor reads minus the applied force, in the ``ee_sensor``
  frame), rotated to world with the measured configuration, then low-passed with cutoff
  ``force_filter_hz`` (first order, exact discretisation α = 1 − exp(−2π f_c h)).
  With ẋ_d = ẍ_d = 0 (the default) this is ``M_d ẍ_c + B_d ẋ_c + K_d (x_c − x_d) = F_ext``.
* **Inner (position) loop**: ``q_ref = IK(x_c)`` (damped least squares warm-started from the
  previous q_ref, so it stays on its elbow branch), ``q̇_ref = J(q_ref)⁻¹ ẋ_c``, and a stiff joint
  PD with gravity compensation::

      τ = K_p (q_ref − q) + K_d,inner (q̇_ref − q̇) + g(q)

Both joints share K_p and K_d,inner. K_d,inner has a hard upper limit from the sampling, see
:func:`inner_damping_limit_nms_rad` (≈ 43 N·m·s/rad for arm2 near the stretched arm at 1 kHz);
with a scalar gain the heavy shoulder is then the less damped joint. The inner loop's own static
compliance adds in series: ``Δx = (K_d⁻¹ + J K_p⁻¹ Jᵀ) F``, so K_p must be large for the
tip to show K_d (K_p = 6000 N·m/rad: +3 % along z at q = (0.6, 0.9)).

The tip then follows x_c as closely as the inner loop is stiff: joint friction (unmodelled)
leaves a joint error of only τ_friction / K_p, which is why admittance control tracks well in free
space. The price is the contact with a stiff environment: the stiff inner loop plus the sensor
force in the outer loop form a loop whose gain grows with the environment stiffness.
The joint reference of the simulation (``observation.q_ref``) is ignored: the target is
``x_d_m``, settable live.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import scipy.linalg

from lab.controllers.base import Command, Observation, Terms
from lab.controllers.impedance import (
    CartesianImpedance,
    low_pass_alpha,
    sensor_address,
)
from lab.errors import LabError
from lab.kinematics import TaskSpace, damped_pseudo_inverse_apply, inverse_kinematics

#: Newton steps of the warm-started IK per control period (it converges in one or two).
_IK_ITERATIONS = 4
#: λ² of the damped least squares [m²]: negligible against J Jᵀ (~0.1 m²) away from the
#: stretched-out arm, so IK converges quadratically, yet finite at the singularity.
_IK_DAMPING_M2 = 1e-6
#: The command terms, in the order :class:`Terms` keeps them.
_TERMS = ("p", "d", "gravity")


def admittance_transition(
    impedance: CartesianImpedance, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exact one-period map of ``M ë + B ė + K e = F`` per axis, F held over the period.

    Returns:
        (Φ, Γ): Φ of shape (axes, 2, 2) and Γ of shape (axes, 2) with
        ``[e, ė]_{k+1} = Φ [e, ė]_k + Γ F_k``, e = x_c − x_d.
    """
    n = len(impedance.stiffness_n_m)
    phi, gamma = np.zeros((n, 2, 2)), np.zeros((n, 2))
    for axis, (k, b, m) in enumerate(
        zip(impedance.stiffness_n_m, impedance.damping_n_s_m, impedance.mass_kg, strict=True)
    ):
        augmented = np.zeros((3, 3))
        augmented[0, 1] = 1.0
        augmented[1, :] = (-k / m, -b / m, 1.0 / m)
        exponential = scipy.linalg.expm(augmented * dt_s)
        phi[axis], gamma[axis] = exponential[:2, :2], exponential[:2, 2]
    return phi, gamma


def inner_damping_limit_nms_rad(mass_matrix_kg_m2: np.ndarray, dt_s: float) -> float:
    """The largest inner-loop D gain [N·m·s/rad] that the sampled velocity loop survives.

    The D term acts on the velocity measured at the start of each period, so over one period
    h the joint velocities follow ``v ← (I − h K_d,inner M⁻¹) v`` (the P term and gravity are
    slow beside it): stable only while ``K_d,inner · h · λ_max(M⁻¹) < 2``. The lightest
    direction of the arm sets the limit: for arm2 (elbow inertia 0.08 kg·m²) it is ~80 at
    q2 = 0.9 rad and falls to ~43 N·m·s/rad as the arm straightens (q2 → 0). Above it the
    elbow chatters between the torque limits.
    """
    largest = float(np.linalg.eigvalsh(np.linalg.inv(mass_matrix_kg_m2)).max())
    return 2.0 / (dt_s * largest)


class AdmittanceController:
    """Admittance outer loop + stiff joint PD inner loop (see the module docstring).

    Attributes (settable live, read every period):
        impedance: M_d, B_d, K_d per task axis (the virtual mass–spring–damper of x_c).
        x_d_m: Target position [m], world (3,); ``xd_d_m_s`` [m/s] and ``xdd_d_m_s2`` [m/s²]
            its velocity and acceleration (default zero).
        inner_kp_nm_rad: Inner joint stiffness K_p [N·m/rad].
        inner_kd_nms_rad: Inner joint damping [N·m·s/rad].
        force_filter_hz: Cutoff of the sensed-force low-pass [Hz] (inf = no filter).

    Attributes (read-only, refreshed every period):
        x_c_m: Commanded pose from the admittance law [m], world (3,).
        xd_c_m_s: Its velocity [m/s], world (3,).
        measured_force_n: Filtered external force [N], world (3,): what the outer loop integrates.
        q_ref_rad / qd_ref_rad_s: The inner loop's joint reference (IK of x_c) [rad], [rad/s].
        position_m: Tip position from the measured q [m], world (3,).

    Command terms [N·m] (they add up to τ): ``"p"`` K_p (q_ref − q), ``"d"`` K_d (q̇_ref − q̇),
    ``"gravity"`` g(q).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        impedance: CartesianImpedance,
        x_d_m: np.ndarray,
        dt_s: float,
        *,
        inner_kp_nm_rad: float,
        inner_kd_nms_rad: float,
        force_filter_hz: float,
        site: str = "ee",
        sensor: str = "ee_force",
    ) -> None:
        if not dt_s > 0:
            raise LabError(f"dt_s must be > 0 s, got {dt_s}")
        for name, value in (
            ("inner_kp_nm_rad", inner_kp_nm_rad),
            ("inner_kd_nms_rad", inner_kd_nms_rad),
        ):
            if not (math.isfinite(value) and value >= 0):
                raise LabError(f"{name} must be a finite value >= 0, got {value}")
        low_pass_alpha(dt_s, force_filter_hz)
        self._task = TaskSpace(model, site)
        self._reference_task = TaskSpace(model, site)
        self._axes = list(self._task.axes)
        self._off_axes_list = [axis for axis in range(3) if axis not in self._axes]
        self._sensor_address, self._sensor_site = sensor_address(model, sensor)
        # Each period needs only g(q) and the sensor's rotation at the measured q: evaluated on
        # a data of its own (kept at rest: RNE gives g) of the TaskSpace's (nominal) model, with
        # the MuJoCo calls TaskSpace.update makes less the Jacobian and the mass matrix.
        self._model = self._task.model
        self._data = mujoco.MjData(self._model)
        self._qpos = self._data.qpos
        sensor_site_id = int(self._model.site(self._sensor_site).id)
        self._sensor_rotation = self._data.site_xmat[sensor_site_id].reshape(3, 3)  # a view
        self._gravity = np.zeros(self._task.n_joints)
        #: The measured (q, q̇) the TaskSpace has yet to be updated at.
        self._task_pending: tuple[np.ndarray, np.ndarray] | None = None
        #: The low-pass factor and the cutoff it is for (exp per period otherwise).
        self._alpha, self._alpha_hz = low_pass_alpha(dt_s, force_filter_hz), force_filter_hz
        self.dt_s = dt_s
        self.impedance = impedance
        self.x_d_m = np.array(x_d_m, dtype=float)
        if self.x_d_m.shape != (3,):
            raise LabError(f"x_d_m must be a world 3-vector [m], got shape {self.x_d_m.shape}")
        self.xd_d_m_s = np.zeros(3)
        self.xdd_d_m_s2 = np.zeros(3)
        self.inner_kp_nm_rad = inner_kp_nm_rad
        self.inner_kd_nms_rad = inner_kd_nms_rad
        self.force_filter_hz = force_filter_hz
        self.x_c_m = np.zeros(3)
        self.xd_c_m_s = np.zeros(3)
        self.measured_force_n = np.zeros(3)
        self.q_ref_rad = np.zeros(self._task.n_joints)
        self.qd_ref_rad_s = np.zeros(self._task.n_joints)
        self._transition_for: CartesianImpedance | None = None
        self._phi, self._gamma = np.zeros((0, 2, 2)), np.zeros((0, 2))
        self._phi_floats: list[list[list[float]]] = []
        self._gamma_floats: list[list[float]] = []
        self.reset()

    def reset(self) -> None:
        """Forget x_c, the force filter and the IK warm start.

        Until the next :meth:`compute` x_c reads x_d; that first call then starts x_c where the
        tip is and moving as it moves, the filter at the first reading and q_ref at the measured
        q, so a (re)start is bumpless: x_c travels to x_d along the virtual dynamics instead of
        the stiff inner loop yanking the arm there.
        """
        self.x_c_m[:] = self.x_d_m
        self.xd_c_m_s[:] = 0.0
        self.measured_force_n[:] = 0.0
        self._started = False

    @property
    def task(self) -> TaskSpace:
        """The :class:`TaskSpace` at the last measured state (J, M, g), brought there when read
        (a period computes only g and the sensor's rotation), with the same MuJoCo calls."""
        pending = self._task_pending
        if pending is not None:
            self._task_pending = None
            self._task.update(*pending)
        return self._task

    @property
    def inner_kd_limit_nms_rad(self) -> float:
        """:func:`inner_damping_limit_nms_rad` at the last measured q [N·m·s/rad]: the inner
        K_d above which the joint loop chatters here (a slider can show it)."""
        return inner_damping_limit_nms_rad(self.task.mass_matrix, self.dt_s)

    @property
    def position_m(self) -> np.ndarray:
        """Tip position from the measured q [m], world (3,) (a copy)."""
        return self.task.position_m.copy()

    def compute(self, observation: Observation) -> Command:
        axes, model, data = self._axes, self._model, self._data
        self._qpos[:] = observation.q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        # RNE at q̇ = 0 (this data's qvel stays zero), q̈ = 0: exactly g(q).
        mujoco.mj_rne(model, data, 0, self._gravity)
        self._task_pending = (observation.q.copy(), observation.qd.copy())
        # As external_force_from_sensor: minus the reading, rotated to world (the same matmul).
        address = self._sensor_address
        external = -(self._sensor_rotation @ observation.sensors[address : address + 3])
        if not self._started:
            task = self.task
            self.measured_force_n[:] = external
            self.q_ref_rad[:] = observation.q
            self.x_c_m[axes] = task.position_m[axes]
            self.xd_c_m_s[axes] = task.velocity_m_s[axes]
            self._started = True
        else:
            if self.force_filter_hz != self._alpha_hz:
                self._alpha = low_pass_alpha(self.dt_s, self.force_filter_hz)
                self._alpha_hz = self.force_filter_hz
            self.measured_force_n += self._alpha * (external - self.measured_force_n)
        self._outer_step(self.measured_force_n[axes])
        self._inverse_kinematics()
        # The joint PD in plain floats (numpy's overhead on two joints exceeds the arithmetic).
        kp, kd = self.inner_kp_nm_rad, self.inner_kd_nms_rad
        q_ref, qd_ref = self.q_ref_rad.tolist(), self.qd_ref_rad_s.tolist()
        p_term = [kp * (r - q) for r, q in zip(q_ref, observation.q.tolist(), strict=True)]
        d_term = [kd * (r - v) for r, v in zip(qd_ref, observation.qd.tolist(), strict=True)]
        gravity = self._gravity.tolist()
        tau = [p + d + g for p, d, g in zip(p_term, d_term, gravity, strict=True)]
        return Command(np.array(tau), Terms(_TERMS, p_term + d_term + gravity, len(tau)))

    def _outer_step(self, force_n: np.ndarray) -> None:
        """Advance x_c one period by the exact discretisation of the admittance law."""
        impedance = self.impedance
        if impedance is not self._transition_for:
            if len(impedance.stiffness_n_m) != len(self._axes):
                raise LabError(
                    f"impedance needs {len(self._axes)} values per field, got {impedance}"
                )
            self._phi, self._gamma = admittance_transition(impedance, self.dt_s)
            self._phi_floats, self._gamma_floats = self._phi.tolist(), self._gamma.tolist()
            self._transition_for = impedance
        h = self.dt_s
        x_c, xd_c = self.x_c_m, self.xd_c_m_s
        x_d_all, v_d_all, a_d_all = (
            self.x_d_m.tolist(),
            self.xd_d_m_s.tolist(),
            self.xdd_d_m_s2.tolist(),
        )
        for axis in self._off_axes_list:
            x_c[axis], xd_c[axis] = x_d_all[axis], 0.0
        # Per axis, in plain floats (this runs 1000×/s on two numbers each).
        for phi, gamma, axis, force in zip(
            self._phi_floats, self._gamma_floats, self._axes, force_n.tolist(), strict=True
        ):
            x_d, v_d, a_d = x_d_all[axis], v_d_all[axis], a_d_all[axis]
            # Relative to the target, e = x_c − x_d obeys M_d ë + B_d ė + K_d e = F_ext.
            error, error_rate = float(x_c[axis]) - x_d, float(xd_c[axis]) - v_d
            error_next = phi[0][0] * error + phi[0][1] * error_rate + gamma[0] * force
            rate_next = phi[1][0] * error + phi[1][1] * error_rate + gamma[1] * force
            # The target moves on over the period as its velocity and acceleration say; the next
            # period's x_d is measured against this prediction (a step in x_d with ẋ_d = 0 is
            # thus filtered by the virtual dynamics; a fed-forward motion is followed without lag).
            x_c[axis] = x_d + h * v_d + 0.5 * h * h * a_d + error_next
            xd_c[axis] = v_d + h * a_d + rate_next

    def _inverse_kinematics(self) -> None:
        """q_ref = IK(x_c) near the previous q_ref; q̇_ref = J(q_ref)⁻¹ ẋ_c (least squares)."""
        reference = self._reference_task
        self.q_ref_rad[:] = inverse_kinematics(
            reference,
            self.x_c_m,
            self.q_ref_rad,
            tolerance_m=1e-9,
            max_iterations=_IK_ITERATIONS,
            damping=_IK_DAMPING_M2,
            strict=False,
        )
        self.qd_ref_rad_s[:] = damped_pseudo_inverse_apply(
            reference.jacobian, self.xd_c_m_s[self._axes], _IK_DAMPING_M2
        )
