"""``grassland score``: gap tables for solution files written by any program.

``grassland score --instances PATH... --solutions DIR --out-dir OUT`` reads every ``*.json``
under ``DIR`` (sub-folders included) as a ``grassland-solution/1`` file, matches it to an
instance by its ``instance`` field, re-scores its plan with the core evaluator (the file's own
``restored``, ``feasible`` and ``energy`` are ignored) and writes what ``compare`` writes: the
tables of :mod:`grassland.app.report` (markdown, CSV, LaTeX) under ``OUT/tables``, the figures
under ``OUT/figures``, ``OUT/README.md``, and the runs as a store ``OUT/runs.sqlite`` (for
``grassland export``).

A file needs ``format``, ``instance``, ``tour`` and ``sigma``; ``algorithm`` (default
``unknown``), ``seed``, ``runtime_s`` and ``history`` are used when present. A file that is no
plan of its instance (a tour that misses an area, sigma out of range, ...) is stored as a failed
run with the reason, never scored; a file that is not a solution file at all is counted as
failed. Either makes the command exit 1 after one line with the count. A file for an instance
that was not given is skipped (and counted).

Refused with one line (exit 2), before anything is written: two files of one run (the same
instance, algorithm and seed; a file without a seed gets the smallest seed no other file of its
instance and algorithm has), naming both; a reference that a scored plan contradicts (a feasible
plan restoring more than the proven optimum or upper bound, or any feasible plan of an instance
recorded infeasible), naming the file; a reference value outside ``[0, C]``, ``C`` the sum of the
capacities of the instance's restorable areas; an ``--exact-dir`` that is not a folder. The
tables cover the instances that some file matched, not every instance given.

``score`` scores plans, it does not re-optimise them: the paths table's shortest plan is the
shortest tour among the files with its own re-scored allocation (a campaign report gives that
tour its exact allocation: the one its ``ortools-dp`` run stored, else solved, a dynamic
programme of minutes at N = 200; :func:`grassland.app.report.plans.scenario_plans`), so the
cost is reading, re-scoring and drawing. When every file is refused, no table is written: the
runs are stored as failed and counted (exit 1).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from grassland.app import campaign, solu, sources
from grassland.app.algorithms import history_from
from grassland.app.records import RunRecord
from grassland.app.store import Store, params_key
from grassland.core.errors import InputError
from grassland.core.instance import Instance, read_instance
from grassland.core.io import loads_strict, read_text
from grassland.core.result import Result
from grassland.core.solution import FORMAT, build_solution, parse_plan


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--instances", nargs="+", required=True, metavar="PATH|GLOB",
                   help="instance files, folders or glob patterns")  # fmt: skip
    p.add_argument("--solutions", nargs="+", required=True, type=Path, metavar="DIR",
                   help="folders of solution files (searched recursively) or files")  # fmt: skip
    p.add_argument("--out-dir", type=Path, required=True)
    p.add_argument("--exact-dir", type=Path, default=None,
                   help="exact references (default: OUT_DIR/exact, then the shipped ones)")
    p.add_argument("--require-references", action="store_true",
                   help="refuse an instance that has no reference (an optimum or bound), "
                   "instead of measuring its gaps against the best plan scored")
    p.add_argument("--name", default=None, help="the title of the tables (default: OUT_DIR's name)")


def solution_files(items: Sequence[Path]) -> list[Path]:
    out: list[Path] = []
    for item in items:
        if item.is_dir():
            out += sorted(p for p in item.rglob("*.json") if p.is_file())
        elif item.is_file():
            out.append(item)
        else:
            raise InputError(f"--solutions: {item}: no such file or folder")
    if not out:
        raise InputError(f"--solutions: no *.json file under {', '.join(map(str, items))}")
    return out


def _seed(value: Any) -> int | None:
    if isinstance(value, bool) or not isinstance(value, int):
        return None
    return value


def score_file(path: Path, by_name: dict[str, Instance], label: str) -> dict[str, Any] | str:
    """The store row of one solution file (the fields of a
    :class:`grassland.app.records.RunRecord`), or a string saying why it is no solution file.

    The row has ``status`` ``ok`` (re-scored plan) or ``error`` (a plan that is not a plan of
    its instance). ``seed`` is filled in later when the file has none.
    """
    try:
        text = read_text(path)
        data = loads_strict(text, str(path))
    except InputError as exc:  # names the file; JSON nested 10^5 deep too (no RecursionError)
        return str(exc)
    except UnicodeDecodeError as exc:
        return f"{path}: not UTF-8 text ({exc})"
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        return f"{path}: not a {FORMAT} file"
    name = data.get("instance")
    if not isinstance(name, str):
        return f"{path}: instance: expected the instance name"
    if name not in by_name:
        return "unmatched"
    inst = by_name[name]
    algorithm = data.get("algorithm")
    algorithm = algorithm if isinstance(algorithm, str) and algorithm else "unknown"
    params = {"file": label}
    row: dict[str, Any] = {
        "instance": name, "algorithm": algorithm, "seed": _seed(data.get("seed")),
        "params_key": params_key(params), "params": params, "run": None,
    }  # fmt: skip
    try:
        tour, sigma = parse_plan(inst, text, str(path))
        history = history_from(data.get("history"), f"{path}: history:")
    except InputError as exc:
        row.update(status="error", error=f"{type(exc).__name__}: {exc}")
        return row
    runtime = data.get("runtime_s")
    seconds = 0.0
    if isinstance(runtime, int | float) and not isinstance(runtime, bool) and runtime >= 0:
        seconds = float(runtime)
    result = Result(
        tour=tour if tour.size else None,
        sigma=sigma if tour.size else None,
        runtime_s=seconds,
        history=history,
    )
    sol, _ = build_solution(inst, algorithm, row["seed"], result)
    row.update(
        status="ok", restored=int(sol["restored"]), energy=float(sol["energy"]["total"]),
        feasible=bool(sol["feasible"]), runtime_s=float(sol["runtime_s"]), tour=sol["tour"],
        sigma=sol["sigma"], history=sol.get("history"),
    )  # fmt: skip
    return row


def _number_runs(rows: list[dict[str, Any]], files: Sequence[Path]) -> None:
    """Fill in missing seeds and the run numbers; two files of one run are refused.

    A file without a seed gets the smallest seed that no other file of its (instance,
    algorithm) has; ``run`` counts the files of each (instance, algorithm) in file order."""
    seen: dict[tuple[str, str, int], Path] = {}
    for row, path in zip(rows, files, strict=True):
        if row["seed"] is not None:
            key = (row["instance"], row["algorithm"], int(row["seed"]))
            if key in seen:
                raise InputError(
                    f"--solutions: {seen[key]} and {path} are both the run of {key[1]} on "
                    f"{key[0]} with seed {key[2]}; score takes one file per run: remove one "
                    "or give it its own seed"
                )
            seen[key] = path
    counters: dict[tuple[str, str], int] = {}
    for row, path in zip(rows, files, strict=True):
        k = (row["instance"], row["algorithm"])
        counters[k] = counters.get(k, 0) + 1
        row["run"] = counters[k] - 1
        if row["seed"] is None:
            seed = 0
            while (*k, seed) in seen:
                seed += 1
            row["seed"] = seed
            seen[(*k, seed)] = path


def _solu_source(name: str, ref_dirs: Sequence[Path]) -> str:
    """Where the reference of ``name`` was read: the first ``.solu`` or ``.csv`` file of the
    reference folders that names it (for messages)."""
    for d in ref_dirs:
        for path in sorted(Path(d).glob("*.csv")) if Path(d).is_dir() else []:
            text = path.read_text(encoding="utf-8", errors="replace")
            if re.search(rf"^{re.escape(name)},", text, re.MULTILINE):
                return str(path)
        for path in sorted(Path(d).glob("*.solu")) if Path(d).is_dir() else []:
            try:
                if name in solu.parse_solu(read_text(path), str(path)):
                    return str(path)
            except InputError:
                continue
    return "the references"


def check_references(rows: Sequence[dict[str, Any]], files: Sequence[Path], refs: Any,
                     ref_dirs: Sequence[Path], by_name: dict[str, Instance]) -> None:  # fmt: skip
    """Refuse (one line of :class:`InputError`) a reference of a scored instance that is out
    of ``[0, C]`` (``C`` the sum of its capacities, :func:`grassland.app.solu.capacity_sum`) or
    that a scored feasible plan contradicts: more restored than the optimum or upper bound it
    records, or a feasible plan of an instance it records infeasible. Gaps against such a
    reference were negative (-250 % for an ``=opt=`` 10 and a plan restoring 35)."""
    # the references in use only: one that find_references dropped as proved on another
    # instance of the same name (with other capacities) is no reason to refuse
    for name, ref in refs.iterrows():
        top = solu.capacity_sum(by_name[str(name)])
        for col in ("restored", "upper_bound"):
            v = ref.get(col)
            if v is not None and not (isinstance(v, float) and math.isnan(v)) and \
                    not 0 <= float(v) <= top:  # fmt: skip
                raise InputError(
                    f"{_solu_source(str(name), ref_dirs)}: the reference of {name} says "
                    f"{col} {float(v):g}, outside [0, {top}] ({top} being the sum of the "
                    "capacities of its restorable areas); the reference is wrong"
                )
    for row, path in zip(rows, files, strict=True):
        name = row["instance"]
        if row["status"] != "ok" or not row.get("feasible") or name not in refs.index:
            continue
        ref, restored = refs.loc[name], int(row["restored"])
        status, ub = str(ref["status"]), ref.get("upper_bound")
        if status == "infeasible":
            said = "that it is infeasible"
        elif status != "best known" and ub is not None and not math.isnan(float(ub)) \
                and restored > float(ub) + 1e-9:  # fmt: skip
            what = "optimum" if status == "optimal" else "upper bound"
            said = f"a proven {what} of {float(ub):g}"
        else:
            continue
        raise InputError(
            f"{_solu_source(name, ref_dirs)}: the reference of {name} says {said}, but "
            f"{path} holds a feasible plan restoring {restored} (re-scored by the evaluator); "
            "the reference is wrong: fix or remove it"
        )


def command(args: argparse.Namespace) -> int:
    from grassland.app.report import write  # heavy: pandas, scipy, matplotlib; --help without

    quiet, verbose = getattr(args, "quiet", False), getattr(args, "verbose", False)
    files = sources.expand_instances(args.instances)
    instances = [read_instance(f) for f in files]
    by_name = {i.name: i for i in instances}
    if len(by_name) != len(instances):
        raise InputError("--instances: two files hold the same instance name")
    sols = solution_files(args.solutions)
    if args.out_dir.exists() and not args.out_dir.is_dir():
        raise InputError(f"--out-dir: {args.out_dir} is not a folder")
    if args.exact_dir is not None and not args.exact_dir.is_dir():  # a typo is no "no reference"
        raise InputError(f"--exact-dir: {args.exact_dir} is not a folder")
    rows, row_files, broken, unmatched = [], [], [], 0
    base = os.path.commonpath([str(p.resolve().parent) for p in sols])
    for path in sols:
        got = score_file(path, by_name, os.path.relpath(path.resolve(), base))
        if got == "unmatched":
            unmatched += 1
        elif isinstance(got, str):
            broken.append(got)
        else:
            rows.append(got)
            row_files.append(path)
    _number_runs(rows, row_files)
    if unmatched and not quiet:
        print(f"{unmatched} solution file(s) name an instance that was not given; skipped",
              file=sys.stderr)  # fmt: skip
    matched = {row["instance"] for row in rows}
    instances = [i for i in instances if i.name in matched]  # the instances scored
    ref_dirs = sources.reference_dirs(args.out_dir, args.exact_dir, files)
    refs = sources.find_references(instances, ref_dirs) if instances else None
    if refs is not None:
        if getattr(args, "require_references", False):
            sources.require_references(instances, refs, ref_dirs)
        check_references(rows, row_files, refs, ref_dirs, {i.name: i for i in instances})
        missing = sources.no_reference_line(args.name or args.out_dir.resolve().name,
                                            instances, refs)  # fmt: skip
        if missing is not None:
            print(missing, file=sys.stderr)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    db = args.out_dir / "runs.sqlite"
    tmp = args.out_dir / ".runs.sqlite.tmp"
    for leftover in (tmp, Path(f"{tmp}-wal"), Path(f"{tmp}-shm")):
        leftover.unlink(missing_ok=True)
    with Store(tmp) as store:
        for row in rows:
            store.add(RunRecord.from_row(row))
        frame = store.frame()
    os.replace(tmp, db)  # a fresh store every time: a file removed from DIR leaves no row
    label = args.name or args.out_dir.resolve().name
    # tables and figures of the plans scored: none when every file was refused (the runs are
    # stored as failed and counted below, exit 1)
    written = write.write_scored(label, frame, instances, refs, len(rows), args.out_dir)
    if not quiet:
        ok = int((frame["status"] == "ok").sum()) if len(frame) else 0
        print(f"scored {ok} plan(s) from {len(sols)} file(s); wrote {len(written)} table/figure "
              f"file(s) under {args.out_dir}", file=sys.stderr)  # fmt: skip
    status = campaign.failed_runs(frame, verbose) if len(frame) else 0
    if broken:
        for line in broken if verbose else broken[:1]:
            print(f"not a solution: {line}", file=sys.stderr)
        print(f"{len(broken)} file(s) are not solution files", file=sys.stderr)
        status = 1
    if not rows and not broken:
        raise InputError("score: no solution file names one of the given instances")
    return status
