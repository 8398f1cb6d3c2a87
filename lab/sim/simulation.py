"""Closed-loop simulation of a MuJoCo arm: the plant a lesson's controller runs on.

Each control period (1/``control_rate_hz``) the simulation

1. measures the joints: the true q, q̇ pass through a measurement delay and q gets seeded
   Gaussian noise;
2. asks the controller for a torque, saturates it at the torque limit and passes it through a
   first-order actuator lag ``T_a τ̇ + τ = τ_cmd`` (exact discretisation);
3. applies disturbances (push, torque step, payload change, site force: those of its
   ``config`` and the ``live_disturbances`` a browser adds) and steps MuJoCo at its own
   timestep until the period is over;
4. records the sample (and the controller's declared signals) and checks for divergence, which
   stops the run with a typed :class:`~lab.sim.divergence.Divergence` instead of an exception.
"""

from __future__ import annotations

import collections
import copy
import functools
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lab.controllers.base import (
    Controller,
    Observation,
    Signal,
    SignalValue,
    check_signals,
    declared_signals,
)
from lab.errors import LabError
from lab.sim.disturbances import Disturbance, Push, SiteForce, TorqueStep
from lab.sim.divergence import Divergence, DivergenceLimits, check_state
from lab.sim.external_forces import ExternalForces
from lab.sim.mujoco_logging import quiet_mujoco_logging
from lab.sim.noise import BlockNoise
from lab.sim.reference import Reference
from lab.sim.trace import Trace, TraceRecorder

ProgressCallback = Callable[[float], None]

#: MuJoCo's warning counters are read every this many control periods (reading costs ~0.5 µs).
_WARNING_CHECK_PERIOD = 10
#: ``tuple.__new__``: builds an :class:`Observation` without NamedTuple's Python-level
#: ``__new__`` (half the cost, and it is built 1000×/s).
_new_tuple = tuple.__new__
_INFINITY = math.inf


@dataclass(frozen=True)
class SimulationConfig:
    """How the plant around the controller behaves.

    Attributes:
        control_rate_hz: Controller call rate [Hz]; a whole number of MuJoCo steps per period.
        torque_limit_nm: Motor saturation [N·m]; None = the MJCF ``ctrlrange``.
        torque_limit_scale: Each motor saturates at this fraction of its own rating (the MJCF
            ``ctrlrange``), in (0, 1]; with ``torque_limit_nm`` the lower of the two holds.
        actuator_lag_s: Time constant T_a of the first-order actuator lag [s]; 0 = none.
        measurement_delay_s: Sensor delay [s], rounded to whole control periods; 0 = none.
        noise_std_rad: Standard deviation of the Gaussian noise on measured q [rad].
        sensor_noise_std: Standard deviation of the Gaussian noise added to every value of the
            model's ``sensordata`` the controller sees, in each sensor's own unit (N for a
            force sensor, N·m for a torque sensor).
        seed: Seed of the noise generator (runs are reproducible).
        disturbances: Pushes, torque steps and payload changes to inject.
        limits: Bounds that declare the closed loop unstable.
    """

    control_rate_hz: float = 1000.0
    torque_limit_nm: float | None = None
    torque_limit_scale: float = 1.0
    actuator_lag_s: float = 0.0
    measurement_delay_s: float = 0.0
    noise_std_rad: float = 0.0
    sensor_noise_std: float = 0.0
    seed: int = 0
    disturbances: tuple[Disturbance, ...] = ()
    limits: DivergenceLimits = field(default_factory=DivergenceLimits)


@dataclass(frozen=True)
class SimulationResult:
    """What a headless run returns.

    Attributes:
        trace: Every control period recorded up to the end (or up to the divergence).
        divergence: None if the run finished; otherwise when and why it was stopped.
    """

    trace: Trace
    divergence: Divergence | None

    @property
    def diverged(self) -> bool:
        return self.divergence is not None


def _reader(buffer: np.ndarray, index: slice | np.ndarray) -> Callable[[], np.ndarray]:
    """A function returning a fresh copy of ``buffer[index]``: for a slice the ``copy`` method of
    a view cached once (one numpy call a read), else fancy indexing (which copies)."""
    if isinstance(index, slice):
        return buffer[index].copy
    return functools.partial(buffer.__getitem__, index)


def _as_index(addresses: np.ndarray) -> slice | np.ndarray:
    """A slice where the addresses are contiguous (indexing by a slice is ~2× faster)."""
    first = int(addresses[0]) if len(addresses) else 0
    if np.array_equal(addresses, np.arange(first, first + len(addresses))):
        return slice(first, first + len(addresses))
    return addresses.copy()


