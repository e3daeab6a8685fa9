"""What the two probe suites share: the case record, its files, and the checks every case makes.

``test_probe.py`` runs each case through ``grassland.app.cli.main`` in the test's process;
``test_probe_2026.py`` through the console script in a subprocess. Both describe a case the same
way (:class:`Case`), write its files the same way, and hold every run to the same promises
(:func:`assert_clean`): the documented exit status, the message, no traceback, one
``grassland: error:`` line for bad input (exit 2), and nothing written by bad input
(:func:`assert_wrote_nothing`).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest


@dataclass(frozen=True)
class Ran:
    """What one run of a case gave: its exit status and its two output streams."""

    rc: int
    out: str
    err: str


@dataclass
class Case:
    category: str
    name: str
    argv: list[str]  # ``{tmp}`` stands for the case's folder
    rc: int
    fragment: str  # regex searched in stderr (and in stdout: see :func:`assert_clean`)
    files: dict[str, str | bytes] = field(default_factory=dict)
    setup: Callable[[Path], None] | None = None
    # looks at the folder and the run after it; an assertion fails the case, and so does a
    # returned ``False`` (a check written as a comparison)
    check: Callable[[Path, Ran], object] | None = None
    marks: tuple[Any, ...] = ()
    stdout: bool = False  # the subprocess probe: search stdout too (the in-process one always)


def case_params(cases: list[Case]) -> list[Any]:
    """The cases as pytest parameters, each with its marks and the id ``category: name``
    (unique: a repeated id fails at collection)."""
    ids = [f"{c.category}: {c.name}" for c in cases]
    assert len(set(ids)) == len(ids), [i for i in ids if ids.count(i) > 1]
    return [pytest.param(c, marks=c.marks, id=i) for c, i in zip(cases, ids, strict=True)]


def expand(argv: list[str], tmp: Path) -> list[str]:
    """``argv`` with ``{tmp}`` replaced by the case's folder."""
    return [a.replace("{tmp}", str(tmp)) for a in argv]


def write_files(tmp: Path, files: dict[str, str | bytes]) -> None:
    """Each file of a case under ``tmp`` (its folders made; text as UTF-8)."""
    for name, content in files.items():
        path = tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")


def snapshot(tmp: Path) -> set[Path]:
    """Every path under ``tmp``."""
    return set(tmp.rglob("*"))


def assert_clean(
    ran: Ran, rc: int, fragment: str, *, stdout: bool, traceback_tail: int | None = None
) -> None:
    """The exit status ``rc``, the message ``fragment`` (a regex searched in stderr, and in
    stdout when ``stdout``), no traceback (in stderr and in the last ``traceback_tail``
    characters of stdout, all of it when ``None``) and, on exit 2, exactly one line on stderr,
    starting ``grassland: error: ``."""
    text = ran.err + (ran.out if stdout else "")
    streams = f"stdout: {ran.out[-2000:]}\nstderr: {ran.err[-2000:]}"
    assert ran.rc == rc, f"exit {ran.rc}, expected {rc}\n{streams}"
    assert re.search(fragment, text), f"{fragment!r} not in\n{text[-2000:]}"
    out_tail = ran.out if traceback_tail is None else ran.out[-traceback_tail:]
    assert "Traceback" not in ran.err and "Traceback" not in out_tail
    if ran.rc == 2:
        assert ran.err.count("\n") == 1 and ran.err.startswith("grassland: error: "), ran.err


def assert_wrote_nothing(before: Iterable[Path], after: set[Path]) -> None:
    """Bad input writes nothing at all: no path under the folder that was not there before."""
    new = after - set(before)
    assert not new, f"bad input wrote {sorted(map(str, new))}"


def run_check(case: Case, tmp: Path, ran: Ran) -> None:
    """The case's own check, if it has one (a returned ``False`` fails it too)."""
    if case.check is not None:
        verdict = case.check(tmp, ran)
        assert verdict is not False, f"{case.category}: {case.name}: the check returned False"
