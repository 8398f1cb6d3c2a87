"""The impedance/admittance lesson's scenario and measurements (helpers of
:mod:`lessons.impedance_admittance`).

The scenario, on the task axes (world x, z) of arm2:

1. **free motion** — x_d moves (minimum jerk) from START_M to FREE_END_M and holds: the tracking
   error while moving and the positioning error at rest are measured;
2. **push** — a staircase of forces along −x (PUSH_STEPS steps up to the push force), then
   released: the static deflection gives the measured stiffness, the whole window (with the
   free response after the release) the apparent mass and damping, by least squares on
   ``F = M ẍ + B ẋ + K Δx``;
3. **contact** — x_d moves through the surface so that the virtual spring asks for the contact
   force F_c = K_d,x (x_d − x_touch): overshoot, settling, contact losses, oscillation.

Everything here is pure and measured from a :class:`~lab.sim.trace.Trace` (the true joints and
the true wrist sensor), so the same numbers come out of a headless run and of the tests.
"""

from __future__ import annotations

import math
import threading
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

from lab.controllers.admittance import AdmittanceController
from lab.controllers.base import Command, Observation
from lab.controllers.impedance import ImpedanceController
from lab.sim.disturbances import SiteForce
from lab.sim.trace import Trace

#: Target at the start, and where the free move ends [m] (world x, z).
START_M = (0.45, 0.80)
FREE_END_M = (0.55, 0.85)
#: Phase times [s].
MOVE_START_S, MOVE_DURATION_S = 0.1, 0.6
REST_WINDOW_S = (1.0, 1.2)
PUSH_START_S, PUSH_STEP_S, PUSH_STEPS = 1.2, 0.25, 4
RELEASE_S = PUSH_START_S + PUSH_STEP_S * PUSH_STEPS
APPROACH_START_S = 2.8
SCENARIO_END_S = 4.6
#: The last this-long of the run is the "steady contact" window [s].
FINAL_WINDOW_S = 0.3
#: Of each push plateau, the last this fraction is taken as static.
PLATEAU_FRACTION = 0.4
#: Settling band of the contact force: ±5 % of its final value (at least 0.2 N).
SETTLING_BAND, SETTLING_FLOOR_N = 0.05, 0.2
#: In the final window, a force standard deviation above this fraction of the final force
#: (or any loss of contact) is chatter.
CHATTER_FRACTION = 0.05

#: ``SiteForce.source`` of the lesson's own staircase push (a live session's pushes differ).
PROBE_SOURCE = "stiffness_probe"

FloatArray = np.ndarray


def minimum_jerk_profile(t_s: float, t0_s: float, duration_s: float) -> tuple[float, float]:
    """(shape, rate) of a minimum-jerk move at t: the fraction of the way done, 10 s³ − 15 s⁴ +
    6 s⁵ with s = (t − t0) / T clipped to [0, 1], and its time derivative [1/s] (plain floats:
    this runs every control period)."""
    s = min(max((t_s - t0_s) / duration_s, 0.0), 1.0)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration_s if 0.0 < s < 1.0 else 0.0
    return shape, rate


def minimum_jerk(
    t_s: float, start: FloatArray, end: FloatArray, t0_s: float, duration_s: float
) -> tuple[FloatArray, FloatArray]:
    """Position and velocity of a minimum-jerk move from ``start`` to ``end`` [m], [m/s]."""
    shape, rate = minimum_jerk_profile(t_s, t0_s, duration_s)
    return start + (end - start) * shape, (end - start) * rate


