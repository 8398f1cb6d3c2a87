"""What a lesson is: a declaration the server, the CLI and the tests all read.

A lesson module defines a frozen ``Params`` dataclass (see :mod:`lab.parameters`) and pure
functions, and exposes them as one :class:`Lesson`. Nothing here imports viser or pyplot.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Generic, TypeVar

import mujoco
import numpy as np
from matplotlib.figure import Figure

from lab.errors import LabError
from lab.parameters import ParamSpec, spec_named
from lab.pushes import JointPush, LessonPush
from lab.results import flattened, json_value, to_json
from lab.sim.assets import load_model
from lab.sim.simulation import ProgressCallback, Simulation, SimulationResult

P = TypeVar("P")
M = TypeVar("M")

#: The step-response keys every lesson's JSON carries for its main joint, each the
#: :class:`~lab.analysis.step_metrics.StepMetrics` attribute it is read from (angles in rad,
#: torque in N·m; ``settled`` says whether the run ended settled, so that the values read from its
#: end are final). The one place these names are declared: see :func:`joint_step_keys`.
STEP_METRIC_KEYS: Mapping[str, str] = MappingProxyType(
    {
        "rise_time_s": "rise_time_s",
        "overshoot_pct": "overshoot_pct",
        "settling_time_s": "settling_time_s",
        "steady_state_error_rad": "steady_state_error",
        "settled": "settled",
        "peak_torque_nm": "peak_abs_input",
        "iae": "iae",
    }
)


def joint_step_keys(**more_keys: str) -> Mapping[str, Any]:
    """Field metadata for a ``Metrics`` field holding the main joint's
    :class:`~lab.analysis.step_metrics.StepMetrics`: it is written into the JSON under
    :data:`STEP_METRIC_KEYS` and ``more_keys`` (JSON key → attribute, e.g.
    ``final_angle_rad="final_value"``)::

        step: StepMetrics = field(metadata=joint_step_keys())

    Use ``StepMetrics.not_measured()`` for a run that diverged or never stepped: its keys are
    then null."""
    return flattened({**STEP_METRIC_KEYS, **more_keys})


@dataclass(frozen=True)
class Challenge(Generic[P, M]):
    """A numeric goal checked on the simulation.

    Attributes:
        name: Key in the JSON output (snake_case).
        title: What the student sees.
        spec: The numeric specification in words, e.g. "overshoot < 5 % and settling < 0.5 s".
        check: ``check(params, metrics) -> bool``; conditions on the scenario go here too.
    """

    name: str
    title: str
    spec: str
    check: Callable[[P, M], bool]


@dataclass(frozen=True)
class ChallengeResult:
    """One challenge's outcome on one run."""

    name: str
    title: str
    spec: str
    passed: bool


@dataclass(frozen=True)
class LessonRun(Generic[P, M]):
    """Everything a headless run of a lesson produced.

    Attributes:
        params: The parameters it ran with.
        result: The simulation's trace and divergence outcome.
        metrics: The lesson's typed metrics.
        challenges: Each challenge's outcome (all failed if the run diverged).
    """

    params: P
    result: SimulationResult
    metrics: M
    challenges: tuple[ChallengeResult, ...]

    @property
    def diverged(self) -> bool:
        return self.result.diverged

    def as_json(self) -> dict[str, Any]:
        """The metrics (see :func:`lab.results.to_json`), ``challenges`` (name → passed),
        ``diverged`` and ``divergence_reason``, JSON-ready (NaN → null)."""
        divergence = self.result.divergence
        return {
            **to_json(self.metrics),
            "challenges": {challenge.name: challenge.passed for challenge in self.challenges},
            "diverged": self.diverged,
            "divergence_reason": None if divergence is None else divergence.reason,
        }

    def _repr_png_(self) -> bytes | None:
        """The report figure as PNG bytes (800 × 500 px): how a notebook shows a run."""
        from lab.run_display import report_png

        return report_png(self)

    def _repr_html_(self) -> str:
        """The report inline, the metrics and each challenge's verdict, as HTML."""
        from lab.run_display import run_html

        return run_html(self)

    def _repr_mimebundle_(self, include: Any = None, exclude: Any = None) -> dict[str, bytes | str]:
        """Both forms from one drawing of the report (a notebook asks for every form)."""
        from lab.run_display import report_png, run_html

        png = report_png(self)
        bundle: dict[str, bytes | str] = {"text/html": run_html(self, png)}
        if png is not None:
            bundle["image/png"] = png
        return bundle


