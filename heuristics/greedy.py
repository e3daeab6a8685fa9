"""The simplest algorithm, ``greedy``: nearest-neighbour tour, then the greedy allocation.

Its registry kind keeps the name ``reference`` (a name of the command line); in the code and docs
"reference" otherwise means the certified optima of ``results/exact`` only.

Anytime under a time limit: the tour (vectorised, ``O(N^2)`` in numpy) and ``sigma = 1`` come
first and are published (:func:`grassland.core.budget.publish`) as soon as they are known
feasible, then the greedy growth improves them until it is done or the deadline passes; so a run
stopped at its time limit (even killed at the hard stop) has a plan whenever ``sigma = 1`` on the
nearest-neighbour tour is feasible.
"""

from __future__ import annotations

import time

import numpy as np

from grassland.core import budget
from grassland.core.allocation import greedy_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance
from grassland.core.result import Result, Stats

from .params import HeuristicParams


def nearest_neighbour(inst: Instance) -> np.ndarray:
    """The tour of :func:`grassland.core.tours.nearest_neighbour_tour` (the closest unvisited area
    next, ties to the lowest index), one numpy ``argmin`` per step instead of a Python loop over
    the areas: 20 ms instead of 1.6 s at N = 2000."""
    n = inst.n
    dist = np.asarray(inst.dist, dtype=float)
    visited = np.zeros(n, dtype=bool)
    row = np.empty(n, dtype=float)
    tour = np.empty(n, dtype=np.int64)
    node = 0
    for k in range(n):
        np.copyto(row, dist[node, 1:])
        row[visited] = np.inf
        nxt = int(np.argmin(row))  # the first minimum: the lowest index among ties
        tour[k] = nxt
        visited[nxt] = True
        node = nxt + 1
    return tour


def greedy(
    inst: Instance, *, seed: int = 0, time_limit: float | None = None, **params: object
) -> Result:
    """Nearest-neighbour tour, then sigma = 1 grown by the cheapest unit while feasible.

    Deterministic: ``seed`` is accepted for a uniform interface and unused. ``time_limit`` (or
    the run's deadline, :mod:`grassland.core.budget`) stops the growth with the plan it has;
    ``stats.stopped`` then says so and ``stop`` is ``time_limit``.
    """
    if params:
        raise InputError(f"algorithm 'greedy' takes no parameters, got {', '.join(params)}")
    start = time.perf_counter()
    with budget.limits(time_limit=time_limit):
        tour = nearest_neighbour(inst)
        ones = np.ones(inst.n, dtype=np.int64)
        if not evaluate(inst, tour, ones).feasible:
            return Result(None, None, runtime_s=time.perf_counter() - start)
        budget.publish(tour, ones)  # the plan a stop at the deadline returns at the least
        grow_start = time.perf_counter()
        alloc = greedy_allocation(inst, tour)
        grow_s = time.perf_counter() - grow_start
        assert alloc.sigma is not None  # sigma = 1 is feasible, so the growth is too
        budget.publish(tour, alloc.sigma)
        if not alloc.proven:
            stats = Stats(stopped="time limit: the greedy growth stopped with the plan it had",
                          evaluations_unknown="the growth was stopped at the time limit")
        else:
            stats = _count(inst, tour, grow_s)
    return Result(tour=tour, sigma=alloc.sigma, runtime_s=time.perf_counter() - start, stats=stats,
                  stop="done" if alloc.proven else "time_limit")  # fmt: skip


def _count(inst: Instance, tour: np.ndarray, grow_s: float) -> Stats:
    """Its count in the heuristics' budget unit: sigma = 1 scored, then MRELS's marginal steps,
    by the counting kernel, which repeats the growth (about as long as it took): skipped when the
    time left would not cover twice that."""
    left = budget.time_left()
    if left is not None and left < 2.0 * grow_s + 0.05:
        return Stats(evaluations_unknown="not counted: the time limit left too little to count")
    from .seeding import allocate_batch, counter_for  # heavy: numba's kernels, for the count

    counter = counter_for(inst)
    try:
        allocate_batch(inst, tour[None, :], "greedy", HeuristicParams(),
                       np.random.default_rng(0), counter)  # fmt: skip
    except MemoryError:
        # the counting kernel's work arrays outgrow a memory limit the plan itself fit in
        # (N = 1000, c = 10^6 under 4 GB): the plan stands, its count is unknown
        return Stats(evaluations_unknown="the counting kernel hit the memory limit")
    return Stats(evaluations=round(counter.evaluations, 3))
