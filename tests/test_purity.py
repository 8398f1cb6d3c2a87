"""The pure layers never pull in viser or pyplot: every lesson and each of its parts, imported,
run and drawn in a fresh interpreter."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

PURE_IMPORTS = textwrap.dedent(
    """
    import importlib, json, pkgutil, sys

    for name in ("lab", "lab.sim", "lab.controllers", "lab.analysis", "lab.plots", "lab.lesson",
                 "lab.parameters", "lab.links", "lab.cli", "lessons"):
        importlib.import_module(name)
    import lessons
    lesson_modules = [m.name for m in pkgutil.walk_packages(lessons.__path__, "lessons.")]
    for name in lesson_modules:
        importlib.import_module(name)

    from lab.lesson import run_lesson
    from lab.plots import figure_to_png, new_figure
    for lesson in lessons.LESSONS.values():
        run = run_lesson(lesson, lesson.default_params(), duration_s=0.2)
        figure = new_figure()
        lesson.draw_report(figure, run)
        png = figure_to_png(figure)

    print(json.dumps({
        "lesson_modules": lesson_modules,
        "png_bytes": len(png),
        "forbidden": sorted(m for m in sys.modules
                            if m == "viser" or m.startswith("viser.")
                            or m == "matplotlib.pyplot" or m.startswith("lab.server")),
    }))
    """
)


def test_the_pure_layers_and_every_lesson_never_import_viser_or_pyplot() -> None:
    completed = subprocess.run(
        [sys.executable, "-c", PURE_IMPORTS], capture_output=True, text=True, timeout=60
    )
    assert completed.returncode == 0, (
        f"importing and running the lessons failed:\n{completed.stderr}"
    )
    report = json.loads(completed.stdout.strip().splitlines()[-1])
    assert "lessons.pid_terms" in report["lesson_modules"], f"found {report['lesson_modules']}"
    assert "lessons.impedance_admittance.report" in report["lesson_modules"], (
        f"each part of a lesson package is imported too: found {report['lesson_modules']}"
    )
    assert report["png_bytes"] > 1000, "the report should have been drawn and encoded"
    assert report["forbidden"] == [], (
        f"lab (except lab.server) and the lessons must stay pure, but loaded {report['forbidden']}"
    )
