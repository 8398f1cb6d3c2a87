"""Closed-loop simulation of a MuJoCo arm: the plant a lesson's controller runs on.

Each control period (1/``control_rate_hz``) the simulation

1. measures the joints: the true q, q̇ pass through a measurement delay and q gets seeded
   Gaussian noise;
2. asks the controller for a torque, saturates it at the torque limit and passes it through a
   first-order actuator lag ``T_a τ̇ + τ = τ_cmd`` (exact discretisation);
3. applies disturbances (push, torque step, payload change) and steps MuJoCo at its own timestep
   until the period is over;
4. records the sample and checks for divergence, which stops the run with a typed
   :class:`~lab.sim.divergence.Divergence` instead of an exception.
"""

from __future__ import annotations

import collections
import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lab.controllers.base import Controller, Observation
from lab.errors import LabError
from lab.sim.disturbances import Disturbance, PayloadChange, SiteForce
from lab.sim.divergence import (
    Divergence,
    DivergenceLimits,
    check_divergence,
    check_tracking_error,
)
from lab.sim.mujoco_logging import quiet_mujoco_logging
from lab.sim.reference import StepReference
from lab.sim.trace import Trace, TraceRecorder

ProgressCallback = Callable[[float], None]

#: MuJoCo's warning counters are read every this many control periods (reading costs ~5 µs).
_WARNING_CHECK_PERIOD = 10
#: Sensor noise samples drawn per numpy call.
_NOISE_BLOCK = 1000


