"""The Push button's declared parameters, the push it starts and what a divergence blames."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from lab.errors import LabError
from lab.parameters import coerce_value, param_specs
from lab.pushes import PLANE_XZ_DIRECTIONS, SPACE_DIRECTIONS, JointPush, SitePush
from lab.server.push import LivePush
from lessons import LESSONS


class _Handle:
    def __init__(self, value: Any) -> None:
        self.value = value
        self.label = ""

    def on_update(self, callback: Any) -> None:
        self.callback = callback


class _Gui:
    """Just enough of viser's GuiApi to build the push's widgets off-line."""

    def add_slider(self, label: str, **kwargs: Any) -> _Handle:
        return _Handle(kwargs["initial_value"])

    def add_dropdown(self, label: str, **kwargs: Any) -> _Handle:
        return _Handle(kwargs["initial_value"])

    def add_checkbox(self, label: str, **kwargs: Any) -> _Handle:
        return _Handle(kwargs["initial_value"])


def test_a_joint_push_declares_its_torque_with_range_and_unit() -> None:
    (spec,) = param_specs(JointPush().params_type)
    assert (spec.name, spec.low, spec.high, spec.unit) == ("torque_nm", -20.0, 20.0, "N·m")
    assert coerce_value(spec, 1e9) == 20.0 and coerce_value(spec, "20") is None


def test_a_site_push_offers_the_declared_directions_and_acts_along_them() -> None:
    planar, spatial = SitePush(), SitePush(directions=SPACE_DIRECTIONS)
    assert planar.axes == (True, False, True) and spatial.axes == (True, True, True)
    options = {s.name: s for s in param_specs(spatial.params_type)}["direction"].options
    assert "+y (left)" in options and "+y (left)" not in dict(PLANE_XZ_DIRECTIONS)
    params = dataclasses.replace(spatial.params_type(), force_n=30.0, direction="−y (right)")
    np.testing.assert_allclose(spatial.disturbance(params, 1.0).force_n, (0.0, -30.0, 0.0))


def test_a_push_declaration_is_checked() -> None:
    with pytest.raises(LabError, match="unit vector"):
        SitePush(directions=(("up", (0.0, 0.0, 2.0)),))
    with pytest.raises(LabError, match="outside"):
        JointPush(default_nm=50.0)


def test_a_divergence_right_after_a_push_blames_the_push_not_the_gains() -> None:
    lesson = LESSONS["pid_terms"]
    model = lesson.load_model()
    simulation = lesson.build_simulation(model, lesson.default_params())
    push = LivePush(_Gui(), lesson, model)  # type: ignore[arg-type]
    assert push.blame(simulation) is None, "no push yet: the gains are to blame"
    push.fire(simulation)
    simulation.run(0.1)
    assert "push of 5 N·m for 150 ms" in (push.blame(simulation) or "")
    simulation.run(1.0)
    assert push.blame(simulation) is None, "long after the push, the push is not to blame"


def test_pushes_replace_each_other_so_their_sum_never_exceeds_one_push() -> None:
    lesson = LESSONS["pid_terms"]
    model = lesson.load_model()
    simulation = lesson.build_simulation(model, lesson.default_params())
    push = LivePush(_Gui(), lesson, model)  # type: ignore[arg-type]
    for _ in range(10):
        push.fire(simulation)
    assert len(simulation.live_disturbances) == 1
    simulation.step()
    assert abs(simulation.recorder.trace().tau_external[-1, 0]) == pytest.approx(5.0)
