"""A clamped value is written back once the student pauses — but only by the newest value's
timer: one that fired just as a newer keystroke replaced it (and waited for the lock) must not
write back, even when the newer value clamps to the same number (typing 1500 into a 50 … 3000
box sends 1 and 15, both kept at 50; a stale write-back put 50 in the box after 1500)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import viser

from lab.parameters import param_specs
from lab.server.widgets import ParamControls
from lessons import LESSONS


@pytest.fixture
def controls() -> Iterator[ParamControls]:
    server = viser.ViserServer(port=0, verbose=False)
    lesson = LESSONS["impedance_admittance"]
    specs = tuple(s for s in param_specs(lesson.params_type) if s.name == "stiffness_x_n_m")
    values = {"stiffness_x_n_m": lesson.default_params().stiffness_x_n_m}
    made = ParamControls(server.gui, specs, values, lambda name, value: None)
    yield made
    made.close()
    server.stop()


def test_a_replaced_timer_that_fires_late_writes_nothing_back(controls) -> None:
    name = "stiffness_x_n_m"
    handle = controls.handles[name]
    assert controls.receive(name, 1.0) == 50.0
    stale = controls._timers[name]
    assert controls.receive(name, 15.0) == 50.0  # a newer timer, the same clamped value
    newer = controls._timers[name]
    assert newer is not stale
    stale.cancel()
    label = handle.label
    controls._correct(name, 50.0, stale)  # what the stale timer's thread would now do
    assert controls._timers.get(name) is newer, "the newer timer is still due"
    assert handle.label == label, "nothing was written back"
    newer.cancel()
    controls._correct(name, 50.0, newer)  # the newest timer writes back, and says why
    assert handle.value == 50.0 and "kept within" in handle.label
