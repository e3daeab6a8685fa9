"""Statistics of a campaign: per-instance and per-scenario Best / Avg / SD, and improvements.

Statistics per scenario are means over the scenario's instances of the per-instance best /
average / SD over runs (with one instance per scenario, as in the paper, they are exactly the
paper's statistics). SD is the sample SD (ddof = 1).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as st

STATS = ("Best", "Avg", "SD")


def per_instance(sc: pd.DataFrame) -> pd.DataFrame:
    """Best / Avg / SD of the score over runs, per (instance, algorithm)."""
    g = sc.groupby(["instance", "side", "n", "algorithm"])["score"]
    out = g.agg(Best="max", Avg="mean", SD="std", runs="count").reset_index()
    rt = sc.groupby(["instance", "algorithm"])["runtime_s"].mean().rename("runtime_s")
    return out.merge(rt.reset_index(), on=["instance", "algorithm"])


def scenario_stats(sc: pd.DataFrame) -> pd.DataFrame:
    """Mean over each scenario's instances of the per-instance Best / Avg / SD; index
    ``(side, algorithm)``."""
    return per_instance(sc).groupby(["side", "algorithm"])[list(STATS)].mean()


def improvement(sc: pd.DataFrame, others: Sequence[str], base: str = "chapbilm") -> pd.DataFrame:
    """``100 (avg base - avg X) / avg X`` per scenario (rows: side) and algorithm X (columns),
    from unrounded averages over every run of the scenario; NaN where it is undefined."""
    avg = sc.groupby(["side", "algorithm"])["score"].mean()
    rows = {}
    for side in sorted(sc["side"].unique()):
        b = avg.get((side, base))
        vals = {}
        for a in others:
            v = avg.get((side, a))
            ok = b is not None and v is not None and v > 0
            vals[a] = 100.0 * (b - v) / v if ok else np.nan
        rows[side] = vals
    return pd.DataFrame.from_dict(rows, orient="index", columns=list(others))


# --- paired tests -------------------------------------------------------------------------------

#: Significance level of every test in the reports.
ALPHA = 0.05


def paired(sc: pd.DataFrame, a: str, b: str) -> pd.DataFrame:
    """Scores of ``a`` and ``b`` paired by (instance, seed): the campaign gives run ``r`` of an
    instance the same seed for every algorithm (common random numbers)."""
    cols = ["instance", "side", "seed", "score"]
    x = sc[sc["algorithm"] == a][cols].rename(columns={"score": "a"})
    y = sc[sc["algorithm"] == b][cols].rename(columns={"score": "b"})
    return x.merge(y, on=["instance", "side", "seed"], how="inner")


#: Up to this many non-zero differences without ties among them, the Wilcoxon p-value is exact.
EXACT_PAIRS = 25


def wilcoxon(x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Two-sided Wilcoxon signed-rank test of ``x - y`` (zero differences dropped, scipy's
    ``zero_method="wilcox"``); ``p`` is 1 when every pair ties.

    The p-value is exact for at most :data:`EXACT_PAIRS` non-zero differences with no ties among
    their absolute values, else the normal approximation with scipy's tie correction (scipy's
    ``auto`` would run a permutation test there, 0.5 s a test).
    """

    d = np.asarray(x, float) - np.asarray(y, float)
    out = {"pairs": float(len(d)), "better": float((d > 0).sum()), "ties": float((d == 0).sum()),
           "worse": float((d < 0).sum()), "mean diff": float(d.mean()) if len(d) else np.nan,
           "statistic": np.nan, "p": 1.0}  # fmt: skip
    nz = d[d != 0]
    if len(nz):
        exact = len(nz) <= EXACT_PAIRS and len(np.unique(np.abs(nz))) == len(nz)
        res = st.wilcoxon(nz, zero_method="wilcox", alternative="two-sided",
                          method="exact" if exact else "approx")  # fmt: skip
        out["statistic"], out["p"] = float(res.statistic), float(res.pvalue)
    return out


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjustment: the ``i``-th smallest of ``m`` p-values is multiplied by
    ``m - i + 1`` (``i`` from 1), made monotone, and capped at 1."""
    p = np.asarray(pvalues, float)
    order = np.argsort(p, kind="stable")
    m = len(p)
    adj = np.empty(m)
    running = 0.0
    for rank, idx in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[idx]))
        adj[idx] = running
    return adj


def wilcoxon_tests(
    sc: pd.DataFrame,
    pairs: Sequence[tuple[str, str]],
    subsets: Mapping[tuple[str, str], tuple[str, Sequence[int]]] | None = None,
) -> pd.DataFrame:
    """Each pair ``(a, b)``: ``a`` against ``b`` over all their paired runs (scope ``all``) and
    per scenario (scope ``500x500`` ...); ``subsets[(a, b)] = (scope, sides)`` adds a test over
    the pairs of those scenario sides only. Holm's correction runs over the tests of scope
    ``all`` and of the subsets (one family) and over every (pair, scenario) test (a second).

    Index ``(a, b, scope)``; columns ``pairs``, ``better``/``ties``/``worse`` (pairs where ``a``
    restores more / as much / less than ``b``), ``mean diff`` (``a - b``), ``statistic``, ``p``,
    ``p Holm``, ``significant`` (``p Holm < ALPHA``).
    """
    rows: dict[tuple[str, str, str], dict[str, float]] = {}
    families: dict[str, list[tuple[str, str, str]]] = {"all": [], "scenario": []}
    for a, b in pairs:
        pr = paired(sc, a, b)
        if not len(pr):
            continue
        rows[(a, b, "all")] = wilcoxon(pr["a"].to_numpy(), pr["b"].to_numpy())
        families["all"].append((a, b, "all"))
        if subsets and (a, b) in subsets:
            scope, sides = subsets[(a, b)]
            sub = pr[pr["side"].isin(list(sides))]
            if len(sub):
                rows[(a, b, scope)] = wilcoxon(sub["a"].to_numpy(), sub["b"].to_numpy())
                families["all"].append((a, b, scope))
        for side, grp in pr.groupby("side"):
            key = (a, b, f"{side}x{side}")
            rows[key] = wilcoxon(grp["a"].to_numpy(), grp["b"].to_numpy())
            families["scenario"].append(key)
    for keys in families.values():
        adj = holm([rows[k]["p"] for k in keys])
        for k, v in zip(keys, adj, strict=True):
            rows[k]["p Holm"] = float(v)
            rows[k]["significant"] = bool(v < ALPHA)
    cols = ["pairs", "better", "ties", "worse", "mean diff", "statistic", "p", "p Holm",
            "significant"]  # fmt: skip
    frame = pd.DataFrame.from_dict(rows, orient="index", columns=cols)
    if len(frame):
        frame.index = pd.MultiIndex.from_tuples(list(rows), names=["a", "b", "scope"])
    return frame


def verdict(tests: pd.DataFrame, a: str, b: str, scopes: Sequence[str], overall: str) -> str:
    """The verdict on "``a`` beats ``b`` in every scenario of ``scopes``".

    ``holds``: ``a`` restores more than ``b`` on average in every scenario of ``scopes``, and the
    paired Wilcoxon test over all their pairs in those scenarios (scope ``overall``) is
    significant after Holm; ``fails``: ``a`` restores more on average in none of them; ``mixed``
    otherwise (more in some only, or in all without significance; also when a test is missing).
    """
    signs = []
    for scope in scopes:
        if (a, b, scope) not in tests.index:
            return "mixed"
        signs.append(float(tests.loc[(a, b, scope)]["mean diff"]) > 0)
    if not signs or not any(signs):
        return "fails" if signs else "mixed"
    if (a, b, overall) not in tests.index:
        return "mixed"
    t = tests.loc[(a, b, overall)]
    ok = bool(t["significant"]) and float(t["mean diff"]) > 0
    return "holds" if all(signs) and ok else "mixed"


@dataclass
class Friedman:
    """Friedman's test over all algorithms, instances as blocks (each algorithm's mean score over
    its runs of the instance), with Nemenyi's post-hoc p-values and critical difference."""

    ranks: pd.Series  # mean rank per algorithm (1 = the highest restored total)
    statistic: float
    p: float
    blocks: int
    nemenyi: pd.DataFrame  # pairwise p-values
    cd: float  # Nemenyi's critical difference of mean ranks at ALPHA


