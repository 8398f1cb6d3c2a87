"""What one frame of a live session drew: what the tabs that follow it mirror
(:mod:`lab.server.follower`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from lab.lesson import SceneMarker, ScenePath


@dataclasses.dataclass(frozen=True)
class ShownFrame:
    """What one frame of a session drew (for tabs that follow it: :mod:`lab.server.follower`).

    Attributes:
        time_s: The simulation's clock [s].
        qpos: MuJoCo's ``qpos`` (a copy).
        q_ref_rad: The reference the ghost shows [rad] (a copy).
        paths: The lesson's scene paths drawn.
        markers: The lesson's scene markers drawn.
    """

    time_s: float
    qpos: np.ndarray
    q_ref_rad: np.ndarray
    paths: tuple[ScenePath, ...] = ()
    markers: tuple[SceneMarker, ...] = ()