def minimum_jerk_profiles(
    t_s: FloatArray, t0_s: float, duration_s: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`minimum_jerk_profile` at every time of ``t_s`` at once, shape (N,) each."""
    s = np.clip((np.asarray(t_s, dtype=float) - t0_s) / duration_s, 0.0, 1.0)
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    moving = (s > 0.0) & (s < 1.0)
    rate = np.where(moving, (30 * s**2 - 60 * s**3 + 30 * s**4) / duration_s, 0.0)
    return shape, rate


@dataclass(frozen=True)
class Scenario:
    """Where the target goes: x_d(t) on the task axes.

    Attributes:
        contact_target_m: x_d during contact (x beyond the surface, z of the free end) [m].
        approach_time_s: Duration of the minimum-jerk move into contact [s].
    """

    contact_target_m: tuple[float, float]
    approach_time_s: float = 0.6

    def target(self, t_s: float) -> tuple[FloatArray, FloatArray]:
        """(x_d, ẋ_d) on the task axes at t [m], [m/s]."""
        x, z, vx, vz = self.target_floats(t_s)
        return np.array([x, z]), np.array([vx, vz])

    def target_floats(self, t_s: float) -> tuple[float, float, float, float]:
        """(x_d, z_d, ẋ_d, ż_d) at t [m], [m/s], as plain floats (the per-period path)."""
        if t_s < APPROACH_START_S:
            (x0, z0), (x1, z1) = START_M, FREE_END_M
            shape, rate = minimum_jerk_profile(t_s, MOVE_START_S, MOVE_DURATION_S)
        else:
            (x0, z0), (x1, z1) = FREE_END_M, self.contact_target_m
            shape, rate = minimum_jerk_profile(t_s, APPROACH_START_S, self.approach_time_s)
        return (
            x0 + (x1 - x0) * shape,
            z0 + (z1 - z0) * shape,
            (x1 - x0) * rate,
            (z1 - z0) * rate,
        )

    def targets(self, t_s: FloatArray) -> FloatArray:
        """x_d at each time [m], shape (N, 2)."""
        return self.targets_and_rates(t_s)[0]

    def targets_and_rates(self, t_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(x_d, ẋ_d) at each time [m], [m/s], shape (N, 2) each (vectorised :meth:`target`)."""
        t = np.asarray(t_s, dtype=float).reshape(-1)
        free_shape, free_rate = minimum_jerk_profiles(t, MOVE_START_S, MOVE_DURATION_S)
        approach_shape, approach_rate = minimum_jerk_profiles(
            t, APPROACH_START_S, self.approach_time_s
        )
        free = (t < APPROACH_START_S)[:, None]
        start, free_end = np.array(START_M), np.array(FREE_END_M)
        contact = np.array(self.contact_target_m)
        position = np.where(
            free,
            start + (free_end - start) * free_shape[:, None],
            free_end + (contact - free_end) * approach_shape[:, None],
        )
        velocity = np.where(
            free,
            (free_end - start) * free_rate[:, None],
            (contact - free_end) * approach_rate[:, None],
        )
        return position, velocity


def push_forces(push_n: float, site: str = "ee") -> tuple[SiteForce, ...]:
    """The staircase: PUSH_STEPS equal forces along −x, each added one step later, all released
    together at RELEASE_S."""
    if push_n == 0:
        return ()
    share = push_n / PUSH_STEPS
    return tuple(
        SiteForce(t, (-share, 0.0, 0.0), RELEASE_S - t, site, source=PROBE_SOURCE)
        for t in (PUSH_START_S + k * PUSH_STEP_S for k in range(PUSH_STEPS))
    )


def push_force_x_n(t_s: FloatArray, push_n: float) -> FloatArray:
    """The scheduled push along x at each time [N] (what :func:`push_forces` applies)."""
    steps = np.clip(np.floor((t_s - PUSH_START_S) / PUSH_STEP_S) + 1, 0, PUSH_STEPS)
    steps[t_s >= RELEASE_S] = 0
    return -push_n / PUSH_STEPS * steps


TaskController = ImpedanceController | AdmittanceController


class ScenarioController:
    """Moves the inner controller's x_d along the scenario until the student takes over.

    ``manual_target`` (the browser gizmo) stops the schedule and holds that target.
    """

    def __init__(self, inner: TaskController, scenario: Scenario) -> None:
        self.inner = inner
        self.scenario = scenario
        self.dt_s = inner.dt_s
        self.scheduled = True

    def reset(self) -> None:
        self.scheduled = True
        self._follow(0.0)
        self.inner.reset()

    def manual_target(self, x_d_m: FloatArray) -> None:
        """Hold x_d = ``x_d_m`` (world (3,)) from now on."""
        self.scheduled = False
        self.inner.x_d_m = np.array(x_d_m, dtype=float)
        self.inner.xd_d_m_s = np.zeros(3)

    def _follow(self, t_s: float) -> None:
        x, z, vx, vz = self.scenario.target_floats(t_s)
        # In place, element by element: new arrays every period cost more than the arithmetic.
        inner = self.inner
        x_d, xd_d = inner.x_d_m, inner.xd_d_m_s
        x_d[0], x_d[1], x_d[2] = x, 0.0, z
        xd_d[0], xd_d[1], xd_d[2] = vx, 0.0, vz

    def compute(self, observation: Observation) -> Command:
        if self.scheduled:
            self._follow(observation.t_s)
        return self.inner.compute(observation)


# -- kinematics of a trace ----------------------------------------------------------------------


#: Per thread: id(model) → (the model, a data of it) for :func:`scratch_data`.
_SCRATCH = threading.local()
#: Models whose scratch data a thread keeps at most (each data holds arm2's ~14 MB arena).
_SCRATCH_MODELS = 4


def scratch_data(model: mujoco.MjModel) -> mujoco.MjData:
    """A data of ``model`` to evaluate kinematics on, one per model and thread: allocating an
    MjData of arm2 costs ~1.3 ms (measured), more than a run's measurements on it. Callers set
    every input they read (qpos; qvel stays zero), so a result does not depend on the last use.
    """
    cache: dict[int, tuple[mujoco.MjModel, mujoco.MjData]] | None = getattr(_SCRATCH, "data", None)
    if cache is None:
        cache = _SCRATCH.data = {}
    entry = cache.get(id(model))
    if entry is None or entry[0] is not model:
        if len(cache) >= _SCRATCH_MODELS:
            cache.clear()
        entry = cache[id(model)] = (model, mujoco.MjData(model))
    return entry[1]


@dataclass(frozen=True)
class TipTrace:
    """The tip and the wrist sensor along a trace, world frame.

    Attributes:
        position_m: Tip (site ee) position on the task axes [m], shape (N, 2).
        velocity_m_s: Tip velocity J q̇ [m/s], shape (N, 2).
        external_force_n: Force on the tip from outside (environment and pushes), from the wrist
            sensor: −R·reading [N], shape (N, 2).
    """

    position_m: FloatArray
    velocity_m_s: FloatArray
    external_force_n: FloatArray


def tip_trace(model: mujoco.MjModel, trace: Trace) -> TipTrace:
    """Forward kinematics and the rotated sensor force of every sample (MuJoCo's own FK).

    The loop only copies MuJoCo's results into (N, ...) arrays; the products J q̇ and R·reading
    are taken for all samples at once afterwards (per-sample numpy calls cost more than FK).
    """
    data = scratch_data(model)
    site = int(model.site("ee").id)
    sensor_site = int(model.site("ee_sensor").id)
    address = int(model.sensor("ee_force").adr[0])
    count = len(trace)
    positions, jacobians = np.zeros((count, 3)), np.zeros((count, 3, model.nv))
    rotations = np.zeros((count, 9))
    qpos, site_xpos, site_xmat = data.qpos, data.site_xpos[site], data.site_xmat[sensor_site]
    kinematics, com_position, jacobian_site = (
        mujoco.mj_kinematics,
        mujoco.mj_comPos,
        mujoco.mj_jacSite,
    )
    for k, q in enumerate(trace.q):
        qpos[:] = q
        kinematics(model, data)
        com_position(model, data)
        jacobian_site(model, data, jacobians[k], None, site)
        positions[k] = site_xpos
        rotations[k] = site_xmat
    velocity = np.einsum("kij,kj->ki", jacobians[:, [0, 2]], trace.qd)
    force = np.zeros((count, 2))
    if trace.sensors.shape[1]:
        reading = trace.sensors[:, address : address + 3]
        world = np.einsum("kij,kj->ki", rotations.reshape(count, 3, 3), reading)
        force = -world[:, [0, 2]]
    return TipTrace(positions[:, [0, 2]], velocity, force)


#: tip_trace per trace still alive: id → (a weak reference to it, the model, the result).
_TIP_TRACES: dict[int, tuple[weakref.ref[Trace], mujoco.MjModel, TipTrace]] = {}


def nominal_tip_trace(model: mujoco.MjModel, trace: Trace) -> TipTrace:
    """:func:`tip_trace`, computed once per trace and model (the lesson's nominal model): the
    measurement and the report of one run share it. Forgotten when the trace is."""
    key = id(trace)
    cached = _TIP_TRACES.get(key)
    if cached is not None and cached[0]() is trace and cached[1] is model:
        return cached[2]
    tip = tip_trace(model, trace)
    _TIP_TRACES[key] = (weakref.ref(trace, lambda _: _TIP_TRACES.pop(key, None)), model, tip)
    return tip


# -- measurements -------------------------------------------------------------------------------


@dataclass(frozen=True)
class FreeMotion:
    """Free-motion accuracy: RMS |x − x_d| during the move and mean |x − x_d| at rest [mm]."""

    tracking_rms_mm: float
    rest_error_mm: float


def free_motion(t_s: FloatArray, tip: TipTrace, scenario: Scenario) -> FreeMotion:
    moving = (t_s >= MOVE_START_S) & (t_s < REST_WINDOW_S[1])
    rest = (t_s >= REST_WINDOW_S[0]) & (t_s < REST_WINDOW_S[1])
    if not rest.any():
        return FreeMotion(math.nan, math.nan)
    error = np.linalg.norm(tip.position_m - scenario.targets(t_s), axis=1)
    return FreeMotion(
        1e3 * float(np.sqrt(np.mean(error[moving] ** 2))), 1e3 * float(np.mean(error[rest]))
    )


@dataclass(frozen=True)
class Identified:
    """The tip's behaviour along x under the push, identified from the trace.

    Attributes:
        stiffness_n_m: Slope of the static force against the deflection [N/m].
        damping_n_s_m: B of ``F − K Δx = M ẍ + B ẋ`` by least squares [N·s/m].
        mass_kg: M of the same fit: the apparent inertia [kg].
        damping_ratio: B / (2 √(K M)).
        displacement_m / force_n: The static points (plateau samples) [m], [N].
    """

    stiffness_n_m: float
    damping_n_s_m: float
    mass_kg: float
    damping_ratio: float
    displacement_m: FloatArray
    force_n: FloatArray


NOT_IDENTIFIED = Identified(math.nan, math.nan, math.nan, math.nan, np.zeros(0), np.zeros(0))


def identify(t_s: FloatArray, tip: TipTrace, push_n: float, dt_s: float) -> Identified:
    """Static stiffness from the push plateaus, then M and B from the push and release."""
    window = (t_s >= PUSH_START_S - 0.1) & (t_s < APPROACH_START_S)
    if push_n == 0 or t_s[-1] < APPROACH_START_S - 2 * dt_s:
        return NOT_IDENTIFIED
    before = (t_s >= PUSH_START_S - 0.1) & (t_s < PUSH_START_S)
    x0 = float(np.mean(tip.position_m[before, 0]))
    displacement = tip.position_m[:, 0] - x0
    force = push_force_x_n(t_s, push_n)
    phase = (t_s - PUSH_START_S) / PUSH_STEP_S
    plateau = (t_s >= PUSH_START_S) & (t_s < RELEASE_S) & (phase % 1.0 >= 1.0 - PLATEAU_FRACTION)
    plateau |= before
    stiffness = float(np.polyfit(displacement[plateau], force[plateau], 1)[0])
    velocity = tip.velocity_m_s[:, 0]
    acceleration = np.gradient(velocity, dt_s)
    rows = np.column_stack([acceleration[window], velocity[window]])
    residual = force[window] - stiffness * displacement[window]
    (mass, damping), *_ = np.linalg.lstsq(rows, residual, rcond=None)
    ratio = damping / (2 * math.sqrt(stiffness * mass)) if stiffness > 0 and mass > 0 else math.nan
    return Identified(
        stiffness, float(damping), float(mass), float(ratio), displacement[plateau], force[plateau]
    )


@dataclass(frozen=True)
class Contact:
    """The contact phase, from the force on the surface (−F_ext,x) [N].

    Attributes:
        touched: Whether the tip reached the surface.
        final_force_n: Mean force over the final window [N].
        peak_force_n: Largest force [N].
        overshoot_pct: (peak − final) / final [%].
        settling_time_s: From the first touch until the force stays within the band [s]; NaN
            unless the contact is stable.
        losses: How often contact was lost after the first touch.
        final_losses: ... of which in the final window.
        oscillation_n: Standard deviation of the force in the final window [N].
        behaviour: "stable", "chattering", "unstable" (diverged) or "no contact".
    """

    touched: bool
    final_force_n: float
    peak_force_n: float
    overshoot_pct: float
    settling_time_s: float
    losses: int
    final_losses: int
    oscillation_n: float
    behaviour: str


def settling_time_s(t_s: FloatArray, force_n: FloatArray, final_n: float) -> float:
    """From ``t_s[0]`` until the force stays within ±5 % of ``final_n`` (at least ±0.2 N) [s];
    NaN if it is outside the band at the last sample."""
    band = max(SETTLING_BAND * abs(final_n), SETTLING_FLOOR_N)
    outside = np.flatnonzero(np.abs(force_n - final_n) > band)
    if not outside.size:
        return 0.0
    settled = int(outside[-1]) + 1
    return float(t_s[settled] - t_s[0]) if settled < t_s.size else math.nan


def contact(t_s: FloatArray, tip: TipTrace, diverged: bool) -> Contact:
    """Overshoot, settling, losses and chatter of the contact force after APPROACH_START_S."""
    phase = t_s >= APPROACH_START_S
    force = -tip.external_force_n[phase, 0]
    t = t_s[phase]
    touching = force > 1e-6
    if not touching.any():
        behaviour = "unstable" if diverged else "no contact"
        return Contact(False, 0.0, 0.0, math.nan, math.nan, 0, 0, 0.0, behaviour)
    first = int(np.argmax(touching))
    breaks = np.flatnonzero(np.diff(touching[first:].astype(int)) < 0) + first + 1
    final = t >= t[-1] - FINAL_WINDOW_S
    final_force = float(np.mean(force[final]))
    peak = float(np.max(force))
    final_losses = int(np.count_nonzero(t[breaks] >= t[-1] - FINAL_WINDOW_S))
    oscillation = float(np.std(force[final]))
    if diverged:
        behaviour = "unstable"
    elif final_losses > 0 or oscillation > CHATTER_FRACTION * max(abs(final_force), 1.0):
        behaviour = "chattering"
    else:
        behaviour = "stable"
    overshoot = 100.0 * (peak - final_force) / final_force if final_force > 0 else math.nan
    settling = settling_time_s(t[first:], force[first:], final_force)
    return Contact(
        True,
        final_force,
        peak,
        overshoot,
        settling if behaviour == "stable" else math.nan,
        int(breaks.size),
        final_losses,
        oscillation,
        behaviour,
    )


def commanded_force_x_n(
    kind: str,
    stiffness_n_m: tuple[float, float],
    damping_n_s_m: tuple[float, float],
    t_s: FloatArray,
    tip: TipTrace,
    scenario: Scenario,
    inner_p_nm: FloatArray | None,
    inner_kp_nm_rad: float,
    model: mujoco.MjModel,
    q_rad: FloatArray,
) -> FloatArray:
    """The force on the surface the controller asks for, along +x [N], at each sample.

    Impedance: K_d (x_d − x) + B_d (ẋ_d − ẋ) (its task force). Admittance: the virtual spring
    K_d (x_d − x_c), with x_c the inner loop's reference, recovered from its P term
    (q_ref = q + p / K_p) by forward kinematics.
    """
    targets, rates = scenario.targets_and_rates(t_s)
    if kind == "impedance" or inner_p_nm is None or inner_kp_nm_rad <= 0:
        return stiffness_n_m[0] * (targets[:, 0] - tip.position_m[:, 0]) + damping_n_s_m[0] * (
            rates[:, 0] - tip.velocity_m_s[:, 0]
        )
    data = scratch_data(model)
    site = int(model.site("ee").id)
    commanded = np.zeros(len(t_s))
    for k in range(len(t_s)):
        data.qpos[:] = q_rad[k] + inner_p_nm[k] / inner_kp_nm_rad
        mujoco.mj_kinematics(model, data)
        commanded[k] = stiffness_n_m[0] * (targets[k, 0] - data.site_xpos[site][0])
    return commanded
