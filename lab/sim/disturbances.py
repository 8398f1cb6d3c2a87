"""Disturbances the simulation can inject: a push, a torque step, a payload change, a force at
a site.

Each is a frozen description; :class:`lab.sim.simulation.Simulation` applies them. Torques act
through MuJoCo's ``qfrc_applied`` (an external generalized force), the payload through the mass
of the model's ``payload`` body — which the controller's own gravity model does not know about.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Push:
    """A short rectangular torque pulse on one joint: an impulse of ``torque_nm · duration_s``.

    Attributes:
        time_s: Start of the pulse [s].
        torque_nm: Torque during the pulse [N·m].
        duration_s: Length of the pulse [s].
        joint: Index of the joint pushed.
    """

    time_s: float
    torque_nm: float
    duration_s: float = 0.05
    joint: int = 0

    def torque_at(self, t_s: float) -> float:
        """External torque [N·m] on ``joint`` at time t."""
        return self.torque_nm if self.time_s <= t_s < self.time_s + self.duration_s else 0.0


@dataclass(frozen=True)
class TorqueStep:
    """A constant external torque on one joint from ``time_s`` on (a load that appears).

    Attributes:
        time_s: When the load appears [s].
        torque_nm: Its size [N·m].
        joint: Index of the joint loaded.
    """

    time_s: float
    torque_nm: float
    joint: int = 0

    def torque_at(self, t_s: float) -> float:
        """External torque [N·m] on ``joint`` at time t."""
        return self.torque_nm if t_s >= self.time_s else 0.0


@dataclass(frozen=True)
class PayloadChange:
    """The ``payload`` body's mass becomes ``mass_kg`` at ``time_s`` (something picked up).

    Attributes:
        time_s: When the payload is attached [s].
        mass_kg: Payload mass [kg], a point mass at the payload body's origin.
        body: Name of the payload body in the MJCF.
    """

    time_s: float
    mass_kg: float
    body: str = "payload"


@dataclass(frozen=True)
class SiteForce:
    """A Cartesian force on the arm at a site (a hand pushing the end effector), world frame.

    It acts through MuJoCo's ``xfrc_applied`` on the site's body, with the moment
    ``(p_site − p_com) × F`` so that the force acts at the site itself. A wrist force/torque
    sensor between the arm and that body sees it, as it would see a person pushing the tool.

    Attributes:
        time_s: Start [s].
        force_n: Force (F_x, F_y, F_z) [N], world frame.
        duration_s: How long it acts [s]; ``math.inf`` = from ``time_s`` on.
        site: Name of the site in the MJCF.
        source: Who applies it (e.g. ``"push"``, ``"hand"``, ``"load"``): lets a live session
            replace its own forces and leave the others.
    """

    time_s: float
    force_n: tuple[float, float, float]
    duration_s: float = math.inf
    site: str = "ee"
    source: str = "push"

    def active_at(self, t_s: float) -> bool:
        """Whether the force acts at time t."""
        return self.time_s <= t_s < self.time_s + self.duration_s


Disturbance = Push | TorqueStep | PayloadChange | SiteForce
