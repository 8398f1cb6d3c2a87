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

**Drift.** With noise n on q, the law integrates φ·(B₀ᵀPe) where q holds n in both factors:
the product carries n², whose mean σ_q² never averages out, and with a reference that excites
nothing to pull them back the gains wander off. σ-modification leaks them back,
`dk̂/dt = −Γ(φ B₀ᵀ P e + σ k̂)` (bounded, at the price of a bias towards 0); projection clips
each gain to the box of every plant with J and m g l within ×3 of the guess and
b ≤ b_guess + 0.5 (V still never increases as long as k* is in the box).

**Why the gains converge slowly.** q follows r, and sin q looks like q over much of a swing, so
the regressor's entries are nearly collinear: the error vanishes long before the gains have
been told apart. Only a reference that keeps q away from r (frequencies near ω_m) and swings
far enough for sin q to bend separates them.

## What to try
1. Run the default: a step sequence with a 0.5 kg payload picked up at 12 s and γ = 100. The
   gains (solid) move but stay far from their matching values (dashed). Raise log10 γ to 3:
   the RMS error over the second half drops below 5 mrad, payload and all.
2. Set the payload to 0 and pick **sines** with log10 γ = 3: ‖k̂ − k*‖ falls to about 0.7 of
   its start in 20 s. Pick **ramp**: the error stays below 1 mrad, yet ‖k̂ − k*‖ stays above
   0.85 of its start: nothing excites the gains.
3. Watch V(t) without payload and noise: it never rises by as much as 0.1 % of V(0) and ρ
   stays below 1. Now set ω_m = 1 rad/s, ζ_m = 0.4, log10 γ = 4 on the sines: ρ is in the
   hundreds and V grows by orders of magnitude (the discrete law is no longer a descent).
4. Noise 0.01 rad, log10 γ = 4, no payload, on the steps: the gains drift by about 1 over the
   second half. Turn on **projection** or **σ-modification** (σ = 0.0002): the drift stays
   below 0.7 (the second challenge). σ-modification's gains end further from k* than they
   started: the leakage's bias.
"""

from __future__ import annotations

import math

from lab.lesson import Challenge, Lesson, LiveScope, ScopeSeries
from lab.sim.simulation import Simulation
from lessons.mrac import report
from lessons.mrac.metrics import Estimate, Metrics, measure
from lessons.mrac.model import Params, apply_params, build_simulation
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
