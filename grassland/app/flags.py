"""The command-line flags and values that several commands share (solve, compare, every
subcommand's ``--quiet``/``--verbose``)."""

from __future__ import annotations

import argparse
import json
from typing import Any

from grassland.app import validate


def param_value(raw: str) -> Any:
    """A ``--param`` value: JSON when it parses (numbers, true/false, null), else the text."""
    try:
        return json.loads(raw)
    except ValueError:  # not JSON (or an integer too long to convert): keep the text
        return raw


def add_run_limits(p: argparse.ArgumentParser) -> None:
    """``--time-limit``, ``--memory-limit`` and ``--force``, shared by solve and compare."""
    p.add_argument("--time-limit", type=float, default=None, help="seconds per run")
    p.add_argument(
        "--memory-limit", default=None, metavar="SIZE",
        help="memory one run may claim, e.g. 4G or 512M (default: "
        f"{100 * validate.DEFAULT_MEMORY_SHARE:.0f} %% of physical memory, shared by the runs "
        "at once); 'none' for no limit",
    )  # fmt: skip
    p.add_argument("--force", action="store_true", help="replace read-only output files")


def add_verbosity(p: argparse.ArgumentParser, default: Any) -> None:
    """``--quiet`` / ``--verbose``, accepted before and after the subcommand."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quiet", "-q", action="store_true", default=default,
                   help="print only errors and the final counts (no progress bar)")
    g.add_argument("--verbose", "-v", action="store_true", default=default,
                   help="print more: every failed run with its error")  # fmt: skip
