"""A lab served with ``--present``: one presenter, a class that follows, and what the teacher
sees of it.

Roles come from tokens (:mod:`lab.server.access_token`). The lab has two, both random: the
*presenter* token, on the presenter link, and the *follower* token, on the link the class
opens. Every request must show one of them (a ``--present`` lab needs tokens even on loopback:
the presenter's tab must be told from a student's). A tab is

* the **presenter** if its page's address carries the presenter token (a script's websocket
  URL: its own query) — the newest such tab is the one followed;
* a **sandbox** if it shows the follower token and its address names a lesson (a sandbox's own
  link, after "Try it myself", reopens a sandbox);
* otherwise a **follower** (:mod:`lab.server.follower`): the presenter's session, read-only.

The presenter's tab has a *Class* tab listing every other tab (the name its student typed, or
"tab N"), its lesson and the challenges it has passed there so far, live, with a CSV download.
A student shares nothing beyond that: the name field is optional, and values, reports and
traces stay in the student's tab.
"""

from __future__ import annotations

import csv
import io
import logging
import threading
import unicodedata
from dataclasses import dataclass, field
from typing import Any, Literal
from urllib.parse import parse_qs

import viser

from lab.lesson import LessonRun
from lab.links import LESSON_KEY
from lab.server.access_token import AccessToken
from lab.server.frame import TabFrame

LOGGER = logging.getLogger("lab.server")

Role = Literal["presenter", "follower", "sandbox"]

#: The longest name a student may give [characters].
MAX_NAME_CHARS = 40
#: Characters a name may hold besides letters and digits (no markup, no CSV formula signs).
NAME_PUNCTUATION = frozenset(" .'-")
#: How often the Class tab looks for changes [s].
CLASS_REFRESH_S = 0.5
#: The name field's label.
NAME_LABEL = "Your name"
#: The CSV's file name and columns.
CSV_FILE_NAME = "class.csv"
CSV_COLUMNS = ("tab", "name", "role", "current_lesson", "lesson", "challenge_passed")


@dataclass(frozen=True)
class ClassTokens:
    """The two tokens of a ``--present`` lab.

    Attributes:
        presenter: On the presenter link.
        follower: On the link the class opens.
    """

    presenter: AccessToken
    follower: AccessToken

    def role_of(self, page_query: str | None, connect_query: str) -> Role:
        """A new tab's role, from its page's query (a browser's; None for a script: then its
        websocket URL's query)."""
        query = (connect_query if page_query is None else page_query).lstrip("?")
        if self.presenter.in_query(query):
            return "presenter"
        return "sandbox" if LESSON_KEY in parse_qs(query) else "follower"


def clean_name(raw: object) -> str:
    """A name as the teacher's table shows it: letters, digits, spaces and ``.'-`` only (no
    markup, no CSV formula), single spaces, at most :data:`MAX_NAME_CHARS` characters."""
    if not isinstance(raw, str):
        return ""
    kept = "".join(
        char
        for char in unicodedata.normalize("NFC", raw)
        if char.isalnum() or char in NAME_PUNCTUATION
    )
    return " ".join(kept.split())[:MAX_NAME_CHARS].strip().lstrip("-'.")


@dataclass
class Student:
    """One tab of the class, as the teacher sees it.

    Attributes:
        label: "tab N", in the order the tabs came.
        role: Its role now (a follower becomes a sandbox).
        name: What its student typed (cleaned), or "".
        lesson: The lesson it has open ("" while it follows).
        passed: lesson → the titles of the challenges passed there so far.
    """

    label: str
    role: Role
    name: str = ""
    lesson: str = ""
    passed: dict[str, list[str]] = field(default_factory=dict)

    @property
    def shown_name(self) -> str:
        return self.name or self.label


