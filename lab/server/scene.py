"""The 3D view of one session: the MuJoCo arm mirrored by mjviser into this tab's own scene,
plus a translucent ghost of the arm at the reference and an arrow for pushes.

mjviser's ``ViserMujocoScene`` is written against a server, but it only uses ``.scene``,
``.atomic()`` and ``.flush()``, which a viser ``ClientHandle`` also has: handing it the client
gives every tab its own arm (a second tab never moves the first tab's arm).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import mjviser
import mujoco
import numpy as np
import viser
from mjviser.conversions import is_fixed_body, merge_geoms

from lab.lesson import SceneMarker, ScenePath

#: Where the lesson's paths are drawn in the scene, and how thick [px].
PATHS_NODE = "/paths"
PATH_THICKNESS_PX = 3.0
#: Where the lesson's markers (spheres) are drawn in the scene.
MARKERS_NODE = "/markers"
#: Ghost colour (RGB 0–255) and opacity.
GHOST_COLOR = (60, 160, 255)
GHOST_OPACITY = 0.35


class ArmView:
    """One tab's arm, ghost and push arrow.

    Args:
        client: The viser client (tab) to draw into.
        model: The MuJoCo model (read only).
        camera_position: Initial camera position [m], world frame.
        camera_look_at: Initial camera target [m], world frame.
    """

    def __init__(
        self,
        client: viser.ClientHandle,
        model: mujoco.MjModel,
        camera_position: tuple[float, float, float],
        camera_look_at: tuple[float, float, float],
    ) -> None:
        self._client = client
        # A private copy: mjviser writes into the model it is given (its decor scales), and
        # sync_static() copies a simulation's moved fixed bodies into it.
        self._model = copy.deepcopy(model)
        model = self._model
        self._scene = mjviser.ViserMujocoScene(client, model, num_envs=1)  # type: ignore[arg-type]
        self._scene.camera_tracking_enabled = False
        self._ghost_data = mujoco.MjData(model)
        self._ghost_handles = self._add_ghost()
        self._ghost_q: np.ndarray | None = None
        self._paths: dict[str, np.ndarray] = {}
        self._markers: dict[str, tuple[viser.IcosphereHandle, float, tuple[int, int, int]]] = {}
        client.scene.add_light_directional(
            "/lights/key", color=(255, 255, 255), intensity=1.2, wxyz=(0.88, -0.28, 0.36, 0.12)
        )
        client.camera.position = camera_position
        client.camera.look_at = camera_look_at
        client.camera.up_direction = (0.0, 0.0, 1.0)

    def _add_ghost(self) -> list[tuple[int, viser.MeshHandle]]:
        """One translucent mesh per moving body, posed later from the reference configuration."""
        model = self._model
        handles = []
        for body in range(1, model.nbody):
            if is_fixed_body(model, body):
                continue
            geoms = [
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] == body and model.geom_group[g] < 3
            ]
            if not geoms:
                continue
            mesh = merge_geoms(model, geoms)
            handle = self._client.scene.add_mesh_simple(
                f"/ghost/body_{body}",
                vertices=np.asarray(mesh.vertices, dtype=np.float32) * 1.01,
                faces=np.asarray(mesh.faces, dtype=np.uint32),
                color=GHOST_COLOR,
                opacity=GHOST_OPACITY,
                cast_shadow=False,
                receive_shadow=False,
            )
            handles.append((body, handle))
        return handles

    #: The model arrays that shape mjviser's static (fixed-body) geometry.
    STATIC_FIELDS = ("body_pos", "body_quat", "geom_pos", "geom_quat", "geom_size", "geom_rgba")

    def sync_static(self, model: mujoco.MjModel) -> bool:
        """Redraw the fixed bodies if ``model`` (a simulation's own) moved, resized or recoloured
        any of them — a lesson's wall put in front of the arm — and say whether it did.

        mjviser bakes fixed geometry into static meshes when the scene is built; a change is
        rare (a slider), so it is copied in and the scene's handles rebuilt.
        """
        mine = self._model
        if all(np.array_equal(getattr(mine, f), getattr(model, f)) for f in self.STATIC_FIELDS):
            return False
        for name in self.STATIC_FIELDS:
            getattr(mine, name)[:] = getattr(model, name)
        self._scene.rebuild_visual_handles()
        return True

    def update(
        self, data: mujoco.MjData, q_ref_rad: np.ndarray, qpos_index: slice | np.ndarray
    ) -> None:
        """Push the arm's pose (and the ghost's, if the reference moved) in one flushed batch."""
        with self._client.atomic():
            if self._ghost_q is None or not np.array_equal(self._ghost_q, q_ref_rad):
                self._pose_ghost(data, q_ref_rad, qpos_index)
            self._scene.update_from_mjdata(data)  # flushes

    def _pose_ghost(
        self, data: mujoco.MjData, q_ref_rad: np.ndarray, qpos_index: slice | np.ndarray
    ) -> None:
        ghost = self._ghost_data
        ghost.qpos[:] = data.qpos
        ghost.qpos[qpos_index] = q_ref_rad
        mujoco.mj_kinematics(self._model, ghost)
        for body, handle in self._ghost_handles:
            handle.position = ghost.xpos[body].copy()
            handle.wxyz = ghost.xquat[body].copy()
        self._ghost_q = np.array(q_ref_rad, copy=True)

    @property
    def drawn_paths(self) -> dict[str, np.ndarray]:
        """The paths last sent to the tab: scene name → points [m], shape (N, 3) (copies)."""
        return {name: points.copy() for name, points in self._paths.items()}

    def show_paths(self, paths: Sequence[ScenePath]) -> None:
        """Draw each path as a line under ``/paths/<name>``; a path whose points are unchanged
        is not sent again, and one no longer given is removed."""
        given = {f"{PATHS_NODE}/{path.name}": path for path in paths}
        for name in self._paths.keys() - given.keys():
            self._client.scene.remove_by_name(name)
            del self._paths[name]
        for name, path in given.items():
            drawn = self._paths.get(name)
            if drawn is not None and np.array_equal(drawn, path.points_m):
                continue
            points = np.asarray(path.points_m, dtype=np.float32)
            self._client.scene.add_line_segments(
                name,
                points=np.stack([points[:-1], points[1:]], axis=1),
                colors=path.color,
                thickness=PATH_THICKNESS_PX,
                thickness_units="screen",
            )
            self._paths[name] = path.points_m.copy()

    @property
    def drawn_markers(self) -> dict[str, tuple[np.ndarray, float]]:
        """The markers shown: scene name → (centre [m], radius [m]) (copies)."""
        return {
            name: (np.array(handle.position, dtype=float), radius)
            for name, (handle, radius, _) in self._markers.items()
        }

    def show_markers(self, markers: Sequence[SceneMarker]) -> None:
        """Draw each marker as a sphere under ``/markers/<name>``: a new one (or one whose size
        or colour changed) is added, a known one only moved, one no longer given removed."""
        given = {f"{MARKERS_NODE}/{marker.name}": marker for marker in markers}
        for name in self._markers.keys() - given.keys():
            self._client.scene.remove_by_name(name)
            del self._markers[name]
        for name, marker in given.items():
            position = np.asarray(marker.position_m, dtype=float)
            shown = self._markers.get(name)
            if shown is not None and (shown[1], shown[2]) == (marker.radius_m, marker.color):
                if not np.array_equal(shown[0].position, position):
                    shown[0].position = position
                continue
            handle = self._client.scene.add_icosphere(
                name, radius=marker.radius_m, color=marker.color, position=position
            )
            self._markers[name] = (handle, marker.radius_m, marker.color)

    def show_push(self, origin_m: np.ndarray, direction: np.ndarray, visible: bool) -> None:
        """An arrow at ``origin_m`` along ``direction`` [m] (a push being applied), or hide it."""
        if not visible:
            self._client.scene.remove_by_name("/push_arrow")
            return
        self.show_arrow("/push_arrow", origin_m, direction, (230, 60, 40))

    def show_arrow(
        self,
        name: str,
        origin_m: np.ndarray,
        vector_m: np.ndarray,
        color: tuple[int, int, int],
    ) -> None:
        """Draw (or move) the arrow ``name`` from ``origin_m`` along ``vector_m`` [m]."""
        self._client.scene.add_arrows(
            name,
            points=np.array([[origin_m, origin_m + vector_m]], dtype=np.float32),
            colors=color,
            shaft_radius=0.012,
            head_radius=0.03,
            head_length=0.06,
        )
