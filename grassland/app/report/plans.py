"""The shortest and the optimal path of each scenario (the paper's Table 5), computed once.

The paths table and the paths figure both read :func:`scenario_plans`'s result, which the
:class:`~grassland.app.report.load.Campaign` computes on first use.

Shortest: the shortest tour the campaign produced (OR-Tools' when it ran, else any algorithm's),
with its exact allocation in the better direction (the most any noncooperative method can get
from that tour). Optimal: the exact reference's plan when it is proven optimal, else the best
plan found in the campaign.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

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
    return list(top["tour"]), list(top["sigma"]), str(top["algorithm"])


def _shortest_tour(sc: pd.DataFrame, inst: Instance) -> tuple[list[int], str] | None:
    """The shortest tour the campaign saw: OR-Tools' if it ran, else any algorithm's."""
    mine = sc[(sc["instance"] == inst.name) & sc["tour"].map(lambda t: bool(t))]
    ortools = mine[mine["algorithm"].str.startswith("ortools")]
    pool = ortools if len(ortools) else mine
    best: tuple[float, list[int], str] | None = None
    for tour, alg in zip(pool["tour"], pool["algorithm"], strict=True):
        length = tour_length(inst, inst.tour_from_ids(list(tour)))
        if best is None or length < best[0] - 1e-9:
            best = (length, list(tour), str(alg))
    return None if best is None else (best[1], best[2])


def scenario_plans(
    sc: pd.DataFrame, instances: Sequence[Instance], refs: pd.DataFrame
) -> dict[str, ScenarioPlans]:
    """Per scenario (its first instance): the shortest and the optimal plan."""
    meta = instance_meta(instances)
    by_name = {i.name: i for i in instances}
    out: dict[str, ScenarioPlans] = {}
    for side in sorted(meta["side"].unique()):
        name = str(meta[meta["side"] == side]["instance"].iloc[0])
        inst = by_name[name]
        shortest = optimal = None
        short = _shortest_tour(sc, inst)
        if short is not None:
            tour = inst.tour_from_ids(short[0])
            fwd, rev = exact_allocation(inst, tour), exact_allocation(inst, tour[::-1].copy())
            use_rev = rev.restored > fwd.restored
            alloc, t = (rev, tour[::-1]) if use_rev else (fwd, tour)
            shortest = Plan(
                inst.tour_to_ids(t), [] if alloc.sigma is None else [int(s) for s in alloc.sigma],
                tour_length(inst, np.asarray(t)), int(alloc.restored),
                f"{label(short[1])} tour, exact allocation, better direction",
            )  # fmt: skip
        opt: tuple[list[int], list[int], str] | None = None
        if name in refs.index and refs.loc[name, "status"] == "optimal" and refs.loc[name, "tour"]:
            opt = (list(refs.loc[name, "tour"]), list(refs.loc[name, "sigma"]), "exact (optimal)")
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
