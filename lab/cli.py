"""``robot-lab``: serve the lab, list lessons, run a lesson headless.

    robot-lab serve [--lesson NAME] [--host 127.0.0.1] [--port 8080] [--allow-origin ORIGIN ...]
                    [--token TOKEN] [--max-sessions N]
    robot-lab lessons
    robot-lab run LESSON [--set NAME=VALUE ...] [--duration SECONDS] [--json] [--plot FILE.png]

Bad input (an unknown command, lesson or parameter, a value that does not parse or is out of
range, a host or port the lab cannot listen on, a plot path it cannot write) exits with code 2
and one line naming the value and what was expected; never a traceback, never argparse's usage
block.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

# Small linear algebra has a long latency tail when OpenBLAS threads fight the simulation
# threads for 2 cores (14-state LQR p75: 8 ms, 0.35 ms with one thread); must be set before numpy
# is imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# Nothing in the lab renders with MuJoCo's OpenGL; without this `import mujoco` loads glfw, which
# runs a Python subprocess per candidate library (~50 ms) in every process, the render one too.
os.environ.setdefault("MUJOCO_GL", "disable")
from collections.abc import Sequence
from typing import Any, NoReturn

from lab.errors import LabError, ParameterError
from lab.parameters import param_specs, params_as_dict, parse_value, spec_named

EXIT_BAD_INPUT = 2
#: File types ``--plot`` can write (matplotlib's Agg canvas), by extension.
PLOT_TYPES = (".png", ".svg", ".pdf", ".jpg", ".jpeg", ".webp", ".tif", ".tiff", ".eps", ".ps")
#: Runs of at least this much simulated time [s] (about a second of wall time) show progress.
PROGRESS_FROM_S = 30.0


def _print_progress(fraction: float) -> None:
    print(f"\rrunning… {100 * fraction:3.0f} %", end="", file=sys.stderr, flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except LabError as error:
        print(f"robot-lab: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # e.g. `robot-lab run lqr | head`: the reader left; not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (its usage block helps nobody find the problem)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _port(text: str) -> int:
    """A ``--port`` value: an integer 0 … 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a port number; valid: 0 … 65535"
        ) from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a TCP port; valid: 0 … 65535")
    return port


