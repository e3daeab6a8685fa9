"""The algorithm registry (docs/plugins.md): one name, one entry; variants are presets.

Entries name their function by module path and are imported only when run, so the core never
imports a solver folder and a missing optional piece cannot break the others.

Algorithms from outside the package come in three ways, none of which edits the package:

- a target given on the command line, resolved by :func:`resolve`: ``module:function``, a path to
  a ``.py`` file (``/path/myalg.py:solve``, or ``/path/myalg.py`` for its ``solve``), or
  ``exec:COMMAND`` (an external program, :mod:`grassland.app.external`), each optionally named
  ``NAME=TARGET``;
- an installed package that declares an entry point in the group ``grassland.algorithms``
  (``name = "module:function"``), registered when this module is imported;
- :func:`register` from a script.

An outside function follows one of two contracts. The *simple* one needs no import of the suite:
``solve(instance: dict, seed: int, time_limit: float | None, **params) -> dict`` gets the parsed
instance file and returns ``{"tour": [area ids], "sigma": [...]}`` (optionally ``"history"``). The
*rich* one is the built-ins': ``solve(inst: Instance, *, seed, time_limit, **params) -> Result``.
Whatever an outside function returns is checked here (a plan of the instance: every restorable area
once, sigma an integer in ``[1, c_i]``) and then re-scored by the core evaluator like any other
plan; a return that is not a plan raises :class:`PluginError`, which a campaign stores as an error,
never as a result.

Outside code never runs in the process that re-scores its plans. :meth:`AlgorithmSpec.load` of an
outside algorithm imports it in a forked child (:func:`grassland.app.runner.probe`), which reports
whether it loads and which contract it follows, and returns a solver that imports the plugin only
when called; :func:`grassland.app.runner.run` calls it in a fresh supervised child per run. Only a
process marked by :func:`enter_run_process` (a run's child) imports outside code as it loads it.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.util
import inspect
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grassland.core import budget
from grassland.core.errors import InputError
from grassland.core.instance import Instance, instance_to_dict
from grassland.core.io import json_default
from grassland.core.result import History, Result
from grassland.core.solution import FORMAT as SOLUTION_FORMAT
from grassland.core.solution import parse_plan

Solver = Callable[..., Result]

#: The entry-point group an installed package declares its algorithms in.
ENTRY_POINT_GROUP = "grassland.algorithms"
#: ``contract`` values: ``rich`` (trusted built-ins), ``simple`` and ``outside-rich`` (checked),
#: ``auto`` (decided from the function).
CONTRACTS = ("rich", "simple", "outside-rich", "auto")
#: Keys of a simple-contract return that the suite computes itself and never takes from a plugin.
_RESERVED = {
    "format", "instance", "algorithm", "seed", "tour", "sigma", "restored", "feasible", "energy",
    "skipped", "runtime_s", "history", "violations", "status", "upper_bound", "gap",
}  # fmt: skip


class PluginError(InputError):
    """An outside algorithm could not be loaded, raised, or returned something that is no plan."""


@dataclass(frozen=True)
class AlgorithmSpec:
    """A registry entry: ``target`` is ``"module:function"`` (or a ``.py`` path with
    ``":function"``); ``preset`` is passed as keywords.

    ``contract`` says how the function is called: ``rich`` (the built-ins: ``Instance`` in,
    ``Result`` out, trusted), ``simple`` (dict in, dict out), ``outside-rich`` (the rich contract,
    return checked) or ``auto`` (decided from the function, :func:`contract_of`). ``search_path``
    is a folder to put on ``sys.path`` first, so workers in other processes import it too.
    """

    name: str
    kind: str
    target: str
    description: str
    preset: Mapping[str, Any] = field(default_factory=dict)
    contract: str = "rich"
    search_path: str | None = None
    #: where an entry point comes from: ``"distribution version"`` (part of the run key)
    origin: str | None = None

    def load(self) -> Solver:
        """The solver. An outside algorithm is imported here only in a run's child
        (:func:`enter_run_process`); elsewhere it is checked in a forked child
        (:func:`inspect_outside`, which raises :class:`PluginError`) and the solver returned
        imports it when called."""
        if self.kind == "outside" and not _RUN_PROCESS:
            inspect_outside(self)
            return _deferred(self)
        func = _import_target(self)
        if self.contract == "rich":
            return func
        contract = contract_of(func) if self.contract == "auto" else self.contract
        return _checked(func, self.name, contract)


#: True in a run's child (:func:`enter_run_process`): outside algorithms are imported as loaded.
_RUN_PROCESS = False
#: What :func:`inspect_outside` learnt per outside target: contract and module file.
_INSPECTED: dict[tuple[str, str | None], dict[str, Any]] = {}


def enter_run_process() -> None:
    """Mark this process as a run's child: outside algorithms are imported here when loaded."""
    global _RUN_PROCESS
    _RUN_PROCESS = True


