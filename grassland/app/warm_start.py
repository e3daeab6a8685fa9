"""The registry's ``exact`` entry: a heuristic warm start, then the proof of the formulations.

``formulations`` never imports ``heuristics`` (the layering rule), so the incumbent is found here,
in the top layer, and travels to :func:`grassland.formulations.exact.solve` as a plain
``(tour, sigma)`` plan. Sources (parameter ``incumbent``): ``auto`` (default: coop-dp within 5 %
of the time limit, and the cheap tour search of :mod:`grassland.heuristics.incumbent`, or above
``CHEAP_MAX_N`` areas the nearest-neighbour tour's exact allocation within another 5 %), ``cheap``
(the cheap search, or the nearest-neighbour allocation, alone) and ``none``. Only a plan the core
evaluator scores feasible is handed in.

Size: the cheap search does not watch a clock in every step (~2-3 s at N = 30 and 9 s at N = 50),
so above ``CHEAP_MAX_N`` areas the nearest-neighbour tour with its exact allocation (which stops
at the warm start's budget) takes its place. coop-dp (``auto``) runs at every N since
``COOP_DP_MAX_N`` went (it was 60): measured at N = 100, where the proof is far from closing and
the incumbent is most of the reported gap, it is the best warm start within the same share.

The measurement behind that rule (uniform family, seed 0 unless said, each candidate alone in a
process at ``nice 10``, two such processes at once on the shared 2-core machine, load average
6-12; the units restored, re-scored by the evaluator):

=====================  ======  ======  ======  ======  ======  ======  ======  =====  =====
instance               NN 15s  NN 90s  coop 5  coop15  coop30  coop60  coop90  ort15  chap15
=====================  ======  ======  ======  ======  ======  ======  ======  =====  =====
uniform-s500-n100-i1      275     275     280     281     284     284     284    270    275
uniform-s1000-n100-i1     579     579     614     616     619     619     640    582    560
uniform-s500-n50-i1       119       -       -     123     123     123       -    118    122
uniform-s1000-n50-i1      282       -       -     294     294     294       -    284    289
=====================  ======  ======  ======  ======  ======  ======  ======  =====  =====

(NN: the nearest-neighbour tour's exact allocation with that budget, at N = 100 stopped by it
with greedy's plan, except s500 at 90 s: done in 43 s, the same 275; coop: coop-dp with that
budget, which it kept within 0.3 s; ort: ortools-dp, chap: chapbilm, each with that time limit.)
Seeds 1 and 2 of coop-dp at 15 s gave 284 and 285 (s500-n100), 621 and 602 (s1000-n100); at 1 s
coop-dp gave 275 and 580, at 5 s 280 and 614, so the share (``WARM_SHARE``, 5 % of the limit:
15 s at 300 s, 90 s at 1,800 s) is past the knee. coop-dp starts from greedy's plan on the
nearest-neighbour tour, so it is never below greedy; the nearest-neighbour exact allocation stays
a candidate and the better plan is handed in, so the warm start is never below the old one (at
N = 70 with a 0.5 s share the nearest-neighbour allocation was the better one: 182 and 393
against coop-dp's greedy plans). The committed references' plans at N = 100 (289 and 579 under
bounds 447 and 971) came from coop-dp (30 s, quiet machine) and the nearest-neighbour tour. End
to end, ``grassland solve uniform-s1000-n100-i1.json -a exact --param method=ngroute --param
threads=1 --time-limit 120`` (a 6 s share, the test suite running alongside) now returns 598,
which ``grassland verify`` accepts, where the reference's run had 579.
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
#: Largest N for the cheap search as a warm start (see the module docstring); coop-dp runs at
#: every N (with ``auto``), within the warm start's share of the time limit.
CHEAP_MAX_N = 30
#: The share of the time limit each warm-start candidate may use (at least 0.1 s).
WARM_SHARE = 0.05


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
    share = None if time_limit is None else max(WARM_SHARE * time_limit, 0.1)
    if inst.n <= CHEAP_MAX_N:
        cheap = cheap_incumbent(inst)
        if cheap is not None:
            found.append((int(cheap[1].sum()), cheap, "cheap"))
    else:
        nn = _nearest_neighbour_incumbent(inst, share)
        if nn is not None:
            found.append((int(nn[1].sum()), nn, "nearest-neighbour"))
    if kind == "auto":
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
