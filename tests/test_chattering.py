"""chattering(): the power above a frequency, against the mean square of known sines."""

from __future__ import annotations

import numpy as np
import pytest

from lab.analysis.chattering import chattering
from lab.errors import LabError

H = 0.001  # [s]
T = np.arange(2000) * H  # 2 s at 1 kHz


def sine(amplitude: float, frequency_hz: float) -> np.ndarray:
    return amplitude * np.sin(2 * np.pi * frequency_hz * T + 0.3)


def test_a_sine_above_the_cutoff_has_the_power_of_half_its_amplitude_squared() -> None:
    power = float(chattering(sine(2.0, 50.0), H, above_hz=20.0))
    assert power == pytest.approx(2.0**2 / 2, rel=1e-6), f"a 2 N·m sine at 50 Hz: {power}"


def test_a_large_slow_torque_below_the_cutoff_hardly_counts() -> None:
    # 10 N·m at 5.3 Hz (not a whole number of periods) on an offset and a slow drift: the window
    # keeps its leakage above 20 Hz a billionth of its own power (50 N²·m²).
    slow = 3.0 + 0.5 * T + sine(10.0, 5.3)
    power = float(chattering(slow, H, above_hz=20.0))
    assert power < 1e-6, f"a slow torque should carry ~no power above 20 Hz, got {power:.3g}"
    with_chatter = float(chattering(slow + sine(0.1, 200.0), H, above_hz=20.0))
    assert with_chatter == pytest.approx(0.1**2 / 2, rel=1e-3)


def test_each_column_is_measured_on_its_own() -> None:
    power = chattering(
        np.column_stack([sine(2.0, 50.0), sine(1.0, 123.0), sine(5.0, 3.0)]), H, 20.0
    )
    assert power.shape == (3,)
    np.testing.assert_allclose(power[:2], [2.0, 0.5], rtol=1e-6)
    assert power[2] < 1e-6


@pytest.mark.parametrize(
    ("tau", "dt_s", "above_hz", "message"),
    [
        (np.zeros(3), H, 20.0, r"tau must have shape \(N,\) or \(N, n\) with N >= 4, got \(3,\)"),
        (np.zeros(100), 0.0, 20.0, "dt_s must be > 0 s, got 0.0"),
        (np.zeros(100), H, 500.0, r"above_hz must lie in \[0, 500\) Hz, got 500.0"),
    ],
)
def test_chattering_rejects_bad_input_naming_it(
    tau: np.ndarray, dt_s: float, above_hz: float, message: str
) -> None:
    with pytest.raises(LabError, match=message):
        chattering(tau, dt_s, above_hz)