def inspect_here(spec: AlgorithmSpec) -> dict[str, Any]:
    """Import ``spec`` in this process and say what it is: ``{"contract", "file"}`` (the
    function's module file, or ``None``). Runs in a child (:func:`grassland.app.runner.probe`)."""
    func = _import_target(spec)
    contract = contract_of(func) if spec.contract == "auto" else spec.contract
    module = sys.modules.get(getattr(func, "__module__", None) or "")
    file = getattr(module, "__file__", None)
    return {"contract": contract, "file": None if file is None else str(Path(file).resolve())}


def inspect_outside(spec: AlgorithmSpec) -> dict[str, Any]:
    """:func:`inspect_here` done in a forked child (once per target and process), so that this
    process never imports the plugin; where ``fork`` is missing, here."""
    key = (spec.target, spec.search_path)
    if key not in _INSPECTED:
        if hasattr(os, "fork"):
            from grassland.app import runner

            _INSPECTED[key] = runner.probe(spec)
        else:  # pragma: no cover - no fork: the plugin is imported here
            _INSPECTED[key] = inspect_here(spec)
    return _INSPECTED[key]


def _deferred(spec: AlgorithmSpec) -> Solver:
    """A solver that imports the outside algorithm when called (in the process that runs it)."""

    def solver(inst: Instance, *, seed: int, time_limit: float | None, **params: Any) -> Result:
        func = _import_target(spec)
        contract = contract_of(func) if spec.contract == "auto" else spec.contract
        return _checked(func, spec.name, contract)(
            inst, seed=seed, time_limit=time_limit, **params
        )

    solver.__name__ = "outside_deferred"
    return solver


def run_source(spec: AlgorithmSpec) -> dict[str, Any] | None:
    """What, besides its parameters, defines a run of ``spec``: ``None`` for the built-ins (their
    run keys stay as they are); for an ``exec:`` program the command (and the sha256 of each
    file it names, such as its script); for a ``.py`` file or a module the target and the
    sha256 of the file; for an entry point its distribution and version. Part of a campaign's
    run key: a changed plugin is a new run."""
    if spec.kind == "external":
        command = str(spec.preset.get("command", ""))
        out: dict[str, Any] = {"command": command}
        files = {}
        try:
            import shlex

            words = shlex.split(command)
        except ValueError:
            words = []
        for i, word in enumerate(words):  # its script, or the program itself when a path
            program = i == 0 and "/" in word and not Path(word).name.startswith("python")
            if "{" in word or not (word.endswith(".py") or program):
                continue
            digest = _sha256(Path(word))
            if digest is not None:
                files[word] = digest
        if files:
            out["files"] = files
        return out
    if spec.kind != "outside":
        return None
    out = {"target": spec.target}
    if spec.origin is not None:
        out["distribution"] = spec.origin
        return out
    module = spec.target.rpartition(":")[0]
    if module.lower().endswith(".py"):
        file: str | None = module
    else:
        file = _INSPECTED.get((spec.target, spec.search_path), {}).get("file")
        if file is None:
            with contextlib.suppress(InputError):
                file = inspect_outside(spec).get("file")
    digest = None if file is None else _sha256(Path(file))
    if digest is not None:
        out["sha256"] = digest
    return out


def _sha256(path: Path) -> str | None:
    try:
        if not path.is_file():
            return None
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


