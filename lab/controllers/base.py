"""The controller interface: what a controller sees each control period and what it returns."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol, TypeAlias

import numpy as np

from lab.errors import LabError

#: One period's value of a signal: ``size`` floats (an array, a sequence, or a float if size 1).
SignalValue: TypeAlias = "np.ndarray | Sequence[float] | float"


class Observation(NamedTuple):
    """What the controller is given at one control instant (a NamedTuple: built 1000×/s).

    Attributes:
        t_s: Simulation time [s].
        q: Measured joint angles [rad], shape (n,): delayed and noisy as the sensor is set up.
        qd: Measured joint velocities [rad/s], shape (n,), delayed like ``q`` (noise-free).
        q_ref: Reference joint angles [rad], shape (n,).
        qd_ref: Reference joint velocities [rad/s], shape (n,).
        sensors: The model's ``sensordata`` (e.g. a wrist force/torque sensor, in each sensor's
            own units and frame), delayed like ``q`` and noisy as set up; empty if the model
            has no sensors.
    """

    t_s: float
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    sensors: np.ndarray = np.zeros(0)


@dataclass(frozen=True)
class Signal:
    """The declaration of a controller's internal signal (an observer's estimate, a solve time).

    A controller that declares signals in its ``signals`` attribute returns their values every
    control period in :attr:`Command.signals`; the simulation records them into the trace and
    keeps the newest for a live scope.

    Attributes:
        name: Key in :attr:`Command.signals` and ``Trace.signals`` (snake_case, e.g. ``"q_hat"``).
        unit: Unit of every element, e.g. ``"rad"``, ``"rad/s"``, ``"N·m"``, ``"s"``; ``"1"`` if
            dimensionless.
        size: Number of floats per control period, ≥ 1.
        description: What the signal is, in a sentence for the student.
    """

    name: str
    unit: str
    size: int = 1
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise LabError(f"a signal's name must be a snake_case identifier, got {self.name!r}")
        if not (isinstance(self.size, int) and self.size >= 1):
            raise LabError(
                f"signal {self.name!r}: size must be a whole number >= 1, got {self.size}"
            )


class Terms(Mapping[str, np.ndarray]):
    """Named contributions to a command kept as plain floats (name → array of n values).

    A dict of numpy arrays costs a controller running 1000×/s more than its arithmetic, and
    the simulation records floats: a controller may return this instead, and each array is
    built only when a term is looked up.

    Args:
        names: The terms' names, in order.
        floats: Their values, term after term: ``names[k]`` is ``floats[k * n : (k + 1) * n]``.
        n: Values per term (the number of joints).
    """

    __slots__ = ("names", "floats", "n")

    def __init__(self, names: tuple[str, ...], floats: list[float], n: int) -> None:
        self.names, self.floats, self.n = names, floats, n

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            k = self.names.index(name)
        except ValueError:
            raise KeyError(name) from None
        return np.array(self.floats[k * self.n : (k + 1) * self.n])

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def __repr__(self) -> str:
        return f"Terms({dict(self.items())!r})"


class Command(NamedTuple):
    """The controller's output for one control period.

    Attributes:
        tau: Commanded joint torques [N·m], shape (n,), after the controller's own saturation.
        terms: Named contributions to ``tau`` [N·m] (e.g. ``"p"``, ``"i"``, ``"d"``,
            ``"gravity"``), each of shape (n,); they add up to ``tau`` before saturation.
        signals: This period's value of each signal the controller declares (see
            :class:`Signal`), name → ``size`` floats in the declared unit; empty if it declares
            none. The simulation keeps references: return fresh values, never mutate them later.
    """

    tau: np.ndarray
    terms: Mapping[str, np.ndarray] = {}
    signals: Mapping[str, SignalValue] = {}


class Controller(Protocol):
    """A discrete-time controller called once per control period ``dt_s``.

    A controller may also have an attribute ``signals: tuple[Signal, ...]`` declaring the
    internal signals its commands carry (read by :func:`declared_signals`; absent = none).
    """

    dt_s: float

    def reset(self) -> None:
        """Forget all internal state (integrator, filters, previous samples)."""

    def compute(self, observation: Observation) -> Command:
        """Return the torque command for this control instant (mutates internal state)."""
        ...


def declared_signals(controller: object) -> tuple[Signal, ...]:
    """The signals ``controller`` declares in its ``signals`` attribute (none if it has none).

    Raises:
        LabError: If a declaration is not a :class:`Signal` or two share a name.
    """
    signals = tuple(getattr(controller, "signals", ()))
    names = [signal.name for signal in signals if isinstance(signal, Signal)]
    if len(names) != len(signals):
        raise LabError(f"{type(controller).__name__}.signals must hold Signal declarations")
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise LabError(f"{type(controller).__name__} declares the signal(s) {duplicates} twice")
    return signals


def check_signals(
    controller_name: str, declared: tuple[Signal, ...], signals: Mapping[str, SignalValue]
) -> None:
    """Check one period's ``signals`` against the ``declared`` ones.

    Raises:
        LabError: Naming a signal returned but not declared, one of the wrong size, or one
            declared but not returned.
    """
    specs = {signal.name: signal for signal in declared}
    for name, value in signals.items():
        signal = specs.get(name)
        if signal is None:
            raise LabError(
                f"{controller_name} returned the signal {name!r}, which it does not declare "
                f"(declared: {sorted(specs) or 'none'}): add Signal({name!r}, unit) to its "
                f"signals"
            )
        size = int(np.size(value))
        if size != signal.size:
            raise LabError(
                f"{controller_name} returned {size} value(s) for the signal {name!r}, which it "
                f"declares of size {signal.size}"
            )
    missing = sorted(specs.keys() - signals.keys())
    if missing:
        raise LabError(
            f"{controller_name} declares the signal(s) {missing} but did not return them"
        )
