"""Step-response metrics (rise time, overshoot, settling time, IAE) from sampled data.

The definitions of rise time, overshoot, undershoot and settling time are exactly those
of :func:`control.step_info`, applied to the step actually made,
``y - y_initial`` against ``y_final - y_initial``, over the samples from the step on.
So for any response,

.. code-block:: python

    m = step_metrics(t_s, y, reference, step_time_s=t0)
    after = t_s >= t0
    info = control.step_info(y[after] - y[after][0], T=t_s[after] - t0,
                             yfinal=m.final_value - y[after][0])
    # m.rise_time_s == info["RiseTime"], m.overshoot_pct == info["Overshoot"], ...

We do not call ``control.step_info`` itself: it returns an untyped dict, raises
``IndexError`` instead of returning nan when a threshold is never reached, silently
ignores ``yfinal=0`` (it tests ``if yfinal:``), and given a system rather than samples it
simulates first (~100 ms). Here everything is a handful of vectorised numpy passes, about
0.1 ms for 5000 samples, so it can run in interactive paths.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lab.errors import LabError

__all__ = ["StepMetrics", "step_metrics"]

_RISE_LOW = 0.1
"""Lower rise-time threshold, as a fraction of the step (``control.step_info`` default)."""

_RISE_HIGH = 0.9
"""Upper rise-time threshold, as a fraction of the step (``control.step_info`` default)."""

_DEFAULT_FINAL_FRACTION = 0.05
"""Default final window, as a fraction of the time from the step to the last sample."""

_ZERO_STEP_RTOL = 1e-12
"""A step smaller than this times the largest ``|y|`` in the window counts as no step."""

STEADY_FRACTION_OF_BAND = 0.1
"""A settled run stays this close to its final value over its tail, as a fraction of the
settling band (a tenth of 2 % is 0.2 % of the step). See :attr:`StepMetrics.settled`."""

SETTLED_TAIL_FRACTION = 0.1
"""The tail checked for :attr:`StepMetrics.settled`: this fraction of the time from the step to
the last sample (and never less than the final window)."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepMetrics:
    """Characteristics of one step response, measured on the step actually made.

    With ``e(t) = r(t) - y(t)``, ``Δ = y_final - y_initial`` (the step made) and the
    normalised response ``s(t) = (y(t) - y_initial) / Δ`` (0 at the step, 1 when
    settled, whatever the sign of ``Δ``):

    * rise time: ``t(s ≥ 0.9) - t(s ≥ 0.1)``, first samples reaching each threshold;
    * overshoot: ``100 · max(0, max s - 1)``;
    * undershoot: ``100 · max(0, -min s)`` (the wrong-way dip of a non-minimum-phase
      system);
    * settling time: the first sample after which ``|s - 1| < band`` holds to the end;
    * IAE: ``∫ |e(t)| dt`` from the step to the last sample;
    * settled: the run ended at rest, so the values read from its final window are final:
      over the last 10 % of the time after the step (``SETTLED_TAIL_FRACTION``, and at least
      the final window), ``|s - 1| < STEADY_FRACTION_OF_BAND · band``: a tenth of the
      settling band, 0.2 % of the step for 2 %. So the settling time is reached before that
      tail, and the final value is good to about a tenth of the band. The band alone is not
      enough: a joint still ringing at 0.5 % of the step is inside 2 %, yet a final window
      shorter than half a period sits on one side of the swing and its mean is off by that.

    All times are relative to the step, in seconds. Values in "y units" are in the
    unit of the measured signal (rad for a joint angle, m for a position).

    Attributes:
        rise_time_s: Time from 10 % to 90 % of the step [s]; nan if there is no step.
        overshoot_pct: Peak beyond the final value in the direction of the step, in
            percent of ``|Δ|`` (>= 0); nan if there is no step.
        undershoot_pct: Largest excursion against the direction of the step, in
            percent of ``|Δ|`` (>= 0); nan if there is no step.
        settling_time_s: Time after which ``|y - y_final|`` stays below
            ``settling_band · |Δ|`` [s]; nan if it never settles or there is no step.
        peak_time_s: Time of the first maximum of ``s`` [s]; nan if there is no step.
        peak_value: ``y`` at ``peak_time_s`` [y units]; nan if there is no step.
        steady_state_error: ``reference - y_final``, both averaged over the final
            window [y units].
        peak_abs_input: Largest ``|u|`` over the window, e.g. peak torque [N·m];
            nan if ``u`` was not given.
        iae: Integral of ``|reference - y|`` over the window, trapezoid rule
            [y units · s].
        final_value: ``y_final``, the mean of ``y`` over the final window [y units].
        initial_value: ``y_initial``, the value the step starts from [y units].
        step_size: ``Δ = y_final - y_initial``, signed [y units].
        settled: Whether the run had settled (see above); False if it never settled, there
            is no step or nothing was measured. When False, ``final_value``,
            ``steady_state_error`` and ``settling_time_s`` are not final: a longer run
            changes them.
    """

    rise_time_s: float
    overshoot_pct: float
    undershoot_pct: float
    settling_time_s: float
    peak_time_s: float
    peak_value: float
    steady_state_error: float
    peak_abs_input: float
    iae: float
    final_value: float
    initial_value: float
    step_size: float
    settled: bool

    @classmethod
    def not_measured(cls) -> StepMetrics:
        """All nan, not settled: the metrics of a run that diverged or never made its step."""
        nan = {f.name: math.nan for f in fields(cls) if f.name != "settled"}
        return cls(**nan, settled=False)