def _origin(text: str) -> str:
    """An ``--allow-origin`` value, e.g. ``https://lab.example.edu``."""
    from lab.server.origin import parse_origin

    try:
        return parse_origin(text)
    except LabError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _token(text: str) -> str:
    """A ``--token`` value (checked without repeating it: it is a secret)."""
    from lab.server.access_token import check_token

    try:
        return check_token(text)
    except LabError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _max_sessions(text: str) -> int:
    """A ``--max-sessions`` value: a whole number ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--max-sessions {text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"--max-sessions {value}: at least 1 tab must fit")
    return value


def _build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="robot-lab", description="Robot Control Lab")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    serve = commands.add_parser("serve", help="start the lab in the browser")
    serve.add_argument("--lesson", default=None, help="lesson to open first (default: pid_terms)")
    serve.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default: 127.0.0.1, this machine only)",
    )
    serve.add_argument(
        "--port", type=_port, default=8080, help="port (default: 8080; 0 = any free port)"
    )
    serve.add_argument(
        "--allow-origin",
        dest="allowed_origins",
        action="append",
        default=[],
        type=_origin,
        metavar="ORIGIN",
        help="also accept pages from ORIGIN (repeatable), e.g. a proxy: "
        "--allow-origin https://lab.example.edu (the lab's own address is always accepted)",
    )
    serve.add_argument(
        "--token",
        default=None,
        type=_token,
        help="the secret a link must carry (?token=…); a lab on a non-loopback --host gets a "
        "random one unless given",
    )
    serve.add_argument(
        "--max-sessions",
        type=_max_sessions,
        default=None,
        metavar="N",
        help="tabs with a live arm at once (default: 20); the next is told the lab is full",
    )
    serve.add_argument(
        "--present",
        action="store_true",
        help="classroom: prints a presenter link (--token, or a random one) and a follower "
        "link; followers see the presenter's arm read-only until they press 'Try it myself'",
    )
    serve.set_defaults(handler=_serve)

    listing = commands.add_parser("lessons", help="list the lessons")
    listing.set_defaults(handler=_list_lessons)

    run = commands.add_parser("run", help="run a lesson headless and print its metrics")
    run.add_argument("lesson", help="lesson name (see `robot-lab lessons`)")
    run.add_argument(
        "--set",
        dest="assignments",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter (repeatable), e.g. --set kp=40 --set gravity_compensation=true",
    )
    run.add_argument(
        "--duration", type=str, default=None, metavar="SECONDS", help="simulated time [s]"
    )
    run.add_argument("--json", action="store_true", help="print one JSON object")
    run.add_argument("--plot", default=None, metavar="FILE.png", help="write the report figure")
    run.add_argument(
        "--list-params", action="store_true", help="list the lesson's parameters and exit"
    )
    run.set_defaults(handler=_run)
    return parser


def _list_lessons(args: argparse.Namespace) -> int:
    from lessons import LESSONS

    width = max(len(name) for name in LESSONS)
    for name, lesson in LESSONS.items():
        print(f"{name:<{width}}  {lesson.title}: {lesson.summary}")
    return 0


def _parse_assignments(params_type: type, assignments: Sequence[str]) -> dict[str, Any]:
    values: dict[str, Any] = {}
    for assignment in assignments:
        name, separator, text = assignment.partition("=")
        if not separator or not name:
            raise ParameterError(f"--set {assignment!r}: expected NAME=VALUE, e.g. --set kp=40")
        try:
            spec = spec_named(params_type, name.strip())
        except ParameterError as error:
            raise ParameterError(f"--set {assignment}: {error}") from None
        values[name.strip()] = parse_value(spec, text.strip())
    return values


def _parse_duration(text: str | None) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"--duration {text}: not a number; valid: 0.05 … 600 s") from None
    if not (math.isfinite(value) and 0.05 <= value <= 600):
        raise ParameterError(f"--duration {text}: out of range; valid: 0.05 … 600 s")
    return value


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from lab.lesson import run_lesson
    from lessons import get_lesson

    lesson = get_lesson(args.lesson)
    if args.list_params:
        for spec in param_specs(lesson.params_type):
            print(f"{spec.name:<28} default {spec.default!s:<8} {spec.range_text:<28} {spec.help}")
        return 0
    values = {
        **dict(lesson.headless_defaults),
        **_parse_assignments(lesson.params_type, args.assignments),
    }
    params = dataclasses.replace(lesson.default_params(), **values)
    duration_s = _parse_duration(args.duration)
    if args.plot:
        _check_plot_path(args.plot)  # before the run, which can take a while
    simulated_s = duration_s if duration_s is not None else lesson.duration_for(params)
    from lab.lesson import measure_reports_progress

    slow = simulated_s >= PROGRESS_FROM_S or (
        bool(lesson.headless_defaults) and measure_reports_progress(lesson.measure)
    )
    progress = _print_progress if slow else None
    run = run_lesson(lesson, params, duration_s, progress=progress)
    if progress is not None:
        print(file=sys.stderr)
    if args.plot:
        _write_plot(lesson, run, args.plot)
    if args.json:
        print(
            json.dumps({"lesson": lesson.name, "params": params_as_dict(params), **run.as_json()})
        )
    else:
        _print_table(lesson.title, run)
    return 0


def _check_plot_path(path: str) -> None:
    """A ``--plot`` path must name a file, of a type the figure can be written as, in a folder
    that exists (matplotlib would silently write ``DIR.png`` for a folder ``DIR``)."""
    if os.path.isdir(path):
        raise LabError(
            f"--plot {path}: is a folder; give a file name, e.g. --plot {path}/report.png"
        )
    extension = os.path.splitext(path)[1].lower()
    if extension not in PLOT_TYPES:
        raise LabError(
            f"--plot {path}: unknown file type {extension or '(none)'}; end the name with .png "
            f"(or {', '.join(PLOT_TYPES[1:])})"
        )
    folder = os.path.dirname(path) or "."
    if not os.path.isdir(folder):
        raise LabError(f"--plot {path}: the folder {folder} does not exist")


def _write_plot(lesson: Any, run: Any, path: str) -> None:
    from lab.plots.render import new_figure, save_figure

    figure = new_figure()
    lesson.draw_report(figure, run)
    try:
        save_figure(figure, path)
    except (OSError, ValueError) as error:
        raise LabError(f"--plot {path}: could not write the figure: {error}") from None


def _print_table(title: str, run: Any) -> None:
    summary = run.as_json()
    print(title)
    if run.diverged:
        print(
            f"  DIVERGED: {summary['divergence_reason']} at t = {run.result.divergence.time_s:.3f} s"
        )
    for key, value in summary.items():
        if key in ("challenges", "diverged", "divergence_reason"):
            continue
        _print_entry(key, value, indent=2)
    print("Challenges")
    for challenge in run.challenges:
        mark = "PASS" if challenge.passed else "fail"
        print(f"  [{mark}] {challenge.title}: {challenge.spec}")


def _print_entry(key: str, value: Any, indent: int) -> None:
    """One metric; a nested table (a comparison per controller, a rule's metrics) as indented
    rows, a list of records (chirp points) as one row per record."""
    pad = " " * indent
    if isinstance(value, dict) and value:
        print(f"{pad}{key}")
        for inner_key, inner in value.items():
            _print_entry(str(inner_key), inner, indent + 2)
    elif isinstance(value, list) and value and all(isinstance(item, dict) for item in value):
        print(f"{pad}{key}")
        for item in value:
            fields = "  ".join(f"{name} {_format_value(v)}" for name, v in item.items())
            print(f"{pad}  {fields}")
    else:
        print(f"{pad}{key:<{max(28 - indent, 1)}} {_format_value(value)}")


def _format_value(value: Any) -> str:
    """Numbers to 4 significant digits, also inside lists (gains, poles); None as a dash."""
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_format_value(item) for item in value) + "]"
    return str(value)


def _serve(args: argparse.Namespace) -> int:
    from lab.server.app import DEFAULT_MAX_SESSIONS, serve

    serve(
        lesson_name=args.lesson,
        host=args.host,
        port=args.port,
        allowed_origins=tuple(args.allowed_origins),
        token=args.token,
        max_sessions=args.max_sessions if args.max_sessions is not None else DEFAULT_MAX_SESSIONS,
        present=args.present,
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
