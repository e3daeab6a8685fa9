"""References in standard form: ``.solu`` lines and reference plans (``grassland references``).

The grammar (MIPLIB's, docs/formats.md) is one record per line, fields separated by blanks::

    =opt=      NAME VALUE    VALUE is the proven optimum (the most unit circles restorable)
    =best=     NAME VALUE    a feasible plan restoring VALUE is known, optimality not proved
    =bestdual= NAME BOUND    no plan restores more than BOUND (goes with =best=)
    =inf=      NAME          proven infeasible: no plan fits the battery

Blank lines and lines starting with ``#`` are ignored. A name has at most one ``=opt=`` or
``=inf=`` record and never both kinds; ``=best=`` never exceeds ``=bestdual=``; no value is
negative. Where the instance is known (:func:`check_record`), every value lies within
``[0, C]``, ``C`` the sum of the capacities of its restorable areas: no plan restores more, so a
record above it is wrong (it would make every gap against it look large, or negative).

``results/exact/X.solu`` is written from ``results/exact/X.csv`` (the proofs' rows), and
``results/exact/solutions/NAME.json`` holds the reference plan of every instance as a
``grassland-solution/1`` file, re-scored by the core evaluator. ``grassland references`` checks
that every instance file has a record, that the records agree with the CSV rows, and that every
reference plan re-scores to its value; ``--write`` (re)writes the ``.solu`` files and the plans.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from grassland.core.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

KINDS = ("=opt=", "=best=", "=bestdual=", "=inf=")


@dataclass(frozen=True)
class SoluRecord:
    """What the ``.solu`` lines say about one instance."""

    name: str
    status: str  # "optimal", "feasible" (best known, maybe with a bound) or "infeasible"
    value: int | None = None  # =opt= or =best=
    bound: float | None = None  # =bestdual=, or the optimum for =opt=


def parse_solu(text: str, source: str = "<string>") -> dict[str, SoluRecord]:
    """Parse ``.solu`` text into one record per instance; a malformed line is an
    :class:`InputError` naming the line."""
    raw: dict[str, dict[str, float | None]] = {}
    for lineno, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        parts = stripped.split()
        where = f"{source}:{lineno}"
        kind = parts[0]
        if kind not in KINDS:
            raise InputError(f"{where}: unknown record {kind!r}; expected one of {KINDS}")
        want = 2 if kind == "=inf=" else 3
        if len(parts) != want:
            raise InputError(f"{where}: {kind} takes {want - 1} field(s), got {len(parts) - 1}")
        name = parts[1]
        value: float | None = None
        if want == 3:
            try:
                value = float(parts[2])
            except ValueError:
                raise InputError(f"{where}: {parts[2]!r} is not a number") from None
            if not math.isfinite(value):
                raise InputError(f"{where}: {parts[2]!r} is not a finite number")
            if kind in ("=opt=", "=best=") and value != int(value):
                raise InputError(f"{where}: a restored total is an integer, got {parts[2]}")
            if value < 0:
                raise InputError(f"{where}: a restored total is at least 0, got {parts[2]}")
        seen = raw.setdefault(name, {})
        if kind in seen:
            raise InputError(f"{where}: a second {kind} record for {name}")
        seen[kind] = value
    out = {}
    for name, rec in raw.items():
        where = f"{source}: {name}"
        if "=opt=" in rec and len(rec) > 1:
            raise InputError(f"{where}: =opt= goes with no other record, got {sorted(rec)}")
        if "=inf=" in rec and len(rec) > 1:
            raise InputError(f"{where}: =inf= goes with no other record, got {sorted(rec)}")
        if "=opt=" in rec:
            v = int(rec["=opt="] or 0)
            out[name] = SoluRecord(name, "optimal", v, float(v))
        elif "=inf=" in rec:
            out[name] = SoluRecord(name, "infeasible")
        else:
            best = rec.get("=best=")
            bound = rec.get("=bestdual=")
            if best is not None and bound is not None and best > bound + 1e-9:
                raise InputError(f"{where}: =best= {best:g} exceeds =bestdual= {bound:g}")
            out[name] = SoluRecord(name, "feasible", None if best is None else int(best), bound)
    return out


def capacity_sum(inst: Any) -> int:
    """The most unit circles any plan of ``inst`` can restore: the sum of the capacities of
    its restorable areas."""
    return int(sum(int(c) for c in inst.cap))


def check_record(rec: SoluRecord, inst: Any, source: str) -> None:
    """One line of :class:`InputError` when a value of ``rec`` lies outside ``[0, C]`` of its
    instance ``inst`` (``C`` :func:`capacity_sum`)."""
    top = capacity_sum(inst)
    kind = "=opt=" if rec.status == "optimal" else "=best="
    for what, v in ((kind, rec.value), ("=bestdual=", None if rec.status == "optimal" else
                                        rec.bound)):  # fmt: skip
        if v is None:
            continue
        if not 0 <= v <= top:
            shown = int(v) if float(v).is_integer() else v
            raise InputError(
                f"{source}: {what} {rec.name} {shown}: outside [0, {top}], {top} being the sum "
                "of the capacities of its restorable areas (no plan restores more); the "
                "record is wrong"
            )


def read_solu_dir(
    exact_dir: Path, instances: Mapping[str, Any] | None = None
) -> dict[str, SoluRecord]:
    """Every record of every ``*.solu`` file in ``exact_dir`` (a name in two files: error);
    each record of an instance in ``instances`` (by name) is checked by :func:`check_record`."""
    from grassland.core.io import read_text

    out: dict[str, SoluRecord] = {}
    for path in sorted(Path(exact_dir).glob("*.solu")) if Path(exact_dir).is_dir() else []:
        for name, rec in parse_solu(read_text(path), str(path)).items():
            if name in out and out[name] != rec:
                raise InputError(f"{path}: {name} has another record in an earlier .solu file")
            if instances is not None and name in instances:
                check_record(rec, instances[name], str(path))
            out[name] = rec
    return out


def solu_lines(refs: pd.DataFrame) -> str:
    """``.solu`` text of a references frame (columns ``instance``, ``status``, ``restored``,
    ``upper_bound``), in its row order. Same lines as the labelling benchmark writes."""
    import pandas as pd

    lines = []
    for row in refs.itertuples():
        if row.status == "optimal":
            lines.append(f"=opt= {row.instance} {int(row.restored)}")
        elif row.status == "infeasible":
            lines.append(f"=inf= {row.instance}")
        else:
            if pd.notna(row.restored):
                lines.append(f"=best= {row.instance} {int(row.restored)}")
            if pd.notna(row.upper_bound):
                lines.append(f"=bestdual= {row.instance} {int(math.floor(row.upper_bound))}")
    return "\n".join(lines) + "\n"


def references_from_solu(
    exact_dir: Path, names: Sequence[str], instances: Mapping[str, Any] | None = None
) -> pd.DataFrame:
    """References of ``names`` that only a ``.solu`` record gives, in the frame shape of
    :func:`grassland.app.report.load.load_references` (no plan: ``tour``/``sigma`` empty);
    the records of ``instances`` (by name) are checked against them (:func:`check_record`)."""
    import pandas as pd

    recs = read_solu_dir(exact_dir, instances)
    rows: list[tuple[str, str, float | None, float | None]] = []
    for name in names:
        r = recs.get(name)
        if r is None:
            continue
        if r.status == "optimal":
            rows.append((name, "optimal", r.value, r.value))
        elif r.status == "infeasible":
            rows.append((name, "infeasible", 0, 0))
        elif r.value is not None:
            if r.bound is None:
                rows.append((name, "best known", r.value, r.value))
            else:
                rows.append((name, "feasible", r.value, r.bound))
    df = pd.DataFrame(rows, columns=["instance", "status", "restored", "upper_bound"])
    df["tour"] = [[] for _ in range(len(df))]
    df["sigma"] = [[] for _ in range(len(df))]
    return df.set_index("instance")


# --- reference plans as solution files --------------------------------------------------------


def reference_solution(inst: Any, row: pd.Series, source: str) -> dict[str, Any]:
    """The ``grassland-solution/1`` dict of a reference row, re-scored by the core evaluator."""
    import numpy as np

    from grassland.core.result import Result
    from grassland.core.solution import build_solution

    tour = inst.tour_from_ids(list(row["tour"])) if len(row["tour"]) else None
    sigma = np.asarray(list(row["sigma"]), dtype=np.int64) if tour is not None else None
    stats: dict[str, Any] = {"status": str(row["status"]), "reference": source}
    if row.get("upper_bound") is not None and not _nan(row["upper_bound"]):
        ub = float(row["upper_bound"])
        stats["upper_bound"] = int(ub) if ub.is_integer() else ub
    if row.get("gap") is not None and not _nan(row["gap"]):
        stats["gap"] = float(row["gap"])
    seconds = row.get("seconds")
    runtime = 0.0 if seconds is None or _nan(seconds) else float(seconds)
    data, _ = build_solution(inst, "exact", None, Result(tour, sigma, runtime, None, stats))
    return data


def _nan(v: Any) -> bool:
    return isinstance(v, float) and math.isnan(v)


def _reference_files(exact_dir: Path) -> list[tuple[Path, pd.DataFrame]]:
    """Every reference file of ``exact_dir`` (``*.csv`` of run records) with its frame of
    :func:`grassland.app.exact_set.reference_frame`."""
    from grassland.app.exact_set import read_references, reference_frame

    return [(path, reference_frame(read_references(path)))
            for path in sorted(Path(exact_dir).glob("*.csv"))]  # fmt: skip


def _reference_rows(exact_dir: Path) -> pd.DataFrame:
    """Every reference row with the file it came from (``_source``), one per instance: the row
    that :func:`grassland.app.report.load.load_references` picks (optimal first, then the
    tighter bound)."""
    import pandas as pd

    from grassland.app.report.load import load_references

    frames = [df.assign(_source=path.name) for path, df in _reference_files(exact_dir)]
    if not frames:
        return pd.DataFrame(columns=["instance", "status", "restored", "upper_bound", "_source"])
    rows = pd.concat(frames, ignore_index=True)
    picked = load_references(exact_dir)
    keep = []
    for name, ref in picked.iterrows():
        mine = rows[(rows["instance"] == name) & (rows["status"] == ref["status"])]
        mine = mine[mine["upper_bound"] == ref["upper_bound"]]
        keep.append(mine.iloc[0])
    return pd.DataFrame(keep).reset_index(drop=True)


def write_references(exact_dir: Path, instances_dir: Path) -> list[Path]:
    """Write ``X.solu`` for every ``X.csv`` and ``solutions/NAME.json`` for every reference."""

    from grassland.core.instance import read_instance
    from grassland.core.io import atomic_write_text
    from grassland.core.solution import dumps_solution

    # a reference CSV can come from anywhere: its names become file names only if valid, and
    # all are checked before anything is written
    rows = [(_row_name(row["instance"], str(row["_source"])), row)
            for _, row in _reference_rows(exact_dir).iterrows()]  # fmt: skip
    written = []
    for path, df in _reference_files(exact_dir):
        out = path.with_suffix(".solu")
        atomic_write_text(out, solu_lines(df))
        written.append(out)
    sol_dir = Path(exact_dir) / "solutions"
    sol_dir.mkdir(exist_ok=True)
    for name, row in rows:
        inst_path = Path(instances_dir) / f"{name}.json"
        if not inst_path.is_file():
            continue
        data = reference_solution(read_instance(inst_path), row, str(row["_source"]))
        out = sol_dir / f"{name}.json"
        atomic_write_text(out, dumps_solution(data))
        written.append(out)
    return written


def _row_name(name: object, source: str) -> str:
    """A reference row's instance name, checked before it becomes part of a path."""
    from grassland.core.instance import check_name

    try:
        return check_name(name)
    except InputError as exc:
        raise InputError(f"{source}: instance {exc}") from None