REGISTRY: dict[str, AlgorithmSpec] = {}


def register(spec: AlgorithmSpec) -> AlgorithmSpec:
    """Add ``spec``; a duplicate name is a programming error and is refused."""
    if spec.name in REGISTRY:
        raise ValueError(f"algorithm {spec.name!r} is already registered")
    if spec.contract not in CONTRACTS:
        raise ValueError(f"algorithm {spec.name!r}: contract must be one of {CONTRACTS}")
    REGISTRY[spec.name] = spec
    return spec


def get(name: str) -> AlgorithmSpec:
    """The entry called ``name``, or the outside algorithm that ``name`` points to
    (:func:`resolve`)."""
    if name in REGISTRY:
        return REGISTRY[name]
    return resolve(name)


def run(
    name: str,
    inst: Instance,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    params: Mapping[str, Any] | None = None,
) -> Result:
    """Run algorithm ``name`` on ``inst``; ``params`` override the preset and the defaults.

    The run's deadline (``time_limit``) is also the budget of :mod:`grassland.core.budget`, so code
    deep inside the solver that takes no limit of its own (the exact allocation) stops with it.
    """
    spec = get(name)
    solver = spec.load()
    kwargs = {**spec.preset, **(params or {})}
    start = time.perf_counter()
    with budget.limits(time_limit):
        result = solver(inst, seed=seed, time_limit=time_limit, **kwargs)
    if not result.runtime_s:
        result.runtime_s = time.perf_counter() - start
    return result


# --- outside algorithms -----------------------------------------------------------------------

_NAME = re.compile(r"^[A-Za-z][\w.+-]*$")


def _is_path(target: str) -> bool:
    head = target.rsplit(":", 1)[0] if not target.lower().endswith(".py") else target
    return head.lower().endswith(".py") or "/" in head or "\\" in head


def _split_path(target: str) -> tuple[Path, str]:
    if target.lower().endswith(".py"):
        return Path(target), "solve"
    path, _, func = target.rpartition(":")
    if not path.lower().endswith(".py") or not func:
        raise InputError(f"algorithm {target!r}: expected /path/file.py or /path/file.py:function")
    return Path(path), func


def resolve(text: str) -> AlgorithmSpec:
    """The registry entry for ``text``, registering an outside algorithm on first use.

    ``text`` is a registered name, or ``[NAME=]TARGET`` where ``TARGET`` is ``module:function``,
    ``/path/file.py[:function]`` or ``exec:COMMAND``. Without ``NAME`` the algorithm is called
    ``module:function``, the file's stem (``stem:function`` for a function other than
    ``solve``), or ``exec-PROGRAM``. The function is imported here, so a wrong target fails at
    once with one clear message (:class:`InputError`).
    """
    text = text.strip()
    if text in REGISTRY:
        return REGISTRY[text]
    name: str | None = None
    target = text
    head, sep, rest = text.partition("=")
    if sep and _NAME.match(head) and rest:
        name, target = head, rest.strip()
        if target in REGISTRY and REGISTRY[target].kind not in ("outside", "external"):
            raise InputError(f"algorithm {text!r}: {target!r} is a registered name, not a target")
    if target.startswith("exec:"):
        from grassland.app import external

        spec = external.spec(target[len("exec:") :], name)
    elif _is_path(target):
        path, func = _split_path(target)
        if not path.is_file():
            raise InputError(f"algorithm {text!r}: no such file {path}")
        default = path.stem if func == "solve" else f"{path.stem}:{func}"
        spec = AlgorithmSpec(name or default, "outside", f"{path.resolve()}:{func}",
                             f"{func} in {path.name}", contract="auto")  # fmt: skip
    elif ":" in target and all(_NAME.match(p) for p in target.split(":", 1)):
        spec = AlgorithmSpec(name or target, "outside", target, f"outside function {target}",
                             contract="auto", search_path=_search_path_for(target))  # fmt: skip
    else:
        raise InputError(
            f"unknown algorithm {text!r}; choose from {', '.join(REGISTRY)}, or give "
            "module:function, /path/file.py[:function] or exec:COMMAND (docs/plugins.md)"
        )
    if spec.name in REGISTRY:
        if REGISTRY[spec.name] == spec:
            return REGISTRY[spec.name]
        raise InputError(
            f"algorithm {text!r}: the name {spec.name!r} is taken; name it with NAME={target}"
        )
    spec.load()  # a wrong module, file or function fails here, before any work
    return register(spec)


