"""The ``grassland`` command line (README, "Commands").

User mistakes (bad files, flags, names, parameters) end in one line on stderr and exit status 2;
every value is checked (:mod:`grassland.app.validate`) before any work, and nothing is written.
``verify`` exits 0 for a feasible plan and 1 for an infeasible one; ``solve`` exits 0 when it wrote
a feasible plan and 1 when the solution it wrote holds no feasible plan (infeasible, a time limit
hit before any plan, or the memory limit: its ``status`` says which). A run that fails inside the
program (a bug, a crashed solver) prints one line and exits 3; Ctrl-C exits 130. No command prints
a Python traceback unless ``GRASSLAND_DEBUG=1`` is set.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from types import ModuleType
from typing import Any, NoReturn

import grassland
from grassland.app import algorithms, runner, validate
from grassland.app.flags import (  # noqa: F401 - param_value, add_run_limits: their old home
    add_run_limits,
    add_verbosity,
    param_value,
)
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.generator import SCENARIOS, SETS, generate, generate_set
from grassland.core.instance import dumps_instance, read_instance
from grassland.core.io import allow_replacing_readonly, atomic_write_text, check_writable
from grassland.core.result import Result
from grassland.core.solution import build_solution, read_plan, write_solution

#: Exit status of a run that failed inside the program (not the user's mistake).
EXIT_FAILED = 3


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise InputError(message)


def _param(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.replace("-", "_"), param_value(raw)


# convenience flags that become algorithm parameters (see docs/heuristics.md)
_PARAM_FLAGS = {
    "generations": int,
    "neighbourhood": int,
    "population": int,
    "iterations": int,
    "threads": int,
    "max_evaluations": int,
}


def _version() -> str:
    try:
        return version("grassland")
    except PackageNotFoundError:
        return grassland.__version__


def _command_of(argv: Sequence[str] | None) -> str | None:
    """The subcommand named on the command line (the first word that is not an option)."""
    words = sys.argv[1:] if argv is None else argv
    return next((w for w in words if not w.startswith("-")), "")


def _parser(
    command: str | None = None, commands: Mapping[str, Command] | None = None
) -> argparse.ArgumentParser:
    """The whole parser, with ``commands`` (default :data:`COMMANDS`) beside solve, verify and
    generate; given ``command``, the other subcommands get their name and help only, so
    ``--version``, ``--help`` and ``verify`` import none of their modules."""
    p = _Parser(prog="grassland", description=__doc__.splitlines()[0])
    p.add_argument("--version", action="version", version=f"grassland {_version()}")
    add_verbosity(p, False)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("solve", help="run one algorithm on one instance")
    s.add_argument("instance", type=Path)
    s.add_argument(
        "--algorithm", "-a", required=True,
        help=f"{', '.join(algorithms.REGISTRY)}; or your own: module:function, "
        "/path/file.py[:function], exec:COMMAND (docs/plugins.md)",
    )  # fmt: skip
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", "-o", type=Path, required=True)
    add_run_limits(s)
    for flag, typ in _PARAM_FLAGS.items():
        flag_name = "--" + flag.replace("_", "-")
        s.add_argument(flag_name, type=typ, default=None, help="algorithm parameter")
    s.add_argument("--param", type=_param, action="append", default=[], metavar="KEY=VALUE")

    v = sub.add_parser("verify", help="re-score a solution with the core evaluator")
    v.add_argument("instance", type=Path)
    v.add_argument("solution", type=Path)

    g = sub.add_parser("generate", help="write instances with the seeded generator")
    g.add_argument("--set", choices=sorted(SETS), help="a whole shipped set")
    g.add_argument("--side", type=int, choices=sorted(SCENARIOS))
    g.add_argument("--n", type=int)
    g.add_argument("--seed", type=int)
    g.add_argument("--out-dir", type=Path, default=Path("instances"))
    g.add_argument("--force", action="store_true", help="replace read-only instance files")

    for name, cmd in (COMMANDS if commands is None else commands).items():
        child = sub.add_parser(name, help=cmd.help)
        if command is None or command == name:
            # only the subcommand asked for is imported: its module may load pandas or a solver
            cmd.load().add_arguments(child)
    for child in sub.choices.values():
        add_verbosity(child, argparse.SUPPRESS)  # SUPPRESS: the top-level value stands
    return p


@dataclass(frozen=True)
class Command:
    """A subcommand that lives in a module of its own: its help line, and ``load`` returning the
    module (with ``add_arguments(p)`` and ``command(args)``), called only when it is asked for."""

    help: str
    load: Callable[[], ModuleType]


# Each loader imports its command's module when that command is asked for: the modules load
# pandas, numba or a solver, and --help, --version and verify start without them.
def _compare() -> ModuleType:
    from grassland.app import compare  # heavy: the runner, numba on use (see above)

    return compare


def _exact_set() -> ModuleType:
    from grassland.app import exact_set  # heavy: the exact solver on use (see above)

    return exact_set


def _score() -> ModuleType:
    from grassland.app import score  # heavy: the reports, pandas (see above)

    return score


def _export() -> ModuleType:
    from grassland.app import export  # heavy: pandas on use (see above)

    return export


def _plot() -> ModuleType:
    from grassland.app import plot  # heavy: matplotlib on use (see above)

    return plot


def _references() -> ModuleType:
    from grassland.app import solu  # heavy: pandas on use (see above)

    return solu


#: The application's subcommands beside solve, verify and generate. The ``grassland`` command
#: adds the field's (:mod:`grassland.cli`, one layer up).
APP_COMMANDS: dict[str, Command] = {
    "compare": Command("run algorithms on an instance set; tables and figures", _compare),
    "exact-set": Command("proven optima for a set or instance files; --jobs N, --scheduler",
                         _exact_set),
    "score": Command("gap tables for solution files written by any program", _score),
    "export": Command("a run store as long-format CSV and IOHprofiler data", _export),
    "plot": Command("draw an instance and a plan as a PNG", _plot),
    "references": Command("check (or write) the .solu lines and reference plans", _references),
}


#: What ``main`` offers when it is given no ``commands``: the application's own. The
#: ``grassland`` command (:mod:`grassland.cli`, one layer up) adds the field's.
COMMANDS: dict[str, Command] = APP_COMMANDS


def solve_params(args: argparse.Namespace) -> dict[str, Any]:
    """The parameters of ``solve``: the convenience flags, then ``--param`` (which wins)."""
    params = {k: getattr(args, k) for k in _PARAM_FLAGS if getattr(args, k) is not None}
    params.update(dict(args.param))
    return params


def _solve(args: argparse.Namespace) -> int:
    # --time-limit T holds for the command: from the process's start to the written file
    # (runner.run_window), so the start-up and imports are spent from T
    started = getattr(args, "started", None) or runner.command_started()
    # every value first: nothing runs before all of them are known to be good
    limit = validate.time_limit(args.time_limit)
    # with a limit, a built-in's solver is imported (and its parameters checked) by the run's
    # child, under the hard stop; an InputError from there is still exit 2 with nothing written
    lazy = limit is not None and runner.isolation_available()
    name = validate.algorithm(args.algorithm, load=not lazy)
    lazy = lazy and validate.builtin(name)
    seed = validate.seed(args.seed)
    memory = (
        validate.default_memory_limit()
        if args.memory_limit is None
        else validate.memory_limit(args.memory_limit)
    )
    params = validate.params(name, solve_params(args), limit, family=not lazy)
    inst = read_instance(args.instance)
    validate.output_file(args.out, [args.instance])
    try:
        result = runner.run(
            name, inst, seed=seed, time_limit=limit, params=params, memory_limit=memory,
            started=started, check=lazy,
        )  # fmt: skip
    except runner.RunFailed as exc:
        if exc.kind != "memory_limit":
            raise
        result = Result(None, None, stats={"error": exc.message}, stop="memory_limit")
    data, ev = build_solution(inst, name, seed, result)
    write_solution(data, args.out)
    status = (f", status {data['status']}" if "status" in data  # the exact solver's proof
              else f", stop {data['stop']}" if data.get("stop", "done") != "done" else "")
    print(
        f"{inst.name}: {name} restored {data['restored']} "
        f"({'feasible' if data['feasible'] else 'INFEASIBLE'}{status}) -> {args.out}"
    )
    if "error" in data:
        print(f"grassland: {data['error']}", file=sys.stderr)
    return 0 if data["feasible"] else 1


def _verify(args: argparse.Namespace) -> int:
    inst = read_instance(args.instance)
    tour, sigma = read_plan(inst, args.solution)
    if tour.size == 0:
        print(f"{inst.name}: the solution holds no plan (no feasible plan was found)")
        return 1
    ev = evaluate(inst, tour, sigma)
    print(f"instance   {inst.name}")
    print(f"restored   {ev.restored}")
    print(f"seeding    {ev.seeding:.15g}")
    print(f"photo      {ev.photo:.15g}")
    print(f"flight     {ev.flight:.15g}")
    print(f"total      {ev.total:.15g}")
    print(f"battery    {inst.battery_capacity:.15g}")
    print(f"residual   {inst.battery_capacity - ev.total:.15g}")
    for area_id, reason in inst.skipped:
        print(f"skipped    area {area_id}: {reason}")
    if ev.feasible:
        print("feasible   yes")
        return 0
    print("feasible   NO: " + "; ".join(ev.violations))
    return 1


def _generate(args: argparse.Namespace) -> int:
    single = (args.side, args.n, args.seed)
    if args.set is not None:
        if any(x is not None for x in single):
            raise InputError("generate: give either --set or --side/--n/--seed, not both")
        validate.output_dir(args.out_dir)
        instances = generate_set(args.set)
    else:
        if any(x is None for x in single):
            raise InputError("generate: give --set, or all of --side, --n and --seed")
        validate.areas(args.n)
        validate.seed(args.seed)
        validate.output_dir(args.out_dir)
        instances = [generate(args.side, args.n, args.seed)]
    try:
        args.out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out-dir: cannot create {args.out_dir} ({exc.strerror})") from None
    targets = [args.out_dir / f"{inst.name}.json" for inst in instances]
    for target in targets:  # all checked before the first is written
        check_writable(target, "--out-dir")
    for inst, target in zip(instances, targets, strict=True):
        atomic_write_text(target, dumps_instance(inst))
    print(f"wrote {len(instances)} instance file(s) to {args.out_dir}")
    return 0


class Terminated(KeyboardInterrupt):
    """SIGTERM, taken as Ctrl-C: the same clean stop (workers shut down, nothing half-written)."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated


