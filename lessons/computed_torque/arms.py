"""The two arms of the lesson and the trajectories each tracks: a quintic between two reachable
poses, a sum of sines about a pose, and a circle of the tool point (arm7: in 3D, tilted).

Every trajectory starts from the arm's ``home`` pose at t = 0 (the circle passes through the home
tool point at θ = 0), so that the only initial error is the one the student sets. ``speed``
scales time: the trajectory at speed s is the one at speed 1 run s times as fast.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lab.errors import LabError
from lab.lesson import ScenePath
from lab.sim.assets import load_model
from lab.sim.reference import Reference
from lab.trajectories import Quintic, SampledTrajectory, Sines, TaskSpaceCircle, control_instants_s

#: The trajectories a student picks from.
TRAJECTORIES = ("quintic", "sines", "circle")
#: Length of the quintic at speed 1 [s].
QUINTIC_DURATION_S = 2.0
#: Frequencies of the two sines at speed 1 [Hz].
SINE_FREQUENCIES_HZ = (0.4, 0.65)
#: The circle goes round twice (one revolution to speed up, one to slow down: (2 + 2) periods
#: of the arm's ``circle_period_s`` in all).
CIRCLE_REVOLUTIONS = 2
#: The slowest speed a student can set: the headless run covers its trajectory.
SLOWEST_SPEED = 0.5


@dataclass(frozen=True)
class Arm:
    """One arm of the lesson and its trajectories.

    Attributes:
        name: The ``arm`` parameter's value (``arm2``, ``arm7``).
        model_file: MJCF file in ``assets/``.
        home_rad: Where every trajectory starts [rad], shape (n,).
        quintic_end_rad: Where the quintic ends [rad], shape (n,).
        sine_amplitudes_rad: a_jk [rad], shape (n, 2), about ``home_rad``.
        circle_radius_m: The circle's radius [m].
        circle_period_s: The circle's period at speed 1 [s].
        circle_normal: The circle plane's normal (world), shape (3,).
        circle_axes: The task axes the circle is resolved on (world indices).
        scope_joint: The joint the live scope shows by default (1-based, as the picker).
        camera_position: The live view's initial camera [m], world frame …
        camera_look_at: … and the point it looks at [m].
    """

    name: str
    model_file: str
    home_rad: tuple[float, ...]
    quintic_end_rad: tuple[float, ...]
    sine_amplitudes_rad: tuple[tuple[float, float], ...]
    circle_radius_m: float
    circle_period_s: float
    circle_normal: tuple[float, float, float]
    circle_axes: tuple[int, ...]
    scope_joint: int
    camera_position: tuple[float, float, float]
    camera_look_at: tuple[float, float, float]

    @property
    def home(self) -> np.ndarray:
        return np.array(self.home_rad)

    @property
    def n_joints(self) -> int:
        return len(self.home_rad)


ARM2 = Arm(
    name="arm2",
    model_file="arm2.xml",
    home_rad=(0.5, 0.8),
    quintic_end_rad=(1.3, 0.3),
    sine_amplitudes_rad=((0.3, 0.1), (0.2, 0.25)),
    circle_radius_m=0.12,
    circle_period_s=0.8,
    circle_normal=(0.0, -1.0, 0.0),
    circle_axes=(0, 2),
    scope_joint=1,
    # As the LQR arm lesson: the arm and its circle (centre (0.5, 0.65) m, r 0.12 m) in view.
    camera_position=(0.35, -2.0, 1.0),
    camera_look_at=(0.35, 0.0, 0.85),
)

ARM7 = Arm(
    name="arm7",
    model_file="arm7.xml",
    home_rad=(0.0, 0.6, 0.0, 1.2, 0.0, 1.3416, 0.7854),
    quintic_end_rad=(0.6, 0.3, 0.3, 1.6, 0.3, 1.0, 0.3),
    sine_amplitudes_rad=(
        (0.3, 0.1),
        (0.2, 0.1),
        (0.2, 0.1),
        (0.2, 0.15),
        (0.2, 0.1),
        (0.2, 0.1),
        (0.3, 0.1),
    ),
    circle_radius_m=0.12,
    circle_period_s=1.2,
    # A tilted plane in front of the arm: the circle moves the tool in x, y and z.
    circle_normal=(1.0, 0.0, 0.5),
    circle_axes=(0, 1, 2),
    scope_joint=2,
    # The arm (x 0–0.55 m, z 0–0.9 m with its pedestal) and the tilted circle (x 0.45–0.55,
    # y ±0.12, z 0.59–0.81 m), seen from the front right so that the circle's plane (normal
    # (1, 0, 0.5)) faces the camera: 1.45 m from the arm's middle (checked in a MuJoCo render
    # at 1366 × 768 with a 57° vertical field of view).
    camera_position=(1.25, -0.85, 1.05),
    camera_look_at=(0.3, 0.0, 0.55),
)

#: The arms by the ``arm`` parameter's value.
ARMS = {arm.name: arm for arm in (ARM2, ARM7)}
#: The most joints an arm has (the scope's joint picker offers 1 … this).
MAX_JOINTS = max(arm.n_joints for arm in ARMS.values())


@functools.cache
def arm_model(model_file: str) -> mujoco.MjModel:
    """A shipped model, compiled once (read only: the lesson copies it)."""
    return load_model(model_file)


def tool_position_m(model: mujoco.MjModel, q_rad: np.ndarray, site: str = "ee") -> np.ndarray:
    """Forward kinematics of ``site`` [m], world, for each row of ``q_rad`` (shape (N, n) →
    (N, 3))."""
    data = mujoco.MjData(model)
    site_id = int(model.site(site).id)
    rows = np.atleast_2d(q_rad)
    out = np.zeros((len(rows), 3))
    # Views cached out of the loop (an MjData attribute costs ~1 µs; a run has ~4000 rows).
    qpos, tool, kinematics = data.qpos, data.site_xpos[site_id], mujoco.mj_kinematics
    for k, q in enumerate(rows):
        qpos[:] = q
        kinematics(model, data)
        out[k] = tool
    return out


def circle_centre_m(arm: Arm) -> np.ndarray:
    """The circle's centre: the home tool point minus r·u (u the circle's θ = 0 direction), so
    the circle starts at the home pose."""
    model = arm_model(arm.model_file)
    start = tool_position_m(model, arm.home)[0]
    normal = np.array(arm.circle_normal) / np.linalg.norm(arm.circle_normal)
    reference = np.array([1.0, 0.0, 0.0])
    if np.linalg.norm(np.cross(normal, reference)) < 1e-6:
        reference = np.array([0.0, 0.0, 1.0])
    u = reference - (reference @ normal) * normal
    return np.asarray(start - arm.circle_radius_m * u / np.linalg.norm(u))


@functools.lru_cache(maxsize=16)
def trajectory(arm: Arm, kind: str, speed: float, start_time_s: float = 0.0) -> Reference:
    """The trajectory ``kind`` of ``arm`` at ``speed``, starting at ``start_time_s`` [s]
    (cached: a circle takes 0.1–0.3 s to resolve)."""
    home = arm.home
    if kind == "quintic":
        return Quintic(
            home, np.array(arm.quintic_end_rad), QUINTIC_DURATION_S / speed, start_time_s
        )
    if kind == "sines":
        # φ = 0: each sine starts at its centre, moving: the arm starts at rest, so ė(0) ≠ 0.
        frequencies = speed * np.array(SINE_FREQUENCIES_HZ)
        phases = -2 * np.pi * np.outer(np.ones(len(home)), frequencies) * start_time_s
        return Sines(home, np.array(arm.sine_amplitudes_rad), frequencies, phases)
    return TaskSpaceCircle(
        arm_model(arm.model_file),
        circle_centre_m(arm),
        arm.circle_radius_m,
        arm.circle_period_s / speed,
        home,
        normal=arm.circle_normal,
        axes=arm.circle_axes,
        revolutions=CIRCLE_REVOLUTIONS,
        start_time_s=start_time_s,
    )


def motion_end_s(arm: Arm, kind: str, speed: float, start_time_s: float = 0.0) -> float:
    """When the trajectory stops moving [s] (inf for the sines, which never stop)."""
    if kind == "quintic":
        return start_time_s + QUINTIC_DURATION_S / speed
    if kind == "circle":
        return start_time_s + (CIRCLE_REVOLUTIONS + 2) * arm.circle_period_s / speed
    return float("inf")


def arm_named(name: str) -> Arm:
    """The arm called ``name`` (``arm2`` or ``arm7``)."""
    try:
        return ARMS[name]
    except KeyError:
        raise LabError(f"arm={name}: not an arm; valid: {' | '.join(ARMS)}") from None


def run_duration_s(arm: Arm) -> float:
    """The longest headless run: the slowest trajectory at the slowest speed, then 1 s at rest
    [s]."""
    slowest = max(QUINTIC_DURATION_S, (CIRCLE_REVOLUTIONS + 2) * arm.circle_period_s)
    return slowest / SLOWEST_SPEED + 1.0


#: How long the arm is watched at rest after its trajectory ends [s].
REST_AFTER_MOTION_S = 1.0


def run_duration_for(arm: Arm, trajectory: str, speed: float) -> float:
    """A headless run of ``trajectory`` at ``speed``: until the motion ends, then
    REST_AFTER_MOTION_S at rest [s]; the sines, which never end, run as long as the circle
    does [s]."""
    end = motion_end_s(arm, trajectory, speed)
    if not math.isfinite(end):
        end = motion_end_s(arm, "circle", speed)
    return end + REST_AFTER_MOTION_S


@functools.lru_cache(maxsize=8)
def sampled_trajectory(
    arm: Arm, kind: str, speed: float, timestep_s: float, substeps: int
) -> SampledTrajectory:
    """The trajectory ``kind`` at ``speed`` from t = 0, tabulated on the control instants of a
    headless run (``run_duration_for`` long, physics steps of ``timestep_s``, ``substeps`` a
    period). Cached: every run on it (a Kp, a mass error, a law changed; the comparison's four
    laws) reads the same q_d, q̇_d, q̈_d; the table holds exactly the trajectory's own values.
    Building it takes a few ms (vectorised); reading it saves ~5–8 µs a period on the circle."""
    periods = int(round(run_duration_for(arm, kind, speed) / (timestep_s * substeps))) + 1
    reference = trajectory(arm, kind, speed, 0.0)
    return SampledTrajectory(reference, control_instants_s(timestep_s, substeps, periods))


@functools.lru_cache(maxsize=8)
def sampled_tool_position_m(
    arm: Arm, kind: str, speed: float, timestep_s: float, substeps: int
) -> np.ndarray:
    """The tool point of :func:`sampled_trajectory` ``(...)``'s q_d at each of its instants
    (forward kinematics, as :func:`tool_position_m`) [m], shape (N, 3), read-only: the desired
    tool path every run on that trajectory is measured against (~2 µs a row to compute)."""
    table = sampled_trajectory(arm, kind, speed, timestep_s, substeps)
    tool = tool_position_m(arm_model(arm.model_file), table.q_rad)
    tool.flags.writeable = False
    return tool


#: Points on the drawn desired path of the tool (a closed polyline).
PATH_POINTS = 97


@functools.lru_cache(maxsize=16)
def circle_path(
    centre_m: tuple[float, ...], radius_m: float, u: tuple[float, ...], v: tuple[float, ...]
) -> ScenePath:
    theta = np.linspace(0.0, 2.0 * np.pi, PATH_POINTS)
    points = (
        np.asarray(centre_m)
        + radius_m * np.outer(np.cos(theta), u)
        + radius_m * np.outer(np.sin(theta), v)
    )
    return ScenePath("desired_tool_path", points, (255, 200, 40))
