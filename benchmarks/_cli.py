"""What every ``python -m benchmarks.*`` entry point shares: bad input (a flag, a value, an
output folder that cannot be made, an instance file the core refuses) is one line on stderr and
exit status 2, as for the ``grassland`` commands; nothing is measured or written then."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from grassland.core.errors import InputError


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (no usage block) and exit 2."""

    def error(self, message: str) -> NoReturn:
        fail(self.prog, message)


def fail(prog: str, message: str) -> NoReturn:
    print(f"{prog}: error: {' '.join(str(message).split())}", file=sys.stderr)
    raise SystemExit(2)


def out_dir(path: Path, prog: str, flag: str = "--out-dir") -> Path:
    """``path`` created (with its parents) before anything runs; refused in one line if it
    cannot be (a file there, no permission)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(prog, f"{flag}: cannot create {path} ({exc.strerror or exc})")
    return path


def entry(prog: str, main: Callable[..., Any], *args: Any) -> NoReturn:
    """Run ``main(*args)`` as the module's entry point: its return value is the exit status (0
    for ``None``); an :class:`InputError` (a bad instance file, a bad value) is one line and 2."""
    try:
        code = main(*args)
    except InputError as exc:
        fail(prog, str(exc))
    raise SystemExit(0 if code is None else int(code))
