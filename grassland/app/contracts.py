"""The contracts of outside algorithms (docs/plugins.md): calling them, checking what they return.

An outside function follows one of two contracts. The *simple* one needs no import of the suite:
``solve(instance: dict, seed: int, time_limit: float | None, **params) -> dict`` gets the parsed
instance file and returns ``{"tour": [area ids], "sigma": [...]}`` (optionally ``"history"``). The
*rich* one is the built-ins': ``solve(inst: Instance, *, seed, time_limit, **params) -> Result``.
Whatever an outside function returns is checked here (a plan of the instance: every restorable area
once, sigma an integer in ``[1, c_i]``) and then re-scored by the core evaluator like any other
plan; a return that is not a plan raises :class:`PluginError`, which a campaign stores as an error,
never as a result. A simple function that takes ``evaluate`` gets a :class:`CountingEvaluator`.
"""

from __future__ import annotations

import inspect
import json
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from grassland.core import budget
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance, instance_to_dict
from grassland.core.io import json_default
from grassland.core.result import History, Result
from grassland.core.solution import FORMAT as SOLUTION_FORMAT
from grassland.core.solution import parse_plan

Solver = Callable[..., Result]


#: Keys of a simple-contract return that the suite computes itself and never takes from a plugin.
_RESERVED = {
    "format", "instance", "algorithm", "seed", "tour", "sigma", "restored", "feasible", "energy",
    "skipped", "runtime_s", "history", "violations", "status", "upper_bound", "gap", "stop",
}  # fmt: skip


class PluginError(InputError):
    """An outside algorithm could not be loaded, raised, or returned something that is no plan."""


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


def takes_budget(func: Callable[..., Any], contract: str) -> bool:
    """Can ``func`` honour an evaluation budget (``max_evaluations``)? A simple function that
    takes ``evaluate`` (its :class:`CountingEvaluator` keeps the budget), or any function that
    names ``max_evaluations`` among its parameters (it declares that it keeps one itself)."""
    if contract == "simple" and _wants(func, "evaluate")[0]:
        return True
    return _wants(func, "max_evaluations")[0]


def checked_solver(func: Callable[..., Any], name: str, contract: str) -> Solver:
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
                result.stats = result.stats.replace(evaluations=counter.calls)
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
    """A history from a plugin (:meth:`History.from_dict`: ``[[evaluations, seconds, best],
    ...]``, ``[evaluations, best]`` pairs, or the dict :meth:`History.to_dict` writes); anything
    else is a :class:`PluginError`."""
    if value is None:
        return None
    try:
        return History.from_dict(value, source)
    except ValueError as exc:
        raise PluginError(str(exc)) from None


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
                      stats=out.stats, stop=out.stop)  # fmt: skip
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
    checked.runtime_s, checked.history, checked.stop = out.runtime_s, out.history, out.stop
    checked.stats = {k: v for k, v in out.stats.items() if k not in _RESERVED}
    _check_counts(checked.stats, source)
    return checked


def _is_json_scalar(v: Any) -> bool:
    if isinstance(v, float):
        return math.isfinite(v)
    return v is None or isinstance(v, str | int | bool)

