"""A controller's declared internal signals: recorded into the trace, kept live for a scope,
checked against the declaration."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pytest

from lab.controllers import (
    Command,
    Observation,
    Pid,
    PidGains,
    Signal,
    Terms,
    declared_signals,
)
from lab.controllers.base import SignalValue
from lab.controllers.state_feedback import ObserverStateFeedback
from lab.errors import LabError
from lab.linearization import linearize
from lab.sim import Simulation, SimulationConfig, StepReference, load_model
from lab.state_feedback_design import discrete_poles, observer_gain, place_poles, reference_gain

H = 0.001  # control period at 1 kHz [s]


@dataclass
class Counting:
    """Zero torque; declares ``signals`` and returns what ``values(observation)`` gives."""

    signals: tuple[Signal, ...] = (Signal("error", "rad", 1, "q_ref − q as seen"),)
    values: object = lambda o: {"error": o.q_ref - o.q}
    dt_s: float = H
    calls: int = 0

    def reset(self) -> None:
        self.calls = 0

    def compute(self, observation: Observation) -> Command:
        self.calls += 1
        signals: Mapping[str, SignalValue] = self.values(observation)  # type: ignore[operator]
        return Command(np.zeros(1), {}, signals)


@dataclass
class Silent:
    """Zero torque and no signals at all (no ``signals`` attribute)."""

    dt_s: float = H
    seen: list[float] = field(default_factory=list)

    def reset(self) -> None:
        self.seen.clear()

    def compute(self, observation: Observation) -> Command:
        return Command(np.zeros(1))


def simulation_of(controller: object, **config: object) -> Simulation:
    """joint.xml at rest at 0.3 rad under ``controller``, the reference at 0."""
    return Simulation(
        load_model("joint.xml"),
        controller,  # type: ignore[arg-type]
        StepReference.constant(0.0),
        SimulationConfig(**config),  # type: ignore[arg-type]
        initial_q_rad=0.3,
    )


# -- declarations ----------------------------------------------------------------------------------


def test_a_controller_without_a_signals_attribute_declares_none() -> None:
    assert declared_signals(Silent()) == ()
    assert declared_signals(Pid(PidGains(kp=1.0), H)) == ()


@pytest.mark.parametrize(
    ("name", "size", "message"),
    [("q hat", 1, "snake_case identifier"), ("x", 0, "size must be"), ("x", 1.5, "size must be")],
)
def test_a_signal_with_a_bad_name_or_size_is_a_clear_error(
    name: str, size: object, message: str
) -> None:
    with pytest.raises(LabError, match=message):
        Signal(name, "rad", size)  # type: ignore[arg-type]


def test_two_signals_of_one_name_are_a_clear_error() -> None:
    twice = Counting(signals=(Signal("error", "rad"), Signal("error", "rad/s")))
    with pytest.raises(LabError, match=r"declares the signal\(s\) \['error'\] twice"):
        declared_signals(twice)


# -- terms kept as floats --------------------------------------------------------------------------


def test_terms_kept_as_floats_read_like_a_dict_of_arrays() -> None:
    terms = Terms(("p", "d"), [1.0, 2.0, 3.0, 4.0], 2)
    assert list(terms) == ["p", "d"] and len(terms) == 2
    np.testing.assert_array_equal(terms["p"], [1.0, 2.0])
    np.testing.assert_array_equal(terms["d"], [3.0, 4.0])
    assert {**terms}.keys() == {"p", "d"}
    with pytest.raises(KeyError):
        terms["i"]


def test_a_pid_commands_terms_as_floats_and_they_are_recorded_as_such() -> None:
    pid = Pid(PidGains(kp=20.0, ki=5.0, kd=1.0), H)
    simulation = Simulation(
        load_model("joint.xml"), pid, StepReference(np.array([0.0]), np.array([1.0]), 0.01)
    )
    trace = simulation.run(0.05).trace
    command = Pid(PidGains(kp=20.0, ki=5.0, kd=1.0), H).compute(
        Observation(0.0, np.array([0.25]), np.zeros(1), np.array([1.0]), np.zeros(1))
    )
    assert isinstance(command.terms, Terms)
    assert command.terms["p"][0] == 20.0 * 0.75
    total = trace.terms["p"] + trace.terms["i"] + trace.terms["d"]
    np.testing.assert_allclose(total, trace.tau_command, rtol=1e-12, atol=1e-12)


# -- recording -------------------------------------------------------------------------------------


def test_a_declared_signal_is_recorded_every_period_with_its_values() -> None:
    simulation = simulation_of(Counting())
    trace = simulation.run(0.05).trace
    assert set(trace.signals) == {"error"}, f"one recorded signal expected: {set(trace.signals)}"
    assert trace.signals["error"].shape == (50, 1), "one row per period, one column per value"
    np.testing.assert_array_equal(
        trace.signals["error"], trace.q_ref - trace.q_measured, "the values the controller gave"
    )
    assert trace.signal_units == {"error": "rad"}
    assert simulation.signal_specs == Counting().signals


def test_a_signal_of_several_values_given_as_a_list_or_a_float_is_recorded_as_floats() -> None:
    signals = (Signal("pair", "N·m", 2), Signal("solve_time", "s"))
    controller = Counting(signals, lambda o: {"pair": [o.t_s, 2.0 * o.t_s], "solve_time": 1e-4})
    trace = simulation_of(controller).run(0.01).trace
    np.testing.assert_array_equal(
        trace.signals["pair"], np.column_stack([trace.t_s, 2 * trace.t_s])
    )
    np.testing.assert_array_equal(trace.signals["solve_time"], np.full((10, 1), 1e-4))


def test_the_csv_names_each_signal_with_its_unit() -> None:
    signals = (Signal("error", "rad"), Signal("rates", "rad/s", 2), Signal("ratio", "1"))
    values = {"error": 0.5, "rates": [1.0, 2.0], "ratio": 3.0}
    trace = simulation_of(Counting(signals, lambda o: values)).run(0.003).trace
    rows = list(csv.reader(io.StringIO(trace.to_csv())))
    header = rows[0]
    assert header[-4:] == ["error_rad", "rates_rad_s[0]", "rates_rad_s[1]", "ratio"], header
    assert [float(value) for value in rows[1][-4:]] == [0.5, 1.0, 2.0, 3.0]


def test_a_controller_without_signals_records_none_and_adds_no_columns() -> None:
    simulation = simulation_of(Silent())
    trace = simulation.run(0.01).trace
    assert dict(trace.signals) == {}, "no signals declared, none recorded"
    assert simulation.latest_signals == {} and simulation.signal_specs == ()
    header = trace.to_csv().splitlines()[0].split(",")
    assert len(header) == 8, f"only t and the seven fixed columns: {header}"
    assert simulation.recorder.fixed_width == 8


def test_a_replaced_controller_records_its_own_signals_and_nan_before_it_came() -> None:
    simulation = simulation_of(Silent())
    for _ in range(5):
        simulation.step()
    simulation.controller = Counting()
    for _ in range(5):
        simulation.step()
    error = simulation.recorder.trace().signals["error"][:, 0]
    assert np.all(np.isnan(error[:5])), "the first controller had no such signal: NaN"
    assert np.all(np.isfinite(error[5:])), "the second one recorded it"


# -- live values -----------------------------------------------------------------------------------


def test_the_latest_signals_follow_every_period_while_recording_is_off() -> None:
    simulation = simulation_of(Counting(values=lambda o: {"error": np.array([o.t_s])}))
    simulation.record = False
    assert simulation.latest_signals == {}, "nothing before the first period"
    for k in range(1, 4):
        simulation.step()
        latest = simulation.latest_signals
        np.testing.assert_array_equal(latest["error"], [(k - 1) * H])
        assert latest["error"].shape == (1,)
    assert len(simulation.recorder) == 0, "and nothing was recorded"


def test_the_latest_signals_are_copies() -> None:
    simulation = simulation_of(Counting())
    simulation.step()
    simulation.latest_signals["error"][0] = 99.0
    assert simulation.latest_signals["error"][0] != 99.0


def test_a_reset_or_a_new_controller_forgets_the_latest_signals() -> None:
    simulation = simulation_of(Counting())
    simulation.step()
    simulation.reset()
    assert simulation.latest_signals == {}
    simulation.step()
    simulation.controller = Silent()  # type: ignore[assignment]
    assert simulation.latest_signals == {} and simulation.signal_specs == ()


# -- checks ----------------------------------------------------------------------------------------


def test_an_undeclared_signal_is_a_lab_error_naming_it() -> None:
    controller = Counting(values=lambda o: {"error": 0.0, "surprise": 1.0})
    with pytest.raises(LabError, match="the signal 'surprise', which it does not declare"):
        simulation_of(controller).step()


def test_a_signal_of_the_wrong_size_is_a_lab_error_naming_it() -> None:
    controller = Counting(values=lambda o: {"error": [1.0, 2.0]})
    with pytest.raises(LabError, match="2 value\\(s\\) for the signal 'error'.*size 1"):
        simulation_of(controller).step()


def test_a_declared_signal_left_out_is_a_lab_error_naming_it() -> None:
    with pytest.raises(LabError, match=r"declares the signal\(s\) \['error'\] but did not"):
        simulation_of(Counting(values=lambda o: {})).step()


def test_a_new_controller_is_checked_on_its_first_period() -> None:
    simulation = simulation_of(Silent())
    simulation.step()
    simulation.controller = Counting(values=lambda o: {"wrong": 0.0})
    with pytest.raises(LabError, match="'wrong'"):
        simulation.step()


def test_a_signal_that_changes_size_later_is_a_lab_error_when_recorded() -> None:
    controller = Counting(values=lambda o: {"error": [0.0] * (1 if o.t_s < 0.002 else 2)})
    simulation = simulation_of(controller)
    with pytest.raises(LabError, match="changed size during the run"):
        simulation.run(0.01)


# -- the observer ----------------------------------------------------------------------------------


def test_the_observer_records_its_estimate_as_q_hat_and_qd_hat() -> None:
    model = load_model("joint.xml")
    plant = linearize(model, 1.0)
    K = place_poles(plant.A, plant.B, [-8.0, -9.0]).K
    Phi, _ = plant.discrete_matrices(H)
    L = observer_gain(Phi, plant.C, discrete_poles(np.array([-30.0, -35.0]), H), domain="discrete")
    controller = ObserverStateFeedback(plant, K, L, reference_gain(plant.A, plant.B, plant.C, K), H)
    reference = StepReference(np.array([1.0]), np.array([1.1]), 0.05)
    simulation = Simulation(model, controller, reference, initial_q_rad=1.05)
    trace = simulation.run(0.3).trace
    history = controller.history()
    assert [signal.unit for signal in simulation.signal_specs] == ["rad", "rad/s"]
    np.testing.assert_array_equal(trace.signals["q_hat"], history.x_hat[:, :1])
    np.testing.assert_array_equal(trace.signals["qd_hat"], history.x_hat[:, 1:])
    np.testing.assert_array_equal(simulation.latest_signals["q_hat"], controller.estimate[:1])
    assert abs(trace.signals["q_hat"][-1, 0] - trace.q[-1, 0]) < 1e-3, "and it converged"
    assert not math.isnan(float(trace.signals["qd_hat"][-1, 0]))
