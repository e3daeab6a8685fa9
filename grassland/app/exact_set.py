"""``grassland exact-set`` (``make exact N=8``): proven optima for every instance of a shipped set.

Writes ``<out-dir>/n<N>.csv`` (``<set>-n<N>.csv`` for a set other than ``small``; ``<name>.csv``
for instance files named on the command line with ``--name``), its ``.md`` view and its ``.solu``
lines, all atomically once every instance is done, the rows in name order.

One proof per task (:class:`grassland.app.campaign.Task`, run by
:func:`grassland.app.campaign.execute`, as ``grassland compare`` runs its runs): one after
another by default, ``--jobs N`` at once in local worker processes (joblib), or on a running Dask
scheduler (``--scheduler ADDRESS``). Every task is guarded the same way (the run's child process,
its memory limit and its hard stop; threads on a Dask worker), so the files a parallel run writes
equal a serial run's apart from the timings (``runtime_s`` and the seconds in ``stats``), as long
as no proof is cut short by its time limit. A task that fails is an error row (``status`` error,
no plan) with its message on stderr, and the command exits 1; no file is ever half written.

Every reference file under ``results/exact/`` has one schema: the columns of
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
import sys
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from grassland.app import algorithms, runner, validate
from grassland.app.campaign import (
    Task,
    cap_jobs,
    dask_rows,
    joblib_rows,
    serial_rows,
    usable_cores,
)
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
    p.add_argument("files", nargs="*", type=Path, metavar="INSTANCE",
                   help="instance files to prove instead of a shipped set (needs --name; "
                   "not with --set or --n)")
    p.add_argument("--set", default=None,
                   help=f"one of {', '.join(sorted(SETS))} (default small)")
    p.add_argument("--n", type=int, default=None, help="only the instances with this N")
    p.add_argument("--name", default=None, metavar="STEM",
                   help="with instance files: write STEM.csv, STEM.md and STEM.solu")
    p.add_argument("--time-limit", type=float, default=600.0, help="seconds per instance")
    p.add_argument("--threads", type=int, default=1,
                   help="threads of each proof (HiGHS, labelling, ng-route; 1: reproducible)")
    p.add_argument("--method", default="milp", help="milp (default), labelling, ngroute or auto")
    p.add_argument("--jobs", type=int, default=None,
                   help="proofs at once in local worker processes, one proof per task "
                   "(default 1: one after another; capped by the cores and the memory; each "
                   "proof also uses --threads)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="send one task per proof to a running Dask distributed scheduler, "
                   "e.g. tcp://host:8786 (not with --jobs)")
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


def instance_list(paths: Sequence[Path]) -> list[tuple[Path, Instance]]:
    """The instance files named on the command line, read, in name order (the order of the
    rows); two files with one instance name are refused."""
    if not paths:
        raise InputError("no instance file given")
    pairs = [(path, read_instance(path)) for path in paths]
    validate.unique_instance_names([inst for _, inst in pairs], [path for path, _ in pairs])
    return sorted(pairs, key=lambda pair: _name_key(pair[1].name))


def _name_key(name: str) -> list[Any]:
    """Name order: ``uniform-s500-n30-i2`` before ``uniform-s1000-n30-i1`` (numbers as numbers);
    a mixed list falls back to text comparison of the same words."""
    return [(0, int(t[1:]), "") if t[1:].isdigit() else (1, 0, t) for t in name.split("-")]


def proof_tasks(
    instances: Sequence[Instance], time_limit: float, threads: int, method: str,
    memory_limit: int | None, isolate: bool = True,
) -> list[Task]:
    """One :class:`grassland.app.campaign.Task` per instance: the registry's ``exact`` with
    seed 0 and the parameters ``threads`` and ``method`` (the reference rows' ``params``)."""
    spec = algorithms.get("exact")
    params = {"threads": threads, "method": method}
    return [Task(inst.name, inst, spec, 0, 0, 0, dict(params), time_limit,
                 memory_limit, isolate=isolate) for inst in instances]  # fmt: skip


def reference_row(record: RunRecord) -> RunRecord:
    """A campaign record as a reference row: without the campaign's run number, seed, host and
    time of day (a reference row is the same whichever worker proved it)."""
    return record.replace(run=None, campaign_seed=None, host=None, finished_at=None)


def check_scheduler(address: str) -> str:
    """``address`` if it is one a Dask client can dial (``tcp://host:port``, ``host:port``,
    ``tls://``, ``inproc://`` ...); an :class:`InputError` otherwise, or without Dask."""
    try:
        from distributed.comm import parse_address  # optional: Dask, only for --scheduler
        from distributed.comm.addressing import parse_host_port
        from distributed.comm.registry import backends
    except ImportError:
        raise InputError("--scheduler: needs the optional package distributed "
                         "(pip install distributed)") from None  # fmt: skip
    try:
        scheme, location = parse_address(address.strip())
        if scheme not in backends:
            raise ValueError(f"unknown scheme {scheme!r} (known: {', '.join(sorted(backends))})")
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(location)
    except ValueError as exc:
        raise InputError(f"--scheduler: not a Dask scheduler address: {address!r} ({exc}); "
                         "e.g. tcp://host:8786") from None  # fmt: skip
    return address.strip()


def run_proofs(
    tasks: Sequence[Task], jobs: int = 1, scheduler: str | None = None
) -> Iterator[RunRecord]:
    """The tasks' records as they finish (any order): in this process's guard, on ``jobs``
    local workers or on the Dask scheduler at ``scheduler`` (the executors of
    :mod:`grassland.app.campaign`). A scheduler that cannot be reached before the first record
    is an :class:`InputError`."""
    rows: Iterable[RunRecord]
    if scheduler is not None:
        rows = dask_rows(tasks, scheduler)
    elif jobs > 1:
        rows = joblib_rows(tasks, jobs)
    else:
        rows = serial_rows(tasks)
    got = 0
    try:
        for row in rows:
            got += 1
            yield reference_row(row)
    except OSError as exc:
        if scheduler is not None and got == 0:
            raise InputError(f"--scheduler: no Dask scheduler answered at {scheduler} "
                             f"({exc})") from None  # fmt: skip
        raise
    finally:
        runner.shutdown()  # the serial proofs' guard process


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
        if args.files:
            raise InputError("--rescore: takes no instance files (it re-scores --out-dir)")
        if not out_dir.is_dir():
            raise InputError(f"--out-dir: {out_dir} is not a folder")
        written = rescore_dir(out_dir, args.instances_dir)
        print(f"re-scored and rewrote {len(written)} file(s) under {out_dir}")
        return 0
    time_limit, threads, method, jobs, memory, scheduler, capped = _check_run_flags(args)
    if args.files:
        if args.set is not None or args.n is not None:
            raise InputError("--set/--n: not with instance files (name the files, or a set)")
        if args.name is None:
            raise InputError("--name: required with instance files (the output file stem)")
        stem = _check_stem(args.name)
        pairs = instance_list(args.files)
        title = f"Exact references: {stem}, limit {time_limit:g} s"
    else:
        if args.name is not None:
            raise InputError("--name: only with instance files (a set's files are named "
                             "after the set and N)")  # fmt: skip
        set_name = "small" if args.set is None else args.set
        if args.n is None:
            raise InputError("--n: required (the instances with this N), unless --rescore")
        files = instance_files(args.instances_dir, set_name, args.n)
        pairs = [(path, read_instance(path)) for path in files]
        stem = f"n{args.n}" if set_name == "small" else f"{set_name}-n{args.n}"
        title = f"Exact references: set {set_name}, N = {args.n}, limit {time_limit:g} s"
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out-dir: {out_dir} is not a folder")
    if not out_dir.parent.is_dir():
        raise InputError(f"--out-dir: folder {out_dir.parent} does not exist")
    instances = [inst for _, inst in pairs]
    tasks = proof_tasks(instances, time_limit, threads, method, memory,
                        isolate=scheduler is None)  # Dask workers are threaded: no forking
    jobs = max(1, min(jobs, len(tasks)))  # no more local workers than proofs
    quiet = bool(getattr(args, "quiet", False))
    if capped is not None and not quiet:
        print(f"grassland: {capped}", file=sys.stderr)
    if (scheduler is not None or jobs > 1) and not quiet:
        where = f"Dask at {scheduler}" if scheduler else f"{jobs} local processes"
        print(f"{len(tasks)} proof(s) on {where}", file=sys.stderr, flush=True)
    done: dict[str, RunRecord] = {}
    for rec in run_proofs(tasks, jobs, scheduler):
        done[rec.instance] = rec
        if rec.status == "error":
            first = (rec.error or "?").splitlines()[0]
            print(f"{rec.instance}: failed: {first}", flush=True)
        else:
            print(
                f"{rec.instance}: {rec.exact_status} restored {rec.restored} "
                f"bound {rec.upper_bound} in {rec.runtime_s:.2f} s",
                flush=True,
            )
    records = [done[inst.name] for inst in instances]  # name order, whatever finished first
    out_dir.mkdir(exist_ok=True)
    write_reference_file(records, out_dir, stem, title)
    print(f"wrote {out_dir / stem}.csv, .md and .solu")
    failed = [r.instance for r in records if r.status == "error"
              or r.exact_status == "error" or (r.tour and not r.feasible)]  # fmt: skip
    if failed:
        print(f"solver failure on {', '.join(failed)} (a failed task: status error; "
              "exact_status error; or a plan the evaluator rejects: feasible 0)")  # fmt: skip
    return 1 if failed else 0


def _check_run_flags(
    args: argparse.Namespace,
) -> tuple[float, int, str, int, int, str | None, str | None]:
    """The checked time limit, threads, method, local jobs, memory per proof, scheduler and the
    note when ``--jobs`` was capped (every flag before anything runs)."""
    if not args.time_limit > 0:
        raise InputError(f"--time-limit: must be > 0, got {args.time_limit}")
    if args.threads < 1:
        raise InputError(f"--threads: must be >= 1, got {args.threads}")
    if args.method not in ("milp", "labelling", "ngroute", "auto"):
        raise InputError(f"--method: one of milp, labelling, ngroute, auto; got {args.method!r}")
    if args.jobs is not None:
        validate.count(args.jobs, "--jobs", 1, validate.MAX_JOBS)
    scheduler = None
    if args.scheduler is not None:
        if args.jobs is not None:
            raise InputError("--jobs: not with --scheduler (the cluster's workers run the "
                             "proofs)")  # fmt: skip
        scheduler = check_scheduler(args.scheduler)
        jobs, capped = usable_cores(), None  # as grassland compare: the driver's share
        memory = max(validate.default_memory_limit() // jobs, validate.MIN_MEMORY)
    else:
        jobs, memory, capped = cap_jobs(1 if args.jobs is None else args.jobs, None)
    return float(args.time_limit), int(args.threads), str(args.method), jobs, memory, \
        scheduler, capped


def _check_stem(name: str) -> str:
    """``--name``: a plain file stem (no folder, no suffix)."""
    stem = str(name).strip()
    if not stem or stem != Path(stem).name or stem.startswith(".") or stem.endswith(
            (".csv", ".md", ".solu")):
        raise InputError(f"--name: expected a plain file stem like uniform-n30, got {name!r}")
    return stem
