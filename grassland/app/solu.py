"""``grassland references``: check (or write) the ``.solu`` lines and the reference plans.

The ``.solu`` grammar and the reference files are :mod:`grassland.app.references`'s.
``results/exact/X.solu`` is written from ``results/exact/X.csv`` (the proofs' rows), and
``results/exact/solutions/NAME.json`` holds the reference plan of every instance as a
``grassland-solution/1`` file, re-scored by the core evaluator. ``grassland references`` checks
that every instance file has a record, that the records agree with the CSV rows, and that every
reference plan re-scores to its value; ``--write`` (re)writes the ``.solu`` files and the plans.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from grassland.app import data
from grassland.app.references import (  # noqa: F401 - re-exported: the names' old home
    KINDS,
    SoluRecord,
    capacity_sum,
    check_record,
    check_references,
    parse_solu,
    read_solu_dir,
    reference_solution,
    references_from_solu,
    solu_lines,
    write_references,
)
from grassland.core.errors import InputError

# --- the command ------------------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--exact-dir", type=Path, default=Path("results/exact"),
                   help="default: results/exact, else the shipped references")  # fmt: skip
    p.add_argument("--instances-dir", type=Path, default=Path("instances"),
                   help="default: instances, else the shipped instances")  # fmt: skip
    p.add_argument(
        "--write", action="store_true",
        help="(re)write X.solu for every X.csv and solutions/NAME.json, then check",
    )  # fmt: skip


def command(args: argparse.Namespace) -> int:
    # the default folders, when this working directory has none: the shipped copies
    given = (args.exact_dir, args.instances_dir)
    args.exact_dir = data.resolve(args.exact_dir, data.DEFAULT_EXACT, "exact")
    args.instances_dir = data.resolve(args.instances_dir, data.DEFAULT_INSTANCES, "instances")
    for d, flag in ((args.exact_dir, "--exact-dir"), (args.instances_dir, "--instances-dir")):
        if not Path(d).is_dir():
            raise InputError(f"{flag}: {d} is not a folder")
    if args.write and args.exact_dir != given[0]:
        raise InputError(f"--write: {given[0]} is not a folder here; the shipped references "
                         f"({args.exact_dir}) are not rewritten: give --exact-dir")  # fmt: skip
    if args.write:
        written = write_references(args.exact_dir, args.instances_dir)
        if not getattr(args, "quiet", False):
            print(f"wrote {len(written)} file(s) under {args.exact_dir}", file=sys.stderr)
    problems = check_references(args.exact_dir, args.instances_dir)
    n = len(list(Path(args.instances_dir).glob("*.json")))
    shown = problems if getattr(args, "verbose", False) else problems[:20]
    for line in shown:
        print(line)
    if len(shown) < len(problems):
        print(f"... and {len(problems) - len(shown)} more (--verbose shows all)")
    if problems:
        print(f"{len(problems)} problem(s) in the references of {n} instance(s)", file=sys.stderr)
        return 1
    print(f"references: all {n} instance(s) have a .solu record; every plan re-scores to it")
    return 0
