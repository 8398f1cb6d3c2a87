"""The chirp on the simulated arm: a sweep added to the torque command of a running PID loop.

The joint (a :class:`~lab.tuning.joint_plant.JointPlant`) starts at rest at its operating
angle q0 with the motor already carrying τ0 = g(q0); the PID (plus the constant τ0, an
:class:`~lab.controllers.gravity.OperatingPointPid`) holds it there, and from ``lead_in_s``
on the excitation d(t) is added to its command — as a drive's commissioning tool adds its
sweep to the torque reference. The record (d, u, c, y) feeds
:func:`lab.analysis.chirp.estimate_loop`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lab.analysis.chirp import Chirp, ChirpRecord
from lab.controllers.base import Command, Controller, Observation
from lab.controllers.gravity import OperatingPointPid
from lab.controllers.pid import Pid, PidGains, PidOptions
from lab.errors import LabError
from lab.sim.simulation import ProgressCallback, SimulationResult
from lab.tuning.joint_plant import JointPlant

__all__ = ["ChirpRun", "ExcitedController", "run_chirp"]

#: The term under which the excitation appears in the trace.
EXCITATION_TERM = "excitation"


class ExcitedController:
    """``inner``'s command plus ``samples[k]`` in control period k after ``start_s`` (0 outside).

    Attributes:
        inner: The controller whose command is excited.
        samples: d per control period [N·m], shape (K,).
        start_s: When the first sample is applied [s].
    """

    def __init__(self, inner: Controller, samples: np.ndarray, start_s: float = 0.0) -> None:
        self.inner = inner
        self.dt_s = inner.dt_s
        self.samples = [float(value) for value in samples]
        self.start_s = start_s

    def reset(self) -> None:
        self.inner.reset()

    def excitation_at(self, t_s: float) -> float:
        """d at time t [N·m]."""
        k = int(round((t_s - self.start_s) / self.dt_s))
        return self.samples[k] if 0 <= k < len(self.samples) else 0.0

    def compute(self, observation: Observation) -> Command:
        command = self.inner.compute(observation)
        d = self.excitation_at(observation.t_s)
        excitation = np.array([d])
        return Command(
            tau=command.tau + excitation, terms={**command.terms, EXCITATION_TERM: excitation}
        )


@dataclass(frozen=True)
class ChirpRun:
    """A chirp run on the joint.

    Attributes:
        record: The signals about the operating point over the sweep (lead-in cut off).
        result: The simulation's trace (lead-in included) and divergence outcome.
        chirp: The sweep injected.
        max_deviation_rad: Largest |q − q0| during the sweep [rad]: a linear-regime check.
    """

    record: ChirpRecord
    result: SimulationResult
    chirp: Chirp
    max_deviation_rad: float


def run_chirp(
    plant: JointPlant,
    gains: PidGains,
    options: PidOptions,
    chirp: Chirp,
    dt_s: float = 0.001,
    lead_in_s: float = 0.5,
    progress: ProgressCallback | None = None,
) -> ChirpRun:
    """Inject ``chirp`` at the torque command of the PID loop holding ``plant`` at q0.

    Raises:
        LabError: If the loop diverged during the sweep (the estimate would mean nothing).
    """
    q0 = plant.operating_angle_rad
    model = plant.load_model()
    tau0 = plant.gravity_torque_nm(model)
    pid = OperatingPointPid(Pid(gains, dt_s, options), tau0)
    controller = ExcitedController(pid, chirp.samples(dt_s), start_s=lead_in_s)
    simulation = plant.simulation(controller, dt_s=dt_s, model=model)
    simulation.initial_tau_nm = np.array([tau0])  # the motor already carries g(q0)
    simulation.reset()
    result = simulation.run(lead_in_s + chirp.duration_s, progress)
    if result.diverged:
        reason = result.divergence.reason if result.divergence else ""
        raise LabError(
            f"the loop went unstable during the chirp ({reason}); the frequency response "
            "of an unstable loop cannot be measured: lower the gains first"
        )
    trace = result.trace
    sweep = trace.t_s >= lead_in_s - 1e-9
    d = trace.terms[EXCITATION_TERM][sweep, 0]
    u = trace.tau_command[sweep, 0] - tau0
    record = ChirpRecord(
        dt_s=dt_s,
        excitation_nm=d,
        command_nm=u,
        controller_nm=u - d,
        output_rad=trace.q_measured[sweep, 0] - q0,
        start_hz=chirp.start_hz,
        stop_hz=chirp.stop_hz,
        sweep=chirp.sweep,
    )
    deviation = float(np.max(np.abs(trace.q[sweep, 0] - q0)))
    return ChirpRun(record, result, chirp, deviation)
