"""The tables of a campaign as DataFrames: the paper's (solution results, local search,
improvement, paths) and ours (summary, gaps). Rendering is :mod:`grassland.app.report.render`'s.

Each builder takes the :class:`~grassland.app.report.load.Campaign` and returns a
:class:`Table`; gaps stay fractions in the frames (columns listed in ``Table.percent`` are shown
in percent by the renderer).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from grassland.app import paper_numbers
from grassland.app.report.load import Campaign
from grassland.app.report.names import LOCAL_SEARCH_PAIRS, label, ordered
from grassland.app.report.stats import STATS, improvement, scenario_stats


@dataclass
class Table:
    """A report table: ``frame`` (index = row labels; columns flat or two-level) and notes.

    ``percent``: the columns that hold fractions, rendered as percent. ``digits``: decimals of
    the rendered floats. A two-level table has an algorithm (or ``shared``, e.g. ``reference``)
    on the first level and a metric of ``metrics`` on the second; ``metric_better`` says per
    metric whether the highest or the lowest value of a row is the best (bold when rendered).
    A flat table bolds the best of each row among its ``compare`` columns (``better``) and the
    best of each column of ``column_better``. ``formats``: a format spec for the floats of a
    column (e.g. ``.2g`` for p-values) instead of ``digits`` decimals.
    """

    name: str
    title: str
    frame: pd.DataFrame
    notes: list[str] = field(default_factory=list)
    digits: int = 2
    percent: tuple[Any, ...] = ()
    metrics: tuple[str, ...] = ()
    shared: tuple[str, ...] = ()
    metric_better: dict[str, str] = field(default_factory=dict)
    better: str | None = None
    compare: tuple[Any, ...] = ()
    column_better: dict[Any, str] = field(default_factory=dict)
    formats: dict[Any, str] = field(default_factory=dict)  # column: format spec of its floats
    #: the campaign the table belongs to (its LaTeX label names it: unique across campaigns)
    campaign: str = ""


#: Restored totals: the highest Best and Avg of a row is the best; SD has no better side.
RESTORED_BETTER = {"Best": "max", "Avg": "max"}


def _scenario_frame(sc: pd.DataFrame, names: Sequence[str]) -> pd.DataFrame:
    agg = scenario_stats(sc)
    cols = pd.MultiIndex.from_product([[label(a) for a in names], list(STATS)])
    out = pd.DataFrame(index=sorted(sc["side"].unique()), columns=cols, dtype=float)
    for (side, alg), vals in agg.iterrows():
        if alg in names:
            for s in STATS:
                out.loc[side, (label(str(alg)), s)] = vals[s]
    return out


def _with_paper(ours: pd.DataFrame, names: Sequence[str], paper_n: bool) -> pd.DataFrame:
    """Rows ``(scenario, "ours")`` and, for N = 15 scenarios, ``(scenario, "paper")``."""
    rows = {}
    for side in ours.index:
        rows[(f"{side}x{side}", "ours")] = ours.loc[side]
        if paper_n and int(side) in paper_numbers.SIDES:
            vals = pd.Series(index=ours.columns, dtype=float)
            for a in names:
                rep = paper_numbers.RESULTS.get(a, {}).get(int(side))
                if rep is not None:
                    for s, v in zip(STATS, rep, strict=True):
                        vals[(label(a), s)] = v
            if vals.notna().any():  # no row of dashes for algorithms the paper never ran
                rows[(f"{side}x{side}", "paper")] = vals
    out = pd.DataFrame(rows).T
    out.index.names = ["Scenario", "Source"]
    return out


def is_paper_scale(sc: pd.DataFrame) -> bool:
    return bool(len(sc)) and set(sc["n"].unique()) == {paper_numbers.PAPER_N}


def solution_table(c: Campaign) -> Table:
    sc = c.scored
    coop = [a for a in ordered(c.algorithms) if a != "exact"]
    paper = is_paper_scale(sc)
    notes = [
        "Best / Avg / SD: restored unit circles over runs, per instance, then the mean over the "
        "scenario's instances. SD is the sample SD.",
        "Cooperative: CHAPBILM, CHAPBIL, CHAILS, coop-DP; noncooperative: HA-*, OR-Tools-*.",
    ]
    if paper:
        notes.append("Rows 'paper' are the paper's Table 'Solution-results' on ITS instances "
                     "(not published): only the ranges can agree.")
    return Table("solution_results", "Solution results per scenario",
                 _with_paper(_scenario_frame(sc, coop), coop, paper), notes, metrics=STATS,
                 metric_better=RESTORED_BETTER)  # fmt: skip


def local_search_table(c: Campaign) -> Table | None:
    names = c.algorithms
    pairs = [p for p in LOCAL_SEARCH_PAIRS if p[0] in names or p[1] in names]
    if not pairs:
        return None
    cols = [a for p in pairs for a in p]
    paper = is_paper_scale(c.scored)
    notes = ["Each pair: with MRELS (first) and without (second)."]
    if paper:
        notes.append("Rows 'paper' are the paper's Table 'Local-Search-Solution-results'.")
    return Table("local_search", "Effect of the local search MRELS",
                 _with_paper(_scenario_frame(c.scored, cols), cols, paper), notes, metrics=STATS,
                 metric_better=RESTORED_BETTER)  # fmt: skip


def improvement_table(c: Campaign) -> Table | None:
    """``100 (avg CHAPBILM - avg X) / avg X`` per scenario, from unrounded averages."""
    if "chapbilm" not in c.algorithms:
        return None
    sc = c.scored
    others = [a for a in ordered(c.algorithms) if a not in ("chapbilm", "exact")]
    ours = improvement(sc, others)
    paper = is_paper_scale(sc)
    rows = {}
    for side in ours.index:
        rows[(f"{side}x{side}", "ours")] = {label(a): ours.loc[side, a] for a in others}
        if paper and int(side) in paper_numbers.SIDES:
            theirs = {label(a): paper_numbers.IMPROVEMENT.get(a, {}).get(int(side), np.nan)
                      for a in others}  # fmt: skip
            if any(not np.isnan(v) for v in theirs.values()):  # else a row of dashes
                rows[(f"{side}x{side}", "paper")] = theirs
    frame = pd.DataFrame(rows).T
    frame.index.names = ["Scenario", "Source"]
    notes = ["Percentage improvement of CHAPBILM's average restored total over each algorithm's "
             "(negative: the other algorithm is better)."]  # fmt: skip
    if paper:
        notes.append("Rows 'paper' are the paper's Table 'Performance-Improvement-Ratio'.")
    return Table("improvement", "Improvement of CHAPBILM over each algorithm (%)", frame, notes)


def fmt_tour(ids: Sequence[int]) -> str:
    return " → ".join(["0", *map(str, ids), "0"])


def paths_table(c: Campaign) -> Table:
    """The shortest and the optimal path of the first instance of each scenario."""
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    n_of = {i.name: i.n for i in c.instances}
    for scen, p in c.plans.items():
        if p.shortest is not None:
            s = p.shortest
            rows[(scen, "shortest")] = {"instance": p.instance, "path": fmt_tour(s.ids),
                                        "length": s.length, "restored": s.restored,
                                        "source": s.source}  # fmt: skip
        if p.optimal is not None:
            o = p.optimal
            rows[(scen, "optimal")] = {"instance": p.instance, "path": fmt_tour(o.ids),
                                       "length": o.length, "restored": o.restored,
                                       "source": o.source}  # fmt: skip
        if n_of[p.instance] == paper_numbers.PAPER_N and p.side in paper_numbers.PATHS:
            ps, po = paper_numbers.PATHS[p.side]
            rows[(scen, "paper: shortest")] = {"instance": "the paper's", "path": fmt_tour(ps)}
            rows[(scen, "paper: optimal")] = {"instance": "the paper's", "path": fmt_tour(po)}
    frame = pd.DataFrame(rows).T
    frame.index.names = ["Scenario", "Path"]
    notes = [
        "Shortest: the shortest tour the campaign produced (OR-Tools' when it ran), with its "
        "exact allocation in the better direction.",
        "Optimal: the exact reference's plan when it is proven optimal, else the best plan found.",
    ]
    if any(k[1].startswith("paper") for k in rows):
        notes.append("'paper' rows: the paper's Table 'Optimal-Shortest-Path', on its own "
                     "(unpublished) instances: ids do not correspond to ours.")
    return Table("paths", "Shortest path versus optimal path", frame, notes)


def gap_table(c: Campaign) -> Table:
    g, ref, sc = c.gaps, c.reference, c.scored
    algs = [a for a in ordered(c.algorithms) if a in set(g["algorithm"])]
    meta = sc.drop_duplicates("instance").set_index("instance")[["side", "n"]]
    cols = pd.MultiIndex.from_tuples(
        [("reference", "status"), ("reference", "value")]
        + [(label(a), s) for a in algs for s in ("best gap", "mean gap")]
    )
    per = g.groupby(["instance", "algorithm"])["gap"].agg(["min", "mean"])
    rows: dict[tuple[str, str], list[Any]] = {}
    for side in sorted(meta["side"].unique()):
        names_side = sorted(meta[meta["side"] == side].index)
        for name in names_side:
            r = ref.loc[name]
            value = (f"{r['lower']:g}" if r["lower"] == r["upper"]
                     else f"[{r['lower']:g}, {r['upper']:g}]")  # fmt: skip
            vals: list[Any] = [r["ref_status"], value]
            for a in algs:
                hit = per.loc[(name, a)] if (name, a) in per.index else None
                vals += [np.nan, np.nan] if hit is None else [hit["min"], hit["mean"]]
            rows[(f"{side}x{side}", name)] = vals
        sub = per[per.index.get_level_values(0).isin(names_side)].groupby(level=1).mean()
        statuses = ref.loc[names_side, "ref_status"].value_counts()
        summary: list[Any] = [", ".join(f"{v} {k}" for k, v in statuses.items()), ""]
        for a in algs:
            summary += [sub.loc[a, "min"], sub.loc[a, "mean"]] if a in sub.index else [np.nan] * 2
        rows[(f"{side}x{side}", "mean")] = summary
    overall = per.groupby(level=1).mean()
    rows[("all", "mean")] = [f"{len(ref)} instances", ""] + [
        v for a in algs for v in (overall.loc[a, "min"], overall.loc[a, "mean"])
    ]
    frame = pd.DataFrame(rows, index=cols).T
    frame.index.names = ["Scenario", "Instance"]
    notes = [
        "Gap (%) = 100 (U - restored) / U, U the reference's upper bound; best and mean over runs. "
        "A run with no feasible plan counts as restored 0.",
        "Status 'optimal': U is the proven optimum. 'time_limit'/'feasible': the value shows "
        "[best known, upper bound] and the gap is an upper bound on the true gap. "
        "'best known': no exact reference; U is the best total any algorithm found here.",
    ]
    title = "Gap to the exact reference per instance (%)"
    missing = [n for n in ref.index if n not in c.refs.index]
    if missing:  # a gap to the best run is no gap to an optimum: say so where it is read
        notes[-1] = (f"'best known': {len(missing)} of {len(ref)} instance(s) have no exact "
                     "reference; U is the best total any algorithm found in this campaign, so "
                     "their gap is to the best run, not to an optimum.")
        title = ("Gap to the best run per instance (%): no exact reference"
                 if len(missing) == len(ref) else
                 "Gap per instance (%): to the exact reference, else to the best run")
    pct = tuple((label(a), s) for a in algs for s in ("best gap", "mean gap"))
    return Table("gaps", title, frame, notes,
                 percent=pct, metrics=("mean gap", "best gap"), shared=("reference",),
                 metric_better={"mean gap": "min", "best gap": "min"})  # fmt: skip


def summary_table(c: Campaign) -> Table:
    rows, sc, g = c.runs, c.scored, c.gaps
    out = {}
    for a in ordered(c.algorithms):
        mine = rows[rows["algorithm"] == a]
        ok = sc[sc["algorithm"] == a]
        ga = g[g["algorithm"] == a]
        opt = ga[ga["ref_status"] == "optimal"]
        out[label(a)] = {
            "runs": len(mine),
            "errors": int((mine["status"] == "error").sum()),
            "no feasible plan": int((ok["score"] == 0).sum()),
            "mean restored": ok["score"].mean(),
            "mean gap %": ga["gap"].mean(),
            "runs at optimum": f"{int((opt['gap'] <= 1e-11).sum())}/{len(opt)}",
        }
    frame = pd.DataFrame(out).T
    frame.index.name = "Algorithm"
    notes = ["Runs at optimum: runs that reached a proven optimum, of the runs on instances "
             "with one. Bold: the best of each of the columns mean restored and mean gap. "
             "Run times: `tables/timings`."]
    missing = [n for n in c.reference.index if n not in c.refs.index]
    if missing:
        notes.append(f"Mean gap: on the {len(missing)} of {len(c.reference)} instance(s) without "
                     "an exact reference, the gap to the best run of this campaign, not to an "
                     "optimum.")
    return Table("summary", "Summary per algorithm", frame, notes,
                 percent=("mean gap %",),
                 column_better={"mean restored": "max", "mean gap %": "min"})  # fmt: skip


def comparison(a: str, b: str) -> str:
    return f"{label(a)} vs {label(b)}"


def wilcoxon_table(c: Campaign) -> Table | None:
    """The paired Wilcoxon signed-rank tests of :attr:`Campaign.pairs` (CHAPBILM against each
    rival; each noncooperative baseline with MRELS against the same without it)."""
    t = c.tests
    if not len(t):
        return None
    rows = {}
    for (a, b, scope), r in t.iterrows():
        result = "no significant difference"
        if bool(r["significant"]):
            result = f"{label(a)} better" if r["mean diff"] > 0 else f"{label(b)} better"
        rows[(comparison(a, b), scope)] = {
            "pairs": r["pairs"], "better": r["better"], "ties": r["ties"], "worse": r["worse"],
            "mean diff": r["mean diff"], "p": r["p"], "p Holm": r["p Holm"], "result": result,
        }  # fmt: skip
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index = pd.MultiIndex.from_tuples(list(rows), names=["Comparison", "Scope"])
    notes = [
        "Two-sided Wilcoxon signed-rank test (scipy.stats.wilcoxon, zero differences dropped) of "
        "the restored totals of A and B paired by instance and seed (every algorithm gets the "
        "same seeds); better / ties / worse: pairs where A restores more / as much / less; mean "
        "diff: A - B. With every pair tied, p = 1.",
        "p Holm: Holm's step-down correction, over the 'all' tests of every comparison (one "
        "family) and over every per-scenario test (a second family); result: at 0.05.",
    ]
    return Table("wilcoxon", "Paired Wilcoxon signed-rank tests", frame, notes,
                 formats={"p": ".2g", "p Holm": ".2g"})  # fmt: skip


def friedman_table(c: Campaign) -> Table | None:
    f = c.friedman
    if f is None:
        return None
    order = f.ranks.sort_values(kind="stable")
    best = str(order.index[0])
    rows = {}
    for a, r in order.items():
        p = 1.0 if a == best else float(f.nemenyi.loc[best, a])
        rows[label(str(a))] = {"mean rank": r, f"Nemenyi p vs {label(best)}": p,
                               "differs from the best": "yes" if p < 0.05 else "no"}  # fmt: skip
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "Algorithm"
    k = len(order)
    notes = [
        f"Friedman test over {k} algorithms with the {f.blocks} instances as blocks (each "
        "algorithm's mean restored total over its runs; rank 1 = the most restored, ties share "
        f"ranks): chi2 = {f.statistic:.2f}, df = {k - 1}, p = {f.p:.2g} (scipy.stats).",
        f"Nemenyi post-hoc test (scikit-posthocs): critical difference of mean ranks "
        f"{f.cd:.2f} at 0.05; figure critical_difference.",
    ]
    return Table("friedman", "Friedman test and mean ranks", frame, notes,
                 formats={f"Nemenyi p vs {label(best)}": ".2g"})  # fmt: skip


#: What the fixed-budget table says about the evaluation counts it compares.
BUDGET_UNIT = (
    "Every history counts evaluations in the budget unit of docs/heuristics.md (one full plan "
    "scored, partial scoring as its documented fraction) when the store was written by a "
    "grassland with that unit; on an older store the counts of different algorithms are not the "
    "same unit (PBIL counted full plan scores, ILS partial steps, coop-dp tours given the exact "
    "allocation), and this table compares them only as counted."
)


def fixed_budget_table(c: Campaign) -> Table | None:
    """Mean best restored total reached within the common budget B, per scenario."""
    if c.budget is None:
        return None
    budget, source = c.budget
    ab = c.at_budget
    algs = [a for a in ordered(c.algorithms) if a != "exact" and
            ab[ab["algorithm"] == a]["at_budget"].notna().any()]  # fmt: skip
    rows = {}
    for side, grp in ab.groupby("side"):
        rows[f"{side}x{side}"] = {label(a): grp[grp["algorithm"] == a]["at_budget"].mean()
                                  for a in algs}  # fmt: skip
    rows["all"] = {label(a): ab[ab["algorithm"] == a]["at_budget"].mean() for a in algs}
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "Scenario"
    left = [label(a) for a in ordered(c.algorithms)
            if a != "exact" and label(a) not in frame.columns]  # fmt: skip
    notes = [
        f"Mean over runs of the best restored total reached within B = {budget:g} evaluations: "
        f"the median evaluation count per run of {label(source)}, the smallest median among the "
        "cooperative algorithms. Read from each run's history of [evaluations, best] points; a "
        "run that used fewer than B evaluations keeps its final result (table evaluations).",
        BUDGET_UNIT,
    ]
    if left:
        notes.append(f"Not shown (no history to read): {', '.join(left)}.")
    return Table("fixed_budget", f"Results at a fixed budget of {budget:g} evaluations", frame,
                 notes, better="max", compare=tuple(frame.columns))  # fmt: skip


def evaluations_table(c: Campaign) -> Table | None:
    if c.budget is None:
        return None
    budget = c.budget[0]
    ab = c.at_budget
    rows = {}
    for a in ordered(c.algorithms):
        tot = ab[ab["algorithm"] == a]["total_evaluations"].dropna()
        if not len(tot):
            continue
        rows[label(a)] = {"median": tot.median(), "min": tot.min(), "max": tot.max(),
                          "runs past B": f"{int((tot > budget).sum())}/{len(tot)}"}  # fmt: skip
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "Algorithm"
    return Table("evaluations", "Evaluations per run", frame,
                 [f"Evaluation counts per run as stored; B = {budget:g}. " + BUDGET_UNIT],
                 digits=1)  # fmt: skip


def timings_table(c: Campaign) -> Table:
    """Run times: the only table whose numbers change from one machine (or run) to the next."""
    rows = {}
    for a in ordered(c.algorithms):
        rt = c.scored[c.scored["algorithm"] == a]["runtime_s"].dropna()
        if len(rt):
            rows[label(a)] = {"mean s": rt.mean(), "median s": rt.median(), "max s": rt.max(),
                              "total s": rt.sum()}  # fmt: skip
    frame = pd.DataFrame.from_dict(rows, orient="index")
    frame.index.name = "Algorithm"
    return Table("timings", "Run times per algorithm (wall clock)", frame,
                 ["Wall-clock seconds per run on the machine that ran it, shared with other work: "
                  "kept apart from the other tables, which depend only on the runs' results."],
                 digits=3)  # fmt: skip


def build_tables(c: Campaign) -> list[Table]:
    """Every table of the campaign, in the order the campaign README shows them (timings last,
    and not in the README)."""
    tables = _tables(c)
    for t in tables:
        t.campaign = c.name
    return tables


def _tables(c: Campaign) -> list[Table]:
    tables = [summary_table(c)]
    if not len(c.scored):
        return tables
    tables.append(solution_table(c))
    for extra in (local_search_table(c), improvement_table(c)):
        if extra is not None:
            tables.append(extra)
    tables += [paths_table(c), gap_table(c)]
    for extra in (wilcoxon_table(c), friedman_table(c), fixed_budget_table(c),
                  evaluations_table(c)):  # fmt: skip
        if extra is not None:
            tables.append(extra)
    return tables + [timings_table(c)]
