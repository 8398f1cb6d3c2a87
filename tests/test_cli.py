"""``robot-lab``: listing lessons, running one headless, and refusing bad input in one line."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from helpers import wait_until

from lab.cli import main
from lab.lesson import STEP_METRIC_KEYS
from lessons.pid_terms import LESSON

SCHEMA = {*STEP_METRIC_KEYS, "challenges", "diverged"}
SHORT = ["--duration", "0.5"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_lessons_lists_pid_terms(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["lessons"]) == 0, "listing the lessons should succeed"
    out = capsys.readouterr().out
    names = [line.split()[0] for line in out.splitlines() if line.strip()]
    assert "pid_terms" in names, f"`robot-lab lessons` should list pid_terms:\n{out}"


def test_run_json_prints_one_object_with_metrics_and_each_challenge(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["run", "pid_terms", "--json", *SHORT]) == 0, "the run should succeed"
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert len(lines) == 1, f"--json should print exactly one line, got {len(lines)}:\n{out}"
    summary = json.loads(lines[0])
    assert isinstance(summary, dict), "one JSON object"
    assert set(summary) >= SCHEMA, f"missing keys {SCHEMA - set(summary)} in {sorted(summary)}"
    challenges = summary["challenges"]
    assert set(challenges) == {c.name for c in LESSON.challenges}, (
        f"each challenge should be listed by name: {challenges}"
    )
    assert all(isinstance(passed, bool) for passed in challenges.values()), f"bools: {challenges}"
    assert summary["diverged"] is False, "the default parameters do not diverge"


def test_set_changes_the_parameter_that_runs(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "pid_terms", "--json", *SHORT, "--set", "kp=42.5"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["params"]["kp"] == 42.5, f"--set kp=42.5 should run with Kp = 42.5: {summary}"


#: Bad command-line input, and what its one-line message must mention (name, value, valid range).
BAD_INPUT = [
    (["--set", "kp=abc"], ["kp", "abc", "0 … 200 N·m/rad"]),
    (["--set", "kp=1e9"], ["kp", "1e9", "0 … 200 N·m/rad"]),
    (["--set", "kp=nan"], ["kp", "nan", "0 … 200 N·m/rad"]),
    (["--set", "kp=-inf"], ["kp", "-inf", "0 … 200 N·m/rad"]),
    (["--set", "nope=1"], ["nope", "kp", "ki", "kd"]),  # an unknown name: the valid names
    (["--set", "kp"], ["kp", "NAME=VALUE"]),  # no "=": the expected form
    (["--set", "=3"], ["=3", "NAME=VALUE"]),
    (["--duration", "-1"], ["--duration", "-1", "0.05 … 600 s"]),
    (["--duration", "soon"], ["--duration", "soon", "0.05 … 600 s"]),
    (["--set", "gravity_compensation=maybe"], ["gravity_compensation", "maybe", "true or false"]),
]


@pytest.mark.parametrize(
    ("arguments", "named"), BAD_INPUT, ids=[" ".join(arguments) for arguments, _ in BAD_INPUT]
)
def test_bad_input_exits_2_with_one_line_naming_the_parameter_value_and_range(
    capsys: pytest.CaptureFixture[str], arguments: list[str], named: list[str]
) -> None:
    code = main(["run", "pid_terms", *arguments])
    captured = capsys.readouterr()
    assert code == 2, f"{' '.join(arguments)} should exit with code 2, not {code}"
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, f"exactly one line on stderr expected, got:\n{captured.err}"
    assert "Traceback" not in captured.err, "a student should never see a traceback"
    for text in named:
        assert text in lines[0], f"the message should mention {text!r}: {lines[0]}"
    assert captured.out == "", f"nothing should be printed on stdout: {captured.out!r}"


def test_an_unknown_lesson_exits_2_with_one_line_listing_the_lessons(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code = main(["run", "no_such_lesson"])
    captured = capsys.readouterr()
    assert code == 2, f"an unknown lesson should exit with code 2, not {code}"
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, f"one line: {captured.err}"
    assert "no_such_lesson" in lines[0] and "pid_terms" in lines[0], (
        f"the message should name the bad lesson and the available ones: {lines[0]}"
    )


def test_plot_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "out.png"
    assert main(["run", "pid_terms", *SHORT, "--plot", str(path)]) == 0, "the run should succeed"
    capsys.readouterr()
    assert path.is_file(), f"--plot should write {path}"
    head = path.read_bytes()[:8]
    assert head == PNG_MAGIC, f"the file should start with the PNG signature, got {head!r}"


def test_an_unwritable_plot_path_exits_2_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "missing" / "out.png"
    code = main(["run", "pid_terms", *SHORT, "--plot", str(path)])
    captured = capsys.readouterr()
    assert code == 2, f"a plot path in a missing folder should exit with code 2, not {code}"
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], f"one line naming the path: {captured.err}"


def test_table_shows_each_challenge_with_pass_or_fail(capsys: pytest.CaptureFixture[str]) -> None:
    # Parameters that solve "fast and gentle" (see test_pid_terms.PASSING) and not the others.
    fast_and_gentle = [
        "kp=60",
        "kd=6",
        "gravity_compensation=true",
        "derivative_on_measurement=true",
    ]
    arguments = [argument for value in fast_and_gentle for argument in ("--set", value)]
    assert main(["run", "pid_terms", *arguments]) == 0, "the run should succeed"
    out = capsys.readouterr().out
    marks = {}
    for challenge in LESSON.challenges:
        line = next((line for line in out.splitlines() if challenge.title in line), None)
        assert line is not None, f"the table should list {challenge.title!r}:\n{out}"
        marks[challenge.name] = "PASS" if "[PASS]" in line else "fail" if "[fail]" in line else "?"
    assert marks == {"fast_and_gentle": "PASS", "no_sag": "fail", "quiet_damping": "fail"}, (
        f"each challenge should be marked PASS or fail: {marks}\n{out}"
    )


def test_python_dash_m_lab_runs_a_lesson_as_a_real_process(tmp_path: Path) -> None:
    completed = subprocess.run(
        [sys.executable, "-m", "lab", "run", "pid_terms", "--json", *SHORT],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert completed.returncode == 0, f"python -m lab failed:\n{completed.stderr}"
    summary = json.loads(completed.stdout)
    assert set(summary) >= SCHEMA, f"missing keys {SCHEMA - set(summary)}"
    assert list(tmp_path.iterdir()) == [], "a run should leave no files behind (no MUJOCO_LOG.TXT)"


def _start_server(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "lab", "serve", "--port", "0", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        start_new_session=True,  # its own process group, like a terminal's foreground job
    )


def _read_until(process: subprocess.Popen[bytes], needle: str, timeout_s: float = 30.0) -> str:
    """What the process printed, up to (at least) the output containing ``needle``.

    Reads the pipe's file descriptor directly (no text-layer buffering to block on)."""
    assert process.stdout is not None
    fd = process.stdout.fileno()
    os.set_blocking(fd, False)
    seen = b""
    deadline = time.monotonic() + timeout_s
    while needle.encode() not in seen:
        if time.monotonic() > deadline:
            raise AssertionError(
                f"never printed {needle!r}; printed:\n{seen.decode(errors='replace')}"
            )
        try:
            chunk = os.read(fd, 65536)
        except BlockingIOError:
            time.sleep(0.05)
            continue
        if not chunk:
            raise AssertionError(
                f"exited before printing {needle!r}; printed:\n{seen.decode(errors='replace')}"
            )
        seen += chunk
    return seen.decode(errors="replace")


