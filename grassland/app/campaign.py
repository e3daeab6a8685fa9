"""Campaigns: their tasks (algorithms x instances x runs) and the executors that run them.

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

The ``grassland compare`` command that plans and reports a campaign is
:mod:`grassland.app.compare`.
"""


from __future__ import annotations

import os
import socket
import sys
import time
import traceback
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np
from tqdm import tqdm

from grassland.app import algorithms, runner, validate
from grassland.app.algorithms import AlgorithmSpec
from grassland.app.records import RunRecord
from grassland.app.store import Store, params_key
from grassland.app.versions import software_versions  # noqa: F401 - re-exported: its old home
from grassland.core.errors import InputError
from grassland.core.instance import Instance, parse_instance
from grassland.core.solution import build_solution, rescore


@dataclass(frozen=True)
class Task:
    """One run to do. Carries the instance in its one form, the :class:`Instance` parsed where
    the campaign read it (it travels to workers, local or remote, and on to the run's child
    pickled as it is: never dumped and parsed again; JSON text given here is parsed once), and
    the registry entry so that an algorithm registered only in the driver (a plugin, a test
    double) runs on workers too."""

    instance: str
    problem: Instance | str = field(compare=False)  # the name above identifies it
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

    def __post_init__(self) -> None:
        if isinstance(self.problem, str):  # JSON text (older callers): parsed once, here
            object.__setattr__(self, "problem", parse_instance(self.problem, self.instance))

    @property
    def inst(self) -> Instance:
        """The instance (parsed, if text was given, when the task was made)."""
        assert isinstance(self.problem, Instance)
        return self.problem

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
        for r in range(runs):
            seed = derive_seed(campaign_seed, inst.name, r)
            for spec in specs:
                tasks.append(
                    Task(inst.name, inst, spec, seed, r, campaign_seed,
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
        inst = task.inst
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


def serial_rows(tasks: Sequence[Task]) -> Iterator[RunRecord]:
    for t in tasks:
        yield execute(t)


def joblib_rows(tasks: Sequence[Task], jobs: int) -> Iterator[RunRecord]:
    # heavy: joblib (loky) loads only for --jobs N
    from joblib import Parallel, delayed
    from joblib._parallel_backends import LokyBackend

    # each worker asks to die with the driver as it starts, before its first task
    backend = LokyBackend(initializer=runner.die_with_parent)
    par = Parallel(n_jobs=jobs, backend=backend, return_as="generator_unordered", batch_size=1)
    yield from par(delayed(execute)(t) for t in tasks)


def dask_rows(tasks: Sequence[Task], scheduler: str) -> Iterator[RunRecord]:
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
        rows: Iterable[RunRecord] = dask_rows(todo, scheduler)
    elif jobs > 1:
        rows = joblib_rows(todo, jobs)
    else:
        rows = serial_rows(todo)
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
    problems = {t.instance: t.inst for t in tasks}
    for row in rows:
        inst = problems.get(row.instance)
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