def _search_path_for(target: str) -> str | None:
    """The current folder when ``module`` is importable only from there (the ``grassland``
    console script does not put it on ``sys.path``, ``python -m`` does)."""
    module = target.split(":", 1)[0]
    try:
        if importlib.util.find_spec(module.split(".")[0]) is not None:
            return None
    except (ImportError, ValueError):
        pass
    cwd = Path.cwd()
    top = module.split(".")[0]
    if (cwd / f"{top}.py").is_file() or (cwd / top / "__init__.py").is_file():
        return str(cwd)
    return None


def _import_target(spec: AlgorithmSpec) -> Callable[..., Any]:
    module_name, _, func_name = spec.target.rpartition(":")
    try:
        if module_name.lower().endswith(".py"):
            module = _import_file(Path(module_name))
        else:
            if spec.search_path and spec.search_path not in sys.path:
                sys.path.append(spec.search_path)
            module = importlib.import_module(module_name)
        func = getattr(module, func_name)
    except (ImportError, AttributeError) as exc:
        if spec.kind in ("outside", "external"):
            raise PluginError(
                f"algorithm {spec.name!r}: cannot load {spec.target} ({exc})"
            ) from None
        raise InputError(
            f"algorithm {spec.name!r} is not available in this build ({exc})"
        ) from None
    except SyntaxError as exc:
        raise PluginError(
            f"algorithm {spec.name!r}: {exc.filename}:{exc.lineno}: {exc.msg}"
        ) from None
    except SystemExit as exc:
        if spec.kind != "outside":
            raise
        raise PluginError(
            f"algorithm {spec.name!r}: cannot load {spec.target} (importing it called "
            f"sys.exit({exc.code!r}))"
        ) from None
    except Exception as exc:
        if spec.kind != "outside":
            raise
        raise PluginError(f"algorithm {spec.name!r}: cannot load {spec.target} "
                          f"({type(exc).__name__}: {exc})") from None  # fmt: skip
    if not callable(func):
        raise PluginError(f"algorithm {spec.name!r}: {spec.target} is not a function")
    return func  # type: ignore[no-any-return]


def _import_file(path: Path) -> Any:
    """Import a ``.py`` file by path, once per process, under a name made from its path."""
    path = path.resolve()
    key = "_grassland_outside_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
    if key in sys.modules:
        return sys.modules[key]
    if not path.is_file():
        raise ImportError(f"no such file {path}")
    loader_spec = importlib.util.spec_from_file_location(key, path)
    if loader_spec is None or loader_spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(loader_spec)
    if str(path.parent) not in sys.path:  # so the file can import its neighbours
        sys.path.append(str(path.parent))
    sys.modules[key] = module
    try:
        loader_spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[key]
        raise
    return module


def _mentions_instance(annotation: Any) -> bool:
    if annotation is inspect.Parameter.empty:
        return False
    if isinstance(annotation, str):
        return annotation.split(".")[-1].split("[")[0].strip() in ("Instance", "Result")
    return isinstance(annotation, type) and issubclass(annotation, Instance | Result)


def contract_of(func: Callable[..., Any]) -> str:
    """``simple`` or ``outside-rich``: the attribute ``grassland_contract`` when set, else rich
    when the first parameter is annotated ``Instance`` or the return ``Result``."""
    declared = getattr(func, "grassland_contract", None)
    if declared is not None:
        if declared not in ("simple", "rich"):
            raise PluginError(f"grassland_contract must be 'simple' or 'rich', got {declared!r}")
        return "simple" if declared == "simple" else "outside-rich"
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return "simple"
    first = next(iter(sig.parameters.values()), None)
    if first is not None and _mentions_instance(first.annotation):
        return "outside-rich"
    if _mentions_instance(sig.return_annotation):
        return "outside-rich"
    return "simple"


