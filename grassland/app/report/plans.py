"""The shortest and the optimal path of each scenario (the paper's Table 5), computed once.

The paths table and the paths figure both read :func:`scenario_plans`'s result, which the
:class:`~grassland.app.report.load.Campaign` computes on first use; ``grassland score`` reads it
too, with ``reallocate=False``.

Shortest: the shortest tour the campaign produced (OR-Tools' when it ran, else any algorithm's),
with its exact allocation in the better direction (the most any noncooperative method can get
from that tour). That plan is read from the run that stored it when the campaign has one
(``ortools-dp`` scores both directions of the OR-Tools tour with the exact allocation and keeps
the better: its stored plan and the restored total of the other direction say which direction
the report keeps); the exact allocation is solved here only for a tour no run allocated
exactly. ``score`` keeps the tour's own re-scored allocation (it scores plans, it does not
re-optimise them). Optimal: the exact reference's plan when it is proven optimal, else the best
plan found in the campaign.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from grassland.app.report.names import label
from grassland.core.allocation import exact_allocation
from grassland.core.instance import Instance
from grassland.core.tours import tour_length


def instance_meta(instances: Sequence[Instance]) -> pd.DataFrame:
    """``side`` and ``n`` of each instance (from its ``meta``, else from its name)."""
    rows = []
    for inst in instances:
        side = inst.meta.get("side")
        if side is None:
            m = re.search(r"-s(\d+)-", inst.name)
            side = int(m.group(1)) if m else 0
        rows.append({"instance": inst.name, "side": int(side), "n": inst.n})
    return pd.DataFrame(rows, columns=["instance", "side", "n"])


@dataclass(frozen=True)
class Plan:
    """A plan as tabled and drawn: area ids in visiting order, sigma aligned, its source."""

    ids: list[int]
    sigma: list[int]
    length: float
    restored: int
    source: str


@dataclass(frozen=True)
class ScenarioPlans:
    scenario: str  # "500x500"
    side: int
    instance: str
    shortest: Plan | None
    optimal: Plan | None


def _best_plan(sc: pd.DataFrame, name: str) -> tuple[list[int], list[int], str] | None:
    mine = sc[(sc["instance"] == name) & (sc["score"] > 0)]
    if not len(mine):
        return None
    top = mine.sort_values(["score", "energy"], ascending=[False, True]).iloc[0]
    return list(top["tour"]), [int(s) for s in top["sigma"]], str(top["algorithm"])


def _shortest_run(sc: pd.DataFrame, inst: Instance) -> tuple[float, Any] | None:
    """The run with the shortest tour the campaign saw (OR-Tools' if it ran, else any
    algorithm's; the first of equal ones in the campaign's order) and that tour's length."""
    mine = sc[(sc["instance"] == inst.name) & sc["tour"].map(lambda t: bool(t))]
    ortools = mine[mine["algorithm"].str.startswith("ortools")]
    pool = ortools if len(ortools) else mine
    best: tuple[float, Any] | None = None
    for row in pool.itertuples(index=False):
        length = tour_length(inst, inst.tour_from_ids(list(row.tour)))
        if best is None or length < best[0] - 1e-9:
            best = (length, row)
    return best


