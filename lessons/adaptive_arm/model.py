"""The lesson's parameters, its two trajectories and the parameter set's truth from MuJoCo."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lab.dynamics import with_payload
from lab.parameters import choice, slider, toggle
from lab.regressor import INERTIAL, PlanarArmGeometry, planar_geometry, true_parameters
from lab.sim.assets import load_model
from lab.trajectories import Sines

#: The two controllers compared on every run.
CONTROLLERS = ("slotine_li", "computed_torque_wrong_model")
#: The two references.
TRAJECTORIES = ("exciting", "not_exciting")
#: The model file.
MODEL_FILE = "arm2.xml"
#: Default length of a headless run [s].
DURATION_S = 30.0
#: The trajectories' centre pose [rad] (the elbow bent, so that cos q2 and sin q2 both vary).
CENTRE_RAD = (0.6, 1.0)
#: The exciting reference: six frequencies [Hz], three per joint (none shared, none a multiple
#: of another below 1 Hz), amplitudes [rad] per joint.
EXCITING_HZ = (0.13, 0.21, 0.37, 0.53, 0.71, 0.89)
EXCITING_RAD = ((0.5, 0.0, 0.3, 0.0, 0.15, 0.0), (0.0, 0.45, 0.0, 0.3, 0.0, 0.15))
#: The non-exciting one: the shoulder swings slowly, the elbow holds still.
NOT_EXCITING_HZ = (0.05,)
NOT_EXCITING_RAD = ((0.3,), (0.0,))
#: The projection's floor for the inertial parameters, as a fraction of the initial guess.
PROJECTION_FLOOR = 0.1
#: The adaptation's scale σ for the damping parameters [N·m·s/rad] (their guess is 0).
DAMPING_SCALE = 0.3


@dataclass(frozen=True)
class Params:
    """The lesson's parameters (the public headless names)."""

    controller: str = choice(
        "slotine_li",
        CONTROLLERS,
        label="controller",
        help="Slotine–Li adaptive, or computed torque on the initial (wrong) model, fixed",
        group="Controller",
    )
    trajectory: str = choice(
        "exciting",
        TRAJECTORIES,
        label="trajectory",
        help="Six sines over both joints (persistently exciting), or a slow swing of the "
        "shoulder alone (not)",
        group="Trajectory",
    )
    payload_kg: float = slider(
        1.0,
        low=0.0,
        high=3.0,
        step=0.1,
        unit="kg",
        label="payload",
        help="The true mass at the tool point, unknown to the controller",
        group="Plant",
    )
    pick_up_at_s: float = slider(
        0.0,
        low=0.0,
        high=60.0,
        step=0.5,
        unit="s",
        label="pick up at",
        help="When the arm picks the payload up (0: it holds it from the start)",
        group="Plant",
    )
    payload_held: bool = toggle(
        True,
        label="payload held",
        help="Live: untick to drop the payload, tick to pick it up again (the estimate adapts)",
        group="Plant",
    )
    initial_estimate_error_pct: float = slider(
        30.0,
        low=-50.0,
        high=100.0,
        step=1.0,
        unit="%",
        label="initial estimate error",
        help="The initial guess of every link parameter is off by this (and knows no payload, "
        "no damping); computed torque uses that guess throughout",
        group="Controller",
    )
    log10_gamma: float = slider(
        1.5,
        low=-2.0,
        high=3.0,
        step=0.1,
        unit="log10(1/J)",
        label="log10 γ",
        help="Adaptation gain Γ = γ diag(σ²), σ the initial guess of each parameter",
        group="Controller",
    )
    lambda_: float = slider(
        10.0,
        low=1.0,
        high=40.0,
        step=0.5,
        unit="1/s",
        label="Λ",
        help="Sliding surface s = ė + Λe: on it the error decays as e^(−Λt)",
        group="Controller",
    )
    kd: float = slider(
        10.0,
        low=0.5,
        high=50.0,
        step=0.5,
        unit="N·m·s/rad",
        label="K_D",
        help="Damping on s: τ = Y θ̂ − K_D s",
        group="Controller",
    )
    projection: bool = toggle(
        True,
        label="projection",
        help="Keep every inertial estimate above a tenth of its guess and the damping ≥ 0",
        group="Controller",
    )
    initial_error_rad: float = slider(
        0.05,
        low=0.0,
        high=0.2,
        step=0.005,
        unit="rad",
        label="initial error e0",
        help="Every joint starts this far from the trajectory's start",
        group="Trajectory",
    )
    noise_std_rad: float = slider(
        0.0,
        low=0.0,
        high=0.005,
        step=0.0001,
        unit="rad",
        label="sensor noise σ",
        help="Standard deviation of the noise on each measured angle",
        group="Plant",
    )
    compare_on_sim: bool = toggle(
        False,
        label="compare with computed torque",
        help="Also run the other controller on this trajectory and plant (one more run as long "
        "as this one; on by default headless)",
        group="Report",
    )

    @property
    def gamma(self) -> float:
        """γ [1/J]."""
        return float(10.0**self.log10_gamma)


