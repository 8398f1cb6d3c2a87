"""The example notebook runs headless, and what it shows holds against MuJoCo and a closed form."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq

nbclient = pytest.importorskip("nbclient")
nbformat = pytest.importorskip("nbformat")
pytest.importorskip("ipykernel")

NOTEBOOK = Path(__file__).resolve().parent.parent / "docs" / "notebook.ipynb"


@pytest.fixture(scope="module")
def executed() -> object:
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3").execute()
    return notebook


def _outputs(notebook: object, index: int) -> list[dict]:
    code_cells = [cell for cell in notebook.cells if cell.cell_type == "code"]  # type: ignore[attr-defined]
    return list(code_cells[index].outputs)


def test_a_run_as_the_last_line_of_a_cell_shows_its_report_metrics_and_challenges(
    executed: object,
) -> None:
    (shown,) = [
        o for o in _outputs(executed, 0) if o.output_type in ("display_data", "execute_result")
    ]
    png = base64.b64decode(shown["data"]["image/png"])
    assert png.startswith(b"\x89PNG"), "the report as an image"
    html = shown["data"]["text/html"]
    for key in ("steady_state_error_rad", "overshoot_pct", "settling_time_s"):
        assert key in html, f"the metric {key} in the table"
    from lessons.pid_terms import LESSON

    for challenge in LESSON.challenges:
        assert challenge.title in html, f"the challenge {challenge.title!r} and its verdict"


def _gravity_torque_nm(q_rad: float) -> float:
    """g(q) of the joint, by MuJoCo's inverse dynamics at rest."""
    from lessons.pid_terms import LESSON

    model = LESSON.load_model()
    data = mujoco.MjData(model)
    data.qpos[:] = q_rad
    mujoco.mj_forward(model, data)
    return float(data.qfrc_bias[0])


def test_the_notebooks_integral_term_removes_the_sag_the_closed_form_predicts(
    executed: object,
) -> None:
    from lessons.pid_terms import Params

    text = "".join(o.get("text", "") for o in _outputs(executed, 1))
    errors = {
        float(ki): float(e)
        for ki, e in re.findall(r"Ki =\s+([\d.]+) .*?steady-state error ([+-][\d.]+) rad", text)
    }
    assert set(errors) == {0.0, 20.0, 50.0}, text
    # P only: at rest Kp·e = g(q) with q = q_ref − e (the sag the notebook's text states).
    target, kp = Params().target_rad, 40.0
    sag = brentq(lambda e: kp * e - _gravity_torque_nm(target - e), 0.0, 1.0)
    assert errors[0.0] == pytest.approx(sag, rel=0.02, abs=2e-4), f"P-only sag {sag:.4f} rad"
    assert abs(errors[50.0]) < 0.05 * abs(errors[0.0]), "the integral term removes it"
    assert np.all(np.isfinite(list(errors.values())))