def step_metrics(
    t_s: ArrayLike,
    y: ArrayLike,
    reference: ArrayLike,
    *,
    u: ArrayLike | None = None,
    step_time_s: float | None = None,
    y_initial: float | None = None,
    settling_band: float = 0.02,
    final_window_s: float | None = None,
) -> StepMetrics:
    """Measures a sampled step response.

    Only samples at ``t_s >= step_time_s`` count. The final value is the mean of ``y``
    over the last ``final_window_s`` rather than the last sample: simulated sensors are
    noisy, and one noisy last sample would shift the 10 %/90 % thresholds, the settling
    band and the steady-state error all at once. The mean lags if the response is
    still moving in that window, so keep the window inside the settled part.

    If the step made is zero (``|Δ| <= 1e-12 · max |y|``, e.g. the arm already sat at
    the target), rise, overshoot, undershoot, settling and peak are nan, since they are
    fractions of a step that does not exist; steady-state error, IAE and peak input
    are still measured.

    Args:
        t_s: Sample times, shape (n,), strictly increasing [s].
        y: Measured output, shape (n,) [y units].
        reference: Commanded value, a scalar or shape (n,) [y units].
        u: Control input, shape (n,) or (n, m), e.g. joint torques [N·m]; optional.
        step_time_s: Time of the step [s]; defaults to ``t_s[0]``.
        y_initial: Value the step starts from [y units]; defaults to the first sample
            at or after the step. Pass it if the step falls between samples.
        settling_band: Settling band as a fraction of ``|Δ|`` (0.02 is 2 %).
        final_window_s: Length of the window averaged for ``y_final`` [s]; defaults
            to 5 % of the time from the step to the last sample. Always includes at
            least the last sample.

    Returns:
        The step metrics; times are relative to the step.

    Raises:
        LabError: If an input is not finite (NaN, inf), has the wrong shape, ``t_s`` is
            not strictly increasing, no sample lies at or after the step, or
            ``settling_band`` / ``final_window_s`` is out of range.
    """
    t_all = _as_vector("t_s", t_s)
    if t_all.size == 0:
        raise LabError("t_s is empty; step metrics need at least one sample")
    y_all = _as_samples("y", y, t_all)
    r_all = _as_samples("reference", reference, t_all, allow_scalar=True)
    u_all = None if u is None else _as_samples("u", u, t_all, allow_matrix=True)
    _check_increasing(t_all)
    _check_options(settling_band, final_window_s)
    t0 = float(t_all[0]) if step_time_s is None else float(step_time_s)
    after = t_all >= t0
    if not after.any():
        raise LabError(
            f"step_time_s = {t0:g} s is after the last sample (t = {t_all[-1]:g} s); "
            "expected a step time inside the recorded window"
        )
    t_win, y_win, r_win = t_all[after] - t0, y_all[after], r_all[after]
    final = _final_window(t_win, final_window_s)
    y_final = float(y_win[final].mean())
    y_start = float(y_win[0]) if y_initial is None else float(y_initial)
    shape = _shape_metrics(t_win, y_win, y_start, y_final, settling_band)
    tail = final | (t_win >= (1 - SETTLED_TAIL_FRACTION) * float(t_win[-1]))
    steady = np.abs(y_win[tail] - y_final) < STEADY_FRACTION_OF_BAND * settling_band * abs(
        y_final - y_start
    )
    return StepMetrics(
        **shape,
        steady_state_error=float(r_win[final].mean()) - y_final,
        peak_abs_input=np.nan if u_all is None else float(np.abs(u_all[after]).max()),
        iae=_trapezoid(np.abs(r_win - y_win), t_win),
        final_value=y_final,
        initial_value=y_start,
        step_size=y_final - y_start,
        # A nan settling time (never settled, or no step) compares False.
        settled=bool(shape["settling_time_s"] <= t_win[tail][0] and steady.all()),
    )