def friedman(sc: pd.DataFrame, names: Sequence[str]) -> Friedman | None:
    """``None`` with fewer than three algorithms or two instances run by all of them."""
    import scikit_posthocs as sp  # optional: the Nemenyi test only

    table = sc[sc["algorithm"].isin(list(names))].pivot_table(
        index="instance", columns="algorithm", values="score", aggfunc="mean")
    table = table[[a for a in names if a in table.columns]].dropna()
    k, n = table.shape[1], table.shape[0]
    if k < 3 or n < 2:
        return None
    ranks = (-table).rank(axis=1, method="average").mean()
    if (table.nunique(axis=1) == 1).all():  # every instance a tie: nothing to rank
        stat, p = 0.0, 1.0
    else:
        res = st.friedmanchisquare(*(table[c].to_numpy() for c in table.columns))
        stat, p = float(res.statistic), float(res.pvalue)
    nemenyi = sp.posthoc_nemenyi_friedman(-table.to_numpy())
    nemenyi.index = nemenyi.columns = list(table.columns)
    q = float(st.studentized_range.ppf(1 - ALPHA, k, np.inf)) / np.sqrt(2.0)
    cd = q * float(np.sqrt(k * (k + 1) / (6.0 * n)))
    return Friedman(ranks, stat, p, n, nemenyi.fillna(1.0), cd)


