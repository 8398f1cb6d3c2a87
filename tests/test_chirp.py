"""The chirp and the closed-loop frequency-response estimate: on a synthetic loop whose L is
known exactly, and on the real simulation of the joint against the loop model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from lab.analysis.chirp import MIN_BINS, Chirp, ChirpRecord, estimate_loop, log_bands_hz
from lab.analysis.chirp_experiment import ChirpRun, run_chirp
from lab.analysis.frequency_response import LoopModel, PidModel, joint_model, loop_margins
from lab.controllers.pid import PidGains, PidOptions
from lab.errors import LabError
from lab.tuning import JointPlant

H = 0.001
GAINS = PidGains(40.0, 20.0, 2.0)
OPTIONS = PidOptions(derivative_cutoff_hz=50.0)
PLANT = JointPlant(0.5, actuator_lag_s=0.01, measurement_delay_s=0.005)
CHIRP = Chirp(0.5, 100.0, 30.0, 0.2)
EXTRA_DELAY_S = 0.005


# -- the sweep -----------------------------------------------------------------------------------


@pytest.mark.parametrize("sweep", ["logarithmic", "linear"])
def test_the_sweeps_instantaneous_frequency_follows_its_law(sweep: str) -> None:
    chirp = Chirp(1.0, 50.0, 10.0, 0.3, sweep)  # type: ignore[arg-type]
    samples = chirp.samples(1e-4)
    t = np.arange(len(samples)) * 1e-4
    rising = np.flatnonzero((samples[:-1] < 0) & (samples[1:] >= 0))  # one per cycle
    times = t[rising]
    measured = 1 / np.diff(times)
    expected = chirp.frequency_hz((times[:-1] + times[1:]) / 2)
    middle = (times[:-1] > 1.0) & (times[1:] < 9.0)
    assert np.allclose(measured[middle], expected[middle], rtol=0.01), (
        f"the {sweep} sweep's cycle-to-cycle frequency should follow f(t) within 1 %"
    )
    halfway = {"logarithmic": math.sqrt(1.0 * 50.0), "linear": (1.0 + 50.0) / 2}[sweep]
    assert chirp.frequency_hz(np.array([5.0]))[0] == pytest.approx(halfway)


def test_the_sweep_starts_and_ends_at_zero_and_peaks_at_its_amplitude() -> None:
    samples = CHIRP.samples(H)
    assert len(samples) == round(CHIRP.duration_s / H)
    assert abs(samples[0]) < 1e-12 and abs(samples[-1]) < 1e-3 * CHIRP.amplitude_nm
    middle = samples[len(samples) // 4 : 3 * len(samples) // 4]
    assert np.max(np.abs(samples)) <= CHIRP.amplitude_nm + 1e-12
    assert np.max(np.abs(middle)) == pytest.approx(CHIRP.amplitude_nm, rel=1e-3)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ((0.0, 10.0, 5.0, 0.1), "start_hz must be a frequency > 0 Hz, got 0.0"),
        ((5.0, 5.0, 5.0, 0.1), "stop_hz = 5.0 must be above start_hz = 5.0 Hz"),
        ((1.0, 10.0, 0.5, 0.1), "duration_s = 0.5 s must exceed twice the taper 0.5 s"),
        ((1.0, 10.0, 5.0, -1.0), "amplitude_nm must be > 0 N·m, got -1.0"),
    ],
)
def test_a_bad_sweep_is_a_lab_error_naming_the_value(
    arguments: tuple[float, ...], message: str
) -> None:
    with pytest.raises(LabError, match=message):
        Chirp(*arguments)  # type: ignore[arg-type]


# -- the estimator on a loop known exactly -------------------------------------------------------


def test_the_estimate_recovers_a_known_discrete_loop_through_its_excitation() -> None:
    # L(z) = 0.02 z / ((z − 1)(z − 0.95)) closed with unit feedback: u = S d, c = −T d
    numerator, denominator = np.array([0.0, 0.02, 0.0]), np.polymul([1, -1], [1, -0.95])
    d = Chirp(0.5, 100.0, 30.0, 1.0).samples(H)
    closed = np.polyadd(denominator, numerator)
    u = lfilter(denominator, closed, d)
    c = -lfilter(numerator, closed, d)
    y = lfilter([0.0, 1.0], [1.0, -0.5], u)  # any plant: only G = S_dy / S_du uses it
    record = ChirpRecord(H, d, u, c, y, 0.5, 100.0)
    estimate = estimate_loop(record, log_bands_hz(2.0, 100.0, 10))
    everywhere = estimate_loop(record, log_bands_hz(0.5, 100.0, 10))
    resolved_from_hz = MIN_BINS / (len(d) * H / 2)  # the default segment is half the record
    assert np.array_equal(everywhere.resolved, log_bands_hz(0.5, 100.0, 10) >= resolved_from_hz), (
        f"points resolve from {resolved_from_hz:.3g} Hz on"
    )
    z = np.exp(2j * math.pi * estimate.frequency_hz * H)
    truth = np.polyval(numerator, z) / np.polyval(denominator, z)
    error = estimate.open_loop / truth
    assert np.all(estimate.good), f"every point should be good: {estimate.coherence}"
    assert np.max(np.abs(20 * np.log10(np.abs(error)))) < 0.1, "gain within 0.1 dB"
    assert np.max(np.abs(np.degrees(np.angle(error)))) < 2.0, "phase within 2°"
    plant = z**-1 / (1 - 0.5 * z**-1)
    assert np.allclose(estimate.plant, plant, rtol=0.02), "G = S_dy / S_du"
    assert np.allclose(estimate.closed_loop, truth / (1 + truth), rtol=0.05), "T = −S_dc/S_dd"


def test_a_point_with_no_linear_relation_to_the_excitation_is_flagged() -> None:
    rng = np.random.default_rng(0)
    d = Chirp(0.5, 100.0, 30.0, 1.0).samples(H)
    noise = rng.normal(size=d.size)
    record = ChirpRecord(H, d, noise, noise, noise, 0.5, 100.0)
    estimate = estimate_loop(record, log_bands_hz(1.0, 100.0, 5))
    assert not np.any(estimate.good), f"noise unrelated to d: coherence {estimate.coherence}"


# -- on the real simulation ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def chirp_runs() -> tuple[ChirpRun, ChirpRun]:
    """The chirp on the joint, and again with EXTRA_DELAY_S more measurement delay."""
    delayed = JointPlant(0.5, 0.01, PLANT.measurement_delay_s + EXTRA_DELAY_S)
    return (
        run_chirp(PLANT, GAINS, OPTIONS, CHIRP, H),
        run_chirp(delayed, GAINS, OPTIONS, CHIRP, H),
    )


def loop_model(plant: JointPlant) -> LoopModel:
    return LoopModel(joint_model(plant, H), PidModel(GAINS, OPTIONS.derivative_cutoff_hz, H))


def test_the_chirp_stays_in_the_linear_regime(chirp_runs: tuple[ChirpRun, ChirpRun]) -> None:
    for run in chirp_runs:
        assert not run.result.diverged
        assert run.max_deviation_rad < 0.03, f"|q − q0| reached {run.max_deviation_rad:.3f} rad"


def test_the_chirp_estimate_matches_the_model_within_1_db_and_10_deg_where_coherent(
    chirp_runs: tuple[ChirpRun, ChirpRun],
) -> None:
    estimate = estimate_loop(chirp_runs[0].record, log_bands_hz(0.5, 100.0, 10))
    good = estimate.good
    assert np.count_nonzero(good) >= 15, f"only {np.count_nonzero(good)} good points"
    assert estimate.frequency_hz[good].max() > 90 and estimate.frequency_hz[good].min() < 2, (
        f"good points should span 2–90 Hz: {estimate.frequency_hz[good]}"
    )
    model = loop_model(PLANT).open_loop(2 * math.pi * estimate.frequency_hz[good])
    ratio = estimate.open_loop[good] / model
    gain_db, phase_deg = 20 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))
    worst = int(np.argmax(np.abs(phase_deg)))
    assert np.max(np.abs(gain_db)) < 1.0, f"gain errors {np.round(gain_db, 2)} dB"
    assert np.max(np.abs(phase_deg)) < 10.0, (
        f"phase error {phase_deg[worst]:.1f}° at {estimate.frequency_hz[good][worst]:.3g} Hz"
    )


def test_the_estimated_closed_loop_bandwidth_is_within_10_percent_of_the_models(
    chirp_runs: tuple[ChirpRun, ChirpRun],
) -> None:
    estimate = estimate_loop(chirp_runs[0].record, log_bands_hz(0.5, 100.0, 30))
    measured = estimate.closed_loop_bandwidth_hz(reference_db=0.0)  # Ki > 0: T(0) = 1
    model = loop_margins(loop_model(PLANT)).bandwidth_hz
    assert measured == pytest.approx(model, rel=0.10), (
        f"chirp bandwidth {measured:.3g} Hz vs the model's {model:.3g} Hz"
    )


def test_an_added_delay_lowers_the_measured_phase_by_omega_times_the_delay(
    chirp_runs: tuple[ChirpRun, ChirpRun],
) -> None:
    frequencies = log_bands_hz(2.0, 100.0, 10)
    before, after = (estimate_loop(run.record, frequencies) for run in chirp_runs)
    both = before.good & after.good
    assert np.count_nonzero(both) >= 10, "enough points good in both runs"
    drop_deg = np.degrees(np.angle(after.open_loop[both] / before.open_loop[both]))
    expected_deg = -np.degrees(2 * math.pi * before.frequency_hz[both] * EXTRA_DELAY_S)
    # wrap the difference of the two into ±180° before comparing
    error = (drop_deg - expected_deg + 180) % 360 - 180
    assert np.max(np.abs(error)) < 3.0, (
        f"phase drop vs −ω·{EXTRA_DELAY_S * 1e3:g} ms: errors {np.round(error, 1)}°"
    )
    assert np.allclose(np.abs(after.open_loop[both]), np.abs(before.open_loop[both]), rtol=0.1), (
        "a pure delay leaves the gain alone"
    )


def test_the_loop_hides_the_arms_resonance_from_the_chirp(
    chirp_runs: tuple[ChirpRun, ChirpRun],
) -> None:
    jm = joint_model(PLANT, H)
    resonance_hz = math.sqrt(jm.stiffness_nm_rad / jm.inertia_kg_m2) / (2 * math.pi)
    estimate = estimate_loop(chirp_runs[0].record, np.array([resonance_hz, 5.0]))
    sensitivity_db = 20 * np.log10(np.abs(estimate.sensitivity))
    assert sensitivity_db[0] < -20, f"|S| at the resonance {sensitivity_db[0]:.1f} dB"
    assert not estimate.good[0] and estimate.good[1], (
        f"the resonance point (coherence {estimate.coherence[0]:.2f}) should be flagged, "
        f"5 Hz ({estimate.coherence[1]:.3f}) not"
    )


def test_at_100_hz_the_sweep_moves_the_arm_by_less_than_a_microradian(
    chirp_runs: tuple[ChirpRun, ChirpRun],
) -> None:
    estimate = estimate_loop(chirp_runs[0].record, np.array([95.0]))
    motion_rad = abs(estimate.plant[0] * estimate.sensitivity[0]) * CHIRP.amplitude_nm
    assert motion_rad < 1e-6, f"|G S| a = {motion_rad:.2e} rad at {estimate.frequency_hz[0]:.3g} Hz"


def test_a_fast_linear_sweep_is_coherent_and_wrong_at_low_frequency_and_flagged_by_its_dwell() -> (
    None
):
    fast = Chirp(2.0, 100.0, 10.0, 0.2, "linear")
    run = run_chirp(PLANT, GAINS, OPTIONS, fast, H)
    estimate = estimate_loop(run.record, np.array([4.0, 20.0]))
    model = loop_model(PLANT).open_loop(2 * math.pi * estimate.frequency_hz)
    phase_error = np.degrees(np.angle(estimate.open_loop / model))
    assert estimate.coherence[0] > 0.95 and abs(phase_error[0]) > 10.0, (
        f"4 Hz: coherence {estimate.coherence[0]:.3f}, phase error {phase_error[0]:.1f}°"
    )
    assert estimate.dwell_cycles is not None and estimate.dwell_cycles[0] < 1.0
    assert not estimate.good[0] and estimate.good[1], "flagged at 4 Hz, good at 20 Hz"
    assert abs(phase_error[1]) < 2.0, f"20 Hz phase error {phase_error[1]:.1f}°"


def test_the_dwell_is_the_same_for_every_band_of_a_log_sweep_and_grows_with_f_squared_linear() -> (
    None
):
    f = np.array([1.0, 10.0])
    log = Chirp(0.2, 100.0, 60.0, 0.1).dwell_cycles(f) / f  # seconds in ±5 %
    assert log == pytest.approx([60 * math.log(1.05 / 0.95) / math.log(500)] * 2)
    assert log[0] == pytest.approx(0.97, abs=0.01), "about 1 s: the narrative's number"
    linear = Chirp(0.2, 100.0, 60.0, 0.1, "linear").dwell_cycles(f)
    assert linear == pytest.approx(60 * 0.1 * f**2 / 99.8)