class EvaluationsExhausted(Exception):  # noqa: N818 - the plugin's stop, as IOH's
    """Raised by :class:`CountingEvaluator` at the call past its budget (``max_evaluations``):
    the run ends there with the best plan evaluated, as IOHprofiler's and COCO's problems do."""


class CountingEvaluator:
    """The ``evaluate(tour, sigma)`` a simple-contract function may ask for (a parameter named
    ``evaluate``): scores a plan (area ids, sigma aligned) with the core evaluator, counts every
    call, refuses the call past ``budget`` (:class:`EvaluationsExhausted`) and records the
    history of improvements by itself, ``(evaluations, seconds, best)``, so that the run's
    ``evaluations`` and history are the suite's count, not the plugin's word.

    Returns ``{"restored", "feasible", "energy", "violations"}``; ``restored`` is the plan's total
    when feasible, else 0. ``calls``, ``budget``, ``remaining`` and ``best`` are attributes."""

    def __init__(self, inst: Instance, budget: int | None = None) -> None:
        self.inst, self.budget = inst, budget
        self.calls = 0
        self.best = 0
        self.best_plan: tuple[list[int], list[int]] | None = None
        self.history = History()

    @property
    def remaining(self) -> int | None:
        return None if self.budget is None else max(self.budget - self.calls, 0)

    def __call__(self, tour: Sequence[int], sigma: Sequence[int]) -> dict[str, Any]:
        from grassland.core.evaluator import evaluate

        if self.budget is not None and self.calls >= self.budget:
            raise EvaluationsExhausted(f"the budget of {self.budget} evaluations is spent")
        ids, units = [int(i) for i in tour], [int(u) for u in sigma]
        if len(ids) != len(units) or len(ids) > len(self.inst.areas):
            raise PluginError(f"evaluate(): a tour of {len(ids)} and a sigma of {len(units)} "
                              f"entries (the instance has {len(self.inst.areas)} area(s))")
        try:
            order = self.inst.tour_from_ids(ids)
        except (KeyError, ValueError, InputError) as exc:
            raise PluginError(f"evaluate(): a tour that is not of this instance ({exc})"
                              ) from None  # fmt: skip
        self.calls += 1
        ev = evaluate(self.inst, order, np.asarray(units, dtype=np.int64))
        restored = int(ev.restored) if ev.feasible else 0
        if ev.feasible and (self.best_plan is None or restored > self.best):
            self.best, self.best_plan = restored, (ids, units)
            self.history.record(self.calls, restored)
            budget.publish(order, np.asarray(units, dtype=np.int64))
        return {"restored": restored, "feasible": bool(ev.feasible), "energy": float(ev.total),
                "violations": list(ev.violations)}  # fmt: skip


def _wants(func: Callable[..., Any], name: str) -> tuple[bool, bool]:
    """Does ``func`` take a parameter ``name`` (by that name), and any keyword (``**kw``)?"""
    try:
        params = inspect.signature(func).parameters.values()
    except (TypeError, ValueError):
        return False, False
    named = any(p.name == name and p.kind is not p.VAR_KEYWORD for p in params)
    return named, any(p.kind is p.VAR_KEYWORD for p in params)


