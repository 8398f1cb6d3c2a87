"""Frequency response of a discrete PID around the joint: the loop L(jω), its margins, T and S.

The loop the simulation closes (``lab.sim.simulation``, one control period h = 1 ms)::

    L = C · A · P · z^{-d}          T = L / (1 + L)          S = 1 / (1 + L)

* C, the discrete PID of :mod:`lab.controllers.pid` evaluated at z = e^{jωh}: the integrator
  ``ki h z / (z − 1)`` (backward Euler) and the filtered backward difference
  ``kd α (z − 1) / (h (z − (1 − α)))``, α = h / (h + 1/(2π f_c)).
* A, the actuator lag as the simulation applies it, ``α_a z / (z − e^{−h/T_a})``.
* P, the joint ``I q̈ + b q̇ + k q = τ`` (k = m g l cos q0) over one period: MuJoCo's own
  one-step map (``lab.linearization``), ``P(z) = [1 0] (zI − A_d)^{-1} B_d``.
* z^{-d} = e^{−jωθ}: the measurement delay θ, a whole number d of periods.

The textbook (continuous) loop, ``sampled=False``, replaces each factor by its analogue:
``C(s) = kp + ki/s + kd s/(1 + s/(2π f_c))``, ``1/(T_a s + 1)``, ``1/(I s² + b s + k)``,
``e^{−sθ}``. The sampled loop matches sine tests on the sim to 0.01 dB and 0.05° up to
100 Hz; the textbook loop agrees with it within 0.3° up to 10 Hz (for the lesson's defaults)
but is about 14° off at 100 Hz. Nor does the sim show the half-period delay e^{−jωh/2} a
zero-order hold is said to add: MuJoCo's semi-implicit Euler moves q by h²·q̈ in a step where
an exact hold moves it by h²/2·q̈, which cancels it (tests/test_frequency_response.py).

Responses are exact complex arithmetic on a dense log grid (exact delays, no Padé); crossovers
are sign changes refined with ``scipy.optimize.brentq``. Python-control cannot be used here (it
imports pyplot, ~1.35 s): it is the test oracle instead (tests/test_frequency_response.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from lab.controllers.pid import PidGains, derivative_filter_alpha
from lab.errors import LabError
from lab.linearization import linearize
from lab.tuning.joint_plant import JointPlant
from lab.tuning.linear_model import joint_parameters

__all__ = [
    "JointModel",
    "LoopMargins",
    "LoopModel",
    "PidModel",
    "closed_loop_bandwidth",
    "joint_model",
    "loop_margins",
]

#: Lowest frequency of the margin search [rad/s].
OMEGA_MIN_RAD_S = 1e-2
#: Highest frequency of the textbook model's margin search [rad/s] (the sampled one stops at π/h).
OMEGA_MAX_RAD_S = 1e4
#: Points of the log grid on which sign changes are looked for.
GRID_POINTS = 3000


@dataclass(frozen=True)
class PidModel:
    """The discrete PID's transfer function from −y to u (derivative on error or measurement:
    the same loop for a constant reference).

    Attributes:
        gains: kp [N·m/rad], ki [N·m/(rad·s)], kd [N·m·s/rad].
        derivative_cutoff_hz: Derivative filter cutoff f_c [Hz]; None = raw backward difference.
        dt_s: Control period h [s].
    """

    gains: PidGains
    derivative_cutoff_hz: float | None
    dt_s: float = 0.001

    def __post_init__(self) -> None:
        if not self.dt_s > 0:
            raise LabError(f"dt_s must be > 0 s, got {self.dt_s}")

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) of C(z), descending powers of z."""
        kp, ki, kd = self.gains.kp, self.gains.ki, self.gains.kd
        h = self.dt_s
        alpha = derivative_filter_alpha(h, self.derivative_cutoff_hz)
        pole = np.array([1.0, -(1.0 - alpha)])
        derivative = kd * alpha / h * np.array([1.0, -1.0])
        numerator = np.polyadd(kp * pole, derivative)
        if ki == 0:
            return numerator, pole
        integrator = np.array([1.0, -1.0])
        numerator = np.polyadd(
            np.polymul(np.polyadd(kp * pole, derivative), integrator),
            ki * h * np.polymul([1.0, 0.0], pole),
        )
        return numerator, np.polymul(pole, integrator)

    def response(self, omega_rad_s: np.ndarray, sampled: bool = True) -> np.ndarray:
        """C(e^{jωh}) (sampled) or C(jω) (textbook), shape of ``omega_rad_s``."""
        omega = np.asarray(omega_rad_s, dtype=float)
        if sampled:
            numerator, denominator = self.polynomials()
            z = np.exp(1j * omega * self.dt_s)
            return np.polyval(numerator, z) / np.polyval(denominator, z)
        s = 1j * omega
        cutoff = self.derivative_cutoff_hz
        filter_s = 0.0 if cutoff is None else 1.0 / (2 * math.pi * cutoff)
        kp, ki, kd = self.gains.kp, self.gains.ki, self.gains.kd
        return kp + ki / s + kd * s / (1 + filter_s * s)


