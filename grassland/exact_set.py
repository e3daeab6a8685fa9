"""``grassland exact-set`` (``make exact N=8``): proven optima for a shipped set.

Placeholder wiring until the exact solver lands: refuses to run rather than pretend.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .errors import InputError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", default="small")
    p.add_argument("--n", type=int, required=True)
    p.add_argument("--time-limit", type=float, default=600.0)
    p.add_argument("--out-dir", type=Path, default=Path("results/exact"))


def command(args: argparse.Namespace) -> int:
    raise InputError("exact-set: the exact solver is not part of this build yet")