def _shape_metrics(
    t_win: FloatArray, y_win: FloatArray, y_start: float, y_final: float, band: float
) -> dict[str, float]:
    """Rise, overshoot, undershoot, settling and peak, as ``control.step_info`` does.

    ``step_info`` works in shifted coordinates with ``yfinal`` as the step; so do we,
    with the same expressions, so that results agree to the last bit.
    """
    shifted = y_win - y_start
    step = y_final - y_start
    if abs(step) <= _ZERO_STEP_RTOL * float(np.abs(y_win).max()):
        nan = float("nan")
        names = ("rise_time_s", "overshoot_pct", "undershoot_pct", "settling_time_s")
        return dict.fromkeys(names + ("peak_time_s", "peak_value"), nan)
    sign = float(np.sign(step))
    peak = int(np.argmax(sign * shifted))
    return {
        "rise_time_s": _rise_time(t_win, shifted, step, sign),
        "overshoot_pct": _overshoot(shifted[peak], step, sign),
        "undershoot_pct": _undershoot(shifted, step, sign),
        "settling_time_s": _settling_time(t_win, shifted, step, band),
        # step_info's PeakTime is the time of max |y - y_initial|; we take the peak in
        # the direction of the step, which is the same unless the wrong-way dip is
        # larger than the whole step (then "peak" would name the dip).
        "peak_time_s": float(t_win[peak]),
        "peak_value": float(y_win[peak]),
    }


def _rise_time(t_win: FloatArray, shifted: FloatArray, step: float, sign: float) -> float:
    """10 %–90 % rise time [s], first samples at or past each threshold.

    Like ``step_info`` we do not interpolate between samples, so the result is a
    difference of sample times, quantised to the sample period. On noisy data the
    "first sample past" also fires on a noise spike before the real crossing, which
    shortens the rise time; we keep that to agree with ``step_info``.
    """
    low = sign * (shifted - _RISE_LOW * step) >= 0
    high = sign * (shifted - _RISE_HIGH * step) >= 0
    if not (low.any() and high.any()):
        return float("nan")
    return float(t_win[np.argmax(high)] - t_win[np.argmax(low)])


def _overshoot(peak_shifted: float, step: float, sign: float) -> float:
    """Overshoot in percent of ``|step|``, 0 if the response never passes the final value.

    Measured against the *mean* final value, so on noisy data the largest noise sample
    after settling already counts as overshoot (about 3 noise sigmas over the step),
    and a monotone response still creeping up in the final window overshoots its own
    mean by a hair (1e-3 % for a first-order lag recorded for 10 tau); ``step_info``
    does the same.
    """
    excess = abs(sign * peak_shifted) - abs(step)
    return float(abs(100.0 * excess / step)) if excess > 0 else 0.0


def _undershoot(shifted: FloatArray, step: float, sign: float) -> float:
    """Largest wrong-way excursion in percent of ``|step|``, 0 if there is none."""
    lowest = float(shifted[np.argmin(sign * shifted)])
    return -100.0 * lowest / step if sign * lowest < 0 else 0.0


