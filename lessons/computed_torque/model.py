"""The computed-torque lesson's parameters, metrics and the measurement of one run.

Gains: one convention for every law. ``kp`` [1/s²] and ``kd`` [1/s] are the *desired error
dynamics* ë + Kd ė + Kp e = 0. Computed torque uses them as they are (its outer loop is in
accelerations). The two PD laws need torques: they use Kp·M̂_jj(q_home) [N·m/rad] and
Kd·M̂_jj(q_home) [N·m·s/rad], each joint's own diagonal of the believed inertia at the home
pose — the same error dynamics if that joint were alone and the inertia did not change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lab.analysis.chattering import chattering
from lab.analysis.step_metrics import StepMetrics, step_metrics
from lab.lesson import joint_step_keys
from lab.parameters import choice, slider, toggle
from lab.results import flattened
from lab.sim.simulation import SimulationResult
from lab.sim.trace import Trace
from lessons.computed_torque.arms import (
    ARM2,
    ARM7,
    ARMS,
    MAX_JOINTS,
    TRAJECTORIES,
    Arm,
    arm_model,
    arm_named,
    motion_end_s,
    sampled_tool_position_m,
    sampled_trajectory,
    tool_position_m,
)

#: The four laws, in the order the comparison lists them.
CONTROLLERS = ("pd_gravity", "pd_feedforward", "computed_torque", "robust")
#: The tracking metrics skip the first part of the run (the initial error dying out) [s].
SKIP_S = 0.2
#: Chattering is the torque's power above this frequency [Hz].
CHATTER_ABOVE_HZ = 25.0


#: The scope joint picker's options: "1" … the most joints an arm has.
SCOPE_JOINTS = tuple(str(k) for k in range(1, MAX_JOINTS + 1))


def arm_choice(default: str) -> Any:
    return choice(
        default,
        tuple(ARMS),
        label="arm",
        help="The planar 2-link arm or the 7-joint arm in 3D (the live tab is rebuilt on it, "
        "the other values kept)",
        group="Plant",
    )


def scope_joint_choice(default: str) -> Any:
    return choice(
        default,
        SCOPE_JOINTS,
        label="scope joint",
        help="The joint whose error and torque the live scope and the report's torque panel "
        "show (and whose initial error the step metrics read); arm2 has two: 3–7 show its "
        "joint 2",
        group="Report",
    )


@dataclass(frozen=True)
class Params:
    """The lesson's parameters (the public headless interface, the same for both arms)."""

    arm: str = arm_choice(ARM2.name)
    controller: str = choice(
        "computed_torque",
        CONTROLLERS,
        label="controller",
        help="PD + gravity, PD + feed-forward (PD+), computed torque, or computed torque with "
        "the robust term",
        group="Controller",
    )
    trajectory: str = choice(
        "circle",
        TRAJECTORIES,
        label="trajectory",
        help="A quintic between two poses, two sines per joint, or a circle of the tool point",
        group="Trajectory",
    )
    speed: float = slider(
        1.0,
        low=0.5,
        high=2.0,
        step=0.05,
        unit="×",
        label="speed",
        help="Time scale of the trajectory: 2 runs it twice as fast (4× the accelerations)",
        group="Trajectory",
    )
    initial_error_rad: float = slider(
        0.03,
        low=0.0,
        high=0.2,
        step=0.005,
        unit="rad",
        label="initial error e0",
        help="Every joint starts this far behind the trajectory (e(0) = e0): watch it die out",
        group="Trajectory",
    )
    kp: float = slider(
        900.0,
        low=1.0,
        high=2500.0,
        step=1.0,
        unit="1/s²",
        label="Kp",
        help="Desired error dynamics ë + Kd ė + Kp e = 0 (ωn = √Kp); the PD laws use Kp·M̂_jj "
        "[N·m/rad]",
        group="Controller",
    )
    kd: float = slider(
        60.0,
        low=1.0,
        high=100.0,
        step=0.5,
        unit="1/s",
        label="Kd",
        help="Damping of the error dynamics (ζ = Kd / 2√Kp); the PD laws use Kd·M̂_jj "
        "[N·m·s/rad]. Ignored while 'critically damped' is on",
        group="Controller",
    )
    critically_damped: bool = toggle(
        True,
        label="critically damped",
        help="Kd = 2√Kp (ζ = 1) instead of the Kd slider",
        group="Controller",
    )
    rho: float = slider(
        30.0,
        low=0.0,
        high=300.0,
        step=1.0,
        unit="rad/s²",
        label="ρ",
        help="Robust term u_r = ρ sat(s/φ): a bound on the acceleration the model gets wrong",
        group="Robust term",
    )
    lambda_: float = slider(
        30.0,
        low=1.0,
        high=60.0,
        step=0.5,
        unit="1/s",
        label="Λ",
        help="Sliding surface s = ė + Λ e; √Kp makes the loop on s first order",
        group="Robust term",
    )
    boundary_layer: float = slider(
        0.05,
        low=0.001,
        high=1.0,
        step=0.001,
        unit="rad/s",
        label="boundary layer φ",
        help="Half-width of the layer where sat(s/φ) is linear: small tracks tightly and chatters",
        group="Robust term",
    )
    mass_error_pct: float = slider(
        0.0,
        low=-50.0,
        high=100.0,
        step=1.0,
        unit="%",
        label="model mass error",
        help="The controller believes every link is this much heavier (its M̂, Ĉ, ĝ are off)",
        group="Model error",
    )
    payload_kg: float = slider(
        0.0,
        low=0.0,
        high=3.0,
        step=0.1,
        unit="kg",
        label="payload",
        help="A point mass at the tool the plant carries and the controller does not know",
        group="Model error",
    )
    plant_damping: bool = toggle(
        True,
        label="joint damping",
        help="The plant's joints have viscous damping (arm2 0.1, arm7 0.5–1 N·m·s/rad) that no "
        "law models; off: the rigid-body model is exact",
        group="Plant",
    )
    torque_limit_scale: float = slider(
        1.0,
        low=0.05,
        high=1.0,
        step=0.01,
        unit="× rating",
        label="torque limit",
        help="Each motor saturates at this fraction of its own rating (arm2 40 N·m; arm7 87 N·m "
        "on joints 1–4, 12 N·m on 5–7)",
        group="Plant",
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
        label="compare the four laws",
        help="Also run all four controllers on this trajectory and plant (four more runs; on "
        "by default headless)",
        group="Report",
    )
    scope_joint: str = scope_joint_choice(str(ARM2.scope_joint))

    @property
    def kd_used(self) -> float:
        """Kd [1/s]: 2√Kp when critically damped, else the slider."""
        return 2.0 * math.sqrt(self.kp) if self.critically_damped else self.kd


