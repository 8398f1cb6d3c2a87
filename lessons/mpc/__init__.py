"""Model predictive control: constraints that LQR cannot keep, the horizon, and the solve time.

## Learning goals
* See the **receding horizon**: at every MPC instant solve a finite-horizon optimal control
  problem from the measured state, apply only its first input, and solve again one period
  later from where the arm really is.
* See what **knowing the limits** buys. The same joint, the same weights, the same model: the
  discrete LQR with its torque clipped accelerates at full torque towards a target near the
  joint limit and cannot brake in time; MPC sees the limit coming and brakes early.
* Read the **QP** that linear MPC solves, and why the terminal cost from the Riccati equation
  makes a short horizon behave, and why without active constraints MPC *is* LQR.
* Measure the **solve time** against the control period: MPC is only as good as its slowest
  solve.

## The receding horizon and the QP
The model is the arm linearised about the target (q0, τ0) and sampled at the MPC period h
(MuJoCo's own one-step map composed over h with the torque held, `lab.linearization`):
`x_{k+1} = A x_k + B (u_k + d)`, x = [q − q0, q̇], u = τ − τ0, d a constant disturbance.
At every instant MPC solves, over N periods,

    min  Σ_{k<N} (x_k − x_s)ᵀ Q (x_k − x_s) + (u_k − u_s)ᵀ R (u_k − u_s)
         + (x_N − x_s)ᵀ P (x_N − x_s)  +  Σ_k ρ₁ s_k + ρ₂ s_k²
    s.t. x_0 = x̂ (measured),   x_{k+1} = A x_k + B (u_k + d̂)
         −τ_max ≤ τ0 + u_k ≤ τ_max               (hard: the motor cannot do more)
         |u_k − u_{k−1}| ≤ rate_limit · h           (hard, if a rate limit is set)
         −q_max − s_k ≤ q_k ≤ q_max + s_k,  s_k ≥ 0  (soft: the angle limit, k = 1 … N)

**Decision variables**: the whole predicted trajectory x_0 … x_N, u_0 … u_{N−1} and the slacks
s_k (the sparse form: OSQP factors its banded matrix once; every instant only x̂, d̂ and the
target change, and the previous solution warm-starts the next). **Constraints**: the dynamics
as equalities, the torque and rate bounds, the soft angle bounds. **Cost**: the LQR cost over
the horizon plus the terminal cost. Q = diag(Q_angle, Q_velocity), R = R_torque; the sliders
hold log10 of each, in 1/rad², s²/rad² and 1/(N·m)².

**Why the terminal cost P.** P solves the discrete Riccati equation
`P = Aᵀ P A − Aᵀ P B (R + Bᵀ P B)⁻¹ Bᵀ P A + Q` (`lab.state_feedback_design.dlqr`): x_Nᵀ P x_N
is exactly the cost the LQR law would still pay from x_N to the end of time. So the N-step
problem with P is the infinite-horizon problem cut at N, its tail priced at what the LQR law
would pay (exactly, when no bound is active after N); a short horizon does not make MPC short-sighted about the cost, only about the constraints
(it cannot see a limit more than N periods ahead).

**Why unconstrained MPC equals LQR.** With no bound active the QP is the finite-horizon LQR
problem with terminal cost P, whose solution by dynamic programming is `u_k = −K x_k` with
the same K at every k (P is the fixed point of the Riccati recursion). The first input is then
the discrete LQR's `u_s − K (x̂ − x_s)`, for any N. The clipped LQR in this lesson is that law
with its output clipped to the torque limit: the two controllers differ only when a limit
matters.

**Why soft angle bounds.** A push or a disturbance can put the arm where no admissible torque
keeps it inside the limit; a hard bound would make the QP infeasible and leave the controller
with no answer. The slack s_k ≥ 0 lets a bound give way at a price: ρ₁ = 10⁴ per rad (linear: an
exact penalty, so once ρ₁ exceeds what crossing would save the bound holds exactly whenever
it can) and ρ₂ = 10⁵ per rad² (keeps the QP strictly convex). The torque bounds stay hard: they can
always be met. (OSQP solves to a tolerance of 1e-4 relative to the problem's largest numbers:
a predicted angle may pass its bound by a few mrad without any slack; the applied torque is
clipped onto its bounds exactly.)

**Offset-free tracking (the scheme used here).** A constant input disturbance d̂ is estimated
from the one-step prediction error, `d̂ ← d̂ + λ B⁺ (x_k − A x_{k−1} − B (u_{k−1} + d̂))`
(λ = 0.3 per period), and the cost is measured from the steady state (x_s, u_s) that holds
the reference against it: `[A − I, B; C, 0] [x_s; u_s] = [−B d̂; r]`. At rest the prediction
error is zero only if d̂ equals the true disturbance, and then q = r: no steady-state error
under a constant load torque, and none from the gravity torque the linearisation gets wrong
away from q0 (it is a disturbance too). This is the disturbance-model scheme (Muske &
Badgwell; Pannocchia & Rawlings), not integral action. The clipped LQR uses the same
estimate and target, so the comparison isolates the constraints.

**Solver failure.** If OSQP returns no solution ("solved", or "solved inaccurate": within 10×
its tolerances) but stops at its 4000-iteration limit or finds the problem infeasible, the
controller applies the clipped LQR input, the stated safe input, and counts a fallback
(`fallbacks` in the JSON). Nothing stops the arm.

**Solve time.** The report measures every solve (the update of the vectors and OSQP's solve)
and draws it against the MPC period: the median, the 99th percentile and the maximum. A
solve takes more ADMM iterations while the bounds are active (braking at the limit) than when
none is, where the warm start is nearly the answer. Between solves the torque is held: the physics runs at 1 kHz, the MPC
at `mpc_rate_hz` (every round(1000 / rate) ms).

## The libraries
| Library | What it is | When it fits |
|---|---|---|
| **OSQP** | A first-order (ADMM) solver for convex QPs, warm-startable, factoring once | Linear MPC (this lesson): a fixed sparse QP, millisecond solves, embedded code generation |
| **CasADi** | Symbolic modelling with automatic differentiation, calling IPOPT and others | Nonlinear MPC prototypes: multiple shooting or collocation on the full dynamics (the swing-up lesson) |
| **ACADOS** | Real-time nonlinear MPC: SQP with real-time iterations, structure-exploiting QP solvers, C code generation | Nonlinear MPC on a robot at 100 Hz – 1 kHz |
| **Crocoddyl** | Differential dynamic programming on rigid-body models (Pinocchio) | Whole-body trajectory optimisation and MPC of legged robots and manipulators |

## What to try
1. Run the default step (to 1.2 rad, the limit at 1.22 rad) with `controller` = `lqr_clipped`,
   then `mpc`: the clipped LQR passes the angle limit by about 0.33 rad, MPC by nothing. Both
   end on the target.
2. Lower the horizon N from 30 towards 1: down to N = 10 the run and its cost barely change
   (the terminal cost prices the tail), below that MPC sees the limit too late and crosses it,
   and at N = 2 it runs as the clipped LQR does. The horizon sweep (Report) plots cost and
   violation against N.
3. Set the angle limit to 3 rad (none within reach): MPC still overshoots far less than the
   clipped LQR (about 0.03 against 0.35 rad), because it plans its braking with the torque it
   has; the angle bound removes the rest.
4. Raise log10 Q_velocity from −2 to 0.5 with the clipped LQR: now it keeps the limit too, by
   damping every step, near a limit or not (the `tame_lqr` challenge). MPC changes its law
   only when a bound becomes active.
5. Watch the end of the run: the 1 N·m disturbance from 1.5 s leaves no error with either
   controller (offset-free); the trace's `disturbance_estimate` settles on it.
6. Raise N to 100 and watch the solve times against the period; lower the MPC rate to 50 Hz.
7. Set a torque-rate limit of 200 N·m/s: MPC plans the ramps, the clipped LQR only clips them.
8. Set `reference` = `quintic`: the target is reached along a 0.6 s quintic (`lab.trajectories`).
   MPC previews it over its horizon, aiming at `x_ref,k = [r(t + k h), ṙ(t + k h)]` with the
   input `u_ref,k = B⁺ (x_ref,k+1 − A x_ref,k) − d̂` that makes the model follow it, and tracks it
   more than twenty times closer than the clipped LQR (about 2 mrad against 0.1 rad at the
   worst), which sees only the reference's present value.

## The 2-link arm (`plant` = `arm2`)
The shoulder steps from hanging to `target_rad` while the elbow is held straight; the angle
limit is on the shoulder. One 4-state model, one QP with two torques, both motors within the
torque limit. The clipped LQR passes the default limit by about 0.15 rad. The linear model
about the target mispredicts the arm's swing more than the joint's (M(q) and the elbow's
gravity torque change along it), so with the limit only 0.02 rad above the target MPC may pass
it by up to about 0.02 rad (the soft bound gives way instead of failing); with 0.1 rad of
margin (angle limit 1.3 rad) MPC keeps it and the clipped LQR still passes it by 0.07 rad.
Choosing the plant live rebuilds the tab on that arm, the other values kept;
`robot-lab run mpc --set plant=arm2` runs it headless.
"""

