"""The ``exact`` algorithm: proven optima (Eq. 12), or both bounds at the time limit.

The top layer (:mod:`grassland.app.warm_start`) finds a truly feasible incumbent (``coop-dp`` and
a cheap tour search, both heuristics) and hands it to :func:`solve` here, whose proof is the
MILP + outer approximation of :mod:`grassland.formulations.solve` (``method="milp"``) or the
labelling search of :mod:`grassland.formulations.labelling` (``method="labelling"``). The default
``"auto"`` takes the MILP (the paper's model, Eq. 12) up to ``AUTO_MILP_MAX_N`` areas, where it
proves optima in seconds, and the labelling search above that (10-500 times faster from N = 12 on)
up to the labelling's ``MAX_AREAS``; beyond, ``ngroute``: the incumbent under the ng-route
Lagrangian bound of :mod:`grassland.formulations.ngroute` (valid at any N; the MILP's bound is
weak there), then the exact search of :mod:`grassland.formulations.ngexact` (backward labels
under subset-free prefix tables) from that bound down. ``formulations`` never
imports ``heuristics``: the incumbent travels as a plain ``(tour, sigma)`` argument.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from grassland.formulations.labelling import (
    MAX_AREAS,
    SCHEDULES,
    _internal_incumbent,
    best_candidate,
    solve_labelling,
)
from grassland.formulations.ngexact import prove
from grassland.formulations.ngroute import ng_units_bound, ng_upper_bound
from grassland.formulations.relaxation import global_upper_bound

from grassland.core import budget
from grassland.core.errors import InputError
from grassland.core.instance import Instance
from grassland.core.result import ExactStats, Result

METHODS = ("milp", "labelling", "ngroute", "auto")
#: ``method="auto"`` uses the MILP up to this many restorable areas, the labelling search above.
AUTO_MILP_MAX_N = 8
#: Visit-price (subgradient) rounds of the ng-route bound after its DSSR rounds (docs/exact.md).
NG_PRICE_ROUNDS = 12
#: Cells of the ng-route bound: ``load`` (a load grid, a price on the battery) or ``units`` (the
#: exact units sown, no battery price; valid but weaker on the N = 30 ``uniform`` set, see
#: docs/exact.md). Same tuple as ``grassland.formulations.ngroute.CELLS``.
NG_CELLS = ("load", "units")
#: The exact search of :mod:`grassland.formulations.ngexact` after the ng-route bound: load bins
#: and ng memory width of its prefix tables (docs/exact.md, "Closing the gap").
NG_PROVE_BINS = 200
NG_PROVE_MEMORY = 8

Plan = tuple[np.ndarray, np.ndarray]


def check_params(params: dict[str, Any]) -> dict[str, Any]:
    """Validated options with their defaults; an unknown or bad one is an :class:`InputError`."""
    allowed = {
        "threads", "method", "tangents", "oa_scope", "max_passes", "memory_limit_gb", "schedule",
        "ng_cells", "ng_prove",
    }
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise InputError(
            f"algorithm 'exact': unknown parameter {unknown[0]!r}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    out = {"threads": 1, "method": "auto", "tangents": 16,
           "oa_scope": "load", "max_passes": 1000, "memory_limit_gb": 6.0,
           "schedule": "descend", "ng_cells": "load", "ng_prove": False,
           **params}
    mem = out["memory_limit_gb"]
    if isinstance(mem, bool) or not isinstance(mem, int | float) or not mem > 0:
        raise InputError(f"algorithm 'exact': memory_limit_gb must be a number > 0, got {mem!r}")
    for key in ("threads", "tangents", "max_passes"):
        value = out[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"algorithm 'exact': {key} must be an integer >= 1, got {value!r}")
    if not isinstance(out["ng_prove"], bool):
        raise InputError(
            f"algorithm 'exact': ng_prove must be true or false, got {out['ng_prove']!r}")
    choices = {"method": METHODS, "oa_scope": ("load", "tour"), "schedule": SCHEDULES,
               "ng_cells": NG_CELLS}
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
    return "labelling" if inst.n <= MAX_AREAS else "ngroute"


def _solve_ngroute(inst: Instance, incumbent: Plan | None, left: float | None, threads: int,
                   memory_limit_gb: float, cells: str = "load", ng_prove: bool = False) -> Result:
    """The incumbent (handed in, or the exact allocation of the nearest-neighbour tours) under
    the tighter of the ng-route Lagrangian bound (:mod:`grassland.formulations.ngroute`) and the
    every-tour relaxation; then, with ``ng_prove`` and a gap left, the exact search of
    :mod:`grassland.formulations.ngexact` descends from that bound (each target proved
    unreachable lowers it by one; a plan at a target is optimal). ``optimal`` when the plan
    meets the bound, ``time_limit`` / ``memory_limit`` when a limit cut the work short (the
    bound proved so far is kept), ``feasible`` otherwise (both bounds, no proof)."""
    start = time.perf_counter()
    deadline = math.inf if left is None else start + left
    # the exact allocations of the nearest-neighbour tours ignore no clock of their own: at
    # N = 100 (capacity 35) they took about 285 s of a 300 s run (uniform-s1000-n100-i1), so
    # they get 5 % of the limit (a stopped allocation falls back to the greedy one)
    with budget.limits(None if left is None else max(0.05 * left, 0.1)):
        internal = _internal_incumbent(inst)
    best, best_units, rejected = best_candidate(inst, (incumbent, internal))
    relax = global_upper_bound(inst)
    budget.publish_bound(relax.bound)  # kept by the guard if the run is stopped later
    stats: dict[str, Any] = {"method": "ngroute", "incumbent_rejected": rejected,
                             "relaxation_bound": relax.bound}
    upper, source = relax.bound, "relaxation"
    status = "feasible"
    if relax.status == "infeasible" and best is None:
        return Result(tour=None, sigma=None, runtime_s=time.perf_counter() - start,
                      stats={**stats, "upper_bound_source": source},
                      exact=ExactStats("infeasible", None, None, "ngroute"))
    if upper is None or best is None or best_units < upper:
        max_bytes = int(min(memory_limit_gb, 12.0) * 2**30 / 2)
        if cells == "units":
            ng = ng_units_bound(inst, threads=threads, deadline=deadline, max_bytes=max_bytes,
                                units_cap=relax.bound,
                                target_units=None if best is None else best_units)
        else:
            ng = ng_upper_bound(inst, threads=threads, deadline=deadline, max_bytes=max_bytes,
                                price_rounds=NG_PRICE_ROUNDS, units_bound=relax.bound,
                                target=None if best is None else float(best_units))
        stats.update(ng_cells=cells, ng_bound=ng.bound, ng_lambda=ng.lam, ng_memory=ng.neighbours,
                     ng_evaluations=len(ng.evaluations), ng_s=round(ng.seconds, 3),
                     ng_final_bins=max((e["bins"] for e in ng.evaluations), default=None),
                     ng_visit_rounds=sum(e["phase"] == "visits" for e in ng.evaluations))
        if ng.bound is not None and (upper is None or ng.bound < upper):
            upper, source = ng.bound, "ngroute"
            budget.publish_bound(upper)
        if time.perf_counter() > deadline:
            status = "time_limit"
        elif (ng_prove and best is not None and upper is not None and upper > best_units
              and ng.lam > 0 and ng.memory is not None):
            proof = prove(inst, start=upper, stop=best_units, prices=[(ng.lam, ng.prices)],
                          bins=NG_PROVE_BINS, memory=ng.memory, width=NG_PROVE_MEMORY,
                          threads=threads, deadline=deadline,
                          max_bytes=int(memory_limit_gb * 2**30 * 0.8),
                          on_bound=budget.publish_bound)
            stats.update(
                ng_prove_status=proof.status, ng_prove_s=round(proof.seconds, 3),
                ng_prove_table_s=proof.table_s,
                ng_prove_proved=[t["target"] for t in proof.targets
                                 if t["result"] == "unreachable"],
                ng_prove_labels=sum(t["labels"] for t in proof.targets),
                ng_prove_labels_kept=sum(t["labels_kept"] for t in proof.targets),
                ng_prove_targets=proof.targets)
            if proof.upper_bound is not None and proof.upper_bound < upper:
                upper, source = proof.upper_bound, "ngexact"
            if proof.plan is not None and proof.units is not None and proof.units > best_units:
                best, best_units = proof.plan, proof.units
            if proof.status in ("time_limit", "memory_limit"):
                status = proof.status
    if best is not None and upper is not None and upper < best_units:
        raise RuntimeError(f"ngroute: bound {upper} below a feasible plan on {inst.name}")
    if best is not None and upper == best_units:
        status = "optimal"
    stats["upper_bound_source"] = source
    return Result(
        tour=None if best is None else best[0],
        sigma=None if best is None else best[1],
        runtime_s=time.perf_counter() - start,
        stats=stats,
        exact=ExactStats(status, upper, None if best is None else best_units, "ngroute"),
    )


def solve(
    inst: Instance,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    incumbent_plan: Plan | None = None,
    incumbent_source: str = "none",
    incumbent_s: float = 0.0,
    **params: Any,
) -> Result:
    """Proven optimum of ``inst`` (Eq. 12), or both bounds at the time limit.

    Parameters (``--param KEY=VALUE``): ``threads`` (default 1: reproducible; HiGHS threads for
    the MILP, stage-expansion threads for the labelling), ``method`` (``auto`` default: MILP up to
    ``AUTO_MILP_MAX_N`` areas, labelling above; ``milp``; ``labelling``), ``incumbent``
    (``auto``: coop-dp and the cheap search; ``cheap``; ``none``: read by the top layer, which
    hands the plan in as ``incumbent_plan`` with its ``incumbent_source`` and the seconds it took,
    ``incumbent_s``; ``time_limit`` is what is left of the run's limit), ``tangents``
    (per arc, default 16), ``oa_scope`` (``load`` default, ``tour``), ``max_passes`` (default 1000),
    ``memory_limit_gb`` (labelling: estimated tables and labels, default 6; beyond it the search
    stops with status ``memory_limit``, its best plan and the bound), ``schedule`` (labelling:
    ``descend`` default, the targets from the root bound down, so a stopped search keeps the
    bound it proved; ``ascend``, from the incumbent up), ``ng_cells`` (ng-route: ``load``
    default, a load grid under a battery price; ``units``, cells by exact units), ``ng_prove``
    (ng-route: ``false`` default, the bound alone; ``true``, then the exact search of
    :mod:`grassland.formulations.ngexact` from the ng bound down while time is left: it proved
    nothing at N = 30 in 25 minutes, docs/exact.md).

    Returns
    -------
    Result
        The best truly feasible plan; ``exact`` has the status (``optimal``, ``feasible``,
        ``infeasible``, ``time_limit``, ``memory_limit``, ``unknown``, or ``error`` when the
        solver failed, with no plan), both bounds and the gap; ``stats`` has ``method``,
        ``passes`` and timings.
    """
    opts = check_params(dict(params))
    if time_limit is not None and not time_limit > 0:
        raise InputError(f"algorithm 'exact': time_limit must be > 0, got {time_limit}")
    start = time.perf_counter() - incumbent_s
    incumbent, source, t_inc = incumbent_plan, incumbent_source, incumbent_s
    method = opts["method"]
    if method == "auto":
        method = _auto_method(inst)
    left = time_limit
    base_stats: dict[str, Any] = {
        "method": method,
        "threads": opts["threads"],
        "incumbent_source": source,
        "incumbent_restored": None if incumbent is None else int(incumbent[1].sum()),
        "incumbent_s": t_inc,
    }
    if method == "ngroute":
        result = _solve_ngroute(inst, incumbent, left, opts["threads"],
                                float(opts["memory_limit_gb"]), opts["ng_cells"],
                                opts["ng_prove"])
        result.stats = {**base_stats, **result.stats}
        result.runtime_s = time.perf_counter() - start
        return result
    if method == "labelling":
        result = solve_labelling(
            inst,
            incumbent,
            left,
            opts["threads"],
            memory_limit_gb=float(opts["memory_limit_gb"]),
            schedule=opts["schedule"],
        )
        # the labelling's own incumbent_restored (best of the plan handed in and its start) wins
        result.stats = {**base_stats, **result.stats}
        result.runtime_s = time.perf_counter() - start
        return result

    # pyomo (3.7 s of import, measured with -X importtime) only when the MILP runs
    from grassland.formulations.solve import SolverError, solve_milp

    # The every-tour relaxation before the MILP (0.1-0.8 s up to N = 100, measured), inside the
    # run's limit: a stopped MILP then reports the tighter bound without overrunning its limit.
    t_relax = time.perf_counter()
    relax = global_upper_bound(inst).bound
    budget.publish_bound(relax)  # kept by the guard if the MILP is stopped before its own bound
    if left is not None:
        left = max(left - (time.perf_counter() - t_relax), 0.01)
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
            stats={**base_stats, "error": str(exc)},
            exact=ExactStats("error", method="milp"),
        )
    upper, source, status = out.exact.upper_bound, "proof", out.exact.status
    if status not in ("optimal", "infeasible"):
        # stopped unproved: the MILP's dual bound is weak beyond N = 10; the every-tour convex
        # relaxation is valid at any N, so report the tighter of the two
        upper, source = out.exact.upper_bound, "milp"
        if relax is not None and (upper is None or relax < upper):
            upper, source = relax, "relaxation"
        if out.tour is not None and upper == out.restored:
            status = "optimal"  # the plan meets a proven bound: that is a proof
    stats = {
        **base_stats,
        "upper_bound_source": source,
        "passes": out.passes,
        "tangents": opts["tangents"],
        "tangents_added": out.tangents_added,
        "milp_s": out.milp_seconds,
    }
    skipped = [e["skipped"] for e in out.log if "skipped" in e]
    if skipped:  # the model was too large for the time or memory left (formulations/solve.py)
        stats["milp_skipped"] = skipped[0]
    return Result(
        tour=out.tour,
        sigma=out.sigma,
        runtime_s=time.perf_counter() - start,
        stats=stats,
        exact=ExactStats(status, upper, out.exact.lower_bound, "milp"),
    )
