"""The state-feedback controllers compute in plain floats: they give the plain numpy formula's
numbers (to the last bit for one joint's feedback, within 1e-12 where numpy's matrix-vector
products fuse multiply-adds), on the joint and on the 2-link arm, with the observer on and off,
and after their gains are changed."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lab.controllers.base import Command, Observation
from lab.controllers.state_feedback import ObserverStateFeedback, StateFeedback
from lab.linearization import LinearModel, linearize
from lab.state_feedback_design import (
    discrete_poles,
    observer_gain,
    place_poles,
    reference_gain,
)

H = 0.001  # control period [s]
PERIODS = 2000  # control periods fed to both laws
#: The float laws against numpy's: relative to the values' size (OpenBLAS's gemv rounds the
#: last bit of Φ x̂ differently; the stable observer keeps those differences from growing).
RTOL, ATOL = 1e-12, 1e-12


class NumpyStateFeedback:
    """τ = τ0 − K (x − x0) + N̄ (r − q0), as numpy products (the formula, written plainly)."""

    def __init__(self, K: np.ndarray, N: np.ndarray, q0: np.ndarray, tau0: np.ndarray) -> None:
        self.K, self.N, self.q0, self.tau0 = K, N, q0, tau0

    def compute(self, observation: Observation) -> Command:
        feedback = -(self.K @ np.concatenate([observation.q - self.q0, observation.qd]))
        reference = self.N @ (observation.q_ref - self.q0)
        terms = {"tau0": self.tau0, "feedback": feedback, "reference": reference}
        return Command(self.tau0 + (feedback + reference), terms)


class NumpyObserverFeedback:
    """δu = −K δx̂ + N̄ δr, δx̂⁺ = Φ δx̂ + Γ δu + L (δy − C δx̂), as numpy products."""

    def __init__(
        self, plant: LinearModel, K: np.ndarray, L: np.ndarray, N: np.ndarray, true_state: bool
    ) -> None:
        self.Phi, self.Gamma = plant.discrete_matrices(H)
        self.plant, self.K, self.L, self.N, self.true_state = plant, K, L, N, true_state
        self.n = plant.n_states // 2
        self.dx_hat = np.zeros(plant.n_states)
        self.history: list[np.ndarray] = []

    def compute(self, observation: Observation) -> Command:
        plant, n, dx_hat = self.plant, self.n, self.dx_hat
        dy = observation.q - plant.q0[:n]
        dx = np.concatenate([dy, observation.qd]) if self.true_state else dx_hat
        feedback = -(self.K @ dx)
        reference = self.N @ (observation.q_ref - plant.q0[:n])
        du = feedback + reference
        self.history.append(plant.x0 + dx_hat)
        innovation = dy - plant.C @ dx_hat
        self.dx_hat = self.Phi @ dx_hat + self.Gamma @ du + self.L @ innovation
        terms = {"tau0": plant.tau0, "feedback": feedback, "reference": reference}
        x_hat = plant.x0 + dx_hat
        return Command(plant.tau0 + du, terms, {"q_hat": x_hat[:n], "qd_hat": x_hat[n:]})


def observations(plant: LinearModel, seed: int) -> list[Observation]:
    """Noisy angles and velocities about q0, a reference that steps, one per control period."""
    rng = np.random.default_rng(seed)
    n = plant.n_states // 2
    q0 = plant.q0[:n]
    step = rng.normal(0.0, 0.1, n)
    return [
        Observation(
            k * H,
            q0 + 0.05 * np.sin(0.01 * k) + rng.normal(0.0, 0.002, n),
            0.5 * np.cos(0.01 * k) + rng.normal(0.0, 0.01, n),
            q0 + (step if k >= PERIODS // 4 else 0.0),
            np.zeros(n),
        )
        for k in range(PERIODS)
    ]


def design(plant: LinearModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, L (on the sampled model) and N̄ placing poles near ωn = 8 rad/s."""
    n_states = plant.n_states
    poles = np.linspace(-8.0, -12.0, n_states) + 0j
    K = place_poles(plant.A, plant.B, poles).K
    Phi, _ = plant.discrete_matrices(H)
    L = observer_gain(Phi, plant.C, discrete_poles(3 * poles, H), domain="discrete")
    return K, L, reference_gain(plant.A, plant.B, plant.C, K)