def check_references(exact_dir: Path, instances_dir: Path) -> list[str]:
    """Every problem found (empty when all is well): a shipped instance with no ``.solu``
    record, a record that disagrees with its CSV row, a reference plan missing or not
    re-scoring to its value."""

    from grassland.core.instance import read_instance
    from grassland.core.solution import read_plan

    problems: list[str] = []
    recs = read_solu_dir(exact_dir)
    names = sorted(p.stem for p in Path(instances_dir).glob("*.json"))
    for name in names:
        if name not in recs:
            problems.append(f"{name}: no .solu record")
    for path, df in _reference_files(exact_dir):
        expected = parse_solu(solu_lines(df), str(path))
        for name, want in expected.items():
            if recs.get(name) != want:
                problems.append(f"{name}: .solu says {recs.get(name)}, {path.name} says {want}")
    sol_dir = Path(exact_dir) / "solutions"
    for name in names:
        rec = recs.get(name)
        if rec is None or rec.status == "infeasible":
            continue
        sol = sol_dir / f"{name}.json"
        if not sol.is_file():
            problems.append(f"{name}: no reference plan {sol}")
            continue
        from grassland.core.evaluator import evaluate

        inst = read_instance(Path(instances_dir) / f"{name}.json")
        try:
            check_record(rec, inst, f"{exact_dir}")
            tour, sigma = read_plan(inst, sol)
        except InputError as exc:
            problems.append(f"{name}: {exc}")
            continue
        ev = evaluate(inst, tour, sigma)
        if not ev.feasible:
            problems.append(
                f"{name}: the reference plan is infeasible ({'; '.join(ev.violations)})"
            )
        elif rec.value is not None and ev.restored != rec.value:
            problems.append(f"{name}: the reference plan restores {ev.restored}, not {rec.value}")
    return problems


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
    from grassland.app import data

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
