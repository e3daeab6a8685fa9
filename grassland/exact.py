"""The ``exact`` algorithm (registry target ``grassland.exact:solve``): proven optima.

Top layer: it finds a truly feasible incumbent (``coop-dp`` when this build has it, else a cheap
tour search scored by the allocations of the core), and hands it to the proof, which is the
MILP + outer approximation of :mod:`grassland.formulations.solve` (``method="milp"``) or the
labelling search of :mod:`grassland.formulations.labelling` (``method="labelling"``). The default
``"auto"`` takes the MILP (the reference model of Eq. 12) up to ``AUTO_MILP_MAX_N`` areas, where it
proves optima in seconds, and the labelling search above that (10-500 times faster from N = 12 on;
the MILP again beyond the labelling's ``MAX_AREAS``). ``formulations`` never
imports ``heuristics``: the incumbent travels as a plain ``(tour, sigma)`` argument.
"""

from __future__ import annotations

import importlib
import time
from typing import Any

import numpy as np

from .allocation import exact_allocation, greedy_allocation
from .errors import InputError
from .evaluator import evaluate
from .instance import Instance
from .result import Result
from .tours import nearest_neighbour_tour, tour_length

METHODS = ("milp", "labelling", "auto")
#: ``method="auto"`` uses the MILP up to this many restorable areas, the labelling search above.
AUTO_MILP_MAX_N = 8
INCUMBENTS = ("auto", "cheap", "none")
#: Tour moves tried by the cheap incumbent search (counted, so the run is deterministic).
CHEAP_EVALUATIONS = 4000

Plan = tuple[np.ndarray, np.ndarray]


def _score(inst: Instance, tour: np.ndarray) -> tuple[int, float]:
    alloc = greedy_allocation(inst, tour)
    return (alloc.restored, -alloc.energy) if alloc.feasible else (-1, -np.inf)


def _two_opt_distance(inst: Instance, tour: np.ndarray) -> np.ndarray:
    """Shortest-tour 2-opt from ``tour`` (first improvement, distance only)."""
    best, best_len = tour.copy(), tour_length(inst, tour)
    improved = True
    while improved:
        improved = False
        for i in range(inst.n - 1):
            for j in range(i + 1, inst.n):
                cand = best.copy()
                cand[i : j + 1] = cand[i : j + 1][::-1]
                length = tour_length(inst, cand)
                if length < best_len - 1e-9:
                    best, best_len, improved = cand, length, True
    return best


def cheap_incumbent(inst: Instance, evaluations: int = CHEAP_EVALUATIONS) -> Plan | None:
    """A good feasible plan in well under a second for N <= 15.

    Start tours: nearest neighbour, its 2-opt shortest tour, both reversed. The best by the greedy
    allocation is improved by first-improvement 2-opt and relocation moves scored by the greedy
    allocation (``evaluations`` scorings at most), and the winner gets the exact allocation.
    """
    nn = nearest_neighbour_tour(inst)
    short = _two_opt_distance(inst, nn)
    starts = [nn, nn[::-1].copy(), short, short[::-1].copy()]
    tour = max(starts, key=lambda t: _score(inst, t))
    score = _score(inst, tour)
    used = 0
    n = inst.n
    improved = True
    while improved and used < evaluations:
        improved = False
        for i in range(n):
            for j in range(n):
                if i == j or used >= evaluations:
                    continue
                if i < j:  # 2-opt: reverse tour[i..j]
                    cand = tour.copy()
                    cand[i : j + 1] = cand[i : j + 1][::-1]
                    s = _score(inst, cand)
                    used += 1
                    if s > score:
                        tour, score, improved = cand, s, True
                moved = np.insert(np.delete(tour, i), j, tour[i])  # relocate tour[i] to j
                s = _score(inst, moved)
                used += 1
                if s > score:
                    tour, score, improved = moved, s, True
    plans = []
    for t in (tour, *starts):
        alloc = exact_allocation(inst, t)
        if alloc.feasible and alloc.sigma is not None:
            plans.append((alloc.restored, -alloc.energy, t, alloc.sigma))
    if not plans:
        return None
    best = max(plans, key=lambda p: (p[0], p[1]))
    return best[2], best[3]


def _coop_dp_incumbent(inst: Instance, seed: int, time_limit: float | None) -> Plan | None:
    try:
        module = importlib.import_module("grassland.heuristics.coop_dp")
    except ImportError:
        return None
    result = module.solve(inst, seed=seed, time_limit=time_limit)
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
    cheap = cheap_incumbent(inst)
    if cheap is not None:
        found.append((int(cheap[1].sum()), cheap, "cheap"))
    if kind == "auto":
        budget = None if time_limit is None else max(0.05 * time_limit, 0.1)
        try:
            coop = _coop_dp_incumbent(inst, seed, budget)
        except Exception:  # a broken optional heuristic must not break the proof
            coop = None
        if coop is not None:
            found.append((int(coop[1].sum()), coop, "coop-dp"))
    found = [f for f in found if evaluate(inst, f[1][0], f[1][1]).feasible]
    if not found:
        return None, "none"
    best = max(found, key=lambda f: f[0])
    return best[1], best[2]