class Roster:
    """Every tab of the class but the presenter's (thread-safe; :attr:`version` counts
    changes)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._students: dict[int, Student] = {}
        self._count = 0
        self.version = 0

    def join(self, client_id: int, role: Role) -> Student:
        with self._lock:
            self._count += 1
            student = self._students[client_id] = Student(f"tab {self._count}", role)
            self.version += 1
            return student

    def leave(self, client_id: int) -> None:
        with self._lock:
            if self._students.pop(client_id, None) is not None:
                self.version += 1

    def _change(self, client_id: int, **changes: Any) -> None:
        with self._lock:
            student = self._students.get(client_id)
            if student is None:
                return
            for name, value in changes.items():
                setattr(student, name, value)
            self.version += 1

    def set_role(self, client_id: int, role: Role) -> None:
        self._change(client_id, role=role)

    def set_name(self, client_id: int, raw: object) -> str:
        """Keep the cleaned ``raw`` as the tab's name; returns it."""
        name = clean_name(raw)
        self._change(client_id, name=name)
        return name

    def set_lesson(self, client_id: int, lesson: str) -> None:
        self._change(client_id, lesson=lesson)

    def record(self, client_id: int, lesson: str, run: LessonRun[Any, Any]) -> None:
        """A report of the tab's ``lesson``: each challenge it passed counts from now on."""
        titles = [challenge.title for challenge in run.challenges if challenge.passed]
        with self._lock:
            student = self._students.get(client_id)
            if student is None:
                return
            passed = student.passed.setdefault(lesson, [])
            new = [title for title in titles if title not in passed]
            if new:
                passed.extend(new)
                self.version += 1

    def students(self) -> list[Student]:
        """Copies, in the order the tabs came."""
        with self._lock:
            return [
                Student(
                    s.label, s.role, s.name, s.lesson, {k: list(v) for k, v in s.passed.items()}
                )
                for s in self._students.values()
            ]

    def markdown(self) -> str:
        """The Class tab's table."""
        students = self.students()
        if not students:
            return "No students yet: they open the follower link printed where the lab started."
        rows = ["| Student | Lesson | Challenges passed there |", "|---|---|---|"]
        for student in students:
            lesson = student.lesson if student.role == "sandbox" else "*following you*"
            passed = student.passed.get(student.lesson, []) if student.role == "sandbox" else []
            rows.append(f"| {student.shown_name} | {lesson} | {', '.join(passed) or '—'} |")
        sandboxes = sum(student.role == "sandbox" for student in students)
        tabs = "1 tab" if len(students) == 1 else f"{len(students)} tabs"
        rows.append(
            f"\n{tabs}: {sandboxes} trying it themselves, {len(students) - sandboxes} following."
        )
        return "\n".join(rows)

    def csv(self) -> str:
        """One row per challenge passed (a tab with none: one row without), columns
        :data:`CSV_COLUMNS`."""
        out = io.StringIO()
        writer = csv.writer(out)
        writer.writerow(CSV_COLUMNS)
        for student in self.students():
            base = (student.label, student.name, student.role, student.lesson)
            pairs = [
                (lesson, title) for lesson, titles in student.passed.items() for title in titles
            ]
            for lesson, title in pairs or [("", "")]:
                writer.writerow((*base, lesson, title))
        return out.getvalue()


class ClassPanel:
    """The presenter's Class tab (beside Report; it stays across the presenter's lessons).

    Args:
        frame: The presenter's frame.
        roster: The class.
    """

    def __init__(self, frame: TabFrame, roster: Roster) -> None:
        self._client = frame.client
        self._roster = roster
        self._stop = threading.Event()
        gui = self._client.gui
        self.tab = frame.panel.add_tab("Class", viser.Icon.USERS)
        with self.tab:
            self.table = gui.add_markdown(roster.markdown())
            self.download = gui.add_button("Download the class as CSV", icon=viser.Icon.DOWNLOAD)
        self.download.on_click(lambda _: self._send_csv())
        self._shown_version = roster.version
        self._thread = threading.Thread(
            target=self._run, name=f"class-{self._client.client_id}", daemon=True
        )
        self._thread.start()

    def _send_csv(self) -> None:
        self._client.send_file_download(CSV_FILE_NAME, self._roster.csv().encode())

    def _run(self) -> None:
        while not self._stop.wait(CLASS_REFRESH_S):
            version = self._roster.version
            if version == self._shown_version:
                continue
            self._shown_version = version
            try:
                self.table.content = self._roster.markdown()
            except Exception:  # the tab has gone
                LOGGER.debug("could not update the class table", exc_info=True)

    def close(self) -> None:
        self._stop.set()


def add_name_field(client: viser.ClientHandle, roster: Roster) -> Any:
    """The optional name a student gives the teacher's table (cleaned on the server, and the
    cleaned name written back to the field)."""
    field_ = client.gui.add_text(
        NAME_LABEL,
        initial_value="",
        hint="Optional: the presenter's class table shows it instead of 'tab N'",
    )

    def changed(_: Any) -> None:
        name = roster.set_name(client.client_id, field_.value)
        if field_.value != name:
            field_.value = name

    field_.on_update(changed)
    return field_
