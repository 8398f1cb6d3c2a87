"""Adaptive control: Slotine–Li on the 2-link arm with an unknown payload.

## Learning goals
* Write the arm's dynamics **linearly in its parameters**, M q̈ + C q̇ + g + B q̇ = Y(q, q̇, q̇, q̈) θ,
  with θ computed from MuJoCo's own model (masses, inertias, centres of mass, joint damping).
* Let the controller **learn θ while it tracks** (Slotine and Li's law) and see the estimate of
  an unknown payload converge to the mass the plant carries — and follow it when the arm picks
  the payload up mid-run.
* See what **persistent excitation** means: on a trajectory that does not excite every
  parameter the error still goes to zero, but θ̂ need not go to θ.

## The parameters
For arm2 (link lengths l1, l2; q = 0 hanging down) the standard planar set is

    θ1 = J1 + m2 l1²,  θ2 = J2,  θ3 = m2 lc2,  θ4 = m1 lc1 + m2 l1,  b1, b2

(J_k link k's inertia about its joint, lc_k its centre of mass's distance from it, b_k the
joints' viscous damping: arm2 has 0.1 N·m·s/rad on each, which the computed-torque lesson found
dominates its error, so it is part of θ here). A payload m_p at the tool rides on link 2 and
adds m_p (l1², l2², l2, l1, 0, 0): the report reads the payload back from θ̂3 as
(θ̂3 − θ3 of the empty arm) / l2. C is the Christoffel form, for which Ṁ − 2C is skew.

## The law (Slotine and Li's convention: e = q − q_d)

    q̇_r = q̇_d − Λ e,   q̈_r = q̈_d − Λ ė,   s = ė + Λ e = q̇ − q̇_r
    τ = Y(q, q̇, q̇_r, q̈_r) θ̂ − K_D s,     θ̂̇ = −Γ Yᵀ s

The loop becomes M ṡ + (C + B + K_D) s = Y θ̃ (θ̃ = θ̂ − θ), and
V = ½ sᵀ M s + ½ θ̃ᵀ Γ⁻¹ θ̃ has V̇ = −sᵀ (B + K_D) s ≤ 0: s → 0, so e → 0, whatever θ̂ does.
θ̂ → θ only if Y along the trajectory is **persistently exciting** (its columns independent
over every window). Γ = γ diag(σ²), σ the initial guess of each inertial parameter (0.3
N·m·s/rad for the damping, whose guess is 0). **Projection** clips θ̂ after each update so that
every inertial estimate stays above a tenth of its guess (masses stay positive) and the damping
≥ 0; V still does not increase while the truth is inside that box.

The comparison, **computed_torque_wrong_model**, is computed torque (Kp = Λ², Kd = 2Λ: both
error poles at −Λ) on the initial guess, fixed: the same model Slotine–Li starts from.

## What to try
1. The default run: Slotine–Li on the exciting trajectory with a 1 kg payload it does not
   know, its initial guess 30 % off. Over the second half of the 30 s run the error stays below
   a mrad, every inertial θ̂ ends within 5 % of MuJoCo's θ (the damping within 30 %) and the
   payload estimate within 2 % of 1 kg. What error is left is the 1 ms sample-and-hold: the
   law with the exact θ and no adaptation does no better.
2. Tick **compare with computed torque** (on by default in `robot-lab run`) and read the
   table's second row: computed torque with the initial guess, on the same run, has over a
   hundred times the error (its wrong model misses the payload's gravity and the joints'
   damping).
3. Pick **not_exciting**: the shoulder swings slowly and the elbow holds. The error still
   converges (to a few µrad), but θ̂1 and the damping stay far from the truth: nothing in the
   motion tells them apart. Holding the arm against gravity still identifies θ3 and θ4 — and so
   the payload.
4. Set **pick up at** 10 s: the error jumps when the payload appears (to about 10 mrad), then
   recovers below 1.5 mrad; the payload estimate moves to the new mass within a second and
   swings less than 30 % about it (its mean within 10 %) while θ̂2 and the damping
   re-converge. Live, untick **payload held** to drop it.
5. Add **sensor noise** (2 mrad), raise log10 γ to 3 and switch **projection** off: within
   seconds the noise drives some mass or inertia estimate negative. With projection on each
   stays above a tenth of its guess.
"""

from __future__ import annotations

import math

import numpy as np