@dataclass(frozen=True)
class Arm7Params(Params):
    """The same parameters with the 7-joint arm (and its shoulder in the scope) as the defaults:
    the ``computed_torque_arm7`` lesson."""

    arm: str = arm_choice(ARM7.name)
    scope_joint: str = scope_joint_choice(str(ARM7.scope_joint))


def arm_of(params: Params) -> Arm:
    """The arm ``params`` run on."""
    return arm_named(params.arm)


def scope_joint_index(arm: Arm, params: Params) -> int:
    """The 0-based index of the joint the scope shows: ``scope_joint`` − 1, at most the arm's
    last joint."""
    return min(int(params.scope_joint), arm.n_joints) - 1


@dataclass(frozen=True)
class Tracking:
    """How one run tracked its trajectory, over [SKIP_S, the end of the motion].

    Attributes:
        rms_error_rad: The largest per-joint RMS of e = q_d − q [rad].
        max_error_rad: The largest |e| of any joint [rad].
        rms_torque_nm: The largest per-joint RMS of the applied torque [N·m].
        max_tool_error_m: The largest distance between the tool point and the desired tool
            point, both by forward kinematics (of q and of q_d) [m].
        chattering: Torque power above CHATTER_ABOVE_HZ (25 Hz), summed over the joints
            [N²·m²] (see :func:`lab.analysis.chattering.chattering`; √ of it is an RMS [N·m]).
        time_at_limit_s: How long any motor's command was at or beyond its limit, whole run [s].
    """

    rms_error_rad: float
    max_error_rad: float
    rms_torque_nm: float
    max_tool_error_m: float
    chattering: float
    time_at_limit_s: float

    @classmethod
    def not_measured(cls) -> Tracking:
        return cls(*(math.nan,) * 6)