class Simulation:
    """A controller closing the loop around the actuated joints of a MuJoCo model.

    The simulation owns a private copy of the model (a payload change never leaks into the
    caller's model) and its ``MjData``. Not thread-safe: one thread steps it.

    Disturbances come from two channels, applied alike: ``config.disturbances`` (the lesson's
    plant) and :attr:`live_disturbances` (what a browser adds while it runs), which belongs to
    the simulation alone: a new ``config`` keeps it, :meth:`reset` clears it.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        controller: Controller,
        reference: Reference,
        config: SimulationConfig | None = None,
        initial_q_rad: np.ndarray | float | None = None,
        initial_tau_nm: np.ndarray | float | None = None,
    ) -> None:
        quiet_mujoco_logging()
        self.model = copy.deepcopy(model)
        #: The model as given (a payload change alters only ``self.model``).
        self.nominal_model = model
        self.data = mujoco.MjData(self.model)
        self.reference = reference
        self._nominal_body_mass = self.model.body_mass.copy()
        #: Record every control period into ``recorder`` (a live session turns this off).
        self.record = True
        joint_ids = self.model.actuator_trnid[:, 0]
        self._qpos_index = _as_index(self.model.jnt_qposadr[joint_ids])
        self._dof_index = _as_index(self.model.jnt_dofadr[joint_ids])
        # Whether qpos is exactly the actuated joints' angles (then one list serves for both).
        index = self._qpos_index
        self._all_qpos_actuated = isinstance(index, slice) and index == slice(0, self.model.nq)
        self.n_joints = int(self.model.nu)
        self._joints = range(self.n_joints)  # made once: range() is a call each period
        self.n_sensors = int(self.model.nsensordata)
        self._no_sensors = np.zeros(0)
        self._no_external = [0.0] * self.n_joints
        self._live: tuple[Disturbance, ...] = ()
        self._external = ExternalForces(self.model, self.data, self._dof_index)
        self._config = config if config is not None else SimulationConfig()
        self._apply_config(self._config)
        self.initial_q_rad = (
            np.zeros(self.n_joints)
            if initial_q_rad is None
            else np.broadcast_to(np.asarray(initial_q_rad, dtype=float), (self.n_joints,)).copy()
        )
        #: Torque the (lagged) motor already applies at t = 0 [N·m]: e.g. the gravity torque at
        #: the start angle, so that an arm held there does not drop while the lag catches up.
        self.initial_tau_nm = (
            np.zeros(self.n_joints)
            if initial_tau_nm is None
            else np.broadcast_to(np.asarray(initial_tau_nm, dtype=float), (self.n_joints,)).copy()
        )
        self.controller = controller
        self.reset()

    # -- configuration -------------------------------------------------------------------------

    @property
    def torque_limit_nm(self) -> np.ndarray:
        """Each motor's saturation now [N·m] (its rating, scaled and capped by the config)."""
        return self._torque_limit_nm.copy()

    @property
    def config(self) -> SimulationConfig:
        return self._config

    @config.setter
    def config(self, config: SimulationConfig) -> None:
        """Change the plant live (torque limit, lag, delay, noise); the state carries over."""
        self._apply_config(config)
        self._config = config

    @property
    def live_disturbances(self) -> tuple[Disturbance, ...]:
        """Disturbances added while the simulation runs (a browser's pushes and hand forces).

        Applied each control period exactly like ``config.disturbances`` (their torques count
        in ``tau_external``), but owned by the simulation: a new ``config`` keeps them,
        :meth:`reset` clears them. Joint torques (:class:`Push`, :class:`TorqueStep`) and
        :class:`SiteForce` s only: a payload is part of the plant, set it in ``config``.
        """
        return self._live

    @live_disturbances.setter
    def live_disturbances(self, disturbances: Iterable[Disturbance]) -> None:
        live = tuple(disturbances)
        for disturbance in live:
            if not isinstance(disturbance, Push | TorqueStep | SiteForce):
                raise LabError(
                    f"a live disturbance is a Push, a TorqueStep or a SiteForce, got "
                    f"{disturbance!r} (a payload change belongs in config.disturbances)"
                )
        self._live = live
        self._set_external_forces()

    def _apply_config(self, config: SimulationConfig) -> None:
        timestep = float(self.model.opt.timestep)
        if not config.control_rate_hz > 0:
            raise LabError(f"control_rate_hz must be > 0 Hz, got {config.control_rate_hz}")
        steps = 1.0 / (config.control_rate_hz * timestep)
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise LabError(
                f"control_rate_hz = {config.control_rate_hz} Hz is not a whole number of "
                f"MuJoCo steps of {timestep} s; use a rate that divides {1 / timestep:.0f} Hz"
            )
        for name in ("actuator_lag_s", "measurement_delay_s", "noise_std_rad", "sensor_noise_std"):
            value = getattr(config, name)
            if not (math.isfinite(value) and value >= 0):
                raise LabError(f"{name} must be a finite value >= 0, got {value}")
        self._substeps = int(round(steps))
        self.dt_s = self._substeps * timestep
        self._mj_step = functools.partial(mujoco.mj_step, self.model, self.data, self._substeps)
        self._delay_steps = int(round(config.measurement_delay_s / self.dt_s))
        self._exact_measurement = (
            self._delay_steps == 0
            and config.noise_std_rad == 0
            and not (config.sensor_noise_std > 0 and self.n_sensors)
        )
        self._lag_alpha = (
            1.0
            if config.actuator_lag_s == 0
            else 1.0 - math.exp(-self.dt_s / config.actuator_lag_s)
        )
        ctrl_range = self.model.actuator_ctrlrange
        scale = config.torque_limit_scale
        if not 0.0 < scale <= 1.0:
            raise LabError(f"torque_limit_scale={scale!r} must be in (0, 1]")
        hardware = scale * np.max(np.abs(ctrl_range), axis=1)
        limit = (
            hardware
            if config.torque_limit_nm is None
            else np.minimum(hardware, config.torque_limit_nm)
        )
        self._torque_limit_nm = limit
        self._limits = config.limits
        #: The limits as floats, read by step()'s screen.
        self._bounds = (
            float(config.limits.max_abs_q_rad),
            float(config.limits.max_abs_qd_rad_s),
            float(config.limits.max_abs_error_rad),
        )
        self._torque_limit_list = [float(value) for value in limit]
        if hasattr(self, "_measurements"):
            self._resize_delay_line()
        if getattr(self, "_noise_seed", None) != config.seed:
            self._noise_seed = config.seed
            self._new_noise(config.seed)
        self._set_external_forces(config)

    def _set_external_forces(self, config: SimulationConfig | None = None) -> None:
        """Hand both channels' disturbances to the external forces, the config's first."""
        configured = (config if config is not None else self._config).disturbances
        self._external.set((*configured, *self._live))

    def set_plant_inertia(self, model: mujoco.MjModel) -> None:
        """Give the plant the bodies' masses and inertial frames of ``model`` (the same arm,
        e.g. :func:`lab.dynamics.with_payload` of :attr:`nominal_model`): a payload the
        controller does not know. Kept by :meth:`reset`; the state carries over.

        Raises:
            LabError: If ``model`` has a different number of bodies.
        """
        if model.nbody != self.model.nbody:
            raise LabError(
                f"the plant has {self.model.nbody} bodies, the given model {model.nbody}"
            )
        for name in ("body_mass", "body_ipos", "body_inertia", "body_iquat"):
            getattr(self.model, name)[:] = getattr(model, name)
        # Re-derive what the compiler computes from them (on scratch data: ours is the state).
        mujoco.mj_setConst(self.model, mujoco.MjData(self.model))
        self._nominal_body_mass = self.model.body_mass.copy()

    # -- controller ----------------------------------------------------------------------------

    @property
    def controller(self) -> Controller:
        return self._controller

    @controller.setter
    def controller(self, controller: Controller) -> None:
        """Swap the controller live (its signals are checked again on the next period)."""
        self._controller = controller
        self._signal_specs = declared_signals(controller)
        self._signals_unchecked = True
        self._latest_signals: Mapping[str, SignalValue] = {}
        if hasattr(self, "recorder"):
            self.recorder.set_signals(self._signal_specs)

    @property
    def signal_specs(self) -> tuple[Signal, ...]:
        """The signals the controller declares (read when it is set and at :meth:`reset`)."""
        return self._signal_specs

    @property
    def latest_signals(self) -> dict[str, np.ndarray]:
        """The newest value of each declared signal, name → copy of shape (size,).

        Updated every control period, also while :attr:`record` is off (a live scope reads
        it); empty before the first period after a reset and if the controller declares none.
        """
        latest = self._latest_signals
        return {
            signal.name: np.array(latest[signal.name], dtype=float).reshape(signal.size)
            for signal in self._signal_specs
            if signal.name in latest
        }

    def _check_signals(self, signals: Mapping[str, SignalValue]) -> None:
        """Raise unless ``signals`` are the declared ones (checked on the first period after a
        reset or a new controller, not on every one)."""
        check_signals(type(self._controller).__name__, self._signal_specs, signals)
        self._signals_unchecked = False

    # -- state ---------------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def q_rad(self) -> np.ndarray:
        """True joint angles [rad] (a copy)."""
        return np.array(self.data.qpos[self._qpos_index])

    @property
    def tau_nm(self) -> np.ndarray:
        """Torque the motor applies now [N·m] (after saturation and lag)."""
        return np.array(self._tau_applied)

    @property
    def qpos_index(self) -> slice | np.ndarray:
        """Where the actuated joints' angles sit in ``data.qpos``."""
        return self._qpos_index

    @property
    def qd_rad_s(self) -> np.ndarray:
        """True joint velocities [rad/s] (a copy)."""
        return np.array(self.data.qvel[self._dof_index])

    def reset(self, initial_q_rad: np.ndarray | float | None = None) -> None:
        """Back to t = 0 at rest at ``initial_q_rad`` (default: the constructor's), trace and
        live disturbances cleared."""
        if initial_q_rad is not None:
            self.initial_q_rad = np.broadcast_to(
                np.asarray(initial_q_rad, dtype=float), (self.n_joints,)
            ).copy()
        mujoco.mj_resetData(self.model, self.data)
        # Views into MjData's fixed buffers, cached: each attribute access costs ~1 µs.
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self._warning_counts = self.data.warning.number  # ~1 µs to look up, ~0.1 µs to read
        self._read_sensors = self.data.sensordata.copy
        self._read_q = _reader(self._qpos, self._qpos_index)
        self._read_qd = _reader(self._qvel, self._dof_index)
        self.model.body_mass[:] = self._nominal_body_mass
        self.data.qpos[self._qpos_index] = self.initial_q_rad
        mujoco.mj_forward(self.model, self.data)
        self._controller.reset()
        self._new_noise(self._config.seed)
        self._tau_applied = [float(value) for value in self.initial_tau_nm]
        self._measurements: collections.deque[tuple[np.ndarray, np.ndarray, np.ndarray]]
        self._measurements = collections.deque()
        self._resize_delay_line()
        self.live_disturbances = ()
        self.controller = self._controller  # its declared signals may have changed
        self.recorder = TraceRecorder(
            self.n_joints, n_sensors=self.n_sensors, signals=self._signal_specs
        )
        self._steps_done = 0

    def _resize_delay_line(self) -> None:
        # Holds the d most recent samples; step() appends the new one and takes the oldest,
        # so the controller sees the sample from d control periods ago (d = 0: none is held).
        current = (self.q_rad, self.qd_rad_s, self._sensor_sample())
        length = self._delay_steps
        while len(self._measurements) < length:
            self._measurements.appendleft(self._measurements[0] if self._measurements else current)
        while len(self._measurements) > length:
            self._measurements.popleft()

    # -- stepping ------------------------------------------------------------------------------

    def step(self) -> Divergence | None:
        """Advance one control period and record it; return a Divergence if the loop blew up.

        This runs 1000×/s per session, so it is written for the interpreter, where every call
        (a Python function's, a numpy method's, a MuJoCo attribute's) costs as much as a dozen
        arithmetic steps: plain floats (several times faster than numpy on arrays of one to
        seven elements), comparisons instead of ``abs``/``min``/``max``, views and ranges made
        once, numpy arrays only for the controller's observation (without delay or noise that
        is the true state itself), the row recorded as floats, and the new state screened here
        before :func:`check_state` is called.
        """
        data = self.data
        t = data.time
        q_true, qd_true = self._read_q(), self._read_qd()
        sensors_true = self._read_sensors() if self.n_sensors else self._no_sensors
        if self._exact_measurement:
            q_measured, qd_measured, sensors_measured = q_true, qd_true, sensors_true
        else:
            q_measured, qd_measured, sensors_measured = self._measure(q_true, qd_true, sensors_true)
        reference = self.reference
        q_ref = reference.position_rad(t)
        qd_ref = reference.velocity_rad_s(t)
        observation = (t, q_measured, qd_measured, q_ref, qd_ref, sensors_measured)
        tau, terms, signals = self._controller.compute(_new_tuple(Observation, observation))
        if self._signals_unchecked:
            self._check_signals(signals)
        self._latest_signals = signals
        tau_command = tau.tolist()
        if not -_INFINITY < sum(tau_command) < _INFINITY:  # not finite (NaN fails both)
            return Divergence(t, "the controller commanded a NaN or infinite torque")
        if len(tau_command) != self.n_joints:
            raise LabError(
                f"{type(self._controller).__name__} commanded {len(tau_command)} torques for "
                f"{self.n_joints} actuated joints"
            )
        joints, alpha, applied, limits, ctrl = (
            self._joints,
            self._lag_alpha,
            self._tau_applied,
            self._torque_limit_list,
            self._ctrl,
        )
        for j in joints:
            u, limit = tau_command[j], limits[j]
            saturated = -limit if u < -limit else (limit if u > limit else u)
            applied[j] += alpha * (saturated - applied[j])
            ctrl[j] = applied[j]
        external = self._external
        tau_external = external.apply(t) if external.active else self._no_external
        q_ref_values = q_ref.tolist()
        if self.record:
            q_values = q_true.tolist()
            row = [
                t,
                *q_values,
                *(q_values if q_measured is q_true else q_measured.tolist()),
                *q_ref_values,
                *qd_true.tolist(),
                *applied,
                *tau_command,
                *tau_external,
            ]
            if self.n_sensors:
                row += sensors_true.tolist()
            self.recorder.append(row, terms, signals)
        self._mj_step()
        steps_done = self._steps_done = self._steps_done + 1
        # The screen: every check of check_state, without its call and its reasons (a call
        # costs as much as the checks). A state it passes is fine; any other goes to
        # check_state, which decides and says why, as do the warning counters (read every
        # _WARNING_CHECK_PERIOD periods). No break in the loops: an arm has a few joints.
        expected_time_s, time_s = t + self.dt_s, data.time
        qpos, qvel = self._qpos.tolist(), self._qvel.tolist()
        q_now = qpos if self._all_qpos_actuated else self._read_q().tolist()
        max_q, max_qd, max_error = self._bounds
        read_warnings = steps_done % _WARNING_CHECK_PERIOD == 0
        suspect = read_warnings or time_s < expected_time_s - 1e-9
        for value in qvel:
            if not -max_qd <= value <= max_qd:  # also true for NaN
                suspect = True
        for value in qpos:
            if not -max_q <= value <= max_q:
                suspect = True
        for j in joints:
            error = q_now[j] - q_ref_values[j]
            if error > max_error or error < -max_error:  # |error| > bound (NaN: neither)
                suspect = True
        if not suspect:
            return None
        return check_state(
            expected_time_s,
            time_s,
            qpos,
            qvel,
            self._limits,
            q_now,
            q_ref_values,
            self._warning_counts.tolist() if read_warnings else None,
        )

    def _measure(
        self, q_rad: np.ndarray, qd_rad_s: np.ndarray, sensors: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the controller sees of the true state: delayed through the delay line, the
        angles and the other sensors noisy as configured."""
        if self._delay_steps:
            self._measurements.append((q_rad, qd_rad_s, sensors))
            q_rad, qd_rad_s, sensors = self._measurements.popleft()
        config = self._config
        if config.noise_std_rad > 0:
            q_rad = q_rad + self._q_noise.sample(config.noise_std_rad)
        if config.sensor_noise_std > 0 and self.n_sensors:
            sensors = sensors + self._sensor_noise.sample(config.sensor_noise_std)
        return q_rad, qd_rad_s, sensors

    def _sensor_sample(self) -> np.ndarray:
        """The true sensor readings now (MuJoCo computes them during the last step)."""
        return self._read_sensors() if self.n_sensors else self._no_sensors

    def _new_noise(self, seed: int) -> None:
        """Fresh, reproducible noise streams for the angles and for the other sensors."""
        self._q_noise = BlockNoise(seed, self.n_joints)
        self._sensor_noise = BlockNoise(seed + 1, self.n_sensors)

    def run(self, duration_s: float, progress: ProgressCallback | None = None) -> SimulationResult:
        """Step for ``duration_s`` from the current state; the result holds the whole trace.

        Args:
            duration_s: How long to simulate [s], > 0.
            progress: Called with the completed fraction (0–1) about every 5 %.
        """
        if not (math.isfinite(duration_s) and duration_s > 0):
            raise LabError(f"duration_s must be a finite time > 0 s, got {duration_s}")
        n_steps = int(round(duration_s / self.dt_s))
        report_every = max(1, n_steps // 20)
        divergence = None
        for k in range(n_steps):
            divergence = self.step()
            if divergence is not None:
                break
            if progress is not None and (k + 1) % report_every == 0:
                progress((k + 1) / n_steps)
        return SimulationResult(self.recorder.trace(), divergence)