@dataclass(frozen=True)
class ExperimentResult:
    """What one run of an experiment produced.

    Attributes:
        summary: JSON-ready numbers (e.g. ``{"ku": 1.31, "tu_s": 1.37}``), shown and exported.
        markdown: A few sentences for the student: what was measured and what it means.
        data: Anything picklable the experiment's ``draw`` needs (traces, fits).
    """

    summary: dict[str, Any]
    markdown: str
    data: Any = None


@dataclass(frozen=True)
class Experiment(Generic[P]):
    """A longer experiment a student starts with one button (a relay test, a gain search).

    It runs headless on the current parameters — in the server's render process, with a
    progress bar — and its figure is drawn by ``draw``.

    Attributes:
        name: Key (snake_case).
        title: Button and heading text.
        description: Markdown shown above the button: what the experiment does.
        run: ``(params, progress) -> ExperimentResult``; ``progress(fraction)`` 0–1.
        draw: ``(figure, result) -> None``.
    """

    name: str
    title: str
    description: str
    run: Callable[[P, ProgressCallback], ExperimentResult]
    draw: Callable[[Figure, ExperimentResult], None]


#: The buttons every live tab has (a :class:`LiveAction` takes another label).
TAB_BUTTONS = ("Reset", "New step", "Push")


@dataclass(frozen=True)
class LiveAction(Generic[P]):
    """A button of the live arm that changes parameters now: "pick up the payload".

    The server sets each changed parameter through its own widget, so the slider shows the new
    value and the change is validated, applied and reported like one the student made.

    Attributes:
        label: Button text (not "Reset", "New step" or "Push", which the tab has already).
        changes: ``(params) -> {name: value}``: the parameters to set.
        notice: What the status line says after the button was pressed.
    """

    label: str
    changes: Callable[[P], Mapping[str, Any]]
    notice: str = ""


@dataclass(frozen=True)
class TaskSpaceTarget:
    """A desired end-effector position x_d the student drags in the 3D view (a gizmo).

    The server places the gizmo at ``get(simulation)``, clamps every position the browser sends
    to the box [``low_m``, ``high_m``] and hands it to ``set``, on the simulation thread.

    Attributes:
        get: ``(simulation) -> x_d`` [m], world frame, shape (3,).
        set: ``(simulation, x_d) -> None``: move the target (already clamped).
        low_m: Lower corner of the allowed box [m], world frame.
        high_m: Upper corner of the allowed box [m], world frame.
        axes: The world axes (x, y, z) the gizmo moves along: all three for a 3D arm,
            :data:`PLANE_XZ` for a planar one.
    """

    get: Callable[[Simulation], np.ndarray]
    set: Callable[[Simulation, np.ndarray], None]
    low_m: tuple[float, float, float]
    high_m: tuple[float, float, float]
    axes: tuple[bool, bool, bool] = (True, True, True)

    def clamp(self, position_m: Sequence[float] | np.ndarray) -> np.ndarray:
        """``position_m`` clamped into the box; a non-finite or misshapen value is a LabError."""
        position = np.asarray(position_m, dtype=float)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise LabError(f"a target position must be 3 finite numbers [m], got {position_m!r}")
        return np.clip(position, self.low_m, self.high_m)


#: The axes of a planar arm that moves in the world's x–z plane.
PLANE_XZ = (True, False, True)


@dataclass(frozen=True)
class SweepRange:
    """A parameter offered for a sweep, with the range the sweep starts from.

    Attributes:
        parameter: The (numeric) parameter's name.
        low: Default start value, in the parameter's unit (None = its lowest allowed value).
        high: Default end value (None = its highest allowed value).
        points: Default number of runs.
    """

    parameter: str
    low: float | None = None
    high: float | None = None
    points: int = 6

    def resolved(self, params_type: type) -> tuple[ParamSpec, float, float]:
        """The parameter's spec and the start and end values, checked against its range."""
        spec = spec_named(params_type, self.parameter)
        if spec.kind != "float":
            raise LabError(
                f"only a numeric parameter can be swept; {self.parameter} is {spec.kind}"
            )
        low = spec.low if self.low is None else self.low
        high = spec.high if self.high is None else self.high
        if not spec.low <= low < high <= spec.high:
            raise LabError(
                f"the sweep of {self.parameter} from {low:g} to {high:g} must rise inside "
                f"{spec.range_text}"
            )
        return spec, low, high