@dataclass(frozen=True)
class Metrics:
    """One run's metrics.

    Attributes:
        step: The scope joint's (``scope_joint``) initial error dying out, read as a step: y = e0 − e(t) rises
            from 0 to e0 (settling: |e| < 2 % of e0; overshoot: e crossing zero; steady-state
            error: e at the end). NaN with no initial error.
        tracking: The tracking metrics (in the JSON: its keys at the top level).
        pd_kp_nm_rad: The PD laws' Kp·M̂_jj per joint [N·m/rad] (their torque gains).
        comparison: With ``compare_on_sim``, controller → its tracking on the same trajectory
            and plant; else empty.
    """

    step: StepMetrics = field(metadata=joint_step_keys())
    tracking: Tracking = field(metadata=flattened())
    pd_kp_nm_rad: tuple[float, ...]
    comparison: Mapping[str, Tracking] = field(default_factory=dict)


def motion_window(arm: Arm, params: Params, trace: Trace) -> np.ndarray:
    """The samples the tracking metrics read: from SKIP_S to the end of the motion."""
    end = motion_end_s(arm, params.trajectory, params.speed)
    return (trace.t_s >= SKIP_S) & (trace.t_s <= end)


def limits_nm(arm: Arm, params: Params) -> np.ndarray:
    """Each motor's limit [N·m]: its rating scaled by the torque limit."""
    rating = np.max(np.abs(arm_model(arm.model_file).actuator_ctrlrange), axis=1)
    return np.asarray(params.torque_limit_scale * rating)


def desired_tool_m(arm: Arm, params: Params, trace: Trace, window: np.ndarray) -> np.ndarray:
    """The tool point of the trace's q_ref [m], shape (count of ``window``, 3): read from the
    trajectory's cached :func:`sampled_tool_position_m` when the trace ran on its table (its
    instants and q_ref are the table's, checked: then the forward kinematics is of the same
    angles), else computed."""
    model = arm_model(arm.model_file)
    count = len(trace)
    if count >= 2:
        timestep = float(model.opt.timestep)
        substeps = max(1, round(float(trace.t_s[1]) / timestep))
        key = (arm, params.trajectory, params.speed, timestep, substeps)
        table = sampled_trajectory(*key)
        if (
            count <= len(table.times_s)
            and np.array_equal(trace.t_s, table.times_s[:count])
            and np.array_equal(trace.q_ref, table.q_rad[:count])
        ):
            return sampled_tool_position_m(*key)[:count][window]
    return tool_position_m(model, trace.q_ref[window])


def tracking(arm: Arm, params: Params, result: SimulationResult) -> Tracking:
    """The tracking metrics of one run (NaN if it diverged or is too short)."""
    trace = result.trace
    window = motion_window(arm, params, trace)
    if result.diverged or np.count_nonzero(window) < 10:
        return Tracking.not_measured()
    error = (trace.q_ref - trace.q)[window]
    tau = trace.tau[window]
    model = arm_model(arm.model_file)
    tool = tool_position_m(model, trace.q[window]) - desired_tool_m(arm, params, trace, window)
    dt = float(trace.t_s[1] - trace.t_s[0])
    at_limit = np.any(np.abs(trace.tau_command) >= limits_nm(arm, params) - 1e-9, axis=1)
    return Tracking(
        rms_error_rad=float(np.max(np.sqrt(np.mean(error**2, axis=0)))),
        max_error_rad=float(np.max(np.abs(error))),
        rms_torque_nm=float(np.max(np.sqrt(np.mean(tau**2, axis=0)))),
        max_tool_error_m=float(np.max(np.linalg.norm(tool, axis=1))),
        chattering=float(np.sum(chattering(tau, dt, CHATTER_ABOVE_HZ))),
        time_at_limit_s=float(np.count_nonzero(at_limit) * dt),
    )


def error_step(arm: Arm, params: Params, result: SimulationResult) -> StepMetrics:
    """The scope joint's initial error dying out, as a step (see :class:`Metrics`)."""
    trace = result.trace
    if result.diverged or len(trace) < 10 or params.initial_error_rad == 0:
        return StepMetrics.not_measured()
    joint = scope_joint_index(arm, params)
    e0 = params.initial_error_rad
    error = trace.q_ref[:, joint] - trace.q[:, joint]
    return step_metrics(trace.t_s, e0 - error, e0, u=trace.tau, step_time_s=0.0, y_initial=0.0)
