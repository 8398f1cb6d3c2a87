"""The simulation's cheap healthy-state check stops a run exactly where ``check_state`` does.

``Simulation`` checks each stepped-to state with a few float comparisons and calls
:func:`lab.sim.divergence.check_state` only when one fails (or MuJoCo's warning counters are
due). The oracle here is a simulation that hands every state to ``check_state`` itself, as the
simulation did before the fast path: both must stop at the same time, for the same reason,
with the same trace.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.controllers import Command, Observation
from lab.sim import Push, Simulation, SimulationConfig, StepReference, load_model
from lab.sim.divergence import Divergence, DivergenceLimits, check_state
from lab.sim.simulation import _WARNING_CHECK_PERIOD, SimulationResult

H = 0.001  # control period [s]


class Law:
    """A controller returning ``gain · q`` (positive feedback blows up) plus a constant."""

    dt_s = H

    def __init__(self, gain: float, constant_nm: float = 0.0) -> None:
        self.gain, self.constant_nm = gain, constant_nm

    def reset(self) -> None:
        pass

    def compute(self, observation: Observation) -> Command:
        return Command(np.array([self.gain * observation.q[0] + self.constant_nm]))


class CheckedEveryStep(Simulation):
    """The oracle: every state goes to ``check_state`` (warnings read every few periods)."""

    def _check_divergence(
        self, expected_time_s: float, q_ref_rad: list[float]
    ) -> Divergence | None:
        self._steps_done += 1
        due = self._steps_done % _WARNING_CHECK_PERIOD == 0
        qpos = self.data.qpos.tolist()
        return check_state(
            expected_time_s,
            float(self.data.time),
            qpos,
            self.data.qvel.tolist(),
            self.config.limits,
            qpos,
            q_ref_rad,
            self.data.warning.number.tolist() if due else None,
        )


SCENARIOS = {
    "healthy": (Law(-20.0), SimulationConfig(), 0.3),
    "spins too fast": (
        Law(2e3),
        SimulationConfig(limits=DivergenceLimits(max_abs_qd_rad_s=20.0)),
        5.0,
    ),
    "winds up past the angle bound": (
        Law(0.0, 50.0),
        SimulationConfig(limits=DivergenceLimits(max_abs_q_rad=3.0, max_abs_qd_rad_s=1e6)),
        5.0,
    ),
    "leaves its reference by a turn": (
        Law(0.0, 30.0),
        SimulationConfig(limits=DivergenceLimits(max_abs_error_rad=2 * math.pi)),
        5.0,
    ),
    "MuJoCo resets it": (Law(0.0), SimulationConfig(disturbances=(Push(0.0, 1e15, 0.1),)), 0.1),
}


def run(simulation_class: type[Simulation], name: str) -> SimulationResult:
    law, config, duration_s = SCENARIOS[name]
    simulation = simulation_class(
        load_model("joint.xml"), law, StepReference.constant(0.0), config, initial_q_rad=0.1
    )
    return simulation.run(duration_s)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_the_fast_check_stops_where_check_state_on_every_step_stops(name: str) -> None:
    fast, oracle = run(Simulation, name), run(CheckedEveryStep, name)
    assert fast.divergence == oracle.divergence, (
        f"{name}: the simulation stopped with {fast.divergence}, check_state on every step "
        f"with {oracle.divergence}"
    )
    assert (name == "healthy") == (fast.divergence is None), f"{name}: {fast.divergence}"
    np.testing.assert_array_equal(fast.trace.q, oracle.trace.q, err_msg=f"{name}: the trace")
