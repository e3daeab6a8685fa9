"""The store's runs and the exact references, joined into the frames every table reads.

:func:`load` is the one entry: it takes the campaign's run records (errors included), its
instances and the folder of exact references, and returns a :class:`Campaign` whose frames are
computed once. A run whose plan is infeasible, or that found none, scores 0 restored; a run that
raised is left out of the statistics (``scored``) and counted in the summary (``runs``).

Gaps are fractions, ``(U - score) / U`` with ``U`` the reference's upper bound (the optimum when
the reference is ``optimal``; otherwise the gap is an upper bound on the true gap); tables render
them in percent. Without an exact reference the best total any algorithm found in the campaign
stands in, with status ``best known``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from grassland.app import algorithms
from grassland.app.paper_numbers import CHAILS_EXCEPT
from grassland.app.references import load_references
from grassland.app.report import plans as _plans  # the module: Campaign.plans is a property
from grassland.app.report import stats
from grassland.app.report.names import LOCAL_SEARCH_PAIRS, ordered, rank
from grassland.app.report.plans import ScenarioPlans, instance_meta
from grassland.core.instance import Instance

__all__ = ["Campaign", "gaps", "instance_meta", "load_campaign", "load_references",
           "reference_of", "scored", "sort_runs"]  # fmt: skip


def sort_runs(rows: pd.DataFrame) -> pd.DataFrame:
    """The runs in one order that depends only on their keys (instance, the algorithms' order,
    seed, parameters), not on the order the store received them (with ``--jobs 2`` that is the
    order the runs finished): sums and ties (the shortest tour, the best plan) come out the same."""
    if not len(rows):
        return rows
    keys = pd.DataFrame({
        "instance": rows["instance"].astype(str).to_numpy(),
        "rank": [rank(str(a)) for a in rows["algorithm"]],
        "algorithm": rows["algorithm"].astype(str).to_numpy(),
        "seed": rows["seed"].to_numpy(),
        "params_key": rows.get("params_key", pd.Series([""] * len(rows))).astype(str).to_numpy(),
    })  # fmt: skip
    order = keys.sort_values(list(keys.columns), kind="stable").index.to_numpy()
    return rows.iloc[order].reset_index(drop=True)


def scored(rows: pd.DataFrame, instances: Sequence[Instance]) -> pd.DataFrame:
    """The finished (non-error) runs with ``side``, ``n`` and ``score`` (0 unless feasible)."""
    ok = rows[rows["status"] == "ok"].copy()
    ok["score"] = np.where(ok["feasible"].fillna(False).astype(bool), ok["restored"], 0)
    ok["score"] = ok["score"].astype(float)
    return ok.merge(instance_meta(instances), on="instance", how="inner")


def reference_of(sc: pd.DataFrame, refs: pd.DataFrame) -> pd.DataFrame:
    """Per instance: status, lower bound, upper bound (U of the gap). Without an exact reference
    the best total found in the campaign stands in, with status ``best known``."""
    out = []
    for name in sorted(sc["instance"].unique()):
        if name in refs.index and refs.loc[name, "status"] != "infeasible":
            r = refs.loc[name]
            out.append((name, str(r["status"]), float(r["restored"]), float(r["upper_bound"])))
        elif name in refs.index:
            out.append((name, "infeasible", 0.0, 0.0))
        else:
            best = float(sc[sc["instance"] == name]["score"].max())
            out.append((name, "best known", best, best))
    cols = ["instance", "ref_status", "lower", "upper"]
    return pd.DataFrame(out, columns=cols).set_index("instance")


def gaps(sc: pd.DataFrame, ref: pd.DataFrame) -> pd.DataFrame:
    """One row per finished run with its gap (a fraction) to the reference's upper bound."""
    out = sc.merge(ref, left_on="instance", right_index=True)
    out = out[out["upper"] > 0].copy()
    out["gap"] = (out["upper"] - out["score"]) / out["upper"]
    return out


