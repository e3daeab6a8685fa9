"""CHAPBILM, CHAPBIL and CHAILS: the paper's cooperative method (section 4, Algorithm 1).

One loop, three allocation presets (``allocation="pbilm" | "pbil" | "ils"``):

1. nearest-neighbour tour, allocated by the chosen stage (Algorithm 1, lines 5-9);
2. each generation: the neighbours of the current tour (``ha_loop="sampled"``: ``neighbourhood``
   random move-neighbours; ``"full"``: all of them), each allocated with the stage (PBIL 10 x 80,
   + MRELS for ``pbilm`` unless ``mrels_on="best"``; ILS + MRELS for ``ils``); move to the best
   neighbour if it restores at least as much (``sampled``) or more (``full``) than the current
   plan (lines 12-15);
3. MRELS on the best-so-far plan (line 16; not for ``pbil``), update the global best (17-18).

The run stops after ``generations`` generations (``full``: also at the first generation without
improvement), or, under a budget, when ``max_evaluations`` is spent, or at ``time_limit``. PBIL's
model is fresh per tour or carried through the run (``pbil_model``). The best plan is re-scored by
:func:`grassland.core.evaluator.evaluate`. The readings: docs/heuristics.md.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from grassland.core import budget
from grassland.core.allocation import greedy_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance
from grassland.core.result import History, Result, SearchStats, Stats
from grassland.core.tours import nearest_neighbour_tour

from .coop_dp import neighbourhood_perms
from .moves import sample_neighbourhood
from .mrels import mrels
from .params import HeuristicParams
from .seeding import EvaluationCounter, allocate_batch, counter_for, initial_model

ALLOCATIONS = ("pbilm", "pbil", "ils")


def _pick(restored: np.ndarray, energy: np.ndarray) -> int:
    """Index of the best plan: most restored, then least energy, then first."""
    return int(np.lexsort((energy, -restored))[0])


def solve(
    inst: Instance,
    *,
    seed: int,
    time_limit: float | None = None,
    allocation: str = "pbilm",
    **params: Any,
) -> Result:
    """Run the cooperative heuristic with allocation stage ``allocation``.

    Parameters
    ----------
    seed
        Seeds the one ``numpy.random.Generator`` of the run (same seed, same result).
    time_limit
        Optional wall-clock stop in seconds, checked between generations.
    allocation
        ``"pbilm"`` (CHAPBILM), ``"pbil"`` (CHAPBIL) or ``"ils"`` (CHAILS).
    **params
        Fields of :class:`HeuristicParams` (paper defaults, section 5.1.3, and the readings).
        With ``max_evaluations`` the budget is the stop: generations go on past ``generations``
        until it is spent (or ``time_limit`` strikes).

    Returns
    -------
    grassland.core.result.Result
        Best plan, runtime, history (best restored after each generation, and after each tour
        allocation at its evaluation count) and ``stats`` (``evaluations`` in the budget unit).
    """
    if allocation not in ALLOCATIONS:
        choices = ", ".join(ALLOCATIONS)
        raise InputError(f"allocation: expected one of {choices}, got {allocation!r}")
    p = HeuristicParams.from_kwargs(params)
    start_time = time.perf_counter()
    rng = np.random.default_rng(seed)
    history = History()
    counter = counter_for(
        inst, p, hook=lambda ev, best: history.evaluations.append((round(ev), best))
    )
    tour = nearest_neighbour_tour(inst)
    # a plan for the guard before the carried model (seconds to fill at c = 10^6), the full
    # neighbourhood and the first allocation
    budget.publish_sigma_one(inst, tour)
    model = initial_model(inst) if p.pbil_model == "carried" and allocation != "ils" else None
    perms = neighbourhood_perms(inst.n) if p.ha_loop == "full" else None

    # mrels_on="best": each tour gets PBIL alone; MRELS runs only on the best-so-far plan (line 16)
    stage = "pbil" if allocation == "pbilm" and p.mrels_on == "best" else allocation

    def allocate_tours(tours: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return allocate_batch(inst, tours, stage, p, rng, counter, model=model)

    r, s, e = allocate_tours(tour[None, :])
    cur_tour, cur_sigma, cur_r, cur_e = tour, s[0].copy(), int(r[0]), float(e[0])
    best_tour, best_sigma, best_r, best_e = cur_tour, cur_sigma, cur_r, cur_e
    if best_r >= 0:
        budget.publish(best_tour, best_sigma)
    generations = 0
    budgeted = p.max_evaluations is not None
    while budgeted or generations < p.generations:
        if counter.exhausted():
            break
        if time_limit is not None and time.perf_counter() - start_time >= time_limit:
            break
        if perms is None:  # 36 sampled neighbours; ties move along plateaus
            neighbours = sample_neighbourhood(cur_tour, p.neighbourhood, rng)
        else:  # the whole neighbourhood, in a random order (the first best wins ties)
            neighbours = cur_tour[perms[rng.permutation(perms.shape[0])]]
        r, s, e = allocate_tours(neighbours)
        top = _pick(r, e)
        moved = r[top] >= 0 and (r[top] >= cur_r if perms is None else r[top] > cur_r)
        if moved:
            cur_tour, cur_sigma, cur_r, cur_e = neighbours[top], s[top].copy(), int(r[top]), e[top]
            # Algorithm 1, line 16: MRELS on the best-so-far solution (not once the budget is spent)
            if allocation != "pbil" and not counter.exhausted():
                improved = mrels(inst, cur_tour, cur_sigma)
                counter.add_legs(improved.legs, improved.restored)
                cur_sigma, cur_r, cur_e = improved.sigma, improved.restored, improved.energy
            if cur_r > best_r or (cur_r == best_r and cur_e < best_e):
                best_tour, best_sigma, best_r, best_e = cur_tour, cur_sigma, cur_r, cur_e
                if best_r >= 0:
                    budget.publish(best_tour, best_sigma)
        generations += 1
        history.generations.append(max(best_r, 0))
        if perms is not None and not moved and not budgeted:
            break  # section 4.3: "until no further improvement can be found"
    if counter.exhausted():  # how the search ended (Result.stop)
        stop = "budget"
    elif time_limit is not None and time.perf_counter() - start_time >= time_limit:
        stop = "time_limit"
    else:
        stop = "done"
    result = _result(
        inst, best_tour, best_sigma, best_r, start_time, history, counter, generations, allocation
    )
    result.stop = stop
    return result


def _result(
    inst: Instance,
    tour: np.ndarray,
    sigma: np.ndarray,
    restored: int,
    start_time: float,
    history: History,
    counter: EvaluationCounter,
    generations: int,
    allocation: str,
) -> Result:
    search = SearchStats(generations_run=generations, allocation=allocation)
    stats = Stats(evaluations=round(counter.evaluations, 3), search=search)
    if restored < 0:
        return Result(None, None, time.perf_counter() - start_time, history, stats)
    if not evaluate(inst, tour, sigma).feasible:  # never expected: the kernels use the same model
        fallback = greedy_allocation(inst, tour)
        stats = replace(stats, search=replace(search, rescored_fallback=True))
        if not fallback.feasible:
            return Result(None, None, time.perf_counter() - start_time, history, stats)
        sigma = fallback.sigma  # type: ignore[assignment]
    return Result(
        np.asarray(tour, dtype=np.int64),
        np.asarray(sigma, dtype=np.int64),
        time.perf_counter() - start_time,
        history,
        stats,
    )
