"""Campaigns (``grassland compare``, ``make compare``): algorithms x instances x runs.

A campaign is a list of :class:`Task` s, one per (instance, algorithm, run). Seeds come from one
campaign seed through :class:`numpy.random.SeedSequence`: run ``r`` of instance ``I`` gets the
same seed for every algorithm (common random numbers), and the seed does not depend on which other
instances or algorithms are in the campaign. Tasks run in parallel over local cores with joblib
(loky) or on a cluster through Dask distributed (``--scheduler ADDRESS``). Workers only compute;
the driver writes each finished run as one row of the SQLite store (:mod:`grassland.app.store`) the
moment it arrives, so a campaign killed at any moment and started again skips what is done.
A run that raises is stored with its traceback, not dropped. Every plan is re-scored by the core
evaluator (:func:`grassland.core.solution.build_solution`) before it is stored; in a campaign
with outside algorithms the driver, which never imports them, re-scores every row again as it
arrives (:func:`rescore_row`), so a plugin that forged the evaluator of a worker changes nothing.
The run key of an outside algorithm includes what defines it (:func:`algorithms.run_source`:
the ``exec:`` command, the file's sha256, the entry point's version); the built-ins' keys are
their parameters and time limit alone.

Each run goes through :func:`grassland.app.runner.run` (a child process with the memory limit and
the hard stop; Ctrl-C stops the campaign at once, every stored row complete). Local worker
processes die with the driver (``PR_SET_PDEATHSIG``). The counts printed are counted in the store
after the run: a run another process stored first is reported as such, never as done here.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import socket
import sys
import time
import traceback
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from grassland.app import algorithms, data, export, runner, sources, validate
from grassland.app.algorithms import AlgorithmSpec
from grassland.app.flags import add_run_limits, param_value
from grassland.app.records import RunRecord
from grassland.app.store import Store, params_key
from grassland.app.versions import software_versions
from grassland.core.errors import InputError
from grassland.core.instance import Instance, dumps_instance, parse_instance, read_instance
from grassland.core.io import same_file
from grassland.core.solution import build_solution, rescore

#: The campaign seed when none is given.
DEFAULT_CAMPAIGN_SEED = 2024
#: Instance size used for ``--set small`` when ``--n`` is not given: the default ``make compare``
#: (30 instances, every heuristic, 3 runs) finishes well within 15 minutes on 2 cores.
DEFAULT_SMALL_N = 8


@dataclass(frozen=True)
class Task:
    """One run to do. Carries the instance as JSON text so that any worker, local or remote,
    needs nothing but the installed package, and the registry entry so that an algorithm
    registered only in the driver (a plugin, a test double) runs on workers too."""

    instance: str
    instance_json: str
    spec: AlgorithmSpec
    seed: int
    run: int
    campaign_seed: int
    params: Mapping[str, Any] = field(default_factory=dict)
    time_limit: float | None = None
    #: bytes one run may claim (:func:`grassland.app.runner.run`); not part of the run's key
    memory_limit: int | None = field(default=None, compare=False)
    #: run in a forked child (local runs); False on a Dask cluster, whose workers are threaded
    isolate: bool = field(default=True, compare=False)
    #: the driver's process id: a worker process (another pid) dies with its driver
    driver_pid: int = field(default_factory=os.getpid, compare=False)
    #: what defines an outside algorithm besides its parameters (:func:`algorithms.run_source`);
    #: ``None`` for the built-ins
    source: Mapping[str, Any] | None = None

    @property
    def algorithm(self) -> str:
        return self.spec.name

    @property
    def params_record(self) -> dict[str, Any]:
        """What identifies the setting of a run: the parameters and the time limit (and, for an
        outside algorithm, its source: a changed command, file or version is a new run)."""
        record = {**dict(self.params), "time_limit": self.time_limit}
        if self.source is not None:
            record["algorithm_source"] = dict(self.source)
        return record

    @property
    def key(self) -> tuple[str, str, int, str]:
        return (self.instance, self.algorithm, self.seed, params_key(self.params_record))


def derive_seed(campaign_seed: int, instance: str, run: int) -> int:
    """Seed of run ``run`` on ``instance``: a 63-bit integer from ``SeedSequence``.

    The instance enters by a checksum of its name, so the seed is stable when the campaign's
    instance list changes.
    """
    ss = np.random.SeedSequence(campaign_seed, spawn_key=(zlib.crc32(instance.encode()), run))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def plan_tasks(
    instances: Sequence[Instance],
    specs: Sequence[AlgorithmSpec],
    runs: int,
    campaign_seed: int,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    time_limit: float | None = None,
    memory_limit: int | None = None,
) -> list[Task]:
    """Every (instance, algorithm, run) task; ``params[name]`` overrides per algorithm."""
    if runs < 1:
        raise InputError(f"--runs: must be >= 1, got {runs}")
    params = params or {}
    sources = {spec.name: algorithms.run_source(spec) for spec in specs}
    tasks = []
    for inst in instances:
        text = dumps_instance(inst)
        for r in range(runs):
            seed = derive_seed(campaign_seed, inst.name, r)
            for spec in specs:
                tasks.append(
                    Task(inst.name, text, spec, seed, r, campaign_seed,
                         dict(params.get(spec.name, {})), time_limit, memory_limit,
                         source=sources[spec.name])
                )  # fmt: skip
    return tasks


_WORKER_READY: set[int] = set()


def _worker_setup(task: Task) -> None:
    """In a local worker process (not the driver): die with the driver, once per process (the
    loky initializer asks too; a worker started otherwise asks here)."""
    pid = os.getpid()
    if pid == task.driver_pid or pid in _WORKER_READY or not task.isolate:
        return
    _WORKER_READY.add(pid)
    runner.die_with_parent()


def execute(task: Task) -> RunRecord:
    """Run one task and return its record; an exception becomes an ``error`` record."""
    _worker_setup(task)
    start = time.perf_counter()
    inst_name, algorithm, seed, pkey = task.key
    common: dict[str, Any] = {
        "run": task.run, "campaign_seed": task.campaign_seed, "params": task.params_record,
        "versions": software_versions(), "host": socket.gethostname(),
    }  # fmt: skip
    try:
        if algorithm not in algorithms.REGISTRY:  # a plugin known to the driver only
            if task.spec.kind != "outside":  # (outside code is imported only in a run's child)
                task.spec.load()  # importing its module may register it
            if algorithm not in algorithms.REGISTRY:
                algorithms.register(task.spec)
        inst = parse_instance(task.instance_json, inst_name)
        result = runner.run(
            algorithm, inst, seed=seed, time_limit=task.time_limit, params=task.params,
            memory_limit=task.memory_limit, isolate=task.isolate, persistent=True,
            started=start,  # --time-limit holds for the task: counted from its start here
        )  # fmt: skip
        data, _ = build_solution(inst, algorithm, seed, result)
        return RunRecord.from_solution(data, params_key=pkey, **common, finished_at=_now())
    except runner.RunFailed as exc:  # out of memory, raised, or died: a failed run
        error = f"{exc.kind}: {exc.message}\n{exc.details}"
    except Exception as exc:  # noqa: BLE001 - a failed run is a result too
        error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"
    return RunRecord(
        instance=inst_name, algorithm=algorithm, seed=seed, params_key=pkey, status="error",
        runtime_s=time.perf_counter() - start, error=error, finished_at=_now(), **common,
    )  # fmt: skip


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


#: ``--max-evaluations`` reaches these kinds of algorithm (the searches that count plans);
#: ``greedy``, ``exact`` and ``ortools-dp`` score one plan per tour and take no budget.
BUDGET_KINDS = ("cooperative", "noncooperative")


def accepts_budget(spec: AlgorithmSpec) -> bool:
    return spec.kind in BUDGET_KINDS and spec.preset.get("allocation") != "dp"


# --- running ----------------------------------------------------------------------------------


def _serial(tasks: Sequence[Task]) -> Iterator[RunRecord]:
    for t in tasks:
        yield execute(t)


def _joblib(tasks: Sequence[Task], jobs: int) -> Iterator[RunRecord]:
    # heavy: joblib (loky) loads only for --jobs N
    from joblib import Parallel, delayed
    from joblib._parallel_backends import LokyBackend

    # each worker asks to die with the driver as it starts, before its first task
    backend = LokyBackend(initializer=runner.die_with_parent)
    par = Parallel(n_jobs=jobs, backend=backend, return_as="generator_unordered", batch_size=1)
    yield from par(delayed(execute)(t) for t in tasks)


def _dask(tasks: Sequence[Task], scheduler: str) -> Iterator[RunRecord]:
    from distributed import Client, as_completed  # optional: Dask, only for --scheduler

    with Client(scheduler) as client:
        futures = client.map(execute, list(tasks), pure=False)
        by_future = dict(zip(futures, tasks, strict=True))
        for fut in as_completed(futures):
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker: store the run as an error
                row = _error_row(by_future[fut], f"{type(exc).__name__}: {exc} (on the cluster)")
                yield row
            fut.release()


def _error_row(task: Task, message: str) -> RunRecord:
    inst_name, algorithm, seed, pkey = task.key
    return RunRecord(
        instance=inst_name, algorithm=algorithm, seed=seed, params_key=pkey, run=task.run,
        campaign_seed=task.campaign_seed, params=task.params_record, status="error",
        error=message, versions=software_versions(), finished_at=_now(),
    )  # fmt: skip


@dataclass
class CampaignSummary:
    """What a campaign did, counted in the store after the run."""

    total: int
    skipped: int  # already in the store when the campaign started
    done: int  # rows this invocation stored
    errors: int  # of those, runs that raised
    not_stored: int = 0  # finished but refused by the store: their key was stored meanwhile


def run_campaign(
    tasks: Sequence[Task],
    store: Store,
    *,
    jobs: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
    retry_errors: bool = False,
    on_row: Callable[[RunRecord], None] | None = None,
) -> CampaignSummary:
    """Run the tasks that the store does not hold yet; store each row as soon as it finishes.

    ``jobs == 1`` runs in this process; ``jobs > 1`` uses joblib's loky processes; a
    ``scheduler`` address sends the tasks to a Dask distributed cluster instead.
    """
    if retry_errors:
        store.delete_errors([t.key for t in tasks])
    stored = store.keys()
    todo = [t for t in tasks if t.key not in stored]
    summary = CampaignSummary(total=len(tasks), skipped=len(tasks) - len(todo), done=0, errors=0)
    if not todo:
        return summary
    added: set[tuple[str, str, int, str]] = set()
    try:
        _drive(todo, store, summary, jobs, scheduler, progress, on_row, added)
    finally:  # also after Ctrl-C: the counts are what the store holds
        runner.shutdown()  # the serial runs' guard process
        summary.done = len(added & store.keys())
    return summary


def _drive(
    todo: Sequence[Task],
    store: Store,
    summary: CampaignSummary,
    jobs: int,
    scheduler: str | None,
    progress: bool,
    on_row: Callable[[RunRecord], None] | None,
    added: set[tuple[str, str, int, str]],
) -> None:
    if scheduler is not None:
        rows: Iterable[RunRecord] = _dask(todo, scheduler)
    elif jobs > 1:
        rows = _joblib(todo, jobs)
    else:
        rows = _serial(todo)
    if any(t.spec.kind == "outside" for t in todo):  # their workers may have run plugin code
        rows = _rescored(rows, todo)
    with tqdm(
        total=summary.total, initial=summary.skipped, unit="run", disable=not progress,
        dynamic_ncols=True, smoothing=0.05, file=sys.stderr,
    ) as bar:  # fmt: skip
        for row in rows:
            if store.add(row):
                added.add((row.instance, row.algorithm, int(row.seed), row.params_key))
                summary.errors += row.status == "error"
            else:  # a concurrent campaign stored this run first: its row stands
                summary.not_stored += 1
            bar.update(1)
            if row.status == "error":
                bar.set_postfix(errors=summary.errors)
            if on_row is not None:
                on_row(row)


def _rescored(rows: Iterable[RunRecord], tasks: Sequence[Task]) -> Iterator[RunRecord]:
    """Each row re-scored here, in the driver (which never imports outside code)."""
    texts = {t.instance: t.instance_json for t in tasks}
    parsed: dict[str, Instance] = {}
    for row in rows:
        if row.instance not in parsed and row.instance in texts:
            parsed[row.instance] = parse_instance(texts[row.instance], row.instance)
        inst = parsed.get(row.instance)
        yield row if inst is None else rescore_row(row, inst)


def rescore_row(row: RunRecord, inst: Instance) -> RunRecord:
    """``row`` with ``restored``, ``feasible``, ``energy`` and the violations the evaluator
    gives its plan here (:func:`grassland.core.solution.rescore`); a plan that is no plan of
    ``inst`` makes the row an error. Rows without a plan are returned as they are."""
    if row.status != "ok" or not row.tour:
        return row
    try:
        tour = inst.tour_from_ids([int(i) for i in row.tour])
        sigma = np.asarray([int(s) for s in row.sigma or []], dtype=np.int64)
        ev = rescore(inst, tour, sigma)
    except Exception as exc:  # noqa: BLE001 - a row whose plan cannot even be scored
        return row.replace(status="error", restored=None, feasible=None, energy=None,
                           error=f"PluginError: the stored plan is no plan of {inst.name} "
                           f"({type(exc).__name__}: {exc})")  # fmt: skip
    stats = {k: v for k, v in (row.stats or {}).items() if k != "violations"}
    if not ev.feasible:
        stats["violations"] = list(ev.violations)
    if (row.restored, row.feasible, row.energy, row.stats or {}) == (
        ev.restored, ev.feasible, float(ev.total), stats
    ):
        return row
    return row.replace(restored=ev.restored, feasible=ev.feasible, energy=float(ev.total),
                       stats=stats)  # fmt: skip


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity), else ``os.cpu_count()``."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def cap_jobs(requested: int | None, memory_text: Any) -> tuple[int, int, str | None]:
    """The local worker count, the memory limit per run and, when the count was capped, one
    line saying why. ``--jobs`` is capped by the usable cores and by the memory: the runs at
    once may claim at most the default share of physical memory between them (with an explicit
    ``--memory-limit M``, the physical memory: at most ``memory // M`` runs)."""
    cores = usable_cores()
    jobs = min(requested or cores, cores)
    reasons = [f"{cores} usable core(s)"] if requested is not None and requested > cores else []
    unlimited = str(memory_text).strip().lower() in ("none", "off", "unlimited")
    if memory_text is None:
        # the default is shared by the runs at once: with --jobs 2 on 24 GB, 75 % each would
        # let two runs claim 36 GB between them (the kernel's OOM killer, not a clean status)
        total = validate.default_memory_limit()
        fit = max(1, total // validate.MIN_MEMORY)
        if jobs > fit:
            jobs = fit
            reasons.append(f"{total / 2**30:.1f} GB of memory for runs of at least "
                           f"{validate.MIN_MEMORY // 2**20} MB")  # fmt: skip
        memory = max(total // jobs, validate.MIN_MEMORY)
    else:
        memory = validate.memory_limit(memory_text)
        physical = validate.physical_memory()
        if physical and not unlimited:
            fit = max(1, physical // memory)
            if jobs > fit:
                jobs = fit
                reasons.append(f"{physical / 2**30:.1f} GB of memory for runs of "
                               f"{memory / 2**30:.2g} GB (--memory-limit)")  # fmt: skip
    if requested is not None and jobs < requested:
        return jobs, memory, f"--jobs {requested} capped at {jobs}: {' and '.join(reasons)}"
    return jobs, memory, None


# --- the command ------------------------------------------------------------------------------


def set_files(instances_dir: Path, set_name: str, n: int | None = None) -> list[Path]:
    files = sorted(instances_dir.glob(f"{set_name}-*.json"))
    if n is not None:
        files = [f for f in files if f"-n{n}-" in f.name]
    if not files:
        raise InputError(f"no instance files for set {set_name!r} (N={n}) under {instances_dir}")
    return files


def _instance_order(path: Path) -> tuple[Any, ...]:
    nums = [int(x) for x in re.findall(r"\d+", path.stem)]
    return (path.stem.split("-")[0], *nums)


def default_algorithms(warn: bool = True) -> list[str]:
    """Every registered non-exact algorithm that this build can load. An installed plugin
    that does not load (any exception at its import, ``sys.exit``, a crash: it is imported in
    a child) is skipped with one warning line that says why."""
    out = []
    for name, spec in algorithms.REGISTRY.items():
        if spec.kind == "exact":
            continue
        try:
            spec.load()
        except InputError as exc:
            if spec.kind == "outside" and warn:
                print(f"grassland: warning: plugin {name!r} ({spec.description}) skipped: "
                      f"{' '.join(str(exc).split())}"[:500], file=sys.stderr)  # fmt: skip
            continue
        out.append(name)
    return out


def parse_params(items: Sequence[str], names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``[ALG:]KEY=VALUE`` strings to per-algorithm parameter dicts (values read as JSON)."""
    out: dict[str, dict[str, Any]] = {name: {} for name in names}
    for text in items:
        head, sep, raw = text.partition("=")
        if not sep or not head:
            raise InputError(f"--param: expected [ALGORITHM:]KEY=VALUE, got {text!r}")
        alg, _, key = head.rpartition(":")
        if alg and alg not in out:
            raise InputError(f"--param {text!r}: {alg!r} is not in this campaign")
        if not key:
            raise InputError(f"--param: expected [ALGORITHM:]KEY=VALUE, got {text!r}")
        value = param_value(raw)
        for name in [alg] if alg else names:
            out[name][key.replace("-", "_")] = value
    return out


def add_arguments(c: argparse.ArgumentParser) -> None:
    c.add_argument("--set", default=None, choices=["paper", "small", "large"],
                   help="a shipped set (default: small)")
    c.add_argument("--instances", nargs="+", default=None, metavar="PATH|GLOB",
                   help="your own instance files, folders or glob patterns (instead of --set); "
                   "the campaign is named after them")
    c.add_argument("--name", default=None,
                   help="the campaign's name and folder under --out-dir (default: from the file "
                   "names with --instances, SET-nN with --set)")
    c.add_argument(
        "--n", default=None,
        help=f"only instances with this N, or 'all' (default: {DEFAULT_SMALL_N} for the small "
        "set, all for the others)",
    )  # fmt: skip
    c.add_argument("--runs", type=int, default=3, help="independent runs per instance (paper: 30)")
    c.add_argument(
        "--algorithms", default=None,
        help="comma-separated names (default: every non-exact algorithm available in this "
        "build), or your own: module:function, /path/file.py[:function] (docs/plugins.md)",
    )  # fmt: skip
    c.add_argument("--external", action="append", default=[], metavar="NAME=COMMAND",
                   help="an external program as an algorithm: a command with {instance} and "
                   "{out} (and {seed}, {time_limit}); repeatable")
    c.add_argument("--seed", type=int, default=DEFAULT_CAMPAIGN_SEED, help="the campaign seed")
    c.add_argument("--param", action="append", default=[], metavar="[ALG:]KEY=VALUE",
                   help="algorithm parameter, for one algorithm or all; repeatable")
    add_run_limits(c)
    c.add_argument("--max-evaluations", type=int, default=None, metavar="B",
                   help="evaluation budget per run for every heuristic search (the parameter "
                   "max_evaluations; greedy, exact and ortools-dp take none)")
    c.add_argument("--jobs", type=int, default=None,
                   help="local worker processes (default: all cores; 1 runs in this process)")
    c.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://host:8786")
    c.add_argument("--retry-errors", action="store_true", help="run stored failed runs again")
    c.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    c.add_argument("--no-report", action="store_true", help="run only; write no tables or figures")
    c.add_argument("--instances-dir", type=Path, default=Path("instances"))
    c.add_argument("--out-dir", type=Path, default=Path("results"))
    c.add_argument("--db", type=Path, default=None,
                   help="the run store (default: OUT_DIR/campaign/runs.sqlite)")
    c.add_argument("--exact-dir", type=Path, default=None,
                   help="exact references (default: OUT_DIR/exact, then the shipped ones)")
    c.add_argument("--baseline", default=None, metavar="paper|FOLDER",
                   help="run only the given algorithms, on the instances, runs and seed of a "
                   "campaign whose runs are shipped (paper: results/paper/runs.csv.gz), and "
                   "report them beside its algorithms' runs, in a folder of their own")
    c.add_argument("--require-references", action="store_true",
                   help="refuse a campaign with an instance that has no reference (an optimum "
                   "or bound), instead of measuring its gaps against the best run")


def _resolve_n(set_name: str, n: str | None) -> int | None:
    if n is None:
        return DEFAULT_SMALL_N if set_name == "small" else None
    if n == "all":
        return None
    try:
        value = int(n)
    except ValueError:
        raise InputError(f"--n: expected an integer or 'all', got {n!r}"[:200]) from None
    return validate.areas(value)


def campaign_label(set_name: str, n: int | None) -> str:
    return set_name if n is None else f"{set_name}-n{n}"


def _names(args: argparse.Namespace) -> list[str]:
    """The campaign's algorithm names; outside targets are resolved (and registered) here."""
    quiet = getattr(args, "quiet", False)
    names: list[str] = []
    if args.algorithms is None and not args.external:
        names = default_algorithms(warn=not quiet)
        skipped = [  # (outside ones said why in their own line)
            n for n, s in algorithms.REGISTRY.items()
            if s.kind not in ("exact", "outside") and n not in names
        ]
        if skipped and not quiet:
            print(f"not available in this build, skipped: {', '.join(skipped)}", file=sys.stderr)
    elif args.algorithms is not None:
        names = validate.algorithm_list(args.algorithms)  # each known, none named twice
    for item in args.external:
        name, sep, cmd = item.partition("=")
        if not sep or not name.strip() or not cmd.strip():
            raise InputError(f"--external: expected NAME=COMMAND, got {item!r}")
        names.append(algorithms.get(f"{name.strip()}=exec:{cmd.strip()}").name)
    return list(dict.fromkeys(names))


def _instance_files(args: argparse.Namespace) -> tuple[list[Path], str]:
    """The instance files and the campaign label: a shipped set, or ``--instances``."""
    if args.instances is not None:
        if args.set is not None or args.n is not None:
            raise InputError("compare: give either --set/--n or --instances, not both")
        files = sources.expand_instances(args.instances)
        return files, args.name or sources.campaign_name(files)
    if args.name is not None and args.set is None:
        raise InputError("compare: --name goes with --instances or --set")
    set_name = args.set or "small"
    n = _resolve_n(set_name, args.n)
    where = data.resolve(args.instances_dir, data.DEFAULT_INSTANCES, "instances")
    files = sorted(set_files(where, set_name, n), key=_instance_order)
    return files, args.name or campaign_label(set_name, n)


def command(args: argparse.Namespace) -> int:
    quiet, verbose = getattr(args, "quiet", False), getattr(args, "verbose", False)
    # every value first: nothing runs before all of them are known to be good
    names = _names(args)
    base = _baseline(args, names) if getattr(args, "baseline", None) else None
    if not names:
        raise InputError("no algorithm to run")
    if args.jobs is not None:
        validate.count(args.jobs, "--jobs", 1, validate.MAX_JOBS)
    validate.count(args.runs, "--runs", 1, validate.MAX_RUNS)
    campaign_seed = validate.seed(args.seed)
    limit = validate.time_limit(args.time_limit)
    if args.scheduler is None:
        jobs, memory, capped = cap_jobs(args.jobs, args.memory_limit)
    else:  # the cluster's workers are its own: nothing to cap here
        jobs, capped = args.jobs or usable_cores(), None
        memory = (
            max(validate.default_memory_limit() // jobs, validate.MIN_MEMORY)
            if args.memory_limit is None
            else validate.memory_limit(args.memory_limit)
        )
    params = parse_params(args.param, names)
    if args.max_evaluations is not None:  # a parameter like any other: checked with the rest
        validate.count(args.max_evaluations, "--max-evaluations", 1, validate.MAX_INT_PARAM)
        for name in names:
            if accepts_budget(algorithms.get(name)):
                params[name].setdefault("max_evaluations", args.max_evaluations)
    for name in names:
        validate.params(name, params[name], limit)
    validate.output_dir(args.out_dir)
    files, label = _instance_files(args)
    instances = [read_instance(f) for f in files]
    if base is not None:
        _same_instances(args, instances, base[2])
    validate.unique_instance_names(instances, files)
    specs = [algorithms.get(name) for name in names]
    db = args.db or args.out_dir / "campaign" / "runs.sqlite"
    for f in files:
        if same_file(db, f):
            raise InputError(f"--db: {db} is an instance file")
    tasks = plan_tasks(instances, specs, args.runs, campaign_seed, params, limit, memory)
    if args.scheduler is not None:  # Dask workers are threaded: no forking there
        tasks = [replace(t, isolate=False) for t in tasks]
    ident = _manifest_checked(args, label, instances, tasks, files)
    if capped is not None and not quiet:
        print(f"grassland: {capped}", file=sys.stderr)
    where = f"Dask at {args.scheduler}" if args.scheduler else f"{jobs} local process(es)"
    start = time.perf_counter()
    with Store(db) as store:  # checked on open: a damaged store is refused before anything runs
        if not quiet:
            print(
                f"campaign {label}: {len(instances)} instances x {len(names)} "
                f"algorithms x {args.runs} runs = {len(tasks)} runs on {where}; store {db}",
                file=sys.stderr,
            )
        try:
            summary = run_campaign(
                tasks, store, jobs=jobs, scheduler=args.scheduler,
                progress=not (args.no_progress or quiet), retry_errors=args.retry_errors,
            )  # fmt: skip
        except KeyboardInterrupt:
            print(f"interrupted; the store {db} holds every run finished so far",
                  file=sys.stderr)  # fmt: skip
            raise
        frame = store.frame()
    # the final counts, with -q too (-q drops the banner, the progress bar and the notes)
    refused = (f", {summary.not_stored} finished but not stored (their key was already "
               "there)" if summary.not_stored else "")  # fmt: skip
    print(
        f"{summary.done} run(s) stored now ({summary.errors} failed){refused}, "
        f"{summary.skipped} already stored, in {time.perf_counter() - start:.1f} s",
        file=sys.stderr,
    )
    wanted = {t.key for t in tasks}
    keys = list(zip(frame["instance"], frame["algorithm"], frame["seed"], frame["params_key"],
                    strict=True))  # fmt: skip
    rows = frame[[k in wanted for k in keys]]
    report_names = list(names)
    if base is not None:  # the baseline's runs beside this campaign's
        import pandas as pd  # heavy: compare --help starts without pandas

        rows = pd.concat([base[0], rows], ignore_index=True)
        report_names = [*base[1], *names]
    if not args.no_report:
        _report(args, rows, instances, report_names, label, quiet, ident)
    return failed_runs(rows, verbose)


def _manifest_checked(args: argparse.Namespace, label: str, instances: Sequence[Instance],
                      tasks: Sequence[Task], files: Sequence[Path]) -> tuple[dict[str, Any], bool]:
    """The campaign's manifest, and whether its folder holds this same campaign already; before
    any run: a folder of another campaign is refused unless ``--force``, and with
    ``--require-references`` so is an instance without a reference."""
    if args.require_references:
        dirs = sources.reference_dirs(args.out_dir, args.exact_dir, files)
        refs = sources.find_references(instances, dirs)
        sources.require_references(instances, refs, dirs)
    keys = {t.algorithm: t.key[3] for t in tasks}  # one setting per algorithm
    ident = sources.manifest(label, instances, keys, args.runs, validate.seed(args.seed),
                             getattr(args, "baseline", None))  # fmt: skip
    same = False
    if not args.no_report:
        same = sources.check_campaign_folder(args.out_dir / label, ident, args.force)
    return ident, same


def _baseline(args: argparse.Namespace, names: Sequence[str]) -> tuple[Any, list[str],
                                                                      dict[str, Any]]:
    """``--baseline``: the shipped runs (frame), their algorithms and the baseline's manifest;
    ``args`` now name the baseline's instances, runs and seed, and a folder of its own."""
    if args.set is not None or args.n is not None or args.instances is not None:
        raise InputError("--baseline: the instances are the baseline's; give no --set, --n or "
                         "--instances")  # fmt: skip
    if args.baseline == "paper":
        root = data.shipped_root()
        folder = (root or data.CLONE) / "results" / "paper"
    else:
        folder = Path(args.baseline)
    runs_file = folder / export.COMPACT_NAME
    ident: dict[str, Any] = dict(sources.read_manifest(folder) or {})
    if not ident or not runs_file.is_file():
        raise InputError(f"--baseline {args.baseline}: {folder} holds no shipped runs "
                         f"({export.COMPACT_NAME} and {sources.MANIFEST}; made by `grassland "
                         f"export --db STORE --compact {runs_file}` after the campaign)")
    theirs = list(ident.get("algorithms") or {})
    both = [n for n in names if n in theirs]
    if both:
        raise InputError(f"--baseline {args.baseline}: {', '.join(both)} ran in the baseline "
                         "already; name only algorithms of your own")  # fmt: skip
    where = data.resolve(args.instances_dir, data.DEFAULT_INSTANCES, "instances")
    wanted = list(ident.get("instances") or {})
    args.instances = [str(where / f"{name}.json") for name in wanted]
    args.name = args.name or f"{folder.name}+{'+'.join(names)}"[:120]
    args.runs, args.seed = int(ident["runs"]), int(ident["seed"])
    records = [r for r in export.read_compact(runs_file)
               if r.algorithm in theirs and r.instance in wanted]  # fmt: skip
    return export.frame_of(records), theirs, ident


def _same_instances(args: argparse.Namespace, instances: Sequence[Instance],
                    ident: dict[str, Any]) -> None:  # fmt: skip
    for inst in instances:
        if hashlib.sha256(dumps_instance(inst).encode()).hexdigest() != ident["instances"].get(
                inst.name):  # fmt: skip
            raise InputError(f"--baseline {args.baseline}: {inst.name} is not the instance the "
                             "baseline ran on (its file differs)")  # fmt: skip


def failed_runs(rows: Any, verbose: bool = False) -> int:
    """Print one line counting the failed runs among ``rows`` (with the first error; every
    error when ``verbose``); 1 when any failed, else 0: the exit status of compare and score."""
    errors = rows[rows["status"] == "error"]
    if not len(errors):
        return 0
    messages = [str(e).splitlines()[0] if str(e) else "?" for e in errors["error"]]
    if verbose:
        for (_, r), m in zip(errors.iterrows(), messages, strict=True):
            print(f"failed: {r['instance']} {r['algorithm']} seed {r['seed']}: {m}",
                  file=sys.stderr)  # fmt: skip
    print(f"{len(errors)} of {len(rows)} run(s) failed; first: {messages[0]}", file=sys.stderr)
    return 1


def _report(args: argparse.Namespace, rows: Any, instances: Sequence[Instance],
            names: Sequence[str], label: str, quiet: bool,
            ident: tuple[dict[str, Any], bool] | None = None) -> None:  # fmt: skip
    # heavy: the reports and figures load pandas, scipy and matplotlib; compare --help without
    from grassland.app import anytime_figures, report
    from grassland.app.report.readme import embed_in_readme, write_results_readme

    files, _ = _instance_files(args)  # their clone's results/exact is searched too
    ref_dirs = sources.reference_dirs(args.out_dir, args.exact_dir, files)
    refs = sources.find_references(instances, ref_dirs)
    missing = sources.no_reference_line(label, instances, refs)
    if missing is not None:
        print(missing, file=sys.stderr)
    out = args.out_dir / label
    camp = report.Campaign(label, rows, list(instances), refs, list(names), args.runs,
                           validate.seed(args.seed))
    written = report.write_campaign(camp, out)
    written += anytime_figures.write_all(rows, instances, refs, out / "figures", algorithms=names)
    if ident is not None:
        written.append(sources.write_manifest(out, ident[0]))
    write_results_readme(args.out_dir)
    # the project README shows the headline tables when it has the results markers: only a
    # shipped campaign regenerated as it was (the same manifest) rewrites them
    readme = args.out_dir.parent / "README.md"
    shipped = ident is not None and ident[1] and sources.is_shipped(label, ident[0])
    if shipped and embed_in_readme(readme, args.out_dir) and not quiet:
        print(f"updated the results section of {readme}", file=sys.stderr)
    if not quiet:
        print(f"wrote {len(written)} table/figure file(s) under {out}", file=sys.stderr)
