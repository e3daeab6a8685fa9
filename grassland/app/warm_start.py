"""The registry's ``exact`` entry: a heuristic warm start, then the proof of the formulations.

``formulations`` never imports ``heuristics`` (the layering rule), so the incumbent is found here,
in the top layer, and travels to :func:`grassland.formulations.exact.solve` as a plain
``(tour, sigma)`` plan. Sources (parameter ``incumbent``): ``auto`` (default: coop-dp within 5 %
of the time limit, and the cheap tour search of :mod:`grassland.heuristics.incumbent`), ``cheap``
(the cheap search alone) and ``none``. Only a plan the core evaluator scores feasible is handed in.

Size: the cheap search and coop-dp do not watch a clock in every step (the cheap search takes
~2-3 s at N = 30 and 9 s at N = 50; coop-dp builds its whole neighbourhood before it looks at
its budget: 3.4 s at N = 100 for a 0.25 s budget, measured on the shared machine). Above
``CHEAP_MAX_N`` and ``COOP_DP_MAX_N`` areas they are left out and the nearest-neighbour tour with
its exact allocation (which stops at the warm start's budget) is the incumbent instead.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from grassland.core import budget
from grassland.core.allocation import exact_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance
from grassland.core.result import Result
from grassland.core.tours import nearest_neighbour_tour
from grassland.formulations import exact
from grassland.heuristics import coop_dp
from grassland.heuristics.incumbent import Plan, cheap_incumbent

INCUMBENTS = ("auto", "cheap", "none")
#: Largest N for the cheap search and for coop-dp as warm starts (see the module docstring).
CHEAP_MAX_N = 30
COOP_DP_MAX_N = 60


def _nearest_neighbour_incumbent(inst: Instance, time_limit: float | None) -> Plan | None:
    """The nearest-neighbour tour with its exact allocation (greedy's, if the budget runs out)."""
    tour = nearest_neighbour_tour(inst)
    with budget.limits(time_limit):
        alloc = exact_allocation(inst, tour)
    if alloc.sigma is None:
        return None
    return tour, np.asarray(alloc.sigma, dtype=np.int64)


def _coop_dp_incumbent(inst: Instance, seed: int, time_limit: float | None) -> Plan | None:
    with budget.limits(time_limit):  # its closing exact allocations stop with the budget too
        result = coop_dp.solve(inst, seed=seed, time_limit=time_limit)
    if result.tour is None or result.sigma is None:
        return None
    return np.asarray(result.tour, dtype=np.int64), np.asarray(result.sigma, dtype=np.int64)


def find_incumbent(
    inst: Instance, kind: str, seed: int, time_limit: float | None
) -> tuple[Plan | None, str]:
    """The best truly feasible plan of the chosen sources, and which source gave it."""
    if kind == "none":
        return None, "none"
    found: list[tuple[int, Plan, str]] = []
    share = None if time_limit is None else max(0.05 * time_limit, 0.1)
    if inst.n <= CHEAP_MAX_N:
        cheap = cheap_incumbent(inst)
        if cheap is not None:
            found.append((int(cheap[1].sum()), cheap, "cheap"))
    else:
        nn = _nearest_neighbour_incumbent(inst, share)
        if nn is not None:
            found.append((int(nn[1].sum()), nn, "nearest-neighbour"))
    if kind == "auto" and inst.n <= COOP_DP_MAX_N:
        budget_s = share
        try:
            coop = _coop_dp_incumbent(inst, seed, budget_s)
        except Exception:  # a failing warm start must not break the proof
            coop = None
        if coop is not None:
            found.append((int(coop[1].sum()), coop, "coop-dp"))
    found = [f for f in found if evaluate(inst, f[1][0], f[1][1]).feasible]
    if not found:
        return None, "none"
    best = max(found, key=lambda f: f[0])
    return best[1], best[2]


def solve_exact(
    inst: Instance, *, seed: int = 0, time_limit: float | None = None, **params: Any
) -> Result:
    """Warm start (parameter ``incumbent``), then :func:`grassland.formulations.exact.solve`."""
    kind = params.pop("incumbent", "auto")
    if kind not in INCUMBENTS:
        raise InputError(
            f"algorithm 'exact': incumbent must be one of {', '.join(INCUMBENTS)}, got {kind!r}"
        )
    exact.check_params(params)  # a bad parameter fails before the warm start runs
    if time_limit is not None and not time_limit > 0:
        raise InputError(f"algorithm 'exact': time_limit must be > 0, got {time_limit}")
    start = time.perf_counter()
    plan, source = find_incumbent(inst, kind, seed, time_limit)
    if plan is not None:  # the guard returns it if the model building outlasts the limit
        budget.publish(plan[0], plan[1])
    t_inc = time.perf_counter() - start
    left = None if time_limit is None else max(time_limit - t_inc, 0.01)
    return exact.solve(
        inst, seed=seed, time_limit=left, incumbent_plan=plan, incumbent_source=source,
        incumbent_s=t_inc, **params,
    )  # fmt: skip
