"""The noncooperative baselines (paper, section 5.1.2): fix the tour on distance, then allocate.

Seven registry names share :func:`solve` (presets in :mod:`grassland.app.algorithms`):

=================  ==========================================  ===================================
name               tour (fixed first, distance alone)          allocation for that tour
=================  ==========================================  ===================================
``ha-pbilm``       the paper's HA on distance                  PBIL + MRELS
``ha-pbil``        the paper's HA on distance                  PBIL
``ha-ils``         the paper's HA on distance                  ILS + MRELS
``ortools-pbilm``  OR-Tools routing + guided local search      PBIL + MRELS
``ortools-pbil``   OR-Tools routing + guided local search      PBIL
``ortools-ils``    OR-Tools routing + guided local search      ILS + MRELS
``ortools-dp``     OR-Tools tour in its better direction       exact allocation (Pareto DP)
=================  ==========================================  ===================================

Direction. A tour and its reverse have the same length but not the same energy: the seeds ride
the early legs. The six faithful baselines use the tour in the direction its solver returns
(``direction="solver"``), as the paper would have: it never mentions reversing a tour.
``ortools-dp`` (beyond the paper) scores both directions with the exact allocation and keeps the
better one (more restored, tie: lower energy, tie: the solver's direction), which is the best any
noncooperative method can do with that tour. ``direction="better"`` also works for the heuristic
allocations (both directions are allocated, each with its own random stream, and the better plan
is kept: twice the allocation budget); ``direction="reverse"`` flips the solver's tour.

The PBIL / ILS / MRELS code is :func:`grassland.heuristics.seeding.allocate`; this module only
orchestrates it. See ``docs/baselines.md``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from grassland.heuristics.greedy import nearest_neighbour
from grassland.heuristics.ha import distance_ha
from grassland.heuristics.params import HeuristicParams
from grassland.heuristics.seeding import allocate, counter_for, initial_model

from grassland.core import budget
from grassland.core.allocation import Allocation, exact_allocation, greedy_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance
from grassland.core.result import History, Result, SearchStats, Stats
from grassland.core.tours import tour_length

from .ortools_tour import OrToolsParams, ortools_tour

TOURS = ("ha", "ortools")
ALLOCATIONS = ("pbilm", "pbil", "ils", "dp")
DIRECTIONS = ("solver", "reverse", "better")

#: ``--param`` names of the OR-Tools search, mapped to :class:`OrToolsParams` fields.
_ORTOOLS_KEYS = {f"ortools_{f.name}": f.name for f in fields(OrToolsParams)}
_HEURISTIC_KEYS = {f.name for f in fields(HeuristicParams)}
_OWN_KEYS = {"tour", "allocation", "direction", "history", "ortools_cache"}


@dataclass(frozen=True)
class Settings:
    """Everything :func:`solve` was asked to do, validated."""

    tour: str
    allocation: str
    direction: str
    history: bool
    ortools_cache: bool
    ortools: OrToolsParams
    heuristic: HeuristicParams


def parse_settings(params: Mapping[str, Any], time_limit: float | None) -> Settings:
    """Validate the keyword parameters of :func:`solve`; anything unknown or bad is InputError."""
    known = _OWN_KEYS | set(_ORTOOLS_KEYS) | _HEURISTIC_KEYS
    unknown = sorted(set(params) - known)
    if unknown:
        raise InputError(
            f"unknown parameter {unknown[0]!r} for a noncooperative baseline; "
            f"known parameters: {', '.join(sorted(known))}"
        )
    tour = params.get("tour", "ortools")
    if tour not in TOURS:
        raise InputError(f"parameter 'tour' must be one of {', '.join(TOURS)}, got {tour!r}")
    allocation = params.get("allocation", "pbilm")
    if allocation not in ALLOCATIONS:
        raise InputError(
            f"parameter 'allocation' must be one of {', '.join(ALLOCATIONS)}, got {allocation!r}"
        )
    direction = params.get("direction", "better" if allocation == "dp" else "solver")
    if direction not in DIRECTIONS:
        raise InputError(
            f"parameter 'direction' must be one of {', '.join(DIRECTIONS)}, got {direction!r}"
        )
    for flag in ("history", "ortools_cache"):
        if not isinstance(params.get(flag, True), bool):
            raise InputError(f"parameter {flag!r} must be true or false, got {params[flag]!r}")
    if time_limit is not None and (not np.isfinite(time_limit) or time_limit <= 0):
        raise InputError(f"time limit must be a positive number of seconds, got {time_limit}")
    ortools_kw = {_ORTOOLS_KEYS[k]: v for k, v in params.items() if k in _ORTOOLS_KEYS}
    ortools = OrToolsParams(**ortools_kw)
    if time_limit is not None and time_limit < ortools.time_limit:
        # the run's time limit caps the GLS guard (the counted stop still applies first)
        ortools = OrToolsParams(**{**ortools_kw, "time_limit": float(time_limit)})
    heuristic = HeuristicParams(**{k: v for k, v in params.items() if k in _HEURISTIC_KEYS})
    return Settings(
        tour=tour,
        allocation=allocation,
        direction=direction,
        history=params.get("history", True),
        ortools_cache=params.get("ortools_cache", True),
        ortools=ortools,
        heuristic=heuristic,
    )


def _distance_ha(inst: Instance, params: HeuristicParams, rng: np.random.Generator) -> np.ndarray:
    """The paper's HA on distance alone (:func:`grassland.heuristics.ha.distance_ha`)."""
    return np.asarray(distance_ha(inst, params, rng), dtype=np.int64)


