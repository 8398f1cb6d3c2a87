"""Computed torque: tracking a moving trajectory with a model of the arm.

## Learning goals
* See why a PD law, even with gravity compensated, **lags** a moving trajectory, and why the lag
  grows with the speed: nothing in it anticipates the acceleration the trajectory asks for.
* Cancel the arm's dynamics with its model (**computed torque**, feedback linearization) and
  see every joint's error obey one linear equation you choose, ë + Kd ė + Kp e = 0.
* Break the model (a mass error, an unknown payload) and see the cancellation fail; add the
  **robust term** and trade tracking for chattering with its boundary layer.

## The arm and the cancellation
An arm of n joints obeys

    M(q) q̈ + C(q, q̇) q̇ + g(q) = τ

(M the inertia, C q̇ the Coriolis and centrifugal torques, g gravity; the plant also has a
little joint damping b q̇ that no law here models). With the tracking error e = q_d − q the
four laws are

    pd_gravity        τ = Kp' e + Kd' ė + ĝ(q)
    pd_feedforward    τ = Kp' e + Kd' ė + M̂(q) q̈_d + Ĉ(q, q̇) q̇_d + ĝ(q)      (Paden–Panja PD+)
    computed_torque   τ = M̂(q) (q̈_d + Kd ė + Kp e) + Ĉ(q, q̇) q̇ + ĝ(q)
    robust            τ = M̂(q) (q̈_d + Kd ė + Kp e + u_r) + Ĉ(q, q̇) q̇ + ĝ(q)

With a perfect model (M̂ = M, Ĉ = C, ĝ = g) computed torque leaves M (q̈_d − q̈ + Kd ė + Kp e)
= 0: since M is invertible, **every joint's error obeys ë + Kd ė + Kp e = 0**, decoupled
from the others and from the trajectory. Kp sets its natural frequency ωn = √Kp [rad/s] and
**Kd = 2√Kp** makes it critically damped (ζ = Kd / 2√Kp = 1): the fastest return without
overshoot. The report draws that prediction (dashed) from each joint's e(0), ė(0).

**The gains' units.** Kp [1/s²] and Kd [1/s] are the error dynamics you ask for, for every law.
Computed torque multiplies them by M̂(q) itself; the PD laws need torques, so they use
Kp' = Kp·M̂_jj and Kd' = Kd·M̂_jj [N·m/rad, N·m·s/rad] with M̂_jj each joint's own inertia at
the home pose (printed in the report): the same dynamics for a lone joint of constant inertia.

## The robust term (Spong; Slotine–Li)
With a model error the loop becomes ë + Kd ė + Kp e = −η, η the acceleration the model gets
wrong. The robust term u_r = ρ sat(s/φ) on the sliding variable s = ė + Λ e pushes back: if
|η| ≤ ρ every s enters the boundary layer |s| ≤ φ and stays. With Λ = √Kp (a root of
λ² − Kd λ + Kp = 0) the loop on s is first order, ṡ = −K s − ρ sat(s/φ) − η with K = Kd − Λ.
A thin layer (small φ) tracks tightly but switches hard — **chattering**, the torque's power at
high frequency; sampled every h the layer holds only while (K + ρ/φ) h < 2. Spong's form uses
u_r = −ρ w/‖w‖ with w = Bᵀ P ẽ instead of the per-joint saturation.

## What to try
1. Start here: computed torque on the circle. Each joint's error (solid) dies out from e0 on
   the dashed prediction ë + Kd ė + Kp e = 0. While the arm goes round, arm2's elbow drifts
   up to 11 mrad off it: the joints' damping, which no law here models. Switch **joint
   damping** off: the model is now exact and the error stays within 1.4 mrad of the
   prediction (what is left is the 1 ms sampling).
2. Switch the controller to **pd_gravity** with the same Kp: the tool now lags the circle by
   over a centimetre (14 mm on arm2), and at **speed** 2 by 49 mm. **pd_feedforward** takes
   most of it back with M̂ q̈_d (4 mm).
3. Back on computed torque, set the **model mass error** to 20 %: the tool error grows from
   2.7 to 5.9 mm on arm2 — raise Kp to get it under 4 mm. Now carry a **payload** of 1 kg:
   34 mm. Pick **robust**: ρ = 30 rad/s² is below the acceleration the payload costs the
   elbow; ρ = 100 with φ = 0.1 rad/s brings it under 1 mm. Then shrink φ to 0.005 and watch
   the chattering (and the torque) explode: (Kd − Λ + ρ/φ)·1 ms has passed 2.
4. Turn on **compare the four laws** to run all of them on the same trajectory and plant
   (headless, `robot-lab run computed_torque --json` does it by default).
5. Pick the **arm**: `arm7`, the 7-joint arm in 3D, tracks a circle in a tilted plane (the
   tab is rebuilt on it, the other values kept; `computed_torque_arm7` is this lesson with arm7
   first, and `robot-lab run computed_torque --set arm=arm7` runs it headless). The **scope
   joint** picks the joint the live scope shows; **Pick up** puts the payload on the tool (drawn
   there as a steel ball of its mass) in mid-run, **Drop it** takes it away.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import mujoco
import numpy as np
from matplotlib.figure import Figure

from lab.dynamics import believed_model
from lab.errors import LabError
from lab.lesson import (
    Lesson,
    LessonRun,
    SweepRange,
)
from lab.sim.simulation import ProgressCallback, Simulation, SimulationResult
from lessons.computed_torque import controllers, report
from lessons.computed_torque.arms import (
    ARMS,
    Arm,
    arm_model,
    motion_end_s,
    run_duration_for,
    run_duration_s,
)
from lessons.computed_torque.challenges import CHALLENGES, THRESHOLDS
from lessons.computed_torque.controllers import desired_path, home_inertia, pd_torque_gains
from lessons.computed_torque.live import payload_actions, payload_marker, scope_of
from lessons.computed_torque.model import (
    CONTROLLERS,
    Arm7Params,
    Metrics,
    Params,
    Tracking,
    arm_of,
    error_step,
    tracking,
)

__all__ = ["ARM2_LESSON", "ARM7_LESSON", "Arm7Params", "Metrics", "Params", "Tracking"]


def compare(
    arm: Arm,
    params: Params,
    result: SimulationResult,
    progress: ProgressCallback | None = None,
    own: Tracking | None = None,
) -> dict[str, Tracking]:
    """Every law's tracking on the same trajectory and plant (the run given is the chosen law's,
    ``own`` its tracking if already measured; the three others run until the motion ends or as
    long as it did)."""
    trace = result.trace
    ran_s = float(trace.t_s[-1]) + 0.001 if len(trace) else 0.0
    duration = min(motion_end_s(arm, params.trajectory, params.speed) + 0.01, ran_s)
    compared: dict[str, Tracking] = {}
    others = [law for law in CONTROLLERS if law != params.controller]
    for law in CONTROLLERS:
        if law == params.controller:
            compared[law] = own if own is not None else tracking(arm, params, result)
            continue
        if duration > 0:
            compared[law] = _law_tracking(comparison_params(params, law), duration)
        else:
            compared[law] = Tracking.not_measured()
        if progress is not None:
            progress((others.index(law) + 1) / len(others))
    return compared


#: The robust term's parameters: only the robust law reads them.
_ROBUST_FIELDS = ("rho", "lambda_", "boundary_layer")


def comparison_params(params: Params, law: str) -> Params:
    """The parameters of ``law``'s run in the comparison, with every field that run does not
    read set to its default: the robust term's for the three other laws, Kd while critically
    damped, the scope joint (read by the report and the step metrics only) and the toggle
    itself. Two parameter sets with the same comparison parameters give the same run."""
    defaults = type(params)()
    unread: dict[str, Any] = {"scope_joint": defaults.scope_joint, "compare_on_sim": False}
    if law != "robust":
        unread.update({name: getattr(defaults, name) for name in _ROBUST_FIELDS})
    if params.critically_damped:
        unread["kd"] = defaults.kd
    return dataclasses.replace(params, controller=law, **unread)


@functools.lru_cache(maxsize=64)
def _law_tracking(params: Params, duration_s: float) -> Tracking:
    """One law's tracking in the comparison (``params`` from :func:`comparison_params`).

    Cached by what the run reads, so that a slider only that law does not read re-runs nothing
    (ρ, Λ and φ move the robust law alone; a change of the chosen law re-runs none of the
    others): never by a value the run depends on. The run is deterministic (seeded noise), so a
    cached Tracking is the one a new run would measure."""
    arm = arm_of(params)
    run = controllers.build_simulation(arm, arm_model(arm.model_file), params).run(duration_s)
    return tracking(arm, params, run)


def measure(
    params: Params, result: SimulationResult, progress: ProgressCallback | None = None
) -> Metrics:
    """This run's tracking and error step; with ``compare_on_sim`` every law's tracking."""
    arm = arm_of(params)
    pd_gains = pd_torque_gains(arm, _home_inertia(arm, params.mass_error_pct), params)
    own = tracking(arm, params, result)
    comparison = compare(arm, params, result, progress, own) if params.compare_on_sim else {}
    return Metrics(
        step=error_step(arm, params, result),
        tracking=own,
        pd_kp_nm_rad=tuple(np.atleast_1d(pd_gains.kp).tolist()),
        comparison=comparison,
    )


def _home_inertia(arm: Arm, mass_error_pct: float) -> np.ndarray:
    """The believed M̂_jj(home) of the PD laws' gains (a copy of the cached values)."""
    return np.array(_home_inertia_values(arm, mass_error_pct))