def _rest_of_output(process: subprocess.Popen[bytes]) -> str:
    assert process.stdout is not None
    os.set_blocking(process.stdout.fileno(), True)
    out, _ = process.communicate(timeout=30)
    return out.decode(errors="replace")


def test_serve_prints_its_url_and_stops_cleanly_on_ctrl_c() -> None:
    process = _start_server()
    try:
        printed = _read_until(process, "Ctrl-C stops")
        assert "open http://127.0.0.1:" in printed
        os.killpg(process.pid, signal.SIGINT)  # as a terminal does: the whole process group
        out = _rest_of_output(process)
        assert process.returncode == 0, (
            f"Ctrl-C should stop the lab cleanly, exit code {process.returncode}:\n{out}"
        )
        assert "stopped" in out and "Traceback" not in out
    finally:
        if process.poll() is None:
            process.kill()


def test_serve_on_a_non_loopback_host_prints_a_link_with_a_fresh_token_and_needs_it() -> None:
    process = _start_server("--host", "0.0.0.0")
    try:
        printed = _read_until(process, "Ctrl-C stops")
        assert "network" in printed and "token" in printed, printed
        match = re.search(r"open (http://127\.0\.0\.1:(\d+)/\?token=([\w.~-]+)) ", printed)
        assert match is not None, printed
        url, port, token = match.group(1), int(match.group(2)), match.group(3)
        assert len(token) >= 32, "a generated token is long"
        assert f"<this machine's address>:{port}/?token={token}" in printed, "the LAN link too"
        assert urllib.request.urlopen(url, timeout=10).status == 200
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10)
        assert refused.value.code == 403, "the same lab without the token"
    finally:
        os.killpg(process.pid, signal.SIGINT)
        _rest_of_output(process)