def _settling_time(t_win: FloatArray, shifted: FloatArray, step: float, band: float) -> float:
    """Settling time [s]: first sample after the last one outside the band.

    As in ``step_info``, "outside" is ``|y/step - 1| >= band`` (a sample exactly on the
    band edge is outside), the time is that of a sample (not interpolated), and a single
    late noise sample beyond the band moves the settling time to after it, or to nan if
    it is the last sample. For noisy data, widen the band above the noise.
    """
    outside = np.abs(shifted / step - 1) >= band
    if not outside.any():
        return float(t_win[0])
    last_outside = outside.size - 1 - int(np.argmax(outside[::-1]))
    settled = last_outside + 1
    return float(t_win[settled]) if settled < t_win.size else float("nan")


def _trapezoid(values: FloatArray, t_win: FloatArray) -> float:
    """Trapezoid-rule integral of ``values`` over ``t_win`` (0 for one sample)."""
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(t_win)))


def _final_window(t_win: FloatArray, final_window_s: float | None) -> NDArray[np.bool_]:
    """Mask of the samples averaged for ``y_final``; always includes the last one."""
    if final_window_s is None:
        final_window_s = _DEFAULT_FINAL_FRACTION * float(t_win[-1] - t_win[0])
    return t_win >= t_win[-1] - final_window_s


def _as_vector(name: str, values: ArrayLike) -> FloatArray:
    """``values`` as a finite 1-D float array, or a LabError naming the problem."""
    array = np.asarray(values, dtype=float)
    if array.ndim != 1:
        raise LabError(f"{name} has shape {array.shape}; expected a 1-D array of samples")
    _check_finite(name, array)
    return array


def _as_samples(
    name: str,
    values: ArrayLike,
    t_all: FloatArray,
    *,
    allow_scalar: bool = False,
    allow_matrix: bool = False,
) -> FloatArray:
    """``values`` as finite samples aligned with ``t_all`` (a scalar is broadcast)."""
    array = np.asarray(values, dtype=float)
    if allow_scalar and array.ndim == 0:
        array = np.full(t_all.shape, float(array))
    ndim_ok = array.ndim == 1 or (allow_matrix and array.ndim == 2)
    if not ndim_ok or array.shape[0] != t_all.size:
        expected = f"({t_all.size},)" + (" or a scalar" if allow_scalar else "")
        expected += f" or ({t_all.size}, m)" if allow_matrix else ""
        raise LabError(f"{name} has shape {array.shape}; expected {expected}, one per t_s")
    _check_finite(name, array, t_all)
    return array


def _check_finite(name: str, array: FloatArray, t_all: FloatArray | None = None) -> None:
    """Raises a LabError naming the first NaN or inf sample of ``array``."""
    bad = ~np.isfinite(array)
    if not bad.any():
        return
    index = int(np.argmax(bad.reshape(bad.shape[0], -1).any(axis=1)))
    row = array.reshape(array.shape[0], -1)[index]
    kind = "NaN" if np.isnan(row).any() else "inf"
    at = "" if t_all is None else f" (t = {t_all[index]:g} s)"
    raise LabError(
        f"{name} contains {kind} at sample {index}{at}; step metrics need finite "
        "samples (did the simulation diverge?)"
    )


def _check_increasing(t_all: FloatArray) -> None:
    """Raises a LabError if ``t_all`` is not strictly increasing."""
    steps = np.diff(t_all)
    if (steps <= 0).any():
        index = int(np.argmax(steps <= 0)) + 1
        raise LabError(
            f"t_s is not strictly increasing at sample {index} "
            f"({t_all[index - 1]:g} s then {t_all[index]:g} s); expected sorted sample times"
        )


def _check_options(settling_band: float, final_window_s: float | None) -> None:
    """Raises a LabError if the band or the final window is out of range."""
    if not 0 < settling_band < 1:
        raise LabError(
            f"settling_band = {settling_band:g}; expected a fraction of the step in (0, 1), "
            "e.g. 0.02 for 2 %"
        )
    if final_window_s is not None and not final_window_s >= 0:
        raise LabError(f"final_window_s = {final_window_s:g} s; expected a duration >= 0 s")