def _restored(v: Any) -> float:
    """A stored restored total; a direction with no feasible plan (``None``) restores 0, as
    :func:`exact_allocation` says of it."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return 0.0
    return float(v)


def _stored_exact(sc: pd.DataFrame, inst: Instance, ids: list[int]) -> tuple[list[int],
                                                                              list[int]] | None:
    """The plan the report would solve for the tour ``ids`` (the exact allocation of ``ids``
    and of its reverse, the reverse kept only when it restores more), read from a run that
    stored it: one that allocated both directions of that tour exactly (``stats``
    ``allocation`` ``dp`` with both directions' totals, ``ortools-dp``), without a time limit
    (a deadline can stop the exact allocation before it is proven). ``None`` when no run did,
    or when the run kept the reverse on a tie (lower energy) where the report keeps ``ids``."""
    back = ids[::-1]
    mine = sc[(sc["instance"] == inst.name) & (sc["score"] > 0)]
    for row in mine.itertuples(index=False):
        stats, params = getattr(row, "stats", None), getattr(row, "params", None)
        if not isinstance(stats, dict) or stats.get("allocation") != "dp":
            continue
        if isinstance(params, dict) and params.get("time_limit") is not None:
            continue
        kept = stats.get("direction")
        both = {"restored_solver_direction", "restored_reverse_direction"}
        if kept not in ("solver", "reverse") or not both <= set(stats):
            continue
        tour = [int(i) for i in row.tour]
        if tour != ids and tour != back:
            continue
        other = _restored(stats["restored_" + ("reverse" if kept == "solver" else "solver")
                                + "_direction"])  # fmt: skip
        # kept == ids: the report keeps ids too (the run kept it, so its reverse is no better);
        # kept == the reverse of ids: the report keeps it only when it restores strictly more
        if tour == ids or float(row.score) > other:
            return tour, [int(s) for s in row.sigma]
    return None


def _exact_shortest(sc: pd.DataFrame, inst: Instance, ids: list[int], algorithm: str) -> Plan:
    """The tour ``ids`` with its exact allocation in the better direction: read from the run
    that stored it (:func:`_stored_exact`), else solved here."""
    source = f"{label(algorithm)} tour, exact allocation, better direction"
    stored = _stored_exact(sc, inst, ids)
    if stored is not None:
        t_ids, sigma = stored
        return Plan(t_ids, sigma, tour_length(inst, inst.tour_from_ids(t_ids)), int(sum(sigma)),
                    source)  # fmt: skip
    tour = inst.tour_from_ids(ids)
    fwd, rev = exact_allocation(inst, tour), exact_allocation(inst, tour[::-1].copy())
    use_rev = rev.restored > fwd.restored
    alloc, t = (rev, tour[::-1]) if use_rev else (fwd, tour)
    return Plan(
        inst.tour_to_ids(t), [] if alloc.sigma is None else [int(s) for s in alloc.sigma],
        tour_length(inst, np.asarray(t)), int(alloc.restored), source,
    )  # fmt: skip


def scenario_plans(
    sc: pd.DataFrame, instances: Sequence[Instance], refs: pd.DataFrame, *,
    reallocate: bool = True,
) -> dict[str, ScenarioPlans]:
    """Per scenario (its first instance): the shortest and the optimal plan.

    ``reallocate``: the shortest tour with its exact allocation in the better direction (a
    campaign's report); ``False``: with its own re-scored allocation (``grassland score``,
    which scores plans and does not re-optimise them: the exact allocation of a 200-area tour
    with a large battery is a dynamic programme of minutes)."""
    meta = instance_meta(instances)
    by_name = {i.name: i for i in instances}
    out: dict[str, ScenarioPlans] = {}
    for side in sorted(meta["side"].unique()):
        name = str(meta[meta["side"] == side]["instance"].iloc[0])
        inst = by_name[name]
        shortest = optimal = None
        short = _shortest_run(sc, inst)
        if short is not None:
            length, row = short
            if reallocate:
                shortest = _exact_shortest(sc, inst, [int(i) for i in row.tour],
                                           str(row.algorithm))  # fmt: skip
            else:
                sigma = [int(s) for s in row.sigma] if row.score > 0 else []
                own = f"{label(str(row.algorithm))} tour, its own allocation"
                shortest = Plan(list(row.tour), sigma, length, int(row.score), own)
        opt: tuple[list[int], list[int], str] | None = None
        if name in refs.index and refs.loc[name, "status"] == "optimal" and refs.loc[name, "tour"]:
            opt = (list(refs.loc[name, "tour"]), [int(s) for s in refs.loc[name, "sigma"]],
                   "exact (optimal)")  # fmt: skip
        else:
            found = _best_plan(sc, name)
            if found is not None:
                opt = (found[0], found[1], f"best found ({label(found[2])})")
        if opt is not None:
            optimal = Plan(opt[0], opt[1], tour_length(inst, inst.tour_from_ids(opt[0])),
                           int(sum(opt[1])), opt[2])  # fmt: skip
        scen = f"{side}x{side}"
        out[scen] = ScenarioPlans(scen, int(side), name, shortest, optimal)
    return out
