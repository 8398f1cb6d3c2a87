"""The true joint, read from MuJoCo, and the references the reference model is driven by."""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lab.controllers.mrac import JointParameters
from lab.dynamics import RigidBodyDynamics
from lab.sim.assets import load_model
from lab.trajectories.sines import Sines

MODEL_FILE = "joint.xml"
#: The body whose mass a payload change sets (as :class:`lab.sim.disturbances.PayloadChange`).
PAYLOAD_BODY = "payload"
#: The step sequence: (time [s], level [rad]); the joint starts at rest at 0 rad. It repeats
#: every STEP_PERIOD_S (a live session runs on).
STEP_SEQUENCE: tuple[tuple[float, float], ...] = ((0.5, 0.6), (5.0, -0.2), (10.0, 0.9), (15.0, 0.3))
STEP_PERIOD_S = 20.0
#: The exciting reference: a sum of two sines about 0.5 rad (zero phase: r(0) = the centre).
SINES_CENTRE_RAD = 0.5
SINES_AMPLITUDES_RAD = (1.2, 0.8)
SINES_FREQUENCIES_HZ = (0.12, 0.45)
#: The slow ramp's slope [rad/s] (from 0 rad at t = 0), up for RAMP_HALF_PERIOD_S, then down.
RAMP_RATE_RAD_S = 0.05
RAMP_HALF_PERIOD_S = 20.0
REFERENCES = ("steps", "sines", "ramp")


@functools.lru_cache(maxsize=1)
def joint_model() -> mujoco.MjModel:
    """``assets/joint.xml``, compiled once (read-only: every Simulation copies it)."""
    return load_model(MODEL_FILE)


def true_joint(model: mujoco.MjModel, payload_kg: float = 0.0) -> JointParameters:
    """J, b and m g l of the joint as MuJoCo simulates it, with ``payload_kg`` on the payload
    body (set the way a :class:`~lab.sim.disturbances.PayloadChange` sets it).

    J is MuJoCo's joint-space inertia M (armature included), b the joint's ``dof_damping`` and
    m g l the gravity torque at the horizontal (q = π/2, where g(q) = m g l sin q is largest).
    """
    loaded = copy.deepcopy(model)
    loaded.body_mass[loaded.body(PAYLOAD_BODY).id] = payload_kg
    dynamics = RigidBodyDynamics(loaded)
    dynamics.update(np.array([math.pi / 2]))
    return JointParameters(
        inertia_kg_m2=float(dynamics.mass_matrix[0, 0]),
        damping_nm_s_rad=float(loaded.dof_damping[0]),
        gravity_nm=float(dynamics.gravity_nm[0]),
    )


@functools.lru_cache(maxsize=16)
def lesson_joint(payload_kg: float = 0.0) -> JointParameters:
    """:func:`true_joint` of the lesson's joint (:func:`joint_model`), cached: it depends only on
    the payload, and each measurement asks for it three times (~1 ms each: a model copy and
    its dynamics), whatever the reference model or the adaptation."""
    return true_joint(joint_model(), payload_kg)


def _read_only(values: list[float]) -> np.ndarray:
    array = np.array(values)
    array.flags.writeable = False
    return array


#: r's velocity and acceleration between the steps (read-only: handed out on every call).
_ZERO = _read_only([0.0])


@dataclass(frozen=True)
class StepSequence:
    """r(t): 0 rad, then each level of :data:`STEP_SEQUENCE` from its time on, repeated every
    ``period_s`` (one joint). The arrays it returns are read-only and shared between calls."""

    steps: tuple[tuple[float, float], ...] = STEP_SEQUENCE
    period_s: float = STEP_PERIOD_S
    #: (time [s], level as a read-only array of one) per step, built once: r(t) is asked for
    #: 1000×/s and a fresh np.array per call was a third of its 1.2 µs.
    _levels: tuple[tuple[float, np.ndarray], ...] = field(
        init=False, repr=False, compare=False, default=()
    )

    def __post_init__(self) -> None:
        levels = tuple((time_s, _read_only([value])) for time_s, value in self.steps)
        object.__setattr__(self, "_levels", levels)

    def position_rad(self, t_s: float) -> np.ndarray:
        level, phase = _ZERO, t_s % self.period_s
        for time_s, value in self._levels:
            if phase >= time_s:
                level = value
        return level

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        return _ZERO

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        return _ZERO


@dataclass(frozen=True)
class Ramp:
    """r(t) = rate · t for ``half_period_s``, then back down at the same rate, and again (a
    triangle wave): slow and smooth, so it excites almost nothing (one joint)."""

    rate_rad_s: float = RAMP_RATE_RAD_S
    half_period_s: float = RAMP_HALF_PERIOD_S

    def _rising(self, t_s: float) -> tuple[bool, float]:
        phase = t_s % (2.0 * self.half_period_s)
        return phase < self.half_period_s, phase

    def position_rad(self, t_s: float) -> np.ndarray:
        rising, phase = self._rising(t_s)
        elapsed = phase if rising else 2.0 * self.half_period_s - phase
        return np.array([self.rate_rad_s * elapsed])

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        return np.array([self.rate_rad_s if self._rising(t_s)[0] else -self.rate_rad_s])

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        return np.zeros(1)


def reference_signal(name: str) -> StepSequence | Sines | Ramp:
    """The reference r(t) called ``name`` (one of :data:`REFERENCES`)."""
    if name == "sines":
        return Sines(
            np.array([SINES_CENTRE_RAD]),
            np.array([SINES_AMPLITUDES_RAD]),
            np.array(SINES_FREQUENCIES_HZ),
        )
    if name == "ramp":
        return Ramp()
    return StepSequence()