@functools.lru_cache(maxsize=8)
def _home_inertia_values(arm: Arm, mass_error_pct: float) -> tuple[float, ...]:
    believed = believed_model(arm_model(arm.model_file), mass_error_pct=mass_error_pct)
    return tuple(home_inertia(arm, believed).tolist())


# -- the arm's functions: each reads the arm from the parameters ------------------------------------


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The simulation on ``params``' arm; ``model`` must be that arm's (see ``model_file_of``)."""
    arm = arm_of(params)
    if model.nu != arm.n_joints:
        raise LabError(
            f"arm={arm.name} runs on {arm.model_file} ({arm.n_joints} motors); the model given "
            f"has {model.nu}"
        )
    return controllers.build_simulation(arm, model, params)


def apply_params(simulation: Simulation, params: Params) -> None:
    controllers.apply_params(arm_of(params), simulation, params)


def new_step(simulation: Simulation, params: Params) -> None:
    controllers.restart(arm_of(params), simulation, params)


def draw_report(figure: Figure, run: LessonRun[Params, Metrics]) -> None:
    report.draw_report(arm_of(run.params), figure, run)


def duration_for(params: Params) -> float:
    """A run with ``params``: its trajectory at its speed, then a second at rest [s]."""
    return run_duration_for(arm_of(params), params.trajectory, params.speed)


def model_file_of(params: Params) -> str:
    """The MJCF of the chosen arm (the lesson's ``model_for``)."""
    return arm_of(params).model_file


def camera_of(
    params: Params,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The chosen arm's initial camera (position, look-at point) [m]."""
    arm = arm_of(params)
    return arm.camera_position, arm.camera_look_at


def divergence_hint(params: Params) -> str:
    if params.controller == "robust":
        return "Widen the boundary layer φ or lower ρ: (Kd − Λ + ρ/φ)·1 ms must stay below 2."
    return "Lower Kp (the sampled loop needs √Kp well below 1000 rad/s) or raise the torque limit."


def make_lesson(name: str, title: str, params_type: type[Params]) -> Lesson[Params, Metrics]:
    """The lesson with ``params_type``'s arm first: every arm-dependent function reads the arm
    from the parameters, so that a lesson switches arm with its ``arm`` setting.

    Every function is a module-level one or a partial of one: the server's render process gets
    the lesson pickled, which pickles functions by reference (a closure would not cross)."""
    first = ARMS[params_type().arm]
    return Lesson(
        name=name,
        title=title,
        summary="Trajectory tracking on the 2-link or the 7-joint arm: PD + gravity, PD+, "
        "computed torque and its robust term, with a model error.",
        narrative=__doc__ or "",
        params_type=params_type,
        model_file=first.model_file,
        duration_s=max(run_duration_s(arm) for arm in ARMS.values()),
        build_simulation=build_simulation,
        apply_params=apply_params,
        measure=measure,
        challenges=CHALLENGES,
        draw_report=draw_report,
        sweep_metrics=(
            ("rms_error_rad", "largest per-joint RMS error [rad]"),
            ("max_tool_error_m", "largest tool error [m]"),
            ("rms_torque_nm", "largest per-joint RMS torque [N·m]"),
            ("chattering", f"torque power above {report.CHATTER_ABOVE_HZ:g} Hz [N²·m²]"),
        ),
        sweep_parameters=(
            SweepRange("kp", 25.0, 1600.0),
            "speed",
            "mass_error_pct",
            "payload_kg",
            SweepRange("rho", 0.0, 100.0),
            SweepRange("boundary_layer", 0.005, 0.5),
        ),
        new_step=new_step,
        camera_position=first.camera_position,
        camera_look_at=first.camera_look_at,
        camera_of=camera_of,
        scope=scope_of(params_type()),
        scope_of=scope_of,
        scene_paths=desired_path,
        scene_markers=payload_marker,
        divergence_hint=divergence_hint,
        headless_defaults=(("compare_on_sim", True),),
        run_duration=duration_for,
        live_actions=payload_actions(tuple(sorted({t.payload_kg for t in THRESHOLDS.values()}))),
        model_for=model_file_of,
    )


#: The lesson, the 2-link arm first.
ARM2_LESSON = make_lesson("computed_torque", "Computed torque on the 2-link arm", Params)
#: The same lesson with the 7-joint arm first (``arm`` = ``arm7``).
ARM7_LESSON = make_lesson("computed_torque_arm7", "Computed torque on the 7-joint arm", Arm7Params)

#: The 2-link lesson (``lessons.computed_torque.LESSON``, as every lesson module has one).
LESSON = ARM2_LESSON