@dataclass(frozen=True)
class ScenePath:
    """A path drawn as a thin line in the 3D view (e.g. the desired path of the tool point).

    Attributes:
        name: Short label, unique in the lesson (``"desired"``).
        points_m: The polyline's points [m], world frame, shape (N, 3), N ≥ 2; a closed path
            repeats its first point at the end.
        color: RGB 0–255.
    """

    name: str
    points_m: np.ndarray
    color: tuple[int, int, int] = (255, 200, 40)

    def __post_init__(self) -> None:
        points = np.asarray(self.points_m, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise LabError(
                f"path {self.name!r}: points_m must have shape (N, 3) with N >= 2, "
                f"got {points.shape}"
            )
        if not np.all(np.isfinite(points)):
            raise LabError(f"path {self.name!r}: points_m must be finite")
        object.__setattr__(self, "points_m", points)


@dataclass(frozen=True)
class SceneMarker:
    """A sphere drawn in the 3D view (e.g. a payload the tool carries).

    Attributes:
        name: Short label, unique in the lesson (``"payload"``).
        position_m: Its centre [m], world frame, shape (3,).
        radius_m: Its radius [m], > 0.
        color: RGB 0–255.
    """

    name: str
    position_m: np.ndarray
    radius_m: float
    color: tuple[int, int, int] = (90, 90, 100)

    def __post_init__(self) -> None:
        position = np.asarray(self.position_m, dtype=float)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise LabError(f"marker {self.name!r}: position_m must be 3 finite numbers [m]")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise LabError(f"marker {self.name!r}: radius_m must be > 0 m, got {self.radius_m!r}")
        object.__setattr__(self, "position_m", position)


@dataclass(frozen=True)
class ForceArrow:
    """A force drawn as an arrow in the 3D view (e.g. commanded vs measured contact force).

    Attributes:
        name: Short label, unique in the lesson (``"measured"``).
        origin_m: Where the arrow starts [m], world frame, shape (3,).
        force_n: The force [N], world frame, shape (3,); the server scales it to a length.
        color: RGB 0–255.
    """

    name: str
    origin_m: np.ndarray
    force_n: np.ndarray
    color: tuple[int, int, int]


@dataclass(frozen=True)
class ScopeSeries:
    """One trace of the live scope.

    Attributes:
        label: Legend text with its unit, e.g. ``"x [m]"``.
        side: ``"left"`` or ``"right"``: the axis it is read against.
        color: CSS colour.
        dashed: Drawn dashed (a reference).
    """

    label: str
    side: str = "left"
    color: str = "#ff7f0e"
    dashed: bool = False


@dataclass(frozen=True)
class LiveScope:
    """What the browser's live scope plots, sampled from the running simulation.

    Attributes:
        series: The traces, in the order ``sample`` returns their values.
        sample: ``(simulation) -> values``, one float per series (called ~100×/s).
        left_label: Left axis title with unit.
        right_label: Right axis title with unit ("" = no right axis).
        left_min_span: The left axis never shows less than this range, in its unit (a tiny
            wiggle is drawn as tiny, not blown up to full height).
        right_min_span: The same for the right axis.
    """

    series: tuple[ScopeSeries, ...]
    sample: Callable[[Simulation], tuple[float, ...]]
    left_label: str
    right_label: str = ""
    left_min_span: float = 1.0
    right_min_span: float = 1.0


def _joint_scope_sample(simulation: Simulation) -> tuple[float, ...]:
    q = simulation.data.qpos[simulation.qpos_index]
    q_ref = simulation.reference.position_rad(simulation.time_s)
    return (math.degrees(float(q[0])), math.degrees(float(q_ref[0])), float(simulation.tau_nm[0]))


#: The default live scope: the first joint's angle, its reference and its torque.
JOINT_SCOPE = LiveScope(
    series=(
        ScopeSeries("q [deg]", "left", "#ff7f0e"),
        ScopeSeries("q_ref [deg]", "left", "#777777", dashed=True),
        ScopeSeries("τ [N·m]", "right", "#111111"),
    ),
    sample=_joint_scope_sample,
    left_label="angle [deg]",
    right_label="torque [N·m]",
)


@dataclass(frozen=True)
class Lesson(Generic[P, M]):
    """A lesson's declaration.

    Attributes:
        name: Command-line name (``pid_terms``).
        title: Human title.
        summary: One line for ``robot-lab lessons``.
        narrative: Markdown front page (learning goals, what to try, equations).
        params_type: The frozen ``Params`` dataclass.
        model_file: MJCF file in ``assets/``.
        duration_s: Default length of a headless run [s] (the longest any settings need).
        run_duration: ``(params) -> seconds``: the length a run with these settings needs (a
            fast trajectory is over sooner), or None for ``duration_s`` always. The server's
            report and ``robot-lab run`` use it; an explicit ``--duration`` wins.
        build_simulation: ``(model, params) -> Simulation`` at rest at the start.
        apply_params: ``(simulation, params) -> None``: change a live simulation in place.
        measure: ``(params, result) -> metrics``. A measure that runs more experiments of
            its own (a relay test, a chirp) may take a keyword ``progress`` (a callback of the
            fraction done, 0–1), and :func:`run_lesson` will report through it.
        challenges: The lesson's challenges.
        draw_report: ``(figure, run) -> None``: draw the report onto a given figure.
        sweep_metrics: Metrics a parameter sweep plots: (key in the run's JSON, label with unit);
            :meth:`Sweep.metric` reads them.
        sweep_parameters: Parameters offered for a sweep: a name (swept over its whole range)
            or a :class:`SweepRange` with the range a sweep starts from.
        new_step: ``(simulation, params) -> None``: the live "new step" button.
        camera_position: Initial camera position in the browser [m], world frame.
        camera_look_at: Initial camera target [m], world frame.
        camera_of: ``(params) -> (position, look_at)`` [m]: the initial camera for these
            settings (a lesson whose setting picks the arm), or None for the two above always.
        push: What the browser's Push button does: a torque pulse on a joint
            (:class:`~lab.pushes.JointPush`, the default) or a force at a site
            (:class:`~lab.pushes.SitePush`, which also gives the tab a draggable hand).
        target: A draggable end-effector target (see :class:`TaskSpaceTarget`), or None.
        force_arrows: ``(simulation) -> arrows`` drawn live in the 3D view, or None.
        scene_paths: ``(simulation) -> paths`` drawn as lines in the 3D view (a desired tool
            path), or None. Called every frame: return the same arrays while nothing changed
            (the server redraws a path only when its points change).
        scene_markers: ``(simulation) -> markers`` drawn as spheres in the 3D view (a payload
            at the tool), or None. Called every frame, like ``scene_paths``.
        scope: What the live scope plots (default: the first joint, its reference, its torque).
        scope_of: ``(params) -> LiveScope``: the scope for these settings (a joint picker), or
            None for ``scope`` always. Return the same (or an equal) scope while the settings
            it reads are unchanged: the live chart is set up anew whenever it changes.
        divergence_hint: What to try when the loop goes unstable (shown to the student): a
            text, or ``(params) -> text`` for advice that depends on the settings (the
            controller in use).
        experiments: One-button experiments shown in their own tab (see :class:`Experiment`).
        headless_defaults: Parameter values ``robot-lab run`` uses unless ``--set`` overrides
            them: measurements too slow for every slider change but wanted when grading.
        live_actions: Buttons beside Reset and Push that change parameters at once (see
            :class:`LiveAction`).
        model_for: ``(params) -> MJCF file``: the model a run with these settings uses (a
            lesson whose ``plant`` parameter picks the arm), or None for ``model_file`` always.
            A live tab whose settings change the model is rebuilt on the new one.
    """

    name: str
    title: str
    summary: str
    narrative: str
    params_type: type[P]
    model_file: str
    duration_s: float
    build_simulation: Callable[[mujoco.MjModel, P], Simulation]
    apply_params: Callable[[Simulation, P], None]
    measure: Callable[[P, SimulationResult], M]
    challenges: tuple[Challenge[P, M], ...]
    draw_report: Callable[[Figure, LessonRun[P, M]], None]
    sweep_metrics: tuple[tuple[str, str], ...] = ()
    sweep_parameters: tuple[str | SweepRange, ...] = ()
    new_step: Callable[[Simulation, P], None] | None = None
    camera_position: tuple[float, float, float] = (1.2, -2.0, 1.4)
    camera_look_at: tuple[float, float, float] = (0.0, 0.0, 0.8)
    push: LessonPush = field(default_factory=JointPush)
    target: TaskSpaceTarget | None = None
    force_arrows: Callable[[Simulation], Sequence[ForceArrow]] | None = None
    scene_paths: Callable[[Simulation], Sequence[ScenePath]] | None = None
    scene_markers: Callable[[Simulation], Sequence[SceneMarker]] | None = None
    scope: LiveScope = JOINT_SCOPE
    scope_of: Callable[[P], LiveScope] | None = None
    camera_of: (
        Callable[[P], tuple[tuple[float, float, float], tuple[float, float, float]]] | None
    ) = None
    divergence_hint: str | Callable[[Any], str] = "Try gentler gains."
    experiments: tuple[Experiment[P], ...] = ()
    headless_defaults: tuple[tuple[str, Any], ...] = ()
    run_duration: Callable[[P], float] | None = None
    live_actions: tuple[LiveAction[P], ...] = ()
    model_for: Callable[[P], str] | None = None

    def __post_init__(self) -> None:
        labels = [action.label for action in self.live_actions]
        for label in labels:
            if label in TAB_BUTTONS or labels.count(label) > 1:
                raise LabError(
                    f"{self.name}: the live action {label!r} would share its button's label "
                    f"(the tab has {', '.join(TAB_BUTTONS)} and each action its own)"
                )

    def default_params(self) -> P:
        return self.params_type()

    def duration_for(self, params: P) -> float:
        """How long a headless run with ``params`` lasts [s]: ``run_duration(params)`` when the
        lesson declares it, else ``duration_s``."""
        if self.run_duration is None:
            return self.duration_s
        duration = float(self.run_duration(params))
        if not (math.isfinite(duration) and duration > 0):
            raise LabError(f"{self.name}: run_duration gave {duration!r} s; it must be > 0")
        return duration

    def load_model(self, params: P | None = None) -> mujoco.MjModel:
        """The compiled model (of ``params``' settings, see ``model_for``)."""
        return load_model(self.model_file if params is None else self.model_file_for(params))

    def model_file_for(self, params: P) -> str:
        """The MJCF file a run with ``params`` uses."""
        return self.model_file if self.model_for is None else self.model_for(params)

    def camera_for(
        self, params: P
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The initial camera (position, look-at point) [m], world frame, for ``params``."""
        if self.camera_of is None:
            return self.camera_position, self.camera_look_at
        return self.camera_of(params)

    def scope_for(self, params: P) -> LiveScope:
        """What the live scope plots with ``params``' settings."""
        return self.scope if self.scope_of is None else self.scope_of(params)

    def sweep_ranges(self) -> tuple[SweepRange, ...]:
        """Every parameter offered for a sweep, with its starting range."""
        return tuple(
            entry if isinstance(entry, SweepRange) else SweepRange(entry)
            for entry in self.sweep_parameters
        )

    def hint_after_divergence(self, params: Any) -> str:
        """What to try after the loop with ``params`` went unstable."""
        hint = self.divergence_hint
        return hint if isinstance(hint, str) else hint(params)


def first_steps(narrative: str, count: int = 2, section: str = "") -> tuple[str, ...]:
    """The first ``count`` numbered steps of a narrative's "What to try" section (markdown).

    A step runs from its ``1.`` to the next numbered line, a heading or a blank line; its
    continuation lines are joined. Empty if the narrative has no such section. With
    ``section``, the search starts at the first heading that contains it (a narrative shared by
    two lessons has one part per lesson, e.g. "## The 2-link arm (`lqr_arm2`)").
    """
    lines = narrative.splitlines()
    begin = next(
        (
            k
            for k, line in enumerate(lines)
            if section and line.lstrip().startswith("#") and section in line
        ),
        0,
    )
    start = next(
        (
            k
            for k, line in enumerate(lines)
            if k >= begin and line.strip().lstrip("#").strip().startswith("What to try")
        ),
        None,
    )
    if start is None:
        return ()
    steps: list[str] = []
    for line in lines[start + 1 :]:
        text = line.strip()
        if text.startswith("#") or (not text and steps):
            break
        head, _, rest = text.partition(". ")
        if head.isdigit():
            if len(steps) == count:
                break
            steps.append(rest)
        elif steps and text:
            steps[-1] += " " + text
    return tuple(steps)


#: Where a measurement's own progress starts on the bar of a run (see :func:`run_lesson`).
MEASURE_START = 0.2


@functools.cache
def measure_reports_progress(measure: Callable[..., Any]) -> bool:
    """Whether a lesson's ``measure`` takes a ``progress`` keyword."""
    try:
        return "progress" in inspect.signature(measure).parameters
    except (TypeError, ValueError):
        return False


def run_lesson(
    lesson: Lesson[P, M],
    params: P,
    duration_s: float | None = None,
    model: mujoco.MjModel | None = None,
    progress: ProgressCallback | None = None,
) -> LessonRun[P, M]:
    """Run a lesson headless from rest and measure it."""
    model = model if model is not None else lesson.load_model(params)
    simulation = lesson.build_simulation(model, params)
    duration = duration_s if duration_s is not None else lesson.duration_for(params)
    if progress is not None and measure_reports_progress(lesson.measure):
        # The measurement runs its own experiments: the run is the first fifth of the bar.
        report = progress
        result = simulation.run(duration, lambda fraction: report(MEASURE_START * fraction))
        measure: Any = lesson.measure
        metrics = measure(
            params,
            result,
            progress=lambda fraction: report(MEASURE_START + (1 - MEASURE_START) * fraction),
        )
        progress(1.0)
    else:
        result = simulation.run(duration, progress)
        metrics = lesson.measure(params, result)
    challenges = tuple(
        ChallengeResult(
            c.name, c.title, c.spec, (not result.diverged) and bool(c.check(params, metrics))
        )
        for c in lesson.challenges
    )
    return LessonRun(params, result, metrics, challenges)


@dataclass(frozen=True)
class Sweep(Generic[P, M]):
    """One parameter varied over values, the rest held: the gain-effects table, measured.

    Attributes:
        parameter: Name of the parameter varied.
        values: Its values, in order.
        runs: One lesson run per value.
    """

    parameter: str
    values: tuple[float, ...]
    runs: tuple[LessonRun[P, M], ...]

    def metric(self, name: str) -> list[float]:
        """One metric across the sweep, by its key in ``robot-lab run --json`` (a lesson's
        ``sweep_metrics`` name it so; read with :func:`lab.results.json_value`, so dots walk
        into nested results); NaN where the run diverged or the value is null."""
        return [
            math.nan if run.diverged else _as_float(json_value(run.metrics, name))
            for run in self.runs
        ]


def _as_float(value: Any) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise LabError(f"a swept metric must be a number, got {value!r}")
    return float(value)


def sweep(
    lesson: Lesson[P, M],
    params: P,
    parameter: str,
    values: Sequence[float],
    duration_s: float | None = None,
    progress: ProgressCallback | None = None,
    model: mujoco.MjModel | None = None,
) -> Sweep[P, M]:
    """Run the lesson once per value of ``parameter`` (validated against its range).

    Args:
        progress: Called with the fraction of runs done (0–1) after each run.
        model: The compiled model of ``params``' settings, if the caller has it (else it is
            loaded).
    """
    spec = spec_named(lesson.params_type, parameter)
    if spec.kind != "float":
        raise LabError(f"only a numeric parameter can be swept; {parameter} is {spec.kind}")
    if len(values) < 2:
        raise LabError(f"a sweep needs at least 2 values of {parameter}, got {len(values)}")
    model = model if model is not None else lesson.load_model(params)
    runs = []
    for k, value in enumerate(values):
        if not spec.low <= value <= spec.high:
            raise LabError(f"{parameter}={value} is out of range; valid: {spec.range_text}")
        varied = dataclasses.replace(params, **{parameter: float(value)})  # type: ignore[type-var]
        runs.append(run_lesson(lesson, varied, duration_s, model))
        if progress is not None:
            progress((k + 1) / len(values))
    return Sweep(parameter, tuple(float(v) for v in values), tuple(runs))
