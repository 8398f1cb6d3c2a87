"""Model-reference adaptive control: the joint learns to behave like a model you choose.

## Learning goals
* State the closed loop you want as a **reference model** and let a Lyapunov-based adaptive law
  find the controller gains that make the joint follow it, without knowing the joint's inertia,
  damping or gravity load.
* See that the **tracking error goes to zero** whatever the reference, but the **gains converge
  to their matching values only under persistent excitation** (PE).
* See noise drive **parameter drift** when γ is large and the reference is not exciting, and the
  two classic fixes, **σ-modification** and **projection**, bound it.

## The plant, the model and the law
The joint is `J q̈ + b q̇ + m g l sin q = τ` (true J = 0.26 kg·m² with the armature, b = 0.1
N·m·s/rad, m g l = 4.905 N·m, read from MuJoCo; a payload m_p at the tip, 0.5 m out, adds
m_p·0.25 to J and m_p·g·0.5 to m g l). The controller only knows the initial guesses. The
reference model is `q̈_m + 2 ζ_m ω_m q̇_m + ω_m² q_m = ω_m² r`, i.e. `ẋ_m = A_m x_m + B_m r`.
The law is

    τ = k̂ᵀ φ,   φ = [q, q̇, r, sin q],   k̂ = [k_q, k_qd, k_r, k_g]

and the gains that make the plant the model exactly (the matching gains) are

    k_q* = −J ω_m²,   k_qd* = b − 2 ζ_m ω_m J,   k_r* = J ω_m²,   k_g* = m g l

With e = x − x_m, k̃ = k̂ − k*, the error obeys `ė = A_m e + (1/J) B₀ φᵀ k̃`, B₀ = [0, 1]ᵀ.
Take P > 0 from the Lyapunov equation `A_mᵀ P + P A_m = −Q` (Q = I, solved by scipy) and

    dk̂/dt = −Γ φ B₀ᵀ P e,   Γ = γ·I
    V = eᵀ P e + (1/J) k̃ᵀ Γ⁻¹ k̃,   V̇ = −eᵀ Q e ≤ 0

So V never increases: e and k̃ stay bounded, and e → 0 (Barbalat). Nothing forces k̃ → 0:
only a reference rich enough that φ cannot hide in a direction k̃ is orthogonal to (PE).

**Discrete time.** The law runs every h = 1 ms: τ held, the model integrated exactly, the
adaptation an Euler step. V then falls by h eᵀQe per period up to the Euler step's own
h² γ |φ|² (B₀ᵀPe)²/J, which is smaller while `ρ = h γ |φ|² ‖P B₀‖² / (J λ_min(Q)) < 1`.
The report shows ρ and V(t) with its largest rise (as a fraction of V(0)); a payload change
moves k*, and V jumps there.

**Drift.** With noise n on q the law integrates φ·(P e) where both hold n: the k_q entry picks up
a bias −γ P₂₁ σ_q², and with nothing exciting to pull the gains back they wander off.
σ-modification leaks them back, `dk̂/dt = −Γ(φ B₀ᵀ P e + σ k̂)` (bounded, at the price of a
bias towards 0); projection clips each gain to the box of every plant with J and m g l within
×3 of the guess (V still never increases as long as k* is in the box).

## What to try
1. Run the default: a step sequence with a 0.5 kg payload picked up at 12 s. The error
   shrinks from step to step, jumps at the pick-up and shrinks again. The gains do not reach
   their matching values (dashed): steps are not exciting enough.
2. Pick **sines** and raise log10 γ to 3: the gains move towards their matching values
   (the gain error ratio falls well below 1). Pick **ramp**: the error is tiny but the gains
   barely move: nothing excites them.
3. Set the payload to 0 and watch V(t): it never rises (by less than 0.1 % of V(0)).
4. Noise 0.01 rad, log10 γ = 4 on the steps: the gains drift. Turn on **projection** or
   **σ-modification**: the drift is bounded.
"""

from __future__ import annotations

import math

from lab.lesson import Challenge, Lesson, LiveScope, ScopeSeries
from lab.sim.simulation import Simulation
from lessons.mrac import report
from lessons.mrac.model import (
    Estimate,
    Metrics,
    Params,
    apply_params,
    build_simulation,
    measure,
)
from lessons.mrac.plant import MODEL_FILE