@dataclass(frozen=True)
class JointModel:
    """The joint from torque command [N·m] to measured angle [rad], about an operating angle.

    Attributes:
        inertia_kg_m2: I [kg·m²].
        damping_nms_rad: b [N·m·s/rad].
        stiffness_nm_rad: k = m g l cos q0 [N·m/rad].
        actuator_lag_s: T_a [s]; 0 = none.
        delay_periods: d, the measurement delay in control periods.
        dt_s: Control period h [s].
        transition: MuJoCo's one-period map A_d (2×2, rows) of (q, q̇).
        input_map: MuJoCo's one-period input B_d (2,) [rad/(N·m), rad/(s·N·m)].
    """

    inertia_kg_m2: float
    damping_nms_rad: float
    stiffness_nm_rad: float
    actuator_lag_s: float
    delay_periods: int
    dt_s: float
    transition: tuple[tuple[float, float], tuple[float, float]]
    input_map: tuple[float, float]

    @property
    def delay_s(self) -> float:
        """The measurement delay θ = d h [s]."""
        return self.delay_periods * self.dt_s

    def lag_polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) of the sim's discrete lag ``α_a z / (z − e^{−h/T_a})``."""
        if self.actuator_lag_s == 0:
            return np.array([1.0]), np.array([1.0])
        decay = math.exp(-self.dt_s / self.actuator_lag_s)
        return np.array([1.0 - decay, 0.0]), np.array([1.0, -decay])

    def plant_polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) of ``[1 0](zI − A_d)^{-1} B_d``."""
        (a, b), (c, d) = self.transition
        b1, b2 = self.input_map
        return np.array([b1, -d * b1 + b * b2]), np.array([1.0, -(a + d), a * d - b * c])

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) of lag · plant · z^{-d}."""
        lag_n, lag_d = self.lag_polynomials()
        plant_n, plant_d = self.plant_polynomials()
        delay = np.zeros(self.delay_periods + 1)
        delay[0] = 1.0
        return np.polymul(lag_n, plant_n), np.polymul(np.polymul(lag_d, plant_d), delay)

    def response(self, omega_rad_s: np.ndarray, sampled: bool = True) -> np.ndarray:
        """G(e^{jωh}) (the sim) or G(jω) = e^{−jωθ}/((T_a jω + 1)(I (jω)² + b jω + k))."""
        omega = np.asarray(omega_rad_s, dtype=float)
        delay = np.exp(-1j * omega * self.delay_s)
        if sampled:
            z = np.exp(1j * omega * self.dt_s)
            lag_n, lag_d = self.lag_polynomials()
            plant_n, plant_d = self.plant_polynomials()
            ratio = np.polyval(lag_n, z) * np.polyval(plant_n, z)
            return ratio / (np.polyval(lag_d, z) * np.polyval(plant_d, z)) * delay
        s = 1j * omega
        plant = 1.0 / (self.inertia_kg_m2 * s**2 + self.damping_nms_rad * s + self.stiffness_nm_rad)
        return plant / (self.actuator_lag_s * s + 1) * delay


def joint_model(plant: JointPlant, dt_s: float = 0.001) -> JointModel:
    """The :class:`JointModel` of ``plant`` about its operating angle, read from MuJoCo:
    I, b, k from :func:`~lab.tuning.linear_model.joint_parameters`, A_d and B_d over one control
    period from :func:`~lab.linearization.linearize`; the delay rounded to whole periods as
    the simulation rounds it."""
    model = plant.load_model()
    parameters = joint_parameters(plant)
    A_d, B_d = linearize(model, plant.operating_angle_rad).discrete_matrices(dt_s)
    return JointModel(
        inertia_kg_m2=parameters.inertia_kg_m2,
        damping_nms_rad=parameters.damping_nms_rad,
        stiffness_nm_rad=parameters.stiffness_nm_rad,
        actuator_lag_s=plant.actuator_lag_s,
        delay_periods=int(round(plant.measurement_delay_s / dt_s)),
        dt_s=dt_s,
        transition=((float(A_d[0, 0]), float(A_d[0, 1])), (float(A_d[1, 0]), float(A_d[1, 1]))),
        input_map=(float(B_d[0, 0]), float(B_d[1, 0])),
    )