@dataclass(frozen=True)
class SimulationConfig:
    """How the plant around the controller behaves.

    Attributes:
        control_rate_hz: Controller call rate [Hz]; a whole number of MuJoCo steps per period.
        torque_limit_nm: Motor saturation [N·m]; None = the MJCF ``ctrlrange``.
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


class _BlockNoise:
    """Gaussian noise of one width, drawn _NOISE_BLOCK samples per numpy call: a call per
    control period would cost more than the physics (and drop the GIL a thousand times a
    second)."""

    def __init__(self, seed: int, width: int) -> None:
        self._rng = np.random.default_rng(seed)
        self._width = width
        self._block = np.zeros((0, width))
        self._index, self._std = 0, 0.0

    def sample(self, std: float) -> np.ndarray:
        """One sample of standard deviation ``std``, shape (width,)."""
        if self._index >= len(self._block) or self._std != std:
            self._block = self._rng.normal(0.0, std, (_NOISE_BLOCK, self._width))
            self._index, self._std = 0, std
        sample = self._block[self._index]
        self._index += 1
        return sample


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
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        controller: Controller,
        reference: StepReference,
        config: SimulationConfig | None = None,
        initial_q_rad: np.ndarray | float | None = None,
        initial_tau_nm: np.ndarray | float | None = None,
    ) -> None:
        quiet_mujoco_logging()
        self.model = copy.deepcopy(model)
        #: The model as given (a payload change alters only ``self.model``).
        self.nominal_model = model
        self.data = mujoco.MjData(self.model)
        self.controller = controller
        self.reference = reference
        self._nominal_body_mass = self.model.body_mass.copy()
        self._body_ids: dict[str, int] = {}
        self._site_ids: dict[str, int] = {}
        self._jacp = np.zeros((3, self.model.nv))
        #: Record every control period into ``recorder`` (a live session turns this off).
        self.record = True
        joint_ids = self.model.actuator_trnid[:, 0]
        self._qpos_index = _as_index(self.model.jnt_qposadr[joint_ids])
        self._dof_index = _as_index(self.model.jnt_dofadr[joint_ids])
        self.n_joints = int(self.model.nu)
        self.n_sensors = int(self.model.nsensordata)
        self._no_sensors = np.zeros(0)
        self._no_external = np.zeros(self.n_joints)
        self._no_external.flags.writeable = False
        self._config = config if config is not None else SimulationConfig()
        self._live: tuple[Disturbance, ...] = ()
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
        self.recorder = TraceRecorder(self.n_joints, n_sensors=self.n_sensors)
        self.reset()

    # -- configuration -------------------------------------------------------------------------

    @property
    def config(self) -> SimulationConfig:
        return self._config

    @config.setter
    def config(self, config: SimulationConfig) -> None:
        """Change the plant live (torque limit, lag, delay, noise); the state carries over."""
        self._apply_config(config)
        self._config = config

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
        self._delay_steps = int(round(config.measurement_delay_s / self.dt_s))
        self._lag_alpha = (
            1.0
            if config.actuator_lag_s == 0
            else 1.0 - math.exp(-self.dt_s / config.actuator_lag_s)
        )
        ctrl_range = self.model.actuator_ctrlrange
        hardware = np.max(np.abs(ctrl_range), axis=1)
        limit = (
            hardware
            if config.torque_limit_nm is None
            else np.minimum(hardware, config.torque_limit_nm)
        )
        self._torque_limit_nm = limit
        self._torque_limit_list = [float(value) for value in limit]
        if hasattr(self, "_measurements"):
            self._resize_delay_line()
        if getattr(self, "_noise_seed", None) != config.seed:
            self._noise_seed = config.seed
            self._new_noise(config.seed)
        # A force that is no longer configured must stop acting.
        self.data.xfrc_applied[:] = 0.0
        self._site_forces = tuple(
            d for d in (*config.disturbances, *self._live) if isinstance(d, SiteForce)
        )

    @property
    def live_disturbances(self) -> tuple[Disturbance, ...]:
        """Disturbances applied from outside the lesson (a browser's pushes and hand), on a
        channel of their own: a ``config`` change keeps them, :meth:`reset` clears them."""
        return self._live

    @live_disturbances.setter
    def live_disturbances(self, disturbances: tuple[Disturbance, ...]) -> None:
        self._live = tuple(disturbances)
        self._apply_config(self._config)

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
        """Back to t = 0 at rest at ``initial_q_rad`` (default: the constructor's), trace cleared."""
        if initial_q_rad is not None:
            self.initial_q_rad = np.broadcast_to(
                np.asarray(initial_q_rad, dtype=float), (self.n_joints,)
            ).copy()
        mujoco.mj_resetData(self.model, self.data)
        if self._live:
            self.live_disturbances = ()
        # Views into MjData's fixed buffers, cached: each attribute access costs ~1 µs.
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self.model.body_mass[:] = self._nominal_body_mass
        self.data.qpos[self._qpos_index] = self.initial_q_rad
        mujoco.mj_forward(self.model, self.data)
        self.controller.reset()
        self._new_noise(self._config.seed)
        self._tau_applied = [float(value) for value in self.initial_tau_nm]
        self._measurements: collections.deque[tuple[np.ndarray, np.ndarray, np.ndarray]]
        self._measurements = collections.deque()
        self._resize_delay_line()
        self.recorder = TraceRecorder(self.n_joints, n_sensors=self.n_sensors)
        self._steps_done = 0

    def _resize_delay_line(self) -> None:
        # Holds the d most recent samples; step() appends the new one and takes the oldest,
        # so the controller sees the sample from d control periods ago (d = 0: the current one).
        current = (self.q_rad, self.qd_rad_s, self._sensor_sample())
        length = self._delay_steps
        while len(self._measurements) < length:
            self._measurements.appendleft(self._measurements[0] if self._measurements else current)
        while len(self._measurements) > length:
            self._measurements.popleft()

    # -- stepping ------------------------------------------------------------------------------

    def step(self) -> Divergence | None:
        """Advance one control period and record it; return a Divergence if the loop blew up.

        This runs 1000×/s per session, so the per-joint arithmetic is done in plain floats
        (several times faster than numpy on arrays of one to seven elements).
        """
        model, data, config = self.model, self.data, self._config
        t = float(data.time)
        q_true = self._qpos[self._qpos_index].copy()
        qd_true = self._qvel[self._dof_index].copy()
        sensors_true = self._sensor_sample()
        self._measurements.append((q_true, qd_true, sensors_true))
        q_delayed, qd_delayed, sensors_measured = self._measurements.popleft()
        q_measured = q_delayed
        if config.noise_std_rad > 0:
            q_measured = q_delayed + self._q_noise.sample(config.noise_std_rad)
        if config.sensor_noise_std > 0 and self.n_sensors:
            sensors_measured = sensors_measured + self._sensor_noise.sample(config.sensor_noise_std)
        q_ref = self.reference.position_rad(t)
        observation = Observation(
            t, q_measured, qd_delayed, q_ref, self.reference.velocity_rad_s(t), sensors_measured
        )
        command = self.controller.compute(observation)
        tau_command = command.tau.tolist()
        if not math.isfinite(sum(tau_command)):
            return Divergence(t, "the controller commanded a NaN or infinite torque")
        alpha = self._lag_alpha
        applied = self._tau_applied
        for j, (u, limit) in enumerate(zip(tau_command, self._torque_limit_list, strict=True)):
            saturated = min(max(u, -limit), limit)
            applied[j] += alpha * (saturated - applied[j])
        tau_external = self._apply_disturbances(t)
        self._ctrl[:] = applied
        if self.record:
            row = (q_true, q_measured, q_ref, qd_true, tuple(applied), tau_command, tau_external)
            self.recorder.append(t, (*row, sensors_true) if self.n_sensors else row, command.terms)
        for _ in range(self._substeps):
            mujoco.mj_step(model, data)
        self._steps_done += 1
        check_warnings = self._steps_done % _WARNING_CHECK_PERIOD == 0
        if config.limits.max_abs_error_rad < math.inf:
            lost = check_tracking_error(
                self._qpos[self._qpos_index].tolist(), q_ref.tolist(), t + self.dt_s, config.limits
            )
            if lost is not None:
                return lost
        return check_divergence(
            data, t + self.dt_s, config.limits, check_warnings, self._qpos, self._qvel
        )

    def _sensor_sample(self) -> np.ndarray:
        """The true sensor readings now (MuJoCo computes them during the last step)."""
        return self.data.sensordata.copy() if self.n_sensors else self._no_sensors

    def _new_noise(self, seed: int) -> None:
        """Fresh, reproducible noise streams for the angles and for the other sensors."""
        self._q_noise = _BlockNoise(seed, self.n_joints)
        self._sensor_noise = _BlockNoise(seed + 1, self.n_sensors)

    def _apply_disturbances(self, t_s: float) -> np.ndarray:
        """Apply this period's disturbances; return the joint torques they amount to [N·m]
        (a site force counts as Jᵀ F)."""
        if not (self._config.disturbances or self._live):
            return self._no_external
        external = np.zeros(self.n_joints)
        for disturbance in (*self._config.disturbances, *self._live):
            if isinstance(disturbance, PayloadChange):
                if t_s >= disturbance.time_s:
                    self.model.body_mass[self._body_id(disturbance.body)] = disturbance.mass_kg
            elif not isinstance(disturbance, SiteForce):
                external[disturbance.joint] += disturbance.torque_at(t_s)
        self.data.qfrc_applied[self._dof_index] = external
        if self._site_forces:
            external = external + self._apply_site_forces(t_s)
        return external

    def _apply_site_forces(self, t_s: float) -> np.ndarray:
        """Set ``xfrc_applied`` for the site forces acting now; return Jᵀ F over the joints.

        Runs every control period while a force is configured: plain floats for the moment and
        one reused Jacobian buffer (numpy's ``cross`` alone costs ~40 µs here)."""
        model, data = self.model, self.data
        data.xfrc_applied[:] = 0.0
        equivalent = np.zeros(model.nv)
        jacp = self._jacp
        for force in self._site_forces:
            if not force.active_at(t_s):
                continue
            site = self._site_id(force.site)
            body = int(model.site_bodyid[site])
            fx, fy, fz = force.force_n
            px, py, pz = (data.site_xpos[site] - data.xipos[body]).tolist()
            frc = data.xfrc_applied[body]
            frc[0] += fx
            frc[1] += fy
            frc[2] += fz
            frc[3] += py * fz - pz * fy
            frc[4] += pz * fx - px * fz
            frc[5] += px * fy - py * fx
            mujoco.mj_jacSite(model, data, jacp, None, site)
            equivalent += fx * jacp[0] + fy * jacp[1] + fz * jacp[2]
        return equivalent[self._dof_index]

    def _site_id(self, name: str) -> int:
        site = self._site_ids.get(name)
        if site is None:
            try:
                site = self._site_ids[name] = int(self.model.site(name).id)
            except KeyError:
                raise LabError(f"the model has no site {name!r} to push on") from None
        return site

    def _body_id(self, name: str) -> int:
        body = self._body_ids.get(name)
        if body is None:
            try:
                body = self._body_ids[name] = self.model.body(name).id
            except KeyError:
                raise LabError(f"the model has no body {name!r} to carry a payload") from None
        return body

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