@dataclass(frozen=True)
class _Allocated:
    """One allocation run on one oriented tour, with its per-iteration record."""

    tour: np.ndarray
    alloc: Allocation
    evaluations: float
    generations: list[int]
    evaluation_trace: list[tuple[float, int]]
    seconds: float  # wall time of the allocation itself
    history_seconds: float = 0.0  # wall time of the replay that rebuilt the history
    # seconds into the allocation at each trace point: a rebuilt point's is the measured time of
    # the prefix run that rebuilt it (the same computation, same stream), capped by ``seconds``
    trace_seconds: list[float] | None = None


def _run_heuristic(
    inst: Instance,
    tour: np.ndarray,
    method: str,
    hp: HeuristicParams,
    stream: int,
    history: bool,
    deadline: float | None = None,
) -> _Allocated:
    """Allocate ``tour`` with PBIL / PBIL + MRELS / ILS + MRELS from random stream ``stream``.

    The history is rebuilt exactly, without touching the heuristics' kernels: PBIL and ILS draw
    their random numbers in sequence, so a run stopped after ``t`` iterations (same stream) *is*
    the first ``t`` iterations of the full run. Entry ``t`` of ``generations`` is the best restored
    total the run holds after iteration ``t`` (PBIL's best sample for ``pbilm``, whose last entry
    is the plan after the closing MRELS). 0 stands for "no feasible plan yet".
    """
    # under a budget (or a time limit) the allocation is repeated on the tour, round after
    # round, until the budget is spent; a round is one allocation as in the paper, stopped early
    # by the budget; the best plan of all rounds is kept
    budgeted = hp.max_evaluations is not None
    counter = counter_for(inst, hp)
    start = time.perf_counter()
    rng = np.random.default_rng(stream)
    # a plan for the guard before the carried model (400 MB at N = 50, c = 10^6: seconds to fill)
    # and the first allocation
    budget.publish_sigma_one(inst, tour)
    model = initial_model(inst) if hp.pbil_model == "carried" and method != "ils" else None
    alloc = allocate(inst, tour, method, hp, rng, counter, model=model)
    if alloc.feasible:
        budget.publish(tour, alloc.sigma)
    while budgeted and not counter.exhausted():
        if deadline is not None and time.perf_counter() >= deadline:
            break
        again = allocate(inst, tour, method, hp, rng, counter, model=model)
        if again.feasible and (
            not alloc.feasible
            or again.restored > alloc.restored
            or (again.restored == alloc.restored and again.energy < alloc.energy)
        ):
            alloc = again
            budget.publish(tour, alloc.sigma)
    seconds = time.perf_counter() - start
    final = alloc.restored if alloc.feasible else 0
    generations: list[int] = []
    trace: list[tuple[float, int]] = []
    trace_s: list[float] = []
    start = time.perf_counter()
    if history and not budgeted:  # a budgeted run keeps only its final point
        prefix_method = "pbil" if method == "pbilm" else method
        for t in range(1, hp.iterations):
            if deadline is not None and time.perf_counter() >= deadline:
                break  # the history is a report, not worth a killed run: keep what is rebuilt
            hp_t = replace(hp, iterations=t)
            c = counter_for(inst)
            t0 = time.perf_counter()
            a = allocate(inst, tour, prefix_method, hp_t, np.random.default_rng(stream), c)
            trace_s.append(min(time.perf_counter() - t0, seconds))
            generations.append(a.restored if a.feasible else 0)
            trace.append((c.evaluations, generations[-1]))
    generations.append(final)
    trace.append((counter.evaluations, final))
    trace_s.append(seconds)
    history_s = time.perf_counter() - start
    return _Allocated(tour, alloc, counter.evaluations, generations, trace, seconds, history_s,
                      trace_s)  # fmt: skip