def _checked(func: Callable[..., Any], name: str, contract: str) -> Solver:
    """Wrap an outside function: call it by its contract, check what it returns. A simple
    function that takes ``evaluate`` gets a :class:`CountingEvaluator` (its budget the parameter
    ``max_evaluations``): the run's evaluations and history are then the evaluator's count."""

    def solver(inst: Instance, *, seed: int, time_limit: float | None, **params: Any) -> Result:
        counter: CountingEvaluator | None = None
        try:
            if contract == "simple":
                if _wants(func, "evaluate")[0]:
                    limit = params.get("max_evaluations")
                    counter = CountingEvaluator(inst, None if limit is None else int(limit))
                    named, any_kw = _wants(func, "max_evaluations")
                    if not (named or any_kw):  # the budget is the evaluator's to keep
                        params = {k: v for k, v in params.items() if k != "max_evaluations"}
                    params["evaluate"] = counter
                out = func(instance_to_dict(inst), seed, time_limit, **params)
            else:
                out = func(inst, seed=seed, time_limit=time_limit, **params)
        except EvaluationsExhausted:
            assert counter is not None
            out = {"tour": [], "sigma": []}
            if counter.best_plan is not None:
                out = {"tour": counter.best_plan[0], "sigma": counter.best_plan[1]}
        except (PluginError, MemoryError, budget.BudgetExceeded):
            raise  # out of memory is the run's memory stop, not a broken plugin
        except Exception as exc:
            raise PluginError(f"algorithm {name!r} raised {type(exc).__name__}: {exc}") from exc
        except SystemExit as exc:  # (KeyboardInterrupt passes: in this process it is Ctrl-C)
            raise PluginError(
                f"algorithm {name!r} called sys.exit({exc.code!r}); an algorithm must return"
            ) from None
        if contract == "simple":
            result = result_from_dict(inst, out, f"algorithm {name!r} returned")
            if counter is not None:  # the suite's count, not the plugin's word
                result.stats["evaluations"] = counter.calls
                if result.history is None:
                    result.history = counter.history
            return result
        return checked_result(inst, out, f"algorithm {name!r} returned")

    solver.__name__ = f"outside_{contract.replace('-', '_')}"
    return solver


def _plan(inst: Instance, tour_ids: Any, sigma: Any, source: str) -> Result:
    """The plan (area ids, sigma) as a :class:`Result`, checked by the solution-file reader.
    A plan longer than the instance has areas is refused first, at once (checking ten million
    ids would take a minute, counted against the run's time limit)."""
    areas = len(inst.areas)
    for key, value in (("tour", tour_ids), ("sigma", sigma)):
        size = len(value) if isinstance(value, list | tuple | np.ndarray) else None
        if size is not None and size > areas:
            raise PluginError(f"{source} a {key} of {size} entries; the instance has "
                              f"{areas} area(s)")  # fmt: skip
    try:
        text = json.dumps({"format": SOLUTION_FORMAT, "instance": inst.name,
                           "tour": tour_ids, "sigma": sigma}, default=json_default)  # fmt: skip
    except (TypeError, ValueError) as exc:
        raise PluginError(f"{source} something that is not JSON data ({exc})") from None
    try:
        tour, sig = parse_plan(inst, text, source)
    except InputError as exc:
        raise PluginError(str(exc)) from None
    if tour.size == 0:
        return Result(tour=None, sigma=None)
    return Result(tour=tour, sigma=sig)


def history_from(value: Any, source: str) -> History | None:
    """A history from a plugin: ``[[evaluations, seconds, best], ...]`` (or ``[evaluations,
    best]`` pairs), or the dict that :meth:`History.to_dict` writes."""
    if value is None:
        return None
    generations: list[int] = []
    if isinstance(value, Mapping):
        gens, points, secs = value.get("generations", []), value.get("evaluations", []), None
        if value.get("seconds") is not None:
            secs = value["seconds"]
        if not isinstance(gens, list) or not isinstance(points, list):
            raise PluginError(f"{source} a history whose generations/evaluations are not lists")
        generations = [_whole(g, f"{source} history.generations[{i}]")
                       for i, g in enumerate(gens)]  # fmt: skip
        if secs is not None:
            if not isinstance(secs, list) or len(secs) != len(points):
                raise PluginError(f"{source} history.seconds not aligned with evaluations")
            points = [[p[0], s, p[1]] if isinstance(p, list) and len(p) == 2 else p
                      for p, s in zip(points, secs, strict=True)]  # fmt: skip
    elif isinstance(value, list):
        points = value
    else:
        raise PluginError(f"{source} a history that is neither a list nor an object")
    timed = [isinstance(p, list | tuple) and len(p) == 3 for p in points]
    pairs: list[tuple[int, int]] = []
    seconds: list[float] = []
    for i, p in enumerate(points):
        where = f"{source} history point {i}"
        if not isinstance(p, list | tuple) or len(p) not in (2, 3):
            raise PluginError(f"{where}: expected [evaluations, seconds, best], got {p!r}")
        pairs.append((_whole(p[0], where), _whole(p[-1], where)))
        if len(p) == 3 and all(timed):
            if (
                isinstance(p[1], bool)
                or not isinstance(p[1], int | float)
                or not math.isfinite(p[1])
                or p[1] < 0
            ):
                raise PluginError(f"{where}: seconds must be a number >= 0, got {p[1]!r}")
            if seconds and p[1] < seconds[-1]:
                raise PluginError(f"{where}: seconds went back ({p[1]!r} < {seconds[-1]!r})")
            seconds.append(float(p[1]))
    # given points keep the plugin's own times (or none): built at once, never stamped here
    return History(generations=generations, evaluations=pairs, seconds=seconds)


