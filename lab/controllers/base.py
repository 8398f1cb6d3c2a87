"""The controller interface: what a controller sees each control period and what it returns."""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple, Protocol

import numpy as np


class Observation(NamedTuple):
    """What the controller is given at one control instant (a NamedTuple: built 1000×/s).

    Attributes:
        t_s: Simulation time [s].
        q: Measured joint angles [rad], shape (n,): delayed and noisy as the sensor is set up.
        qd: Measured joint velocities [rad/s], shape (n,), delayed like ``q`` (noise-free).
        q_ref: Reference joint angles [rad], shape (n,).
        qd_ref: Reference joint velocities [rad/s], shape (n,).
        sensors: The model's ``sensordata`` (e.g. a wrist force/torque sensor, in each sensor's
            own units and frame), delayed like ``q`` and noisy as set up; empty if the model
            has no sensors.
    """

    t_s: float
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    sensors: np.ndarray = np.zeros(0)


class Command(NamedTuple):
    """The controller's output for one control period.

    Attributes:
        tau: Commanded joint torques [N·m], shape (n,), after the controller's own saturation.
        terms: Named contributions to ``tau`` [N·m] (e.g. ``"p"``, ``"i"``, ``"d"``,
            ``"gravity"``), each of shape (n,); they add up to ``tau`` before saturation.
    """

    tau: np.ndarray
    terms: Mapping[str, np.ndarray] = {}


class Controller(Protocol):
    """A discrete-time controller called once per control period ``dt_s``."""

    dt_s: float

    def reset(self) -> None:
        """Forget all internal state (integrator, filters, previous samples)."""

    def compute(self, observation: Observation) -> Command:
        """Return the torque command for this control instant (mutates internal state)."""
        ...
