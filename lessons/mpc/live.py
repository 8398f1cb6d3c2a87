"""The live extras: the predicted tool path and the angle limit in the 3D view, and the scope
with the limits drawn."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import mujoco
import numpy as np

from lab.controllers.mpc import ModelPredictiveController
from lab.lesson import LiveScope, ScenePath, ScopeSeries
from lab.sim.simulation import Simulation

#: Colours of the predicted path and of the angle limit (RGB 0–255).
PREDICTED_COLOR = (40, 160, 255)
LIMIT_COLOR = (220, 40, 40)
#: Site of the tool point per number of joints (the joint's tip, the arm's end effector).
TOOL_SITES = {1: "tip", 2: "ee"}


def tool_points_m(model: mujoco.MjModel, q_rad: np.ndarray) -> np.ndarray:
    """The tool point [m], world frame, at each row of joint angles ``q_rad`` (shape (K, n)),
    by MuJoCo's forward kinematics; shape (K, 3)."""
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, TOOL_SITES[model.nu])
    points = np.empty((len(q_rad), 3))
    for k, q in enumerate(q_rad):
        data.qpos[: q.size] = q
        mujoco.mj_kinematics(model, data)
        points[k] = data.site_xpos[site]
    return points


@functools.lru_cache(maxsize=16)
def _limit_lines(model: mujoco.MjModel, limit_rad: float) -> tuple[ScenePath, ...]:
    """From the first joint's axis to the tool point with the first joint at ±limit and the
    others straight: where the limit is (cached, so the server draws it once)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    anchor = data.xanchor[int(model.actuator_trnid[0, 0])].copy()
    lines = []
    for sign, name in ((1.0, "limit +"), (-1.0, "limit −")):
        q = np.zeros((1, model.nu))
        q[0, 0] = sign * limit_rad
        tip = tool_points_m(model, q)[0]
        lines.append(
            ScenePath(name, np.vstack([anchor, anchor + 1.15 * (tip - anchor)]), LIMIT_COLOR)
        )
    return tuple(lines)


def scene_paths(simulation: Simulation) -> Sequence[ScenePath]:
    """The angle limit of the stepping joint and, under MPC, the tool path the latest solve
    predicts over its horizon."""
    controller = simulation.controller
    design = getattr(controller, "design", None)
    paths: list[ScenePath] = []
    if design is not None and math.isfinite(design.angle_limit_rad):
        paths += _limit_lines(simulation.nominal_model, design.angle_limit_rad)
    if isinstance(controller, ModelPredictiveController):
        solution = controller.solution
        if solution is not None and solution.ok:
            q = controller.design.plant.q0 + solution.x[:, : simulation.n_joints]
            points = tool_points_m(simulation.model, q)
            paths.append(ScenePath("predicted", points, PREDICTED_COLOR))
    return paths


def _sample(simulation: Simulation) -> tuple[float, ...]:
    q = float(simulation.data.qpos[simulation.qpos_index][0])
    q_ref = float(simulation.reference.position_rad(simulation.time_s)[0])
    design = getattr(simulation.controller, "design", None)
    limit = math.degrees(design.angle_limit_rad) if design is not None else math.nan
    torque_limit = simulation.config.torque_limit_nm
    tau_max = math.nan if torque_limit is None else float(torque_limit)
    return (
        math.degrees(q),
        math.degrees(q_ref),
        limit,
        float(simulation.tau_nm[0]),
        tau_max,
        -tau_max,
    )


#: The scope: the stepping joint's angle, reference and limit; its torque and ±limit.
SCOPE = LiveScope(
    series=(
        ScopeSeries("q [deg]", "left", "#ff7f0e"),
        ScopeSeries("q_ref [deg]", "left", "#777777", dashed=True),
        ScopeSeries("q_max [deg]", "left", "#d62728", dashed=True),
        ScopeSeries("τ [N·m]", "right", "#111111"),
        ScopeSeries("+τ_max [N·m]", "right", "#9467bd", dashed=True),
        ScopeSeries("−τ_max [N·m]", "right", "#9467bd", dashed=True),
    ),
    sample=_sample,
    left_label="angle [deg]",
    right_label="torque [N·m]",
    left_min_span=5.0,
)