def _whole(v: Any, where: str) -> int:
    if (
        isinstance(v, bool)
        or not isinstance(v, int | float | np.integer | np.floating)
        or not math.isfinite(float(v))
        or float(v) != int(v)
    ):
        raise PluginError(f"{where}: expected an integer, got {v!r}")
    return int(v)


def result_from_dict(inst: Instance, out: Any, source: str) -> Result:
    """The :class:`Result` of a simple-contract return (``{"tour": ids, "sigma": [...]}``)."""
    if not isinstance(out, Mapping):
        raise PluginError(f"{source} {type(out).__name__}, expected a dict with tour and sigma")
    for key in ("tour", "sigma"):
        if key not in out:
            raise PluginError(f"{source} no {key!r} (expected a dict with tour and sigma)")
    tour, sigma = out["tour"], out["sigma"]
    if isinstance(tour, np.ndarray):
        tour = tour.tolist()
    if isinstance(sigma, np.ndarray):
        sigma = sigma.tolist()
    result = _plan(inst, tour, sigma, source)
    result.history = history_from(out.get("history"), source)
    result.stats = {str(k): v for k, v in out.items()
                    if k not in _RESERVED and _is_json_scalar(v)}  # fmt: skip
    _check_counts(result.stats, source)
    return result


#: Statistics with a meaning in the run record: whole numbers >= 0 (or absent).
_COUNTS = ("evaluations",)


def _check_counts(stats: Mapping[str, Any], source: str) -> None:
    """``evaluations`` (the budget unit the tables read) must be a whole number >= 0: anything
    else is a contract error, said in one line, rather than a plan lost later in the store."""
    for key in _COUNTS:
        if key not in stats or stats[key] is None:
            continue
        v = stats[key]
        ok = (not isinstance(v, bool) and isinstance(v, int | float | np.integer | np.floating)
              and math.isfinite(float(v)) and float(v) == int(v) and v >= 0)  # fmt: skip
        if not ok:
            raise PluginError(f"{source} {key} = {v!r}; expected a whole number >= 0"[:300])


def checked_result(inst: Instance, out: Any, source: str) -> Result:
    """A rich-contract return, checked: a :class:`Result` whose plan is a plan of ``inst``."""
    if not isinstance(out, Result):
        raise PluginError(f"{source} {type(out).__name__}, expected a grassland Result")
    if out.tour is None or out.sigma is None:
        return Result(tour=None, sigma=None, runtime_s=out.runtime_s, history=out.history,
                      stats=dict(out.stats))  # fmt: skip
    tour = np.asarray(out.tour)
    if max(tour.size, np.size(out.sigma)) > len(inst.areas):
        raise PluginError(f"{source} a plan of {max(tour.size, np.size(out.sigma))} entries; "
                          f"the instance has {len(inst.areas)} area(s)")  # fmt: skip
    if (
        tour.ndim != 1
        or not np.issubdtype(tour.dtype, np.integer)
        or (tour.size and (tour.min() < 0 or tour.max() >= inst.n))
    ):
        raise PluginError(f"{source} a tour that is not a list of area indices 0..{inst.n - 1}")
    sigma = np.asarray(out.sigma).tolist()
    checked = _plan(inst, inst.tour_to_ids(tour), sigma, source)
    checked.runtime_s, checked.history = out.runtime_s, out.history
    checked.stats = {k: v for k, v in out.stats.items() if k not in _RESERVED}
    _check_counts(checked.stats, source)
    return checked


