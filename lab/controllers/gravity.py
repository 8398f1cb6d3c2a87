"""Gravity compensation with the gravity torque g(q) taken from MuJoCo itself.

PD + gravity compensation::

    tau = Kp (q_ref − q) − Kd q̇ + g(q),    g(q) = ∂V/∂q  (MuJoCo's qfrc_bias at q̇ = 0)

With an exact g(q) the equilibrium is q = q_ref for any Kp > 0: no integral term is needed to
remove the gravity sag. A payload the model does not know about brings the sag back.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from lab.controllers.base import Command, Observation
from lab.controllers.pid import Pid


class GravityModel:
    """g(q) [N·m] of a MuJoCo model, evaluated on a private copy (the model as it was given).

    The copy is taken at construction, so a payload added to the simulated model later is
    unmodelled here — exactly the mismatch a real robot's gravity model has.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self._model = copy.deepcopy(model)
        self._data = mujoco.MjData(self._model)
        self._qpos = self._data.qpos  # a view, cached: MjData's attributes cost ~1 µs each
        self._torque = np.zeros(self._model.nv)

    def torque(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) [N·m], shape (nv,) — the torque that holds the arm still at q."""
        self.torque_values(q)
        return self._torque.copy()

    def torque_values(self, q: np.ndarray) -> list[float]:
        """:meth:`torque` as a list of nv floats (what a controller in plain floats adds)."""
        data = self._data
        self._qpos[:] = q
        # Recursive Newton–Euler at q̇ = 0, q̈ = 0 is exactly g(q); only the position stages are
        # needed (the private data's velocities are never set, so they stay zero): ~2× cheaper
        # than a full mj_fwdPosition + mj_fwdVelocity, and this runs 1000×/s.
        mujoco.mj_kinematics(self._model, data)
        mujoco.mj_comPos(self._model, data)
        mujoco.mj_rne(self._model, data, 0, self._torque)
        values: list[float] = self._torque.tolist()
        return values


class GravityCompensatedPid:
    """A :class:`~lab.controllers.pid.Pid` plus the feedforward g(q_measured)."""

    def __init__(self, pid: Pid, gravity: GravityModel) -> None:
        self.pid = pid
        self.gravity = gravity
        self.dt_s = pid.dt_s

    def reset(self) -> None:
        self.pid.reset()

    def compute(self, observation: Observation) -> Command:
        # As floats: the PID works in floats (an array would cost a copy and a conversion).
        q = observation.q
        return self.pid.compute(observation, feedforward_nm=self.gravity.torque_values(q))


class OperatingPointPid:
    """A :class:`~lab.controllers.pid.Pid` plus a constant feedforward τ0 [N·m], shape (n,).

    τ0 = g(q0) holds the arm at an operating angle q0, so the PID acts on the linearised plant
    about q0 — what a tuning rule assumes — instead of on g(q_measured), which would change the
    plant being tuned.
    """

    def __init__(self, pid: Pid, feedforward_nm: np.ndarray | float) -> None:
        self.pid = pid
        self.dt_s = pid.dt_s
        self.feedforward = np.atleast_1d(np.asarray(feedforward_nm, dtype=float))

    def reset(self) -> None:
        self.pid.reset()

    def compute(self, observation: Observation) -> Command:
        return self.pid.compute(observation, feedforward_nm=self.feedforward)
