"""The MRAC lesson's parameters and its simulation."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lab.controllers.mrac import (
    JointParameters,
    Mrac,
    ReferenceModel,
    matching_gains,
)
from lab.parameters import choice, slider, toggle
from lab.sim.disturbances import PayloadChange
from lab.sim.divergence import DivergenceLimits
from lab.sim.simulation import Simulation, SimulationConfig
from lessons.mrac.plant import (
    PAYLOAD_BODY,
    REFERENCES,
    reference_signal,
)

#: The prior box the projection keeps the gains in: every plant with J and m g l within this
#: factor of the guess (either way) and b within [0, b_guess + PRIOR_DAMPING] is allowed.
PRIOR_FACTOR = 3.0
PRIOR_DAMPING_NM_S_RAD = 0.5
#: A loop this far from its model [rad] has lost control (one full turn).
LOST_CONTROL = DivergenceLimits(max_abs_error_rad=2 * math.pi)


@dataclass(frozen=True)
class Params:
    """The MRAC lesson's parameters (the public headless interface)."""

    omega_m_rad_s: float = slider(
        3.0, low=1.0, high=8.0, step=0.1, unit="rad/s", label="ω_m",
        help="The reference model's natural frequency", group="Reference model",
    )  # fmt: skip
    zeta_m: float = slider(
        1.0, low=0.4, high=1.5, step=0.05, unit="-", label="ζ_m",
        help="The reference model's damping ratio", group="Reference model",
    )  # fmt: skip
    reference: str = choice(
        "steps", REFERENCES, label="reference r",
        help="steps: a step sequence; sines: a sum of two sines (persistently exciting); "
        "ramp: a slow ramp (not exciting)", group="Reference model",
    )  # fmt: skip
    log10_gamma: float = slider(
        2.0, low=-1.0, high=4.0, step=0.1, unit="log10", label="log10 γ",
        help="Adaptation gain Γ = 10^value · I", group="Adaptation",
    )  # fmt: skip
    sigma_modification: bool = toggle(
        False, label="σ-modification", help="Add the leakage −Γσk̂ to the adaptive law",
        group="Adaptation",
    )  # fmt: skip
    sigma: float = slider(
        2e-4, low=0.0, high=0.01, step=1e-4, unit="1/s", label="σ",
        help="The σ-modification's leakage (used when it is on)", group="Adaptation",
    )  # fmt: skip
    projection: bool = toggle(
        False, label="projection", group="Adaptation",
        help=f"Keep every gain inside the box of plants with J, m g l within ×{PRIOR_FACTOR:g} "
        "of the guess",
    )  # fmt: skip
    inertia_guess_kg_m2: float = slider(
        0.13, low=0.02, high=1.0, step=0.01, unit="kg·m²", label="initial guess J",
        help="The inertia the initial gains assume (true: 0.26)", group="Initial guesses",
    )  # fmt: skip
    damping_guess_nm_s_rad: float = slider(
        0.0, low=0.0, high=1.0, step=0.01, unit="N·m·s/rad", label="initial guess b",
        help="The damping the initial gains assume (true: 0.1)", group="Initial guesses",
    )  # fmt: skip
    gravity_guess_nm: float = slider(
        2.5, low=0.0, high=15.0, step=0.1, unit="N·m", label="initial guess m g l",
        help="The gravity load the initial gains assume (true: 4.905)", group="Initial guesses",
    )  # fmt: skip
    payload_kg: float = slider(
        0.5, low=0.0, high=2.0, step=0.05, unit="kg", label="payload",
        help="A point mass picked up at the tip (0.5 m) mid-run", group="Plant",
    )  # fmt: skip
    payload_at_s: float = slider(
        12.0, low=0.0, high=60.0, step=0.5, unit="s", label="payload picked up at",
        help="When the payload appears", group="Plant",
    )  # fmt: skip
    noise_std_rad: float = slider(
        0.0, low=0.0, high=0.02, step=0.0005, unit="rad", label="sensor noise σ_q",
        help="Standard deviation of the angle noise", group="Plant",
    )  # fmt: skip

    @property
    def gamma(self) -> float:
        return float(10.0**self.log10_gamma)

    @property
    def reference_model(self) -> ReferenceModel:
        return ReferenceModel(self.omega_m_rad_s, self.zeta_m)

    @property
    def guess(self) -> JointParameters:
        return JointParameters(
            self.inertia_guess_kg_m2, self.damping_guess_nm_s_rad, self.gravity_guess_nm
        )


def projection_box(params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) gains, shape (4,) each: the matching gains of every plant in the prior box
    (J and m g l within ×PRIOR_FACTOR of the guess, b in [0, b_guess + PRIOR_DAMPING])."""
    guess, model = params.guess, params.reference_model
    w, z = model.omega_rad_s, model.zeta
    j_low, j_high = guess.inertia_kg_m2 / PRIOR_FACTOR, guess.inertia_kg_m2 * PRIOR_FACTOR
    b_high = guess.damping_nm_s_rad + PRIOR_DAMPING_NM_S_RAD
    g_low, g_high = guess.gravity_nm / PRIOR_FACTOR, guess.gravity_nm * PRIOR_FACTOR
    lower = np.array([-j_high * w * w, -2 * z * w * j_high, j_low * w * w, g_low])
    upper = np.array([-j_low * w * w, b_high - 2 * z * w * j_low, j_high * w * w, g_high])
    return lower, upper


def initial_angle_rad(params: Params) -> float:
    """Where the joint (and the model) start at rest: r(0)."""
    return float(reference_signal(params.reference).position_rad(0.0)[0])


def controller_of(params: Params, dt_s: float) -> Mrac:
    q0 = initial_angle_rad(params)
    return Mrac(
        params.reference_model,
        matching_gains(params.guess, params.reference_model),
        params.gamma,
        dt_s,
        sigma=params.sigma if params.sigma_modification else 0.0,
        bounds=projection_box(params) if params.projection else None,
        initial_state=(q0, 0.0),
    )


def config_of(params: Params) -> SimulationConfig:
    payload = (
        (PayloadChange(params.payload_at_s, params.payload_kg, PAYLOAD_BODY),)
        if params.payload_kg > 0
        else ()
    )
    return SimulationConfig(
        noise_std_rad=params.noise_std_rad, disturbances=payload, limits=LOST_CONTROL
    )


def build_simulation(model: mujoco.MjModel, params: Params) -> Simulation:
    """The joint at rest at r(0), the MRAC law with the guessed plant's matching gains."""
    config = config_of(params)
    controller = controller_of(params, 1.0 / config.control_rate_hz)
    return Simulation(
        model,
        controller,
        reference_signal(params.reference),
        config,
        initial_q_rad=initial_angle_rad(params),
    )


def apply_params(simulation: Simulation, params: Params) -> None:
    """Change a live simulation in place: the model x_m carries over; the gains carry over too
    unless a guess or the reference model changed (then they restart from the new guesses)."""
    simulation.config = config_of(params)
    simulation.reference = reference_signal(params.reference)
    fresh, old = controller_of(params, simulation.dt_s), simulation.controller
    if isinstance(old, Mrac):
        same_start = bool(np.array_equal(old.initial_gains, fresh.initial_gains))
        fresh.continue_from(old, keep_gains=same_start)
    simulation.controller = fresh
