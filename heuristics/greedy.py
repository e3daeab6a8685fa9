"""The simplest algorithm, ``greedy``: nearest-neighbour tour, then the greedy allocation.

Its registry kind keeps the name ``reference`` (a name of the command line); in the code and docs
"reference" otherwise means the certified optima of ``results/exact`` only.
"""

from __future__ import annotations

import time

import numpy as np

from grassland.core.allocation import greedy_allocation
from grassland.core.errors import InputError
from grassland.core.instance import Instance
from grassland.core.result import Result
from grassland.core.tours import nearest_neighbour_tour


def greedy(
    inst: Instance, *, seed: int = 0, time_limit: float | None = None, **params: object
) -> Result:
    """Nearest-neighbour tour, then sigma = 1 grown by the cheapest unit while feasible.

    Deterministic: ``seed`` and ``time_limit`` are accepted for a uniform interface and unused.
    """
    if params:
        raise InputError(f"algorithm 'greedy' takes no parameters, got {', '.join(params)}")
    start = time.perf_counter()
    tour = nearest_neighbour_tour(inst)
    alloc = greedy_allocation(inst, tour)
    # its count in the heuristics' budget unit: sigma = 1 scored, then MRELS's marginal steps
    from .params import HeuristicParams
    from .seeding import allocate_batch, counter_for

    counter = counter_for(inst)
    stats: dict[str, object] = {}
    try:
        allocate_batch(inst, tour[None, :], "greedy", HeuristicParams(),
                       np.random.default_rng(0), counter)  # fmt: skip
        stats["evaluations"] = round(counter.evaluations, 3)
    except MemoryError:
        # the counting kernel's work arrays outgrow a memory limit the plan itself fit in
        # (N = 1000, c = 10^6 under 4 GB): the plan stands, its count is unknown
        stats["evaluations_unknown"] = "the counting kernel hit the memory limit"
    return Result(
        tour=tour if alloc.feasible else None,
        sigma=alloc.sigma,
        runtime_s=time.perf_counter() - start,
        stats=stats,
    )