__all__ = ["LESSON", "Estimate", "Metrics", "Params"]

#: Challenge thresholds.
PAYLOAD_MIN_KG = 0.5
PAYLOAD_RMS_RAD = 0.005
NOISE_MIN_RAD = 0.01
NOISE_MIN_LOG10_GAMMA = 3.5
NOISE_RMS_RAD = 0.02
NOISE_DRIFT = 0.7
PE_RATIO = 0.75


def _payload_tracked(params: Params, metrics: Metrics) -> bool:
    return (
        params.payload_kg >= PAYLOAD_MIN_KG
        and params.payload_at_s <= 12.0
        and params.noise_std_rad == 0.0
        and metrics.rms_error_rad < PAYLOAD_RMS_RAD
    )


def _no_drift(params: Params, metrics: Metrics) -> bool:
    return (
        params.noise_std_rad >= NOISE_MIN_RAD
        and params.log10_gamma >= NOISE_MIN_LOG10_GAMMA
        and params.reference == "steps"
        and metrics.gain_drift < NOISE_DRIFT
        and metrics.rms_error_rad < NOISE_RMS_RAD
    )


def _gains_learned(params: Params, metrics: Metrics) -> bool:
    return params.noise_std_rad == 0.0 and metrics.gain_error_ratio < PE_RATIO


CHALLENGES = (
    Challenge(
        "payload_tracked",
        "Pick up the payload and keep following",
        f"payload ≥ {PAYLOAD_MIN_KG:g} kg picked up by 12 s, no noise: RMS of e = q − q_m over "
        f"the second half < {PAYLOAD_RMS_RAD * 1e3:g} mrad",
        _payload_tracked,
    ),
    Challenge(
        "no_drift",
        "No drift in the noise",
        f"steps, noise ≥ {NOISE_MIN_RAD:g} rad, log10 γ ≥ {NOISE_MIN_LOG10_GAMMA:g}: the gains "
        f"move less than {NOISE_DRIFT:g} over the second half and RMS e < "
        f"{NOISE_RMS_RAD * 1e3:g} mrad",
        _no_drift,
    ),
    Challenge(
        "gains_learned",
        "Learn the plant",
        f"no noise: ‖k̂ − k*‖ at the end below {PE_RATIO:g} × its start",
        _gains_learned,
    ),
)


def sample(simulation: Simulation) -> tuple[float, ...]:
    """The live scope: q and q_m [deg], and the error [mrad]."""
    q = float(simulation.data.qpos[simulation.qpos_index][0])
    signals = simulation.latest_signals
    q_model = float(signals["q_model"][0]) if "q_model" in signals else q
    return (math.degrees(q), math.degrees(q_model), 1e3 * (q - q_model))


SCOPE = LiveScope(
    series=(
        ScopeSeries("q [deg]", "left", "#ff7f0e"),
        ScopeSeries("q_m [deg]", "left", "#777777", dashed=True),
        ScopeSeries("e [mrad]", "right", "#9467bd"),
    ),
    sample=sample,
    left_label="angle [deg]",
    right_label="error [mrad]",
    left_min_span=5.0,
    right_min_span=2.0,
)


LESSON: Lesson[Params, Metrics] = Lesson(
    name="mrac",
    title="Model-reference adaptive control",
    summary="The joint learns the gains that make it follow a reference model (Lyapunov MRAC).",
    narrative=__doc__ or "",
    params_type=Params,
    model_file=MODEL_FILE,
    duration_s=20.0,
    build_simulation=build_simulation,
    apply_params=apply_params,
    measure=measure,
    challenges=CHALLENGES,
    draw_report=report.draw_report,
    sweep_metrics=(
        ("rms_error_rad", "RMS error, 2nd half [rad]"),
        ("gain_error_ratio", "‖k̂ − k*‖ end / start"),
        ("gain_drift", "gain drift, 2nd half"),
    ),
    sweep_parameters=("log10_gamma", "omega_m_rad_s", "noise_std_rad"),
    camera_position=(0.55, -1.75, 1.2),
    camera_look_at=(0.0, 0.0, 0.75),
    scope=SCOPE,
    divergence_hint="Lower γ (keep ρ = h γ |φ|² ‖P B₀‖² / (J λ_min Q) below 1) or add projection.",
)