def main(
    argv: Sequence[str] | None = None, commands: Mapping[str, Command] | None = None
) -> int:
    """The ``grassland`` command: solve, verify, generate and ``commands`` (default
    :data:`COMMANDS`); returns the exit status."""
    if (
        argv is None  # the console script (a test calling main keeps its own handlers)
        and threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    ):
        # left at the default, SIGTERM killed a --jobs N driver mid-run: loky's resource tracker
        # then printed four lines of "leaked semlock objects" warnings to the user
        signal.signal(signal.SIGTERM, _on_sigterm)
    # the command's start: the process's for the console script, this call's otherwise
    started = None if argv is None else time.perf_counter()
    try:
        table = COMMANDS if commands is None else commands
        args = _parser(_command_of(argv), table).parse_args(argv)
        args.started = started
        with allow_replacing_readonly(bool(getattr(args, "force", False))):
            handler = {"solve": _solve, "verify": _verify, "generate": _generate}
            if args.command == "solve" and argv is None:
                # the console script: the file is written; leave without the interpreter's
                # teardown (about 1 s with numba and a solver loaded), counted in --time-limit
                _leave_now(_solve(args))
            if args.command in handler:
                return handler[args.command](args)
            return int(table[args.command].load().command(args))
    except InputError as exc:
        print(f"grassland: error: {_one_line(str(exc))}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt as exc:
        term = isinstance(exc, Terminated)
        print(f"grassland: {'terminated' if term else 'interrupted'}", file=sys.stderr)
        status = 128 + signal.SIGTERM if term else 130
        if argv is None:  # the console script: leave now, without the interpreter's teardown
            _leave_now(status)
        return status
    except BrokenPipeError:  # the reader of our output went away (e.g. `| head`)
        _quiet_stdout()
        return 1
    except runner.RunFailed as exc:
        print(f"grassland: run failed: {_one_line(exc.message)}", file=sys.stderr)
        if os.environ.get("GRASSLAND_DEBUG") and exc.details:
            print(exc.details, file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback on request
        print(
            f"grassland: internal error: {type(exc).__name__}: {_one_line(str(exc))} "
            "(set GRASSLAND_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        if os.environ.get("GRASSLAND_DEBUG"):
            traceback.print_exc()
        return EXIT_FAILED


def _leave_now(status: int) -> NoReturn:
    """Exit at once. Tearing down the interpreter with pandas, Pyomo, numba and OR-Tools loaded
    costs about 0.5 s of CPU (2-3 s on a busy machine), too long for Ctrl-C; everything that
    matters is already safe (files are written atomically, store rows are committed, worker
    processes die with this one)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def _one_line(text: str) -> str:
    first = " ".join(text.split())
    return first if len(first) <= 500 else first[:497] + "..."


def _quiet_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