def _is_json_scalar(v: Any) -> bool:
    if isinstance(v, float):
        return math.isfinite(v)
    return v is None or isinstance(v, str | int | bool)


def outside_names() -> list[str]:
    """Registered algorithms that come from outside the package."""
    return [n for n, s in REGISTRY.items() if s.kind in ("outside", "external")]


def discover_entry_points(group: str = ENTRY_POINT_GROUP) -> list[str]:
    """Register every algorithm that installed packages declare in ``group``; returns their
    names. A name that is already registered is left alone (the first one wins), with a warning."""
    from importlib.metadata import entry_points

    found: list[str] = []
    try:
        eps: Sequence[Any] = list(entry_points(group=group))
    except Exception:  # noqa: BLE001 - broken metadata of another package must not stop the CLI
        return found
    for ep in eps:
        dist = getattr(getattr(ep, "dist", None), "name", None) or "an installed package"
        version = getattr(getattr(ep, "dist", None), "version", None)
        spec = AlgorithmSpec(ep.name, "outside", ep.value, f"from {dist}", contract="auto",
                             origin=f"{dist} {version}")  # fmt: skip
        if ep.name in REGISTRY:
            if REGISTRY[ep.name] != spec:
                print(f"grassland: warning: {dist} declares algorithm {ep.name!r}, which is "
                      "already registered; ignored", file=sys.stderr)  # fmt: skip
            continue
        register(spec)
        found.append(ep.name)
    return found


_H = "grassland.heuristics"
_B = "grassland.baselines"
for _spec in (
    AlgorithmSpec(
        "chapbilm",
        "cooperative",
        f"{_H}.cooperative:solve",
        "HA move operators scored by PBIL + MRELS (the paper's method)",
        {"allocation": "pbilm"},
    ),
    AlgorithmSpec(
        "chapbil",
        "cooperative",
        f"{_H}.cooperative:solve",
        "HA move operators scored by PBIL",
        {"allocation": "pbil"},
    ),
    AlgorithmSpec(
        "chails",
        "cooperative",
        f"{_H}.cooperative:solve",
        "HA move operators scored by ILS + MRELS",
        {"allocation": "ils"},
    ),
    AlgorithmSpec(
        "ha-pbilm",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "HA tour on distance, then PBIL + MRELS",
        {"tour": "ha", "allocation": "pbilm"},
    ),
    AlgorithmSpec(
        "ha-pbil",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "HA tour on distance, then PBIL",
        {"tour": "ha", "allocation": "pbil"},
    ),
    AlgorithmSpec(
        "ha-ils",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "HA tour on distance, then ILS + MRELS",
        {"tour": "ha", "allocation": "ils"},
    ),
    AlgorithmSpec(
        "ortools-pbilm",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "OR-Tools shortest tour, then PBIL + MRELS",
        {"tour": "ortools", "allocation": "pbilm"},
    ),
    AlgorithmSpec(
        "ortools-pbil",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "OR-Tools shortest tour, then PBIL",
        {"tour": "ortools", "allocation": "pbil"},
    ),
    AlgorithmSpec(
        "ortools-ils",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "OR-Tools shortest tour, then ILS + MRELS",
        {"tour": "ortools", "allocation": "ils"},
    ),
    AlgorithmSpec(
        "exact",
        "exact",
        "grassland.app.warm_start:solve_exact",
        "proven optimum: Pyomo MILP solved by HiGHS with outer approximation",
    ),
    AlgorithmSpec(
        "greedy",
        "reference",
        "grassland.heuristics.greedy:greedy",
        "nearest-neighbour tour, then greedy allocation",
    ),
    AlgorithmSpec(
        "coop-dp",
        "cooperative",
        f"{_H}.coop_dp:solve",
        "tour ILS scored by greedy allocation, best tours re-allocated exactly",
    ),
    AlgorithmSpec(
        "ortools-dp",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "OR-Tools shortest tour in its better direction, exact allocation",
        {"tour": "ortools", "allocation": "dp"},
    ),
):
    register(_spec)

discover_entry_points()