#: Share of the run's remaining time the first plan's greedy growth may take (at N = 1000 the
#: whole growth takes 0.25 to 0.8 s; a stopped growth is a smaller plan, still feasible).
FIRST_PLAN_SHARE = 0.1


def _first_plan(inst: Instance) -> None:
    """Publish the nearest-neighbour tour with ``sigma = 1`` and then, under a deadline, its
    greedy allocation (stopped after :data:`FIRST_PLAN_SHARE` of the time left), before the
    OR-Tools search starts: a run stopped inside that search (it may use the whole limit at
    N = 1000) returns this plan instead of none. Only for a guarded run (someone listens)."""
    if not budget.publishing_active():
        return
    tour = nearest_neighbour(inst)
    budget.publish_sigma_one(inst, tour)
    left = budget.time_left()
    if left is None or left <= 0:
        return
    with budget.limits(time_limit=FIRST_PLAN_SHARE * left):
        alloc = greedy_allocation(inst, tour)
    if alloc.feasible and alloc.sigma is not None:
        budget.publish(tour, alloc.sigma)


def _run_exact(inst: Instance, tour: np.ndarray) -> _Allocated:
    start = time.perf_counter()
    budget.publish_sigma_one(inst, tour)  # a plan for the guard before the exact allocation
    alloc = exact_allocation(inst, tour)
    if alloc.feasible:
        budget.publish(tour, alloc.sigma)
    seconds = time.perf_counter() - start
    final = alloc.restored if alloc.feasible else 0
    return _Allocated(tour, alloc, 1, [final], [(1, final)], seconds, 0.0, [seconds])


def _better(a: _Allocated, b: _Allocated) -> bool:
    """Is ``b`` strictly better than ``a``: feasible, more restored, tie -> lower energy."""
    if not b.alloc.feasible:
        return False
    if not a.alloc.feasible:
        return True
    if b.alloc.restored != a.alloc.restored:
        return b.alloc.restored > a.alloc.restored
    return b.alloc.energy < a.alloc.energy


