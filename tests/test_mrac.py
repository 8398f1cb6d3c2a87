"""The MRAC controller: its Lyapunov matrix, its reference model, its matching gains, and its law
on the real joint."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from lab.controllers.mrac import (
    JointParameters,
    Mrac,
    ReferenceModel,
    lyapunov_matrix,
    matching_gains,
)
from lab.errors import LabError
from lab.sim.simulation import Simulation
from lessons.mrac.plant import joint_model, reference_signal, true_joint

MODEL = ReferenceModel(3.0, 0.8)


def test_the_lyapunov_matrix_solves_the_lyapunov_equation_and_is_positive_definite() -> None:
    P = lyapunov_matrix(MODEL)
    residual = MODEL.A.T @ P + P @ MODEL.A + np.eye(2)
    assert np.max(np.abs(residual)) < 1e-12, f"A_mᵀP + PA_m + Q should be 0, got {residual}"
    assert np.all(np.linalg.eigvalsh(P) > 0), "P must be positive definite"
    assert np.allclose(P, control.lyap(MODEL.A.T, np.eye(2)), rtol=1e-10), "python-control agrees"


def test_the_discrete_reference_model_is_python_controls_zero_order_hold() -> None:
    Ad, Bd = MODEL.discrete(0.001)
    sampled = control.sample_system(control.ss(MODEL.A, MODEL.B[:, None], np.eye(2), 0), 0.001)
    assert np.allclose(Ad, sampled.A, atol=1e-12) and np.allclose(Bd, sampled.B[:, 0], atol=1e-12)


def test_the_matching_gains_turn_the_plant_into_the_reference_model() -> None:
    plant = JointParameters(0.3, 0.2, 5.0)
    k_q, k_qd, k_r, k_g = matching_gains(plant, MODEL)
    # J q̈ = −b q̇ − m g l sin q + k_q q + k_qd q̇ + k_r r + k_g sin q
    closed = np.array([[0.0, 1.0], [k_q / 0.3, (k_qd - 0.2) / 0.3]])
    assert np.allclose(closed, MODEL.A), f"closed loop {closed} should be A_m {MODEL.A}"
    assert np.isclose(k_r / 0.3, MODEL.B[1]) and k_g == 5.0, "r enters as B_m, gravity cancels"


def test_bad_adaptation_gains_are_refused_naming_the_value() -> None:
    with pytest.raises(LabError, match="gamma"):
        Mrac(MODEL, np.zeros(4), -1.0, 0.001)
    with pytest.raises(LabError, match="projection"):
        Mrac(MODEL, np.zeros(4), 1.0, 0.001, bounds=(np.ones(4), 2 * np.ones(4)))
    with pytest.raises(LabError, match="omega"):
        ReferenceModel(0.0, 1.0)


def _frozen_run_error_rad(plant: JointParameters) -> float:
    model = ReferenceModel(3.0, 1.0)
    gains = matching_gains(plant, model)
    reference = reference_signal("sines")
    q0 = float(reference.position_rad(0.0)[0])
    controller = Mrac(model, gains, 0.0, 0.001, initial_state=(q0, 0.0))
    trace = Simulation(joint_model(), controller, reference, initial_q_rad=q0).run(5.0).trace
    assert np.allclose(trace.signals["gains"], gains), "γ = 0 leaves the gains where they are"
    return float(np.max(np.abs(trace.q[:, 0] - trace.signals["q_model"][:, 0])))


def test_frozen_matching_gains_of_the_plant_read_from_mujoco_make_the_joint_follow_the_model() -> (
    None
):
    # If J (with armature), b and m g l read from MuJoCo were wrong, k* would not match.
    truth = true_joint(joint_model())
    exact = _frozen_run_error_rad(truth)
    off = _frozen_run_error_rad(JointParameters(1.1 * truth.inertia_kg_m2, 0.1, 1.1 * 4.905))
    assert exact < 3e-3, (
        f"with k* the joint should follow q_m within 3 mrad (1 ms sampling): {exact}"
    )
    assert off > 5 * exact, f"a 10 % wrong plant should follow far worse: {off} vs {exact}"


def test_the_command_is_its_terms_and_the_projection_clips_into_the_box() -> None:
    from lab.controllers.base import Observation

    gains = np.array([-2.0, -1.0, 2.0, 5.0])
    box = (gains - 0.01, gains + 0.01)
    controller = Mrac(MODEL, gains, 1e6, 0.001, bounds=box)
    q, qd, r = 0.4, -0.3, 0.9
    command = controller.compute(
        Observation(0.0, np.array([q]), np.array([qd]), np.array([r]), np.zeros(1))
    )
    assert np.isclose(command.tau[0], gains @ [q, qd, r, np.sin(q)])
    assert np.isclose(sum(float(v[0]) for v in command.terms.values()), command.tau[0])
    assert np.allclose(command.terms["gravity"], 5.0 * np.sin(q))
    assert np.all(np.abs(np.array(controller.gains) - gains) <= 0.01 + 1e-12), "clipped to the box"
    assert np.any(np.abs(np.array(controller.gains) - gains) > 0.009), "and it did move"


class _GenericMrac(Mrac):
    """The law as the module's docstring writes it, generically (zips over φ and k̂, one helper
    per stage, numpy to read the observation): what the written-out :meth:`Mrac.compute` must
    reproduce float for float."""

    def compute(self, observation):  # type: ignore[no-untyped-def]
        from lab.controllers.base import Command, Terms

        q, qd, r = float(observation.q[0]), float(observation.qd[0]), float(observation.q_ref[0])
        regressor = (q, qd, r, math.sin(q))
        gains = list(self.gains)
        terms = [gains[0] * q + gains[1] * qd, gains[2] * r, gains[3] * regressor[3]]
        signals = {"q_model": self.q_model, "qd_model": self.qd_model, "gains": gains}
        s = self.P[1, 0].item() * (q - self.q_model) + self.P[1, 1].item() * (qd - self.qd_model)
        step = self.gamma * self.dt_s
        self.gains = self._projected(
            [k - step * (phi * s + self.sigma * k) for k, phi in zip(gains, regressor, strict=True)]
        )
        (a11, a12), (a21, a22) = self.model.discrete(self.dt_s)[0].tolist()
        b1, b2 = self.model.discrete(self.dt_s)[1].tolist()
        q_m, qd_m = self.q_model, self.qd_model
        self.q_model, self.qd_model = (
            a11 * q_m + a12 * qd_m + b1 * r,
            a21 * q_m + a22 * qd_m + b2 * r,
        )
        return Command(
            np.array([sum(terms)]), Terms(("state", "reference", "gravity"), terms, 1), signals
        )


@pytest.mark.parametrize(
    ("sigma", "projected", "noise_std_rad"),
    [(0.0, False, 0.0), (2e-4, False, 0.01), (0.0, True, 0.01), (1e-3, True, 0.0)],
)
def test_the_written_out_law_gives_the_generic_laws_floats_exactly(
    sigma: float, projected: bool, noise_std_rad: float
) -> None:
    from lab.sim.simulation import SimulationConfig

    plant = JointParameters(0.13, 0.0, 2.5)
    gains = matching_gains(plant, MODEL)
    bounds = (gains - np.abs(gains) * 0.5, gains + np.abs(gains) * 0.5) if projected else None
    traces = []
    for law in (Mrac, _GenericMrac):
        controller = law(MODEL, gains, 1e3, 0.001, sigma=sigma, bounds=bounds)
        config = SimulationConfig(noise_std_rad=noise_std_rad)
        simulation = Simulation(joint_model(), controller, reference_signal("steps"), config)
        traces.append(simulation.run(3.0).trace)
    fast, generic = traces
    for name in ("gains", "q_model", "qd_model"):
        assert np.array_equal(fast.signals[name], generic.signals[name]), f"{name} differs"
    assert np.array_equal(fast.tau, generic.tau) and np.array_equal(fast.q, generic.q)
    assert not np.allclose(fast.signals["gains"][-1], gains), "the gains did adapt"