# --- equal budgets ------------------------------------------------------------------------------


def total_evaluations(row: Any) -> float | None:
    """A run's evaluation count: its ``evaluations`` column, else its history's last count."""
    ev = row.get("evaluations") if hasattr(row, "get") else None
    if ev is not None and not (isinstance(ev, float) and np.isnan(ev)):
        return float(ev)
    hist = row.get("history") if hasattr(row, "get") else None
    pts = (hist or {}).get("evaluations") if isinstance(hist, dict) else None
    return float(pts[-1][0]) if pts else None


def best_at(history: Any, total: float | None, final: float, budget: float) -> float:
    """The best restored total a run had reached within ``budget`` evaluations, read from its
    history's ``[evaluations, best]`` points (0 before its first point); a run that stopped
    within the budget keeps its final score; NaN when it cannot be read."""
    pts = history.get("evaluations") if isinstance(history, dict) else None
    if total is not None and total <= budget:
        return float(final)
    if not pts:
        return np.nan
    arr = np.asarray(pts, dtype=float)
    within = arr[arr[:, 0] <= budget, 1]
    best = float(within.max()) if len(within) else 0.0
    return min(best, float(final)) if total is not None and total > budget else best


def budget_of(sc: pd.DataFrame, cooperative: Sequence[str]) -> tuple[float, str] | None:
    """The common budget B: the smallest median total evaluation count per run among the
    cooperative algorithms that report one, and the algorithm it comes from."""
    best: tuple[float, str] | None = None
    for a in cooperative:
        cols = [c for c in ("evaluations", "history") if c in sc.columns]
        counts = [total_evaluations(r) for r in sc[sc["algorithm"] == a][cols].to_dict("records")]
        tot = [float(t) for t in counts if t is not None and t > 1]
        if tot:
            med = float(np.median(tot))
            if best is None or med < best[0]:
                best = (med, a)
    return best


def at_budget(sc: pd.DataFrame, budget: float) -> pd.DataFrame:
    """``sc`` with ``total_evaluations`` and ``at_budget`` (the best reached within ``budget``)."""
    out = sc.copy()
    cols = [c for c in ("evaluations", "history") if c in sc.columns]
    out["total_evaluations"] = [total_evaluations(r) for r in sc[cols].to_dict("records")]
    out["at_budget"] = [
        best_at(h, t, s, budget)
        for h, t, s in zip(out["history"], out["total_evaluations"], out["score"], strict=True)
    ]
    return out


# --- the layout as the unit of inference (issue 24) ---------------------------------------------

#: Resamples and seed of the bootstrap over layouts.
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 0


def layout_of(instance: str) -> str:
    """The layout of an instance: its name without the scenario (``paper-s500-n15-i3`` ->
    ``paper-n15-i3``). The generator draws a layout from its seed alone and scales it by the
    side, so the instances of one seed across the six scenarios are one layout."""
    return re.sub(r"-s\d+-", "-", instance, count=1)