from __future__ import annotations

from lab.lesson import Lesson, SweepRange
from lessons.mpc import live, report
from lessons.mpc.challenges import CHALLENGES
from lessons.mpc.metrics import Metrics, measure
from lessons.mpc.model import (
    DURATION_S,
    JOINT,
    Params,
    apply_params,
    build_simulation,
    model_file_of,
    new_step,
)

__all__ = ["LESSON", "Metrics", "Params"]

LESSON: Lesson[Params, Metrics] = Lesson(
    name="mpc",
    title="Model predictive control (OSQP)",
    summary="Linear MPC with OSQP keeps a joint limit the clipped LQR overshoots; the horizon, "
    "the terminal cost, soft constraints and the solve time against the period.",
    narrative=__doc__ or "",
    params_type=Params,
    model_file=JOINT.model_file,
    duration_s=DURATION_S,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=report.draw_report,
    sweep_metrics=(
        ("max_angle_violation_rad", "past the angle limit [rad]"),
        ("closed_loop_cost", "closed-loop cost"),
        ("solve_time_median_ms", "median solve time [ms]"),
        ("max_abs_torque_nm", "largest |τ| [N·m]"),
    ),
    sweep_parameters=(
        SweepRange("horizon_steps", 1.0, 40.0, 8),
        "torque_limit_nm",
        "q_angle",
        "r_torque",
    ),
    new_step=new_step,
    camera_position=(0.0, -2.4, 1.0),
    camera_look_at=(0.0, 0.0, 0.8),
    scene_paths=live.scene_paths,
    scope=live.SCOPE,
    divergence_hint="Raise the torque limit or lower Q_angle / R_torque.",
    headless_defaults=(("horizon_sweep", True),),
    model_for=model_file_of,
)
