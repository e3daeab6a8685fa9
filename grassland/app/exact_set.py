"""``grassland exact-set`` (``make exact N=8``): proven optima for every instance of a shipped set.

Writes ``<out-dir>/n<N>.csv`` (``<set>-n<N>.csv`` for a set other than ``small``), its ``.md``
view and its ``.solu`` lines, all atomically once every instance is done. Every reference
file under ``results/exact/`` has one schema: the columns of
:class:`grassland.app.records.RunRecord` (the run store's), with ``algorithm`` ``exact``, the
solver's verdict in ``exact_status``, ``upper_bound`` and ``gap`` (a fraction), tours and sigma
as JSON lists of area ids, the solver's other numbers in ``stats``. Every plan goes through
:func:`grassland.core.solution.build_solution`, so ``restored``, ``energy`` and ``feasible`` are the
core evaluator's; a plan it rejects is written with ``feasible`` 0 and the command fails.

``grassland exact-set --rescore`` re-scores every committed reference file with the evaluator
and rewrites it (and its ``.md`` and ``.solu`` files) in this schema, without solving anything:
a plan whose evaluator total differs from the file is an error, and nothing is written.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path
from typing import Any

from grassland.app import algorithms
from grassland.app.records import RunRecord
from grassland.app.references import (  # noqa: F401 - re-exported: the names' old home
    markdown,
    read_references,
    reference_frame,
    reference_record,
    solu_text,
    write_reference_file,
)
from grassland.app.store import params_key
from grassland.app.versions import software_versions
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.generator import SETS
from grassland.core.instance import Instance, check_name, read_instance
from grassland.core.io import read_text


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", default="small", help=f"one of {', '.join(sorted(SETS))}")
    p.add_argument("--n", type=int, default=None, help="only the instances with this N")
    p.add_argument("--time-limit", type=float, default=600.0, help="seconds per instance")
    p.add_argument("--threads", type=int, default=1, help="HiGHS threads (1: reproducible)")
    p.add_argument("--method", default="milp", help="milp (default), labelling, ngroute or auto")
    p.add_argument("--rescore", action="store_true",
                   help="re-score and rewrite every reference file of --out-dir; solve nothing")
    p.add_argument("--instances-dir", type=Path, default=Path("instances"))
    p.add_argument("--out-dir", type=Path, default=Path("results/exact"))


def instance_files(instances_dir: Path, set_name: str, n: int) -> list[Path]:
    """The shipped instance files of ``set_name`` with ``n`` areas, in name order."""
    if set_name not in SETS:
        raise InputError(f"--set: expected one of {', '.join(sorted(SETS))}, got {set_name!r}")
    sizes = SETS[set_name][0]
    if n not in sizes:
        raise InputError(
            f"--n: set {set_name!r} has N in {', '.join(map(str, sizes))}, got {n}"
        )
    if not instances_dir.is_dir():
        raise InputError(f"--instances-dir: {instances_dir} is not a folder")
    files = sorted(
        instances_dir.glob(f"{set_name}-s*-n{n}-i*.json"),
        key=lambda f: [int(t[1:]) if t[1:].isdigit() else t for t in f.stem.split("-")],
    )
    if not files:
        raise InputError(f"no {set_name!r} instance files with N={n} under {instances_dir}")
    return files


def solve_record(path: Path, time_limit: float, threads: int, method: str) -> RunRecord:
    """Solve one instance file with ``exact``; its reference record."""
    inst = read_instance(path)
    params = {"threads": threads, "method": method}
    result = algorithms.run("exact", inst, time_limit=time_limit, params=params)
    return reference_record(inst, result, {**params, "time_limit": time_limit},
                            versions=software_versions())  # fmt: skip


# --- --rescore ---------------------------------------------------------------------------------

#: The layouts written before the one schema, and the parameters their files were made with.
_LEGACY_MILP = ["instance", "status", "restored", "upper_bound", "gap", "seconds", "tour",
                "sigma", "passes"]  # fmt: skip
_LEGACY_LABELLING = _LEGACY_MILP[:6] + ["cpu_s"] + _LEGACY_MILP[6:] + [
    "target_proved_infeasible", "labels", "labels_kept", "bound", "peak_memory_mb", "incumbent",
    "incumbent_source", "incumbent_seconds", "threads", "max_rss_mb"]  # fmt: skip


def _legacy_record(row: dict[str, str], layout: list[str]) -> RunRecord:
    """A record of a row in one of the layouts written before the one schema (no re-solving:
    the parameters are those the files' generators used, as far as they are known)."""
    num = {k: v for k, v in row.items() if k not in _LEGACY_MILP[:8] and v != ""}
    stats: dict[str, Any] = {}
    for k, v in num.items():
        try:
            stats[k] = int(v)
        except ValueError:
            try:
                stats[k] = float(v)
            except ValueError:
                stats[k] = v
    if layout is _LEGACY_MILP:
        params: dict[str, Any] = {"method": "milp", "threads": 1, "time_limit": 600.0}
    else:
        params = {"method": "labelling", "threads": stats.pop("threads"),
                  "incumbent": stats.get("incumbent_source")}  # fmt: skip
    return RunRecord.from_row({
        "instance": row["instance"], "algorithm": "exact", "seed": 0,
        "params_key": params_key(params), "params": params, "status": "ok",
        "restored": row["restored"], "runtime_s": row["seconds"],
        "exact_status": row["status"], "upper_bound": row["upper_bound"], "gap": row["gap"],
        "tour": [int(t) for t in row["tour"].split()],
        "sigma": [int(v) for v in row["sigma"].split()], "stats": stats,
    })  # fmt: skip


def _load_any(path: Path) -> list[RunRecord]:
    text = read_text(path)
    head = text.splitlines()[0].split(",") if text else []
    if head == list(RunRecord.header()):
        return read_references(path)
    for layout in (_LEGACY_MILP, _LEGACY_LABELLING):
        if head == layout:
            return [_legacy_record(r, layout) for r in csv.DictReader(io.StringIO(text))]
    raise InputError(f"{path}: not a reference file in a known layout")


def rescore(record: RunRecord, inst: Instance) -> RunRecord:
    """The record with ``restored``, ``energy`` and ``feasible`` from the core evaluator;
    :class:`InputError` when the evaluator's total is not the file's."""
    if not record.tour:
        return record.replace(restored=0, feasible=False, energy=None)
    ev = evaluate(inst, inst.tour_from_ids(list(record.tour)), list(record.sigma or []))
    if record.restored is not None and ev.restored != record.restored:
        raise InputError(f"{record.instance}: the file says restored {record.restored}, the "
                         f"evaluator {ev.restored}")  # fmt: skip
    gap, up = record.gap, record.upper_bound
    if up is not None and ev.feasible:
        gap = 0.0 if up <= 0 else (up - ev.restored) / up
    return record.replace(restored=ev.restored, feasible=ev.feasible, energy=ev.total, gap=gap)


def _set_of(stem: str) -> str:
    return "small" if stem.startswith("n") and stem[1:].isdigit() else stem.split("-")[0]


def rescore_dir(out_dir: Path, instances_dir: Path) -> list[Path]:
    """Re-score every ``*.csv`` of ``out_dir`` and rewrite it, its ``.md`` and each set's
    ``.solu`` (all checked before anything is written). Returns the paths written."""
    files = sorted(out_dir.glob("*.csv"))
    if not files:
        raise InputError(f"--out-dir: no reference files (*.csv) under {out_dir}")
    done: dict[Path, list[RunRecord]] = {}
    for path in files:
        recs = []
        for rec in _load_any(path):
            inst = read_instance(instances_dir / f"{check_name(rec.instance)}.json")
            recs.append(rescore(rec, inst))
        bad = [r.instance for r in recs if r.tour and not r.feasible]
        if bad:
            raise InputError(f"{path}: the evaluator rejects the plan of {', '.join(bad)}")
        done[path] = recs
    written: list[Path] = []
    for path, recs in done.items():
        stem = path.stem
        set_name = _set_of(stem)
        title = f"Exact references: set {set_name}" + (
            f", N = {stem[1:]}" if set_name == "small" else "")  # fmt: skip
        limits = {(r.params or {}).get("time_limit") for r in recs}
        if len(limits) == 1 and None not in limits:
            title += f", limit {limits.pop():g} s"
        written += write_reference_file(recs, out_dir, stem, title)
    return written


# --- the command -------------------------------------------------------------------------------


def command(args: argparse.Namespace) -> int:
    out_dir: Path = args.out_dir
    if args.rescore:
        if not out_dir.is_dir():
            raise InputError(f"--out-dir: {out_dir} is not a folder")
        written = rescore_dir(out_dir, args.instances_dir)
        print(f"re-scored and rewrote {len(written)} file(s) under {out_dir}")
        return 0
    if args.n is None:
        raise InputError("--n: required (the instances with this N), unless --rescore")
    if not args.time_limit > 0:
        raise InputError(f"--time-limit: must be > 0, got {args.time_limit}")
    if args.threads < 1:
        raise InputError(f"--threads: must be >= 1, got {args.threads}")
    if args.method not in ("milp", "labelling", "ngroute", "auto"):
        raise InputError(f"--method: one of milp, labelling, ngroute, auto; got {args.method!r}")
    files = instance_files(args.instances_dir, args.set, args.n)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out-dir: {out_dir} is not a folder")
    if not out_dir.parent.is_dir():
        raise InputError(f"--out-dir: folder {out_dir.parent} does not exist")
    records = []
    for path in files:
        rec = solve_record(path, args.time_limit, args.threads, args.method)
        records.append(rec)
        print(
            f"{rec.instance}: {rec.exact_status} restored {rec.restored} "
            f"bound {rec.upper_bound} in {rec.runtime_s:.2f} s",
            flush=True,
        )
    out_dir.mkdir(exist_ok=True)
    stem = f"n{args.n}" if args.set == "small" else f"{args.set}-n{args.n}"
    title = f"Exact references: set {args.set}, N = {args.n}, limit {args.time_limit:g} s"
    write_reference_file(records, out_dir, stem, title)
    print(f"wrote {out_dir / stem}.csv, .md and .solu")
    failed = [r.instance for r in records
              if r.exact_status == "error" or (r.tour and not r.feasible)]  # fmt: skip
    if failed:
        print(f"solver failure on {', '.join(failed)} (exact_status error, or a plan the "
              "evaluator rejects: feasible 0)")  # fmt: skip
    return 1 if failed else 0
