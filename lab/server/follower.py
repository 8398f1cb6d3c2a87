"""A tab that follows the presenter: the presenter's session, mirrored live and read-only.

In a lab served with ``--present`` (see :mod:`lab.server.classroom`) a tab opened with the
follower link has no simulation of its own. Its thread reads, at the scene rate, what the
presenter's :class:`~lab.server.session.LessonSession` last drew (:attr:`~LessonSession.shown`:
the arm's ``qpos``, the reference, the lesson's paths), its parameters, its newest report, its
live scope's samples and its experiments' results, and shows them in this tab: the same arm, the
same slider values, the same report. Nothing flows back: the presenter's session never waits for
a follower, and this tab's widgets are greyed out and their callbacks refuse (a value a follower
sends reaches only its own widget, which the next frame sets back to the presenter's).

A new presenter session (a lesson switch, a model change, a new presenter tab) rebuilds the
mirror. "Try it myself" hands the tab back to the server, which opens a sandbox of its own from
the presenter's current lesson and values.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

import mujoco
import viser

from lab.server.frame import TabFrame
from lab.server.layout import TabLayout, build_tab
from lab.server.panels.context import TabContext
from lab.server.panels.scope import SCOPE_REFRESH_S
from lab.server.report import ProgressQueues, RenderedReport
from lab.server.scene import ArmView
from lab.server.session import FRAME_RATE_HZ, RELEASE_PAUSE_S, LessonSession
from lab.server.shared_scene import shared_scene
from lab.server.shown_frame import ShownFrame

LOGGER = logging.getLogger("lab.server")

#: The button that turns a follower into a sandbox of its own.
TRY_IT_LABEL = "Try it myself"
#: The status line while there is no presenter to follow.
WAITING_TEXT = (
    "**Waiting for the presenter…** This tab shows the presenter's arm once they open the lab."
)
#: How often a follower redraws its scope and its status line [s]: less often than the
#: presenter's own (SCOPE_REFRESH_S), because a classroom's followers share one server process
#: and viser sends each its own copy of every update (benchmarks/classroom.py).
FOLLOWER_SCOPE_REFRESH_S = 2 * SCOPE_REFRESH_S
FOLLOWER_STATUS_REFRESH_S = 0.5
#: The status line's source while following.
FOLLOWING_SOURCE = "Following the presenter"


@dataclass
class _Mirror:
    """The mirror of one presenter session in this tab."""

    session: LessonSession
    layout: TabLayout
    view: ArmView
    data: mujoco.MjData
    shown: ShownFrame | None = None
    params: Any = None
    report: RenderedReport | None = None
    last_scope_s: float = -float("inf")
    last_status_s: float = -float("inf")
    scene_version: int = 0
    experiments: dict[str, tuple[Any, ...]] = field(default_factory=dict)


class FollowerView:
    """One follower tab.

    Args:
        frame: The tab's frame (kept: a sandbox opened by "Try it myself" uses it).
        presenter: ``() -> the presenter's live session``, or None when there is none.
        on_try: Called (viser's thread pool) when the student presses "Try it myself".
        executor: The render process (the mirrored report's downloads run there).
        progress_queues: Where long jobs' progress comes back from.
        frame_rate_hz: How often the mirror looks at the presenter's session.
    """

    def __init__(
        self,
        frame: TabFrame,
        presenter: Callable[[], LessonSession | None],
        on_try: Callable[[], None],
        executor: Executor,
        progress_queues: ProgressQueues,
        frame_rate_hz: float = FRAME_RATE_HZ,
    ) -> None:
        self.frame, self.client = frame, frame.client
        self._presenter = presenter
        self._executor = executor
        self._progress_queues = progress_queues
        self._period_s = 1.0 / frame_rate_hz
        self._stop = threading.Event()
        self._mirror: _Mirror | None = None
        self._waiting = False
        self._unfollowable: LessonSession | None = None
        #: A follower's widget was moved: the next frame puts the presenter's values back.
        self._resync = threading.Event()
        #: Frames mirrored (scene updates sent), for benchmarks and tests.
        self.frames = 0
        self.refused = 0
        frame.picker.disabled = True
        self.try_button = self.client.gui.add_button(
            TRY_IT_LABEL,
            icon=viser.Icon.PLAYER_PLAY,
            hint="Leave the presenter's view: your own arm, starting from the presenter's "
            "lesson and values",
        )
        self.try_button.on_click(lambda _: on_try())
        self._thread = threading.Thread(
            target=self._run, name=f"follow-{self.client.client_id}", daemon=True
        )
        self._thread.start()

    @property
    def following(self) -> LessonSession | None:
        """The presenter session mirrored now (None while waiting)."""
        mirror = self._mirror
        return None if mirror is None else mirror.session

    # -- what a follower sends is refused ---------------------------------------------------------

    def _refuse_change(self, name: str, value: Any) -> None:
        if threading.current_thread() is self._thread:
            return  # the mirror itself put the presenter's value on the widget
        self.refused += 1
        LOGGER.info(
            "tab %s follows the presenter: its change of %s was refused",
            self.client.client_id,
            name,
        )
        self._resync.set()

    def _refuse_action(self, name: str) -> None:
        self.refused += 1
        LOGGER.info("tab %s follows the presenter: its %s was refused", self.client.client_id, name)

    # -- the follower's thread --------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            start = time.perf_counter()
            try:
                self._frame(start)
            except Exception:  # the presenter's session closing under us, or a closed tab
                LOGGER.warning(
                    "tab %s: a mirrored frame failed", self.client.client_id, exc_info=True
                )
            self._stop.wait(max(0.0, self._period_s - (time.perf_counter() - start)))

    def _frame(self, now_s: float) -> None:
        session = self._presenter()
        mirror = self._mirror
        if (
            session is not None
            and (mirror is None or mirror.session is not session)
            and session is not self._unfollowable
        ):
            try:
                mirror = self._follow(session)
            except Exception:  # not again for this session: its widgets would pile up
                self._unfollowable = session
                raise
        if mirror is None or session is None:
            if not self._waiting:
                self._waiting = True
                self.frame.status.content = WAITING_TEXT
            return
        self._waiting = False
        # One batch for the frame's every update (a websocket send per follower and frame:
        # what the server's loop spends most on in a classroom, benchmarks/classroom.py).
        with self.client.atomic():
            self._mirror_frame(session, mirror, now_s)

    def _mirror_frame(self, session: LessonSession, mirror: _Mirror, now_s: float) -> None:
        shown = session.shown
        if shown is not None:  # (the shared scene says whether anything is new for this tab)

            def draw_own() -> None:
                assert shown is not None
                mirror.data.qpos[:] = shown.qpos
                mujoco.mj_kinematics(session.model, mirror.data)
                mirror.view.update(mirror.data, shown.q_ref_rad, session.simulation.qpos_index)
                mirror.view.show_paths(shown.paths)
                mirror.view.show_markers(shown.markers)

            version = shared_scene(session).draw(
                self, shown, self.client, draw_own, mirror.scene_version
            )
            if version != mirror.scene_version:
                self.frames += 1
            mirror.scene_version = version
            mirror.shown = shown
        params = session.params
        if params is not mirror.params or self._resync.is_set():
            self._resync.clear()
            mirror.layout.controls.show_values(params)
            mirror.params = params
        report = session.tab.report.last
        if report is not None and report is not mirror.report:
            mirror.layout.report.show(report)
            mirror.report = report
        if now_s - mirror.last_scope_s >= FOLLOWER_SCOPE_REFRESH_S:
            mirror.last_scope_s = now_s
            mirror.layout.scope.mirror(session.tab.scope.samples)
            mirror.layout.scope.refresh(now_s)
        if now_s - mirror.last_status_s >= FOLLOWER_STATUS_REFRESH_S:
            mirror.last_status_s = now_s
            if shown is not None:
                mirror.layout.controls.show_live(
                    shown.time_s, session.stats.real_time_factor, FOLLOWING_SOURCE
                )
            self._mirror_experiments(session, mirror)

    def _mirror_experiments(self, session: LessonSession, mirror: _Mirror) -> None:
        theirs, mine = session.tab.experiments, mirror.layout.experiments
        if theirs is None or mine is None:
            return
        for name, source in theirs.widgets.items():
            target = mine.widgets.get(name)
            if target is None:
                continue
            state = (
                source.result.content,
                source.progress.value,
                source.image.visible,
                id(source.image.image),
            )
            if mirror.experiments.get(name) == state:
                continue
            mirror.experiments[name] = state
            with self.client.atomic():
                target.result.content = source.result.content
                target.progress.value = source.progress.value
                if source.image.visible:
                    target.image.image = source.image.image
                target.image.visible = source.image.visible

    def _follow(self, session: LessonSession) -> _Mirror:
        """Mirror ``session`` from now on (the presenter's lesson, in this tab's frame)."""
        self._drop_mirror()
        lesson, client = session.lesson, self.client
        self.frame.show_picked(lesson)
        context = TabContext(
            client,
            lesson,
            session.model,
            lambda: session.params,
            self._executor,
            self._progress_queues,
            self._stop,
        )
        layout = build_tab(
            context, self.frame, self._refuse_change, self._refuse_action, read_only=True
        )
        view = ArmView(client, session.model, *lesson.camera_for(session.params))
        self._mirror = _Mirror(session, layout, view, mujoco.MjData(session.model))
        LOGGER.info("tab %s follows the presenter's %s", client.client_id, lesson.name)
        return self._mirror

    def _drop_mirror(self) -> None:
        """Take the current mirror's widgets and scene away (the frame's stay)."""
        mirror, self._mirror = self._mirror, None
        if mirror is None:
            return
        shared_scene(mirror.session).leave(self)
        mirror.layout.close()
        self.client.scene.reset()
        self.client.flush()
        time.sleep(RELEASE_PAUSE_S)  # see LessonSession.release
        mirror.layout.remove()

    # -- lifecycle --------------------------------------------------------------------------------

    def close(self) -> None:
        """Stop following (the tab is gone, or becomes a sandbox: then :meth:`release`)."""
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        mirror = self._mirror
        if mirror is not None:
            shared_scene(mirror.session).leave(self)

    def release(self) -> None:
        """After :meth:`close`: remove the mirror and the button; the frame is the tab's again."""
        self._drop_mirror()
        self.try_button.remove()
        self.frame.picker.disabled = False
