"""Task-space interaction in one tab: the draggable target x_d, the hand that pushes the end
effector, Cartesian push buttons' force, and the lesson's live force arrows and markers.

Threads: viser calls the gizmo callbacks on its thread pool; they only store the newest
(clamped) position under a lock. The session's simulation thread calls :meth:`apply` before it
steps (delivering the target to the lesson, turning the hand drag into a spring force) and
:meth:`draw` after (arrows, labels, gizmo placement). Nothing a browser sends reaches the
simulation unchecked: positions are validated and clamped to the lesson's box, forces are capped.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any

import mujoco
import numpy as np
import viser

from lab.errors import LabError
from lab.lesson import ForceArrow, Lesson, SceneMarker
from lab.pushes import SitePush
from lab.sim.disturbances import SiteForce
from lab.sim.simulation import Simulation

LOGGER = logging.getLogger("lab.server")

#: Stiffness of the virtual spring between the dragged hand and the end effector [N/m].
HAND_STIFFNESS_N_M = 150.0
#: The hand's force is capped at this [N] (a student can't fling the arm through the floor).
HAND_FORCE_LIMIT_N = 80.0
#: Arrow length per newton [m/N], and the longest arrow drawn [m].
ARROW_M_PER_N = 0.01
ARROW_MAX_LENGTH_M = 0.6
#: Where the force arrows and their readout are drawn in the scene.
FORCES_NODE = "/forces"
#: The resting hand follows the tip only after this long without an event from the browser [s]:
#: the server must not move the gizmo under a drag whose first messages are still queued.
HAND_FOLLOW_DELAY_S = 0.5


def hand_force_n(hand_m: np.ndarray, tip_m: np.ndarray) -> np.ndarray:
    """The spring force of the dragged hand on the tip [N], capped at HAND_FORCE_LIMIT_N."""
    force = HAND_STIFFNESS_N_M * (np.asarray(hand_m, dtype=float) - tip_m)
    size = float(np.linalg.norm(force))
    if size > HAND_FORCE_LIMIT_N:
        force *= HAND_FORCE_LIMIT_N / size
    return force


def arrow_vector_m(force_n: np.ndarray) -> np.ndarray:
    """The drawn arrow for a force: ARROW_M_PER_N long per newton, at most ARROW_MAX_LENGTH_M."""
    vector = np.asarray(force_n, dtype=float) * ARROW_M_PER_N
    length = float(np.linalg.norm(vector))
    if length > ARROW_MAX_LENGTH_M:
        vector *= ARROW_MAX_LENGTH_M / length
    return vector


class TaskSpaceControls:
    """The target gizmo, the hand, the force arrows and the markers of one tab.

    Args:
        client: The tab.
        lesson: Its lesson (``target``, ``push``, ``force_arrows``, ``scene_markers``): the
            gizmos move along the axes the target and the push declare.
        simulation: The tab's simulation (read here for the initial gizmo poses only).
    """

    def __init__(
        self, client: viser.ClientHandle, lesson: Lesson[Any, Any], simulation: Simulation
    ) -> None:
        self._client = client
        self._lesson = lesson
        self._lock = threading.Lock()
        self._target_request: np.ndarray | None = None
        self._hand_request: np.ndarray | None = None
        self._hand_dragging = False
        self._hand_force_n = np.zeros(3)
        self._hand_event_s = -math.inf
        self._hand_placed_m: np.ndarray | None = None
        self._target_event_s = -math.inf
        self._target_placed_m: np.ndarray | None = None
        self._arrows_shown: set[str] = set()
        self._readout: viser.LabelHandle | None = None
        self._hand_push: SitePush | None = (
            lesson.push if isinstance(lesson.push, SitePush) else None
        )
        self._site = (
            None if self._hand_push is None else site_id(simulation.model, self._hand_push.site)
        )
        self._hand_disturbance: SiteForce | None = None
        self.target_gizmo: viser.TransformControlsHandle | None = None
        self.hand_gizmo: viser.TransformControlsHandle | None = None
        target = lesson.target
        if target is not None:
            low, high = target.low_m, target.high_m
            self.target_gizmo = client.scene.add_transform_controls(
                "/target_xd",
                scale=0.18,
                disable_rotations=True,
                active_axes=target.axes,
                translation_limits=((low[0], high[0]), (low[1], high[1]), (low[2], high[2])),
                position=tuple(target.clamp(target.get(simulation))),
            )
            client.scene.add_label(
                "/target_xd/label",
                "x_d",
                position=(0.0, 0.0, 0.2),
                anchor="bottom-center",
                font_screen_scale=0.85,
            )

            @self.target_gizmo.on_update
            def _(event: Any) -> None:
                self.receive_target(event.target.position)

        if self._hand_push is not None and self._site is not None:
            tip = simulation.data.site_xpos[self._site].copy()
            self.hand_gizmo = client.scene.add_transform_controls(
                "/hand",
                scale=0.12,
                disable_rotations=True,
                active_axes=self._hand_push.axes,
                position=tuple(tip),
                opacity=0.8,
            )
            client.scene.add_label(
                "/hand/label",
                "hand: drag to push",
                position=(0.0, 0.0, -0.06),
                anchor="top-center",
                font_screen_scale=0.85,
            )

            @self.hand_gizmo.on_update
            def _(event: Any) -> None:
                phase = getattr(event, "phase", "update")
                if phase == "start":
                    self._set_dragging(True)
                self.receive_hand(event.target.position)
                if phase == "end":
                    self._set_dragging(False)

    # -- viser's thread pool ------------------------------------------------------------------

    def receive_target(self, raw: object) -> np.ndarray | None:
        """A new x_d from the browser: validated and clamped, or refused (returns what is used)."""
        target = self._lesson.target
        if target is None:
            return None
        try:
            position = target.clamp(raw)  # type: ignore[arg-type]
        except (LabError, TypeError, ValueError) as error:
            LOGGER.warning("refused target position %r: %s", raw, error)
            return None
        with self._lock:
            self._target_event_s = time.monotonic()
            if self._target_placed_m is not None and np.allclose(position, self._target_placed_m):
                return None  # where the server put the gizmo, not where the user dragged it
            self._target_request = position
        return position

    def receive_hand(self, raw: object) -> np.ndarray | None:
        """A new hand position from the browser (finite 3-vector, else refused)."""
        try:
            position = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):
            return None
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            LOGGER.warning("refused hand position %r", raw)
            return None
        with self._lock:
            self._hand_event_s = time.monotonic()
            if self._hand_placed_m is not None and np.array_equal(position, self._hand_placed_m):
                return None  # where the server put the gizmo, not where the user dragged it
            self._hand_request = np.clip(position, -5.0, 5.0)
        return position

    def _set_dragging(self, dragging: bool) -> None:
        with self._lock:
            self._hand_event_s = time.monotonic()
            self._hand_dragging = dragging
            if not dragging:
                self._hand_request = None

    # -- the simulation thread ----------------------------------------------------------------

    def apply(self, simulation: Simulation) -> None:
        """Deliver the newest target and turn the hand drag into a force on the tip."""
        with self._lock:
            target, self._target_request = self._target_request, None
            hand, dragging = self._hand_request, self._hand_dragging
        if target is not None and self._lesson.target is not None:
            self._lesson.target.set(simulation, target)
        if self._site is None or self._hand_push is None:
            return
        force = np.zeros(3)
        if dragging and hand is not None:
            force = hand_force_n(hand, simulation.data.site_xpos[self._site])
        if np.array_equal(force, self._hand_force_n):
            return
        self._hand_force_n = force
        kept = tuple(d for d in simulation.live_disturbances if d is not self._hand_disturbance)
        self._hand_disturbance = None
        if np.any(force):
            self._hand_disturbance = SiteForce(
                simulation.time_s,
                (float(force[0]), float(force[1]), float(force[2])),
                math.inf,
                self._hand_push.site,
            )
            kept = (*kept, self._hand_disturbance)
        simulation.live_disturbances = kept

    @property
    def hand_force_n(self) -> np.ndarray:
        """The force the hand applies now [N] (zero when not dragging)."""
        return self._hand_force_n.copy()

    def draw(self, simulation: Simulation, view: Any) -> tuple[SceneMarker, ...]:
        """The lesson's force arrows and their readout, its markers (returned: what was drawn);
        the hand gizmo follows the tip when let go."""
        markers: tuple[SceneMarker, ...] = ()
        if self._lesson.scene_markers is not None:
            markers = tuple(self._lesson.scene_markers(simulation))
            view.show_markers(markers)
        arrows = self._lesson.force_arrows(simulation) if self._lesson.force_arrows else ()
        drawn: dict[str, ForceArrow] = {}
        for arrow in arrows:
            name = f"{FORCES_NODE}/{arrow.name}"
            if float(np.linalg.norm(arrow.force_n)) < 0.05:
                continue
            view.show_arrow(name, arrow.origin_m, arrow_vector_m(arrow.force_n), arrow.color)
            drawn[name] = arrow
        for name in self._arrows_shown - drawn.keys():
            self._client.scene.remove_by_name(name)
        self._arrows_shown = set(drawn)
        self._show_readout(tuple(drawn.values()))
        self._place_target_gizmo(simulation)
        if self.hand_gizmo is not None and self._site is not None:
            with self._lock:
                idle = (
                    not self._hand_dragging
                    and time.monotonic() - self._hand_event_s > HAND_FOLLOW_DELAY_S
                )
                if idle:
                    self._hand_placed_m = simulation.data.site_xpos[self._site].copy()
            if idle:
                self.hand_gizmo.position = tuple(self._hand_placed_m)  # type: ignore[arg-type]
        return markers

    def _show_readout(self, arrows: tuple[ForceArrow, ...]) -> None:
        """One label for every force shown, one line each, above and right of the first arrow's
        origin (the tip): labels at the arrow heads sat on each other and on the hand's label
        whenever the forces agreed, which is what a good controller does."""
        if not arrows:
            if self._readout is not None:
                self._readout.visible = False
            return
        text = "\n".join(
            f"{arrow.name} {float(np.linalg.norm(arrow.force_n)):.1f} N" for arrow in arrows
        )
        position = np.asarray(arrows[0].origin_m, dtype=float)
        if self._readout is None:
            self._readout = self._client.scene.add_label(
                f"{FORCES_NODE}/readout",
                text,
                position=position,
                anchor="bottom-left",
                font_screen_scale=0.85,
            )
            return
        self._readout.text = text
        self._readout.position = position
        self._readout.visible = True

    def _place_target_gizmo(self, simulation: Simulation) -> None:
        """Keep the x_d gizmo on the lesson's current target (a slider or the scenario may move
        it) while the user is not dragging it."""
        target = self._lesson.target
        if target is None or self.target_gizmo is None:
            return
        x_d = target.clamp(target.get(simulation))
        with self._lock:
            idle = time.monotonic() - self._target_event_s > HAND_FOLLOW_DELAY_S
            moved = self._target_placed_m is None or not np.allclose(x_d, self._target_placed_m)
            if not (idle and moved and self._target_request is None):
                return
            self._target_placed_m = x_d
        self.target_gizmo.position = tuple(x_d)  # type: ignore[assignment]

    def after_reset(self, simulation: Simulation) -> None:
        """The simulation was rebuilt: drop the hand force, put the target gizmo on x_d."""
        with self._lock:
            self._hand_request, self._target_request = None, None
        self._hand_force_n = np.zeros(3)
        self._hand_disturbance = None
        with self._lock:
            self._target_placed_m, self._target_event_s = None, -math.inf
        self._place_target_gizmo(simulation)


def site_id(model: mujoco.MjModel, name: str) -> int | None:
    """The id of site ``name``, or None if the model has none."""
    try:
        return int(model.site(name).id)
    except KeyError:
        return None
