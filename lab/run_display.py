"""A lesson run as a notebook shows it: its report figure, its metrics and its challenges.

``run_lesson(LESSON, params)`` as the last line of a notebook cell shows the run through
:meth:`~lab.lesson.LessonRun._repr_png_` and :meth:`~lab.lesson.LessonRun._repr_html_`, which
call :func:`report_png` and :func:`run_html`. Nothing here imports IPython or pyplot: a notebook
finds the ``_repr_*`` methods by name.

A run does not carry its lesson, so the report is drawn by the registered lesson whose
``Params`` type the run's parameters have (each lesson has its own). A run of a lesson that is
not registered (one written in the notebook) shows its table without a figure.
"""

from __future__ import annotations

import base64
import html
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lab.lesson import Lesson, LessonRun

#: The keys of ``LessonRun.as_json()`` that the table shows in its own rows, not as metrics.
_OUTCOME_KEYS = ("challenges", "diverged", "divergence_reason")


def lesson_of(run: LessonRun[Any, Any]) -> Lesson[Any, Any] | None:
    """The registered lesson whose parameters ``run`` ran with, or None."""
    from lessons import LESSONS  # the registry is read only when a run is shown

    for lesson in LESSONS.values():
        if lesson.params_type is type(run.params):
            return lesson
    return None


def report_png(run: LessonRun[Any, Any]) -> bytes | None:
    """The lesson's report of ``run`` as PNG bytes (800 × 500 px, see
    :data:`lab.plots.render.REPORT_SIZE_IN`), or None if its lesson is not registered."""
    lesson = lesson_of(run)
    if lesson is None:
        return None
    from lab.plots.render import figure_to_png, new_figure

    figure = new_figure()
    lesson.draw_report(figure, run)
    return figure_to_png(figure)


def run_html(run: LessonRun[Any, Any], png: bytes | None = None) -> str:
    """An HTML fragment: the report inline (``png``, drawn here if not given), the run's
    metrics (the keys of ``robot-lab run --json``, nested ones with dots) and each challenge
    with PASS or fail."""
    png = report_png(run) if png is None else png
    lesson = lesson_of(run)
    title = lesson.title if lesson is not None else type(run.params).__qualname__
    parts = [f'<div class="robot-lab-run"><h4>{html.escape(title)}</h4>']
    if png is not None:
        data = base64.b64encode(png).decode("ascii")
        alt = html.escape(f"Report of {title}", quote=True)
        parts.append(f'<img src="data:image/png;base64,{data}" alt="{alt}"/>')
    divergence = run.result.divergence
    if divergence is not None:
        parts.append(
            f"<p><b>DIVERGED</b>: {html.escape(divergence.reason)} "
            f"at t = {divergence.time_s:.3f} s</p>"
        )
    parts.append(_metrics_table(run))
    parts.append(_challenges_table(run))
    parts.append("</div>")
    return "\n".join(parts)


def _metrics_table(run: LessonRun[Any, Any]) -> str:
    summary = {k: v for k, v in run.as_json().items() if k not in _OUTCOME_KEYS}
    rows = [
        f"<tr><td><code>{html.escape(key)}</code></td><td>{html.escape(_value_text(value))}</td>"
        "</tr>"
        for key, value in _dotted(summary)
    ]
    return (
        '<table class="robot-lab-metrics"><thead><tr><th>Metric</th><th>Value</th></tr>'
        f"</thead><tbody>{''.join(rows)}</tbody></table>"
    )


def _challenges_table(run: LessonRun[Any, Any]) -> str:
    rows = [
        f"<tr><td>{'PASS' if c.passed else 'fail'}</td><td>{html.escape(c.title)}</td>"
        f"<td>{html.escape(c.spec)}</td></tr>"
        for c in run.challenges
    ]
    return (
        '<table class="robot-lab-challenges"><thead><tr><th>Result</th><th>Challenge</th>'
        f"<th>Goal</th></tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )


def _dotted(value: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """(key, value) rows of a JSON object; a nested object's keys joined with dots, as
    :func:`lab.results.json_value` reads them."""
    rows: list[tuple[str, Any]] = []
    for key, item in value.items():
        if isinstance(item, dict) and item:
            rows.extend(_dotted(item, f"{prefix}{key}."))
        else:
            rows.append((f"{prefix}{key}", item))
    return rows


def _value_text(value: Any) -> str:
    """Numbers to 4 significant digits, also inside lists; null as a dash."""
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return "[" + ", ".join(_value_text(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_value_text(v)}" for k, v in value.items()) + "}"
    return str(value)