@dataclass(frozen=True)
class LoopModel:
    """The PID closed around the joint; ``sampled`` picks the sim's discrete loop or the
    textbook continuous one (see the module docstring).

    Attributes:
        plant: The joint with its lag and delay.
        controller: The PID.
        sampled: True: evaluate every factor as the sim computes it, at z = e^{jωh}.
    """

    plant: JointModel
    controller: PidModel
    sampled: bool = True

    @property
    def nyquist_rad_s(self) -> float:
        """π/h [rad/s]: the sampled response repeats beyond it."""
        return math.pi / self.plant.dt_s

    def open_loop(self, omega_rad_s: np.ndarray) -> np.ndarray:
        """L(jω) = C · G (dimensionless), shape of ``omega_rad_s``."""
        return self.controller.response(omega_rad_s, self.sampled) * self.plant.response(
            omega_rad_s, self.sampled
        )

    def closed_loop(self, omega_rad_s: np.ndarray) -> np.ndarray:
        """T = L/(1 + L): reference (or minus an input excitation's PID share) to output."""
        loop = self.open_loop(omega_rad_s)
        return loop / (1 + loop)

    def sensitivity(self, omega_rad_s: np.ndarray) -> np.ndarray:
        """S = 1/(1 + L): excitation torque to plant input."""
        return 1 / (1 + self.open_loop(omega_rad_s))

    def characteristic_polynomial(self) -> np.ndarray:
        """Den_C·Den_G + Num_C·Num_G of the sampled loop, descending powers of z."""
        c_n, c_d = self.controller.polynomials()
        g_n, g_d = self.plant.polynomials()
        return np.polyadd(np.polymul(c_d, g_d), np.polymul(c_n, g_n))

    def closed_loop_poles(self) -> np.ndarray:
        """Poles of the sampled closed loop (z-plane); stable iff all |z| < 1."""
        return np.roots(self.characteristic_polynomial())

    def step_response(self, n_samples: int, size: float = 1.0) -> np.ndarray:
        """Measured-angle response [rad] of the sampled loop to a reference step of ``size``,
        one value per control period from the step on (derivative on error)."""
        from scipy.signal import lfilter

        c_n, c_d = self.controller.polynomials()
        g_n, g_d = self.plant.polynomials()
        numerator = np.polymul(c_n, g_n)
        denominator = self.characteristic_polynomial()
        pad = np.zeros(len(denominator) - len(numerator))
        return size * lfilter(np.concatenate([pad, numerator]), denominator, np.ones(n_samples))


@dataclass(frozen=True)
class LoopMargins:
    """Stability margins of a loop L, chosen as python-control's ``stability_margins`` does:
    of all phase crossovers the gain margin closest to 1 (0 dB), of all gain crossovers the
    phase margin smallest in size.

    Attributes:
        gain_margin_ratio: GM = 1/|L(jω_pc)|; inf without a phase crossover.
        gain_margin_db: 20 log10 GM [dB].
        phase_margin_deg: PM = ∠L(jω_gc) + 180° [deg]; inf without a gain crossover.
        phase_crossover_rad_s: ω_pc, where ∠L = −180° [rad/s]; NaN if none.
        phase_crossover_hz: ω_pc / 2π [Hz].
        gain_crossover_rad_s: ω_gc, where |L| = 1 [rad/s]; NaN if none.
        gain_crossover_hz: ω_gc / 2π [Hz].
        stability_margin: min |1 + L|, the distance of the Nyquist curve from −1 (1/Ms).
        bandwidth_rad_s: First ω where |T| falls 3 dB below its zero-frequency value [rad/s].
        bandwidth_hz: The bandwidth [Hz].
        stable: The closed loop's poles all inside the unit circle (sampled loop); None for the
            textbook loop, whose exact delay has no finite pole set.
        phase_crossovers_rad_s: Every phase crossover found [rad/s].
        gain_crossovers_rad_s: Every gain crossover found [rad/s].
    """

    gain_margin_ratio: float
    gain_margin_db: float
    phase_margin_deg: float
    phase_crossover_rad_s: float
    phase_crossover_hz: float
    gain_crossover_rad_s: float
    gain_crossover_hz: float
    stability_margin: float
    bandwidth_rad_s: float
    bandwidth_hz: float
    stable: bool | None
    phase_crossovers_rad_s: tuple[float, ...]
    gain_crossovers_rad_s: tuple[float, ...]


def _roots_on_grid(function: object, grid: np.ndarray, values: np.ndarray) -> list[float]:
    """Every sign change of ``values`` (= function(grid)) refined with brentq."""
    changes = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
    return [float(brentq(function, grid[i], grid[i + 1], xtol=1e-12)) for i in changes]  # type: ignore[arg-type]