@functools.cache
def arm_model() -> mujoco.MjModel:
    """arm2, compiled once (read only)."""
    return load_model(MODEL_FILE)


@functools.cache
def geometry() -> PlanarArmGeometry:
    return planar_geometry(arm_model())


@functools.cache
def _loaded_theta(payload_kg: float) -> tuple[float, ...]:
    model = with_payload(arm_model(), payload_kg) if payload_kg > 0 else arm_model()
    return tuple(true_parameters(model).tolist())


def true_theta(payload_kg: float) -> np.ndarray:
    """θ of the plant carrying ``payload_kg`` at the tool, from MuJoCo's model (shape (6,))."""
    return np.array(_loaded_theta(float(payload_kg)))


def initial_estimate(params: Params) -> np.ndarray:
    """θ̂(0): the unloaded arm's inertial parameters off by ``initial_estimate_error_pct``, no
    damping — exactly the model computed torque believes (lab.dynamics.believed_model scales
    every link's mass and inertia alike, and every inertial θ_i is linear in them)."""
    scale = 1.0 + params.initial_estimate_error_pct / 100.0
    return np.where(INERTIAL, scale * true_theta(0.0), 0.0)


def sines(kind: str) -> Sines:
    """The trajectory as a :class:`lab.trajectories.Sines`, starting at rest (every phase π/2:
    q̇_d(0) = 0)."""
    hz, amplitudes = (
        (EXCITING_HZ, EXCITING_RAD) if kind == "exciting" else (NOT_EXCITING_HZ, NOT_EXCITING_RAD)
    )
    a = np.array(amplitudes)
    return Sines(np.array(CENTRE_RAD), a, np.array(hz), np.full(a.shape, math.pi / 2))


class SinesAtOnce:
    """A :class:`Sines` evaluated once per time: q_d, q̇_d and q̈_d share their sines and
    cosines (the simulation asks for the first two and the controller for the third at the same
    t), in float arithmetic over the non-zero terms only. A third of the cost of three Sines
    calls, which matter at 1 kHz.

    Attributes:
        sines: The trajectory it evaluates.
    """

    def __init__(self, sines: Sines) -> None:
        self.sines = sines
        omega = 2.0 * math.pi * np.asarray(sines.frequencies_hz)
        phases = (
            np.zeros(sines.amplitudes_rad.shape) if sines.phases_rad is None else sines.phases_rad
        )
        self._terms = [
            [
                (float(a), float(w), float(p))
                for a, w, p in zip(sines.amplitudes_rad[j], omega, phases[j], strict=True)
                if a != 0.0
            ]
            for j in range(len(sines.centre_rad))
        ]
        self._centre = sines.centre_rad.tolist()
        self._t = math.nan
        self._values = (np.zeros(0), np.zeros(0), np.zeros(0))

    def _at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if t_s != self._t:
            q, qd, qdd = [], [], []
            for centre, terms in zip(self._centre, self._terms, strict=True):
                position, velocity, acceleration = centre, 0.0, 0.0
                for a, w, p in terms:
                    angle = w * t_s + p
                    sine = math.sin(angle)
                    position += a * sine
                    velocity += a * w * math.cos(angle)
                    acceleration -= a * w * w * sine
                q.append(position)
                qd.append(velocity)
                qdd.append(acceleration)
            self._t, self._values = t_s, (np.array(q), np.array(qd), np.array(qdd))
        return self._values

    def position_rad(self, t_s: float) -> np.ndarray:
        return self._at(t_s)[0].copy()

    def velocity_rad_s(self, t_s: float) -> np.ndarray:
        return self._at(t_s)[1].copy()

    def acceleration_rad_s2(self, t_s: float) -> np.ndarray:
        return self._at(t_s)[2].copy()


def reference(kind: str) -> SinesAtOnce:
    """The lesson's trajectory ``kind`` (see :func:`sines`)."""
    return SinesAtOnce(sines(kind))
