"""``lab.tuning`` as a package: tuning on the joint stays pure (no python-control, no pyplot)."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

PURE_TUNING = textwrap.dedent(
    """
    import json, sys
    from lab.tuning import JointPlant, relay_experiment, ziegler_nichols, fit_fopdt
    result = relay_experiment(JointPlant(0.5), 0.05, duration_s=20.0)
    ziegler_nichols(result.ku, result.tu)
    print(json.dumps(sorted(m for m in sys.modules
                            if m in ("control", "matplotlib.pyplot", "viser"))))
    """
)


def test_tuning_on_the_joint_never_imports_python_control_or_pyplot() -> None:
    completed = subprocess.run(
        [sys.executable, "-c", PURE_TUNING], capture_output=True, text=True, timeout=60
    )
    assert completed.returncode == 0, f"the relay on the joint failed:\n{completed.stderr}"
    loaded = json.loads(completed.stdout.strip().splitlines()[-1])
    assert loaded == [], (
        f"lab.tuning must stay pure for the lessons (python-control loads pyplot); it loaded {loaded}"
    )