def test_serve_on_a_busy_port_exits_2_naming_the_port() -> None:
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        result = subprocess.run(
            [sys.executable, "-m", "lab", "serve", "--port", str(port)],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert result.returncode == 2
    assert (
        f"port {port}" in result.stderr
        and "busy" in result.stderr
        and "Traceback" not in result.stderr
    )


def test_a_run_whose_measurement_runs_a_chirp_shows_its_progress_on_stderr(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code = main(
        ["run", "frequency_response", "--json", "--set", "chirp_duration_s=5",
         "--set", "chirp_start_hz=2"]
    )  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0
    shown = [int(line.split()[1]) for line in captured.err.split("\r") if "running…" in line]
    assert shown and shown == sorted(shown) and shown[-1] == 100, f"progress shown: {shown}"
    assert any(0 < value < 100 for value in shown), "some progress before the end"
    assert json.loads(captured.out)["chirp"], "the chirp's estimate is in the JSON"


def test_a_measurement_that_reports_progress_continues_the_runs_bar() -> None:
    import dataclasses

    from lab.lesson import MEASURE_START, run_lesson

    def measure_in_steps(params, result, progress=None):  # type: ignore[no-untyped-def]
        for k in range(1, 5):
            if progress is not None:
                progress(k / 4)
        return LESSON.measure(params, result)

    lesson = dataclasses.replace(LESSON, measure=measure_in_steps)
    seen: list[float] = []
    run_lesson(lesson, lesson.default_params(), 0.3, progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == 1.0
    assert max(v for v in seen if v <= MEASURE_START) == pytest.approx(MEASURE_START)
    assert [v for v in seen if v > MEASURE_START][:4] == pytest.approx(
        [MEASURE_START + (1 - MEASURE_START) * k / 4 for k in range(1, 5)]
    )


def test_the_table_prints_nested_results_as_indented_rows_not_python_literals(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code = main(["run", "ziegler_nichols", "--duration", "1"])
    out = capsys.readouterr().out
    assert code == 0
    metrics = out.split("Challenges")[0]
    assert "{" not in metrics and "'" not in metrics, f"a dict literal leaked in:\n{metrics}"
    lines = out.splitlines()
    gains = lines.index("  gains")
    assert lines[gains + 1].startswith("    ") and lines[gains + 2].startswith("      kp"), (
        "each rule's gains as an indented block"
    )


def _children(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (Linux /proc)."""
    children = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            children.append(int(entry))
    return children


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads child processes from /proc")
def test_sigterm_with_tabs_open_stops_the_lab_and_its_render_process_within_seconds() -> None:
    from lab.server.protocol_client import ProtocolClient

    process = _start_server()
    tabs = []
    try:
        printed = _read_until(process, "Ctrl-C stops")
        url = printed.split("open ", 1)[1].split()[0]
        tabs = [ProtocolClient(url) for _ in range(3)]
        for tab in tabs:
            tab.gui_uuid("Kp", timeout_s=60)  # its session is built
        children = _children(process.pid)
        assert children, "the render process should be a child of the server"
        started = time.monotonic()
        process.terminate()  # SIGTERM, as systemd or `kill` sends it
        out = _rest_of_output(process)
        took_s = time.monotonic() - started
        assert process.returncode == 0, f"exit code {process.returncode}:\n{out}"
        assert took_s < 6.0, f"stopping took {took_s:.1f} s:\n{out}"
        assert "stopped" in out and "Traceback" not in out, out
        wait_until(lambda: not any(_running(child) for child in children), 5, "the children")
    finally:
        for tab in tabs:
            tab.close()
        if process.poll() is None:
            process.kill()


@pytest.mark.parametrize(
    ("name", "named"),
    [("", ["is a folder", "report.png"]), ("out", ["unknown file type", ".png"])],
    ids=["a folder", "no file type"],
)
def test_a_plot_path_that_is_not_an_image_file_exits_2_before_running(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, named: list[str]
) -> None:
    path = tmp_path / name if name else tmp_path
    code = main(["run", "pid_terms", *SHORT, "--plot", str(path)])
    captured = capsys.readouterr()
    assert code == 2, f"--plot {path} should exit with code 2, not {code}"
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and all(text in lines[0] for text in named), captured.err
    assert list(tmp_path.iterdir()) == [], "nothing written (matplotlib would write DIR.png)"
    assert not Path(f"{path}.png").exists()


#: Bad `robot-lab serve` input, and what its one line must say.
BAD_SERVE_INPUT = [
    (["--port", "abc"], ["--port", "'abc'", "not a port number", "0 … 65535"]),
    (["--port", "70000"], ["--port", "70000", "0 … 65535"]),
    (["--host", "nosuch.invalid"], ["nosuch.invalid", "not a name or address"]),
    (["--host", "192.0.2.1"], ["192.0.2.1", "not an address of this machine"]),
    (["--allow-origin", "evil"], ["--allow-origin", "'evil'", "https://"]),
    (["--lesson", "nope"], ["nope", "pid_terms"]),
    (["--bogus"], ["--bogus"]),
]


@pytest.mark.parametrize(
    ("arguments", "named"), BAD_SERVE_INPUT, ids=[" ".join(a) for a, _ in BAD_SERVE_INPUT]
)
def test_bad_serve_input_exits_2_with_one_line_naming_the_real_problem(
    arguments: list[str], named: list[str]
) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "lab", "serve", "--port", "0", *arguments],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2, f"exit code {result.returncode}:\n{result.stderr}"
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, f"exactly one line on stderr expected, got:\n{result.stderr}"
    assert "busy" not in lines[0] and "usage:" not in lines[0]
    for text in named:
        assert text in lines[0], f"the message should mention {text!r}: {lines[0]}"


@pytest.mark.parametrize("arguments", [[], ["frobnicate"], ["run"], ["lessons", "extra"]])
def test_a_usage_error_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], arguments: list[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(arguments)
    captured = capsys.readouterr()
    assert exited.value.code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and "--help" in lines[0], captured.err


def _ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as probe:
            probe.bind(("::1", 0))
    except OSError:
        return False
    return True


@pytest.mark.skipif(not _ipv6_loopback(), reason="no IPv6 loopback here")
def test_serve_on_every_ipv6_interface_prints_an_address_a_browser_can_open() -> None:
    process = _start_server("--host", "::")
    try:
        printed = _read_until(process, "Ctrl-C stops")
        assert "open http://[::1]:" in printed, printed
        assert ":::" not in printed.replace("[::]:", ""), f"a URL with ':::' printed:\n{printed}"
    finally:
        os.killpg(process.pid, signal.SIGINT)
        _rest_of_output(process)