def instance_means(sc: pd.DataFrame) -> pd.DataFrame:
    """Each algorithm's mean score over its runs of each instance: columns ``instance``,
    ``side``, ``layout``, ``algorithm``, ``mean``, ``runs``."""
    g = sc.groupby(["instance", "side", "algorithm"])["score"]
    out = g.agg(mean="mean", runs="count").reset_index()
    out["side"] = out["side"].astype(int)
    out["layout"] = [layout_of(str(i)) for i in out["instance"]]
    return out[["instance", "side", "layout", "algorithm", "mean", "runs"]]


def layout_differences(means: pd.DataFrame, a: str, b: str, sides: Sequence[int]) -> pd.DataFrame:
    """Per layout, over its instances in ``sides``: the mean of ``a`` and of ``b`` and their
    difference ``d`` (only instances both ran); index ``layout``."""
    sub = means[means["side"].isin([int(s) for s in sides])]
    wide = sub.pivot_table(index=["layout", "instance"], columns="algorithm", values="mean")
    if a not in wide.columns or b not in wide.columns:
        return pd.DataFrame(columns=["a", "b", "d"])
    pair = wide[[a, b]].dropna()
    per = pair.groupby(level="layout").mean()
    per.columns = ["a", "b"]
    per["d"] = per["a"] - per["b"]
    return per


def least_p(n: int) -> float:
    """The smallest two-sided p-value an exact signed-rank (or sign) test can give on ``n``
    units: ``2 / 2**n`` (all differences of one sign); 1 without units."""
    return 1.0 if n < 1 else min(1.0, 2.0 / 2.0**n)


def bootstrap_improvement(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """95 % percentile bootstrap interval over the units (paired) of ``100 (sum a - sum b) /
    sum b``; NaNs with fewer than two units or when it is undefined."""

    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 2 or b.sum() <= 0 or np.all(a - b == (a - b)[0]):
        v = 100.0 * (a.sum() - b.sum()) / b.sum() if len(a) and b.sum() > 0 else np.nan
        return (float(v), float(v)) if len(a) >= 2 else (np.nan, np.nan)

    def stat(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
        sy = np.sum(y, axis=axis)
        return np.asarray(100.0 * (np.sum(x, axis=axis) - sy) / np.where(sy > 0, sy, np.nan))

    res = st.bootstrap((a, b), stat, paired=True, vectorized=True, method="percentile",
                       n_resamples=BOOTSTRAP_RESAMPLES,
                       rng=np.random.default_rng(BOOTSTRAP_SEED))  # fmt: skip
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def beats_verdict(ahead: Sequence[bool], significant: bool) -> str:
    """'A beats B' from its per-scenario directions and its joint layout test: ``holds`` (ahead
    in every scenario, joint test significant with A ahead), ``consistent`` (ahead in every
    scenario, not significant), ``fails`` (ahead in none), ``mixed`` (otherwise, or no scenario)."""
    if not ahead:
        return "mixed"
    if not any(ahead):
        return "fails"
    if all(ahead):
        return "holds" if significant else "consistent"
    return "mixed"


def combine_verdicts(verdicts: Sequence[str]) -> str:
    """All hold: ``holds``; all fail: ``fails``; all hold or are consistent: ``consistent``;
    otherwise (or none): ``mixed``."""
    if verdicts and all(v == "holds" for v in verdicts):
        return "holds"
    if verdicts and all(v == "fails" for v in verdicts):
        return "fails"
    if verdicts and all(v in ("holds", "consistent") for v in verdicts):
        return "consistent"
    return "mixed"


def exception_verdict(significant: Sequence[bool], testable: bool) -> str:
    """'A and B are comparable in these scenarios': ``holds`` when no layout test is
    significant, ``fails`` when all are, ``mixed`` when some are; ``consistent`` when the layouts
    are too few for a test to reach ``ALPHA`` (nothing could have been found)."""
    if not significant:
        return "mixed"
    if not testable:
        return "consistent"
    if not any(significant):
        return "holds"
    return "fails" if all(significant) else "mixed"
