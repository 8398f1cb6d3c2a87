"""The Push button of one tab: its declared parameters, the push it starts, and its arrow.

The push acts on the simulation's own channel for the browser's disturbances
(``Simulation.live_disturbances``): a lesson's ``apply_params`` never sees it, and a new push
replaces the one still acting instead of adding to it, so what acts at any instant is at most one
push of the declared size.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Any

import numpy as np
import viser

from lab.lesson import Lesson
from lab.parameters import param_specs, params_as_dict
from lab.pushes import JointPush, SitePush
from lab.server.scene import ArmView
from lab.server.task_space import arrow_vector_m, site_id
from lab.server.widgets import ParamControls
from lab.sim.disturbances import Push, SiteForce
from lab.sim.simulation import Simulation

#: Where a Cartesian push's arrow starts, relative to the tip [m] (towards the camera).
PUSH_ARROW_OFFSET_M = np.array([0.0, -0.08, 0.0])
#: A divergence this soon after a push ends is blamed on the push [s].
BLAME_WINDOW_S = 0.5
#: Length of a joint push's arrow [m].
JOINT_ARROW_LENGTH_M = 0.25


class LivePush:
    """The push widgets and the push they start.

    Args:
        gui: The tab's GUI API (the widgets are added where the caller's context puts them).
        lesson: The lesson (its ``push`` declaration).
        model: The lesson's model (for the arrow's site).
    """

    def __init__(self, gui: viser.GuiApi, lesson: Lesson[Any, Any], model: Any) -> None:
        self.declaration: JointPush | SitePush = lesson.push
        params_type = self.declaration.params_type
        self._lock = threading.Lock()
        self._params = params_type()
        self.controls = ParamControls(
            gui, param_specs(params_type), params_as_dict(self._params), self._set
        )
        self._active: Push | SiteForce | None = None
        declared = self.declaration
        arrow_site = declared.site if isinstance(declared, SitePush) else declared.arrow_site
        self._site = site_id(model, arrow_site)
        self._shown = False

    def _set(self, name: str, value: Any) -> None:
        with self._lock:
            self._params = dataclasses.replace(self._params, **{name: value})

    @property
    def params(self) -> Any:
        """The push's current parameters (of ``declaration.params_type``)."""
        with self._lock:
            return self._params

    # -- the simulation thread ----------------------------------------------------------------

    def fire(self, simulation: Simulation) -> None:
        """Start a push now, replacing one that still acts."""
        push = self.declaration.disturbance(self.params, simulation.time_s)
        kept = tuple(d for d in simulation.live_disturbances if d is not self._active)
        simulation.live_disturbances = (*kept, push)
        self._active = push

    def blame(self, simulation: Simulation) -> str | None:
        """If a push acted in the last half second, a sentence saying it (not the gains) threw
        the arm out (for a divergence notice); None otherwise."""
        push = self._active
        if push is None or push not in simulation.live_disturbances:
            return None
        if simulation.time_s > push.time_s + push.duration_s + BLAME_WINDOW_S:
            return None
        if isinstance(push, Push):
            size = f"{push.torque_nm:g} N·m for {push.duration_s * 1000:.0f} ms"
        else:
            size = f"{float(np.linalg.norm(push.force_n)):g} N for {push.duration_s:g} s"
        return (
            f"It happened during a push of {size}: the push, not the gains, threw the arm out "
            "of its range. Try a gentler push."
        )

    def after_reset(self) -> None:
        self._active = None

    def draw(self, simulation: Simulation, view: ArmView, live_site_force_n: np.ndarray) -> None:
        """The push arrow: along the force for a Cartesian push (and the hand's pull), tangent
        to the joint's motion for a torque push; hidden when nothing pushes."""
        if self._site is None:
            return
        data = simulation.data
        t = simulation.time_s
        if np.any(live_site_force_n):
            # From the tip along the force, set off towards the camera (−y) so that neither the
            # arm nor the lesson's own force arrows at the tip hide it.
            origin = data.site_xpos[self._site] + PUSH_ARROW_OFFSET_M
            view.show_push(origin, arrow_vector_m(live_site_force_n), True)
            self._shown = True
            return
        push = self._active
        pushing = isinstance(push, Push) and push.torque_at(t) != 0.0
        if not pushing or not isinstance(self.declaration, JointPush):
            if self._shown:
                view.show_push(np.zeros(3), np.zeros(3), False)
                self._shown = False
            return
        assert isinstance(push, Push)
        joint = int(simulation.model.actuator_trnid[self.declaration.joint, 0])
        tip = data.site_xpos[self._site]
        tangent = np.cross(data.xaxis[joint], tip - data.xanchor[joint])
        norm = float(np.linalg.norm(tangent))
        if norm > 0:
            direction = np.sign(push.torque_nm) * tangent / norm * JOINT_ARROW_LENGTH_M
            view.show_push(tip - direction, direction, True)
            self._shown = True


def live_site_force_n(simulation: Simulation) -> np.ndarray:
    """The sum of the browser's site forces acting now [N], world frame."""
    total = np.zeros(3)
    t = simulation.time_s
    for disturbance in simulation.live_disturbances:
        if isinstance(disturbance, SiteForce) and disturbance.active_at(t):
            total += disturbance.force_n
    return total