def _frequency_grid(loop: LoopModel, points: int) -> np.ndarray:
    top = loop.nyquist_rad_s * (1 - 1e-9) if loop.sampled else OMEGA_MAX_RAD_S
    return np.geomspace(OMEGA_MIN_RAD_S, top, points)


def loop_margins(loop: LoopModel, points: int = GRID_POINTS) -> LoopMargins:
    """Gain and phase margins, crossovers, stability margin and bandwidth of ``loop``."""
    grid = _frequency_grid(loop, points)
    response = loop.open_loop(grid)

    def imaginary(omega: float) -> float:
        return float(np.imag(loop.open_loop(np.array([omega]))[0]))

    def log_gain(omega: float) -> float:
        return float(np.log(np.abs(loop.open_loop(np.array([omega]))[0])))

    phase_crossovers = [
        w for w in _roots_on_grid(imaginary, grid, response.imag) if _real_at(loop, w) < 0
    ]
    if loop.sampled and _real_at(loop, loop.nyquist_rad_s) < 0:
        phase_crossovers.append(loop.nyquist_rad_s)  # L(−1) is real: python-control counts it
    with np.errstate(divide="ignore"):  # L = 0 (no gains) has no gain crossover
        gain_crossovers = _roots_on_grid(log_gain, grid, np.log(np.abs(response)))
    gm, w_pc = _chosen_gain_margin(loop, phase_crossovers)
    pm, w_gc = _chosen_phase_margin(loop, gain_crossovers)
    bandwidth = closed_loop_bandwidth(loop, grid)
    stable = bool(np.all(np.abs(loop.closed_loop_poles()) < 1)) if loop.sampled else None
    return LoopMargins(
        gain_margin_ratio=gm,
        gain_margin_db=20 * math.log10(gm) if gm > 0 else -math.inf,
        phase_margin_deg=pm,
        phase_crossover_rad_s=w_pc,
        phase_crossover_hz=w_pc / (2 * math.pi),
        gain_crossover_rad_s=w_gc,
        gain_crossover_hz=w_gc / (2 * math.pi),
        stability_margin=_stability_margin(loop, grid, response),
        bandwidth_rad_s=bandwidth,
        bandwidth_hz=bandwidth / (2 * math.pi),
        stable=stable,
        phase_crossovers_rad_s=tuple(phase_crossovers),
        gain_crossovers_rad_s=tuple(gain_crossovers),
    )


def _real_at(loop: LoopModel, omega: float) -> float:
    return float(np.real(loop.open_loop(np.array([omega]))[0]))


def _chosen_gain_margin(loop: LoopModel, crossovers: list[float]) -> tuple[float, float]:
    if not crossovers:
        return math.inf, math.nan
    margins = [1.0 / abs(loop.open_loop(np.array([w]))[0]) for w in crossovers]
    best = int(np.argmin(np.abs(np.log(margins))))
    return float(margins[best]), crossovers[best]


def _chosen_phase_margin(loop: LoopModel, crossovers: list[float]) -> tuple[float, float]:
    if not crossovers:
        return math.inf, math.nan
    angles = np.degrees(np.angle(loop.open_loop(np.asarray(crossovers))))
    margins = np.remainder(angles, 360.0) - 180.0
    best = int(np.argmin(np.abs(margins)))
    return float(margins[best]), crossovers[best]


def _stability_margin(loop: LoopModel, grid: np.ndarray, response: np.ndarray) -> float:
    distance = np.abs(1 + response)
    i = int(np.argmin(distance))
    low, high = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    refined = minimize_scalar(
        lambda w: float(np.abs(1 + loop.open_loop(np.array([w]))[0])),
        bounds=(low, high),
        method="bounded",
        options={"xatol": 1e-10},
    )
    return float(min(distance[i], refined.fun))


def closed_loop_bandwidth(loop: LoopModel, grid: np.ndarray | None = None) -> float:
    """First ω [rad/s] where |T| is 3 dB below |T(0)| (inf if never on the grid)."""
    grid = _frequency_grid(loop, GRID_POINTS) if grid is None else grid
    dc = abs(loop.closed_loop(np.array([1e-9]))[0])
    level = dc * 10 ** (-3 / 20)
    below = np.flatnonzero(np.abs(loop.closed_loop(grid)) < level)
    if len(below) == 0:
        return math.inf
    i = int(below[0])
    if i == 0:
        return float(grid[0])
    return float(
        brentq(
            lambda w: abs(loop.closed_loop(np.array([w]))[0]) - level,
            grid[i - 1],
            grid[i],
            xtol=1e-12,
        )
    )