@dataclass
class Campaign:
    """One campaign's runs, instances and references, and the frames computed from them once.

    ``runs``: every stored run of the campaign (errors too); ``scored``: the finished ones with
    ``side``, ``n`` and ``score``; ``reference``: per instance the reference status and bounds;
    ``gaps``: ``scored`` with the reference columns and ``gap`` (a fraction); ``plans``: the
    shortest and the optimal path of each scenario (computed on first use, once).
    """

    name: str
    runs: pd.DataFrame
    instances: list[Instance]
    refs: pd.DataFrame
    algorithms: list[str]
    n_runs: int = 1
    campaign_seed: int = 0
    scored: pd.DataFrame = field(init=False)
    reference: pd.DataFrame = field(init=False)
    gaps: pd.DataFrame = field(init=False)

    def __post_init__(self) -> None:
        self.runs = sort_runs(self.runs)
        self.scored = scored(self.runs, self.instances)
        self.reference = reference_of(self.scored, self.refs)
        self.gaps = gaps(self.scored, self.reference) if len(self.scored) else self.scored

    @cached_property
    def plans(self) -> dict[str, ScenarioPlans]:
        return _plans.scenario_plans(self.scored, self.instances, self.refs)

    @property
    def by_name(self) -> dict[str, Instance]:
        return {i.name: i for i in self.instances}

    # --- statistics, each computed once for the tables, the figures and the claims --------
    @cached_property
    def pairs(self) -> list[tuple[str, str]]:
        """The paired comparisons: CHAPBILM against every other algorithm, and each
        noncooperative baseline with MRELS against the same without it."""
        algs = ordered(self.algorithms)
        out = [("chapbilm", r) for r in algs if r not in ("chapbilm", "exact")]
        out = out if "chapbilm" in algs else []
        out += [p for p in LOCAL_SEARCH_PAIRS if p[0] != "chapbilm" and set(p) <= set(algs)]
        return out

    @cached_property
    def tests(self) -> pd.DataFrame:
        """Wilcoxon signed-rank tests of :attr:`pairs` (see :func:`.stats.wilcoxon_tests`)."""
        scopes = {("chapbilm", "chails"): self.chails_scope}
        return stats.wilcoxon_tests(self.scored, self.pairs, scopes)

    @property
    def chails_scope(self) -> tuple[str, list[int]]:
        """The scenarios where the paper finds CHAPBILM better than CHAILS (all but 500 and 900)
        and the name of their joint test in the Wilcoxon table."""
        sides = [int(s) for s in sorted(self.scored["side"].unique()) if s not in CHAILS_EXCEPT]
        return "without " + " and ".join(f"{s}x{s}" for s in CHAILS_EXCEPT), sides

    @cached_property
    def friedman(self) -> stats.Friedman | None:
        return stats.friedman(self.scored, [a for a in ordered(self.algorithms) if a != "exact"])

    @cached_property
    def cooperative(self) -> list[str]:
        """The campaign's cooperative algorithms (the registry's kind)."""
        reg = algorithms.REGISTRY
        return [a for a in ordered(self.algorithms) if a in reg and reg[a].kind == "cooperative"]

    @cached_property
    def budget(self) -> tuple[float, str] | None:
        """The common budget B of the fixed-budget table and the algorithm it comes from."""
        return stats.budget_of(self.scored, self.cooperative) if len(self.scored) else None

    @cached_property
    def at_budget(self) -> pd.DataFrame:
        return stats.at_budget(self.scored, self.budget[0]) if self.budget else self.scored.iloc[:0]


def load_campaign(
    runs: pd.DataFrame,
    instances: Sequence[Instance],
    exact_dir: Path,
    *,
    name: str,
    algorithms: Sequence[str],
    n_runs: int = 1,
    campaign_seed: int = 0,
) -> Campaign:
    """The :class:`Campaign` of ``runs`` (a store frame) with the references of ``exact_dir``."""
    refs = load_references(exact_dir, [i.name for i in instances])
    return Campaign(name, runs, list(instances), refs, list(algorithms), n_runs, campaign_seed)