def solve(
    inst: Instance, *, seed: int, time_limit: float | None = None, **params: Any
) -> Result:
    """Run one noncooperative baseline: shortest tour on distance first, then the allocation.

    Parameters
    ----------
    inst
        The instance.
    seed
        Seeds the one generator of the run (HA's moves, then the allocation streams). The OR-Tools
        tour does not depend on it.
    time_limit
        Seconds; caps the OR-Tools guided local search (whose default stop is counted).
    **params
        ``tour`` ("ha" | "ortools"), ``allocation`` ("pbilm" | "pbil" | "ils" | "dp"),
        ``direction`` ("solver" | "reverse" | "better"; default "solver", "better" for "dp"),
        ``history`` (rebuild the per-iteration history, default true), the HA / PBIL / ILS
        parameters of :class:`grassland.heuristics.params.HeuristicParams`, and the OR-Tools
        settings ``ortools_solution_limit``, ``ortools_time_limit``, ``ortools_scale``,
        ``ortools_first_solution``, ``ortools_metaheuristic``, ``ortools_cache``.

    Returns
    -------
    grassland.core.result.Result
        ``runtime_s`` = the tour search (for a cached OR-Tools tour: the time the search took when
        it ran) + the allocation; the history replay is excluded and reported as
        ``stats["history_s"]``.
    """
    settings = parse_settings(params, time_limit)
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    rng = np.random.default_rng(seed)
    search = SearchStats(tour_method=settings.tour, allocation=settings.allocation)
    if settings.tour == "ortools":
        _first_plan(inst)  # a plan for the guard before OR-Tools, which publishes nothing
        shortest, cached = ortools_tour(inst, settings.ortools, cache=settings.ortools_cache)
        tour = shortest.tour.copy()
        tour_s = shortest.seconds
        search = replace(search, ortools_stop=shortest.stop,
                         ortools_scaled_cost=shortest.scaled_cost, tour_cached=cached)  # fmt: skip
    else:
        start = time.perf_counter()
        tour = _distance_ha(inst, settings.heuristic, rng)
        tour_s = time.perf_counter() - start
    if sorted(tour.tolist()) != list(range(inst.n)):
        raise RuntimeError(f"the {settings.tour} tour is not a permutation of the restorable areas")
    search = replace(search, tour_length=tour_length(inst, tour), tour_s=tour_s)

    oriented = {"solver": [tour], "reverse": [tour[::-1].copy()]}.get(
        settings.direction, [tour, tour[::-1].copy()]
    )
    runs: list[_Allocated] = []
    hp = settings.heuristic
    if hp.max_evaluations is not None and settings.allocation == "dp":
        search = replace(search, max_evaluations_ignored=True)  # one exact allocation: no budget
    elif hp.max_evaluations is not None and len(oriented) == 2:  # each direction gets half
        hp = replace(hp, max_evaluations=max(1, hp.max_evaluations // 2))
    for t in oriented:
        if settings.allocation == "dp":
            runs.append(_run_exact(inst, t))
        else:
            stream = int(rng.integers(0, 2**63 - 1))
            runs.append(
                _run_heuristic(
                    inst, t, settings.allocation, hp, stream, settings.history, deadline
                )
            )
    best = runs[0]
    for other in runs[1:]:
        if _better(best, other):
            best = other
    if len(runs) == 2:
        search = replace(
            search,
            restored_solver_direction=runs[0].alloc.restored if runs[0].alloc.feasible else None,
            restored_reverse_direction=runs[1].alloc.restored if runs[1].alloc.feasible else None,
        )
    direction = (
        settings.direction if len(runs) == 1 else ("solver" if best is runs[0] else "reverse")
    )
    evaluations = sum(r.evaluations for r in runs)
    alloc_s = sum(r.seconds for r in runs)
    search = replace(search, direction=direction,
                     history_s=sum(r.history_seconds for r in runs))  # fmt: skip
    stats = Stats(evaluations=round(evaluations, 3), search=search)
    history = _merge_history(runs, tour_s)

    if not best.alloc.feasible or best.alloc.sigma is None:
        return Result(None, None, tour_s + alloc_s, history, stats)
    check = evaluate(inst, best.tour, best.alloc.sigma)
    if not check.feasible:  # a bug upstream; never hand on a plan that breaks a constraint
        raise RuntimeError(f"allocation returned an infeasible plan: {'; '.join(check.violations)}")
    if check.restored != best.alloc.restored:
        raise RuntimeError("allocation's restored total disagrees with the evaluator")
    return Result(best.tour, best.alloc.sigma.copy(), tour_s + alloc_s, history, stats)


def _merge_history(runs: list[_Allocated], tour_s: float = 0.0) -> History:
    """One history for one or two allocation runs: run after run, best restored so far.

    Seconds count from the start of the run as ``runtime_s`` does: the tour search
    (``tour_s``), then the allocation runs one after the other; the replay that rebuilt the
    points is not part of them. Seconds never decrease and the last is ``runtime_s``.
    """
    generations: list[int] = []
    trace: list[tuple[int, int]] = []
    seconds: list[float] = []
    best = 0
    offset = 0.0
    offset_s = float(tour_s)
    for r in runs:
        for g in r.generations:
            generations.append(max(best, g))
        run_best = best
        times = r.trace_seconds or [r.seconds] * len(r.evaluation_trace)
        for (ev, g), t in zip(r.evaluation_trace, times, strict=True):
            run_best = max(run_best, g)
            trace.append((round(offset + ev), run_best))
            seconds.append(max(offset_s + t, seconds[-1] if seconds else 0.0))
        best = max(best, *r.generations)
        offset += r.evaluations
        offset_s += r.seconds
    return History(generations=generations, evaluations=trace, seconds=seconds)