def _check_params(params: dict[str, Any]) -> dict[str, Any]:
    allowed = {"threads", "method", "incumbent", "tangents", "oa_scope", "max_passes"}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise InputError(
            f"algorithm 'exact': unknown parameter {unknown[0]!r}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    out = {"threads": 1, "method": "auto", "incumbent": "auto", "tangents": 16,
           "oa_scope": "load", "max_passes": 1000, **params}
    for key in ("threads", "tangents", "max_passes"):
        value = out[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"algorithm 'exact': {key} must be an integer >= 1, got {value!r}")
    choices = {"method": METHODS, "incumbent": INCUMBENTS, "oa_scope": ("load", "tour")}
    for key, allowed_values in choices.items():
        if out[key] not in allowed_values:
            raise InputError(
                f"algorithm 'exact': {key} must be one of {', '.join(allowed_values)}, "
                f"got {out[key]!r}"
            )
    return out


def _auto_method(inst: Instance) -> str:
    """The method ``auto`` picks for ``inst`` (see the module docstring)."""
    if inst.n <= AUTO_MILP_MAX_N:
        return "milp"
    try:
        labelling = importlib.import_module("grassland.formulations.labelling")
    except ImportError:
        return "milp"
    return "labelling" if inst.n <= labelling.MAX_AREAS else "milp"


def solve(
    inst: Instance, *, seed: int = 0, time_limit: float | None = None, **params: Any
) -> Result:
    """Proven optimum of ``inst`` (Eq. 12), or both bounds at the time limit.

    Parameters (``--param KEY=VALUE``): ``threads`` (default 1: reproducible; HiGHS threads for
    the MILP, stage-expansion threads for the labelling), ``method`` (``auto`` default: MILP up to
    ``AUTO_MILP_MAX_N`` areas, labelling above; ``milp``; ``labelling``), ``incumbent``
    (``auto``: coop-dp if present and the cheap search; ``cheap``; ``none``), ``tangents``
    (per arc, default 16), ``oa_scope`` (``load`` default, ``tour``), ``max_passes`` (default 1000).

    Returns
    -------
    Result
        The best truly feasible plan; ``stats`` has ``status`` (``optimal``, ``feasible``,
        ``infeasible``, ``time_limit``, or ``error`` when the solver failed, with no plan),
        ``upper_bound``, ``gap``, ``passes`` and timings.
    """
    opts = _check_params(dict(params))
    if time_limit is not None and not time_limit > 0:
        raise InputError(f"algorithm 'exact': time_limit must be > 0, got {time_limit}")
    start = time.perf_counter()
    incumbent, source = find_incumbent(inst, opts["incumbent"], seed, time_limit)
    t_inc = time.perf_counter() - start
    method = opts["method"]
    if method == "auto":
        method = _auto_method(inst)
    left = None if time_limit is None else max(time_limit - t_inc, 0.01)
    base_stats: dict[str, Any] = {
        "method": method,
        "threads": opts["threads"],
        "incumbent_source": source,
        "incumbent_restored": None if incumbent is None else int(incumbent[1].sum()),
        "incumbent_s": t_inc,
    }
    if method == "labelling":
        from .formulations.labelling import solve_labelling

        result = solve_labelling(inst, incumbent, left, opts["threads"])
        # the labelling's own incumbent_restored (best of the plan handed in and its start) wins
        result.stats = {**base_stats, **result.stats}
        result.runtime_s = time.perf_counter() - start
        return result

    from .formulations.solve import SolverError, solve_milp

    try:
        out = solve_milp(
            inst,
            incumbent,
            time_limit=left,
            threads=opts["threads"],
            tangents=opts["tangents"],
            oa_scope=opts["oa_scope"],
            max_passes=opts["max_passes"],
        )
    except SolverError as exc:
        return Result(
            tour=None,
            sigma=None,
            runtime_s=time.perf_counter() - start,
            stats={**base_stats, "status": "error", "error": str(exc), "upper_bound": None,
                   "gap": None},
        )
    stats = {
        **base_stats,
        "status": out.status,
        "upper_bound": out.upper_bound,
        "gap": out.gap,
        "passes": out.passes,
        "tangents": opts["tangents"],
        "tangents_added": out.tangents_added,
        "milp_s": out.milp_seconds,
    }
    return Result(
        tour=out.tour,
        sigma=out.sigma,
        runtime_s=time.perf_counter() - start,
        stats=stats,
    )