from lab.lesson import Lesson, LiveAction, LiveScope, ScenePath, ScopeSeries
from lab.sim.simulation import Simulation
from lessons.adaptive_arm import report
from lessons.adaptive_arm.challenges import CHALLENGES
from lessons.adaptive_arm.metrics import Estimate, Metrics, Tracking, measure
from lessons.adaptive_arm.model import DURATION_S, MODEL_FILE, Params
from lessons.adaptive_arm.plant import PickUpSimulation, apply_params, build_simulation

__all__ = ["LESSON", "Estimate", "Metrics", "Params", "Tracking"]

#: The points of the circle drawn round a held payload.
_MARKER_POINTS = 24
#: Its radius [m].
_MARKER_RADIUS_M = 0.05


def sample_scope(simulation: Simulation) -> tuple[float, ...]:
    """Both joints' error [mrad], θ̂3 and the true θ3 [kg·m]."""
    q = simulation.data.qpos[simulation.qpos_index]
    q_ref = simulation.reference.position_rad(simulation.time_s)
    theta_hat = simulation.latest_signals.get("theta_hat")
    truth = simulation.true_theta[2] if isinstance(simulation, PickUpSimulation) else math.nan
    return (
        1e3 * float(q[0] - q_ref[0]),
        1e3 * float(q[1] - q_ref[1]),
        math.nan if theta_hat is None else float(theta_hat[2]),
        float(truth),
    )


SCOPE = LiveScope(
    series=(
        ScopeSeries("e1 [mrad]", "left", "#1f77b4"),
        ScopeSeries("e2 [mrad]", "left", "#ff7f0e"),
        ScopeSeries("θ̂3 [kg·m]", "right", "#2ca02c"),
        ScopeSeries("θ3 true [kg·m]", "right", "#777777", dashed=True),
    ),
    sample=sample_scope,
    left_label="error [mrad]",
    right_label="m2 lc2 [kg·m]",
    left_min_span=2.0,
    right_min_span=0.5,
)


def payload_marker(simulation: Simulation) -> tuple[ScenePath, ...]:
    """A ring round the tool point while the arm holds the payload."""
    if not (isinstance(simulation, PickUpSimulation) and simulation.carrying):
        return ()
    tool = simulation.data.site_xpos[simulation.model.site("ee").id]
    angle = np.linspace(0.0, 2.0 * np.pi, _MARKER_POINTS)
    ring = tool + _MARKER_RADIUS_M * np.stack(
        (np.cos(angle), np.zeros_like(angle), np.sin(angle)), axis=1
    )
    return (ScenePath("payload", ring, (230, 60, 40)),)


def pick_up_now(params: Params) -> dict[str, object]:
    """The live "Pick up" button: the payload is held from now on (a pick-up time of 0 s is in
    the past of any running arm)."""
    return {"payload_held": True, "pick_up_at_s": 0.0}


def drop(params: Params) -> dict[str, object]:
    """The live "Drop it" button."""
    return {"payload_held": False}


LIVE_ACTIONS = (
    LiveAction(
        "Pick up the payload",
        pick_up_now,
        "The tool holds the payload now; watch θ̂3 move to its new true value.",
    ),
    LiveAction("Drop it", drop, "The payload is dropped; the estimate adapts back."),
)


LESSON: Lesson[Params, Metrics] = Lesson(
    name="adaptive_arm",
    title="Adaptive control: Slotine–Li on the 2-link arm",
    summary="Slotine–Li adaptive tracking on arm2 with an unknown payload: the estimates "
    "against MuJoCo's true parameters, persistent excitation, a mid-run pick-up.",
    narrative=__doc__ or "",
    params_type=Params,
    model_file=MODEL_FILE,
    duration_s=DURATION_S,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=report.draw_report,
    sweep_metrics=(
        ("rms_error_rad", "largest per-joint RMS error, 2nd half [rad]"),
        ("payload_estimate_kg", "payload estimate [kg]"),
        ("rms_s_rad_s", "RMS ‖s‖, 2nd half [rad/s]"),
    ),
    sweep_parameters=("log10_gamma", "payload_kg", "initial_estimate_error_pct", "lambda_", "kd"),
    camera_position=(0.35, -2.0, 1.0),
    camera_look_at=(0.35, 0.0, 0.85),
    # The comparison doubles a run: headless only by default (the live report stays quick).
    headless_defaults=(("compare_on_sim", True),),
    scope=SCOPE,
    scene_paths=payload_marker,
    live_actions=LIVE_ACTIONS,
    divergence_hint="Lower γ or K_D (the sampled loop needs K_D/M·1 ms well below 2), or Λ.",
)