def assert_same_commands(fast: list[Command], plain: list[Command], exact: bool) -> None:
    """Every period's torque, terms and signals alike (exactly, or within RTOL and ATOL)."""
    check = np.testing.assert_array_equal if exact else _close
    check(table(fast, "tau"), table(plain, "tau"), err_msg="τ")
    assert all(list(f.terms) == list(p.terms) for f, p in zip(fast, plain, strict=True))
    for name in plain[0].terms:
        check(table(fast, "terms", name), table(plain, "terms", name), err_msg=f"term {name}")
    assert all(set(f.signals) == set(p.signals) for f, p in zip(fast, plain, strict=True))
    for name in plain[0].signals:
        check(table(fast, "signals", name), table(plain, "signals", name), err_msg=name)


def table(commands: list[Command], field: str, name: str | None = None) -> np.ndarray:
    """One field of every command, a row per period."""
    values = [getattr(command, field) for command in commands]
    return np.array([np.asarray(v if name is None else v[name], dtype=float) for v in values])


def _close(actual: np.ndarray, desired: np.ndarray, err_msg: str) -> None:
    np.testing.assert_allclose(actual, desired, rtol=RTOL, atol=ATOL, err_msg=err_msg)


@pytest.fixture(scope="module")
def joint(joint_model: mujoco.MjModel) -> LinearModel:
    return linearize(joint_model, 2.5)


@pytest.fixture(scope="module")
def arm(arm_model: mujoco.MjModel) -> LinearModel:
    return linearize(arm_model, np.array([0.6, 0.8]))


@pytest.mark.parametrize("plant_name", ["joint", "arm"])
def test_full_state_feedback_in_floats_gives_the_numpy_formulas_torques(
    plant_name: str, request: pytest.FixtureRequest
) -> None:
    plant: LinearModel = request.getfixturevalue(plant_name)
    K, _, N = design(plant)
    n = plant.n_states // 2
    fast = StateFeedback(K, N, plant.q0[:n], plant.tau0, H)
    plain = NumpyStateFeedback(K, N, plant.q0[:n], plant.tau0)
    feed = observations(plant, seed=1)
    # One joint: K is one row, a dot product numpy sums exactly as plain floats do.
    exact = n == 1
    assert_same_commands([fast.compute(o) for o in feed], [plain.compute(o) for o in feed], exact)


@pytest.mark.parametrize("plant_name", ["joint", "arm"])
@pytest.mark.parametrize("true_state", [False, True])
def test_the_observer_law_in_floats_gives_the_numpy_formulas_torques_and_estimates(
    plant_name: str, true_state: bool, request: pytest.FixtureRequest
) -> None:
    plant: LinearModel = request.getfixturevalue(plant_name)
    K, L, N = design(plant)
    fast = ObserverStateFeedback(plant, K, L, N, H, use_true_state=true_state)
    plain = NumpyObserverFeedback(plant, K, L, N, true_state)
    feed = observations(plant, seed=2)
    assert_same_commands([fast.compute(o) for o in feed], [plain.compute(o) for o in feed], False)
    history = fast.history()
    _close(history.x_hat, np.array(plain.history), err_msg="the estimates recorded")
    np.testing.assert_array_equal(history.t_s, [o.t_s for o in feed])
    _close(fast.estimate, plain.history[-1], err_msg="the latest estimate")


def test_new_gains_set_on_a_running_observer_law_take_effect_at_once(joint: LinearModel) -> None:
    K, L, N = design(joint)
    fast = ObserverStateFeedback(joint, K, L, N, H)
    plain = NumpyObserverFeedback(joint, K, L, N, true_state=False)
    feed = observations(joint, seed=3)
    for observation in feed[:500]:
        fast.compute(observation), plain.compute(observation)
    fast.K, fast.L, fast.reference_gain = 2 * K, 0.5 * L, 2 * N
    plain.K, plain.L, plain.N = 2 * K, 0.5 * L, 2 * N
    later = feed[500:]
    assert_same_commands([fast.compute(o) for o in later], [plain.compute(o) for o in later], False)
    np.testing.assert_array_equal(fast.K, 2 * K)
    np.testing.assert_array_equal(fast.L, 0.5 * L)
    np.testing.assert_array_equal(fast.reference_gain, 2 * N)
