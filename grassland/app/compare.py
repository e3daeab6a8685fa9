"""``grassland compare`` (``make compare``): plan a campaign, run it, report it.

Every value is checked before anything runs (:mod:`grassland.app.validate`); the instances
come from a shipped set or ``--instances`` (:mod:`grassland.app.sources`), the references from
:mod:`grassland.app.references`; the tasks run through :func:`grassland.app.campaign.run_campaign`
into the run store, and the tables, figures and READMEs are written from the store's rows
(:mod:`grassland.app.report`, :mod:`grassland.app.anytime_figures`).
"""

from __future__ import annotations

import argparse
import hashlib
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from grassland.app import algorithms, data, export, external, references, sources, validate
from grassland.app.algorithms import AlgorithmSpec
from grassland.app.campaign import (
    Task,
    cap_jobs,
    failed_runs,
    plan_tasks,
    run_campaign,
    usable_cores,
)
from grassland.app.flags import add_run_limits, param_value
from grassland.app.plugins import inspect_outside
from grassland.app.store import Store, frame_of, joined
from grassland.core.errors import InputError
from grassland.core.instance import Instance, dumps_instance, read_instance
from grassland.core.io import same_file

#: The campaign seed when none is given.
DEFAULT_CAMPAIGN_SEED = 2024


#: Instance size used for ``--set small`` when ``--n`` is not given: the default ``make compare``
#: (30 instances, every heuristic, 3 runs) finishes well within 15 minutes on 2 cores.
DEFAULT_SMALL_N = 8


#: ``--max-evaluations`` reaches these kinds of built-in algorithm (the searches that count
#: plans); ``greedy``, ``exact`` and ``ortools-dp`` score one plan per tour and take no budget.
BUDGET_KINDS = ("cooperative", "noncooperative")


def accepts_budget(spec: AlgorithmSpec) -> bool:
    """Does ``--max-evaluations`` reach ``spec``? The built-in searches of :data:`BUDGET_KINDS`
    (not ``ortools-dp``); an outside function that can honour a budget: a simple one that takes
    ``evaluate`` (the suite's counting evaluator stops it) or one that names
    ``max_evaluations`` (learnt in a child, :func:`grassland.app.plugins.inspect_outside`); an
    ``exec:`` program whose command has the ``{max_evaluations}`` placeholder."""
    if spec.kind in BUDGET_KINDS:
        return spec.preset.get("allocation") != "dp"
    if spec.kind == "external":
        return external.BUDGET_PLACEHOLDER in str(spec.preset.get("command", ""))
    if spec.kind == "outside":
        return bool(inspect_outside(spec).get("budget"))
    return False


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
                   help="evaluation budget per run for every heuristic search and every "
                   "outside algorithm that keeps one (the parameter max_evaluations; greedy, "
                   "exact and ortools-dp take none; docs/plugins.md)")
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
        rows = joined([base[0], rows])
        report_names = [*base[1], *names]
    if not args.no_report:
        _report(args, rows, instances, files, report_names, label, quiet, ident)
    return failed_runs(rows, verbose)


def _manifest_checked(args: argparse.Namespace, label: str, instances: Sequence[Instance],
                      tasks: Sequence[Task], files: Sequence[Path]) -> tuple[dict[str, Any], bool]:
    """The campaign's manifest, and whether its folder holds this same campaign already; before
    any run: a folder of another campaign is refused unless ``--force``, and with
    ``--require-references`` so is an instance without a reference."""
    if args.require_references:
        dirs = references.reference_dirs(args.out_dir, args.exact_dir, files)
        refs = references.find_references(instances, dirs)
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
    return frame_of(records), theirs, ident


def _same_instances(args: argparse.Namespace, instances: Sequence[Instance],
                    ident: dict[str, Any]) -> None:  # fmt: skip
    for inst in instances:
        if hashlib.sha256(dumps_instance(inst).encode()).hexdigest() != ident["instances"].get(
                inst.name):  # fmt: skip
            raise InputError(f"--baseline {args.baseline}: {inst.name} is not the instance the "
                             "baseline ran on (its file differs)")  # fmt: skip


def _report(args: argparse.Namespace, rows: Any, instances: Sequence[Instance],
            files: Sequence[Path], names: Sequence[str], label: str, quiet: bool,
            ident: tuple[dict[str, Any], bool] | None = None) -> None:  # fmt: skip
    from grassland.app.report import write  # heavy: pandas, scipy, matplotlib; --help without

    # the clone's results/exact beside the instance files is searched too
    ref_dirs = references.reference_dirs(args.out_dir, args.exact_dir, files)
    refs = references.find_references(instances, ref_dirs)
    missing = sources.no_reference_line(label, instances, refs)
    if missing is not None:
        print(missing, file=sys.stderr)
    out = args.out_dir / label
    camp = write.Campaign(label, rows, list(instances), refs, list(names), args.runs,
                          validate.seed(args.seed))
    written = write.write_compared(camp, out)
    if ident is not None:
        written.append(sources.write_manifest(out, ident[0]))
    write.write_results_readme(args.out_dir)
    # the project README shows the headline tables when it has the results markers: only a
    # shipped campaign regenerated as it was (the same manifest) rewrites them
    readme = args.out_dir.parent / "README.md"
    shipped = ident is not None and ident[1] and sources.is_shipped(label, ident[0])
    if shipped and write.embed_in_readme(readme, args.out_dir) and not quiet:
        print(f"updated the results section of {readme}", file=sys.stderr)
    if not quiet:
        print(f"wrote {len(written)} table/figure file(s) under {out}", file=sys.stderr)

