"""Statistics of the reports: Holm, the paired Wilcoxon tests, Friedman, equal budgets, and the
claims' verdict rule, on data whose answers are worked out by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as st

from grassland.app.report import stats
from grassland.app.report.claims import Claims, combine
from grassland.app.report.load import Campaign
from grassland.core.generator import generate
from grassland.core.tours import nearest_neighbour_tour


def test_holm_by_hand():
    # sorted: 0.005 * 4 = 0.02, 0.01 * 3 = 0.03, 0.03 * 2 = 0.06, 0.04 * 1 -> max(0.06, 0.04)
    adj = stats.holm([0.01, 0.04, 0.03, 0.005])
    assert adj == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert stats.holm([0.5, 0.9]).tolist() == [1.0, 1.0]  # capped at 1
    assert stats.holm([]).tolist() == []


def test_wilcoxon_counts_and_matches_scipy():
    x = np.array([10, 12, 9, 14, 11, 10, 15, 13])
    y = np.array([9, 10, 9, 11, 12, 7, 10, 6])
    out = stats.wilcoxon(x, y)
    assert (out["better"], out["ties"], out["worse"]) == (6, 1, 1)
    d = (x - y)[x != y]
    assert out["p"] == pytest.approx(st.wilcoxon(d, method="approx").pvalue)  # ties in |d|
    tied = stats.wilcoxon(np.ones(5), np.ones(5))
    assert tied["p"] == 1.0 and tied["ties"] == 5
    distinct = stats.wilcoxon(np.array([5.0, 7, 10, 14]), np.array([4.0, 5, 7, 10]))
    assert distinct["p"] == pytest.approx(0.125)  # exact: 2 / 2**4, every difference positive


def _rows(spec: dict[tuple[int, str], list[float]]) -> tuple[list, list[dict]]:
    """Runs of two instances per scenario, six seeds each: ``spec[(side, alg)]`` gives the
    scores of its (instance, seed) pairs in order."""
    insts, rows = [], []
    for side in sorted({s for s, _ in spec}):
        for k in (1, 2):
            insts.append(generate(side, 5, k, "t"))
    by = {(i.meta["side"], k): i for i in insts for k in (1, 2) if i.name.endswith(f"i{k}")}
    for (side, alg), scores in spec.items():
        for j, score in enumerate(scores):
            inst = by[(side, 1 + j // 6)]
            tour = inst.tour_to_ids(nearest_neighbour_tour(inst))
            rows.append({"instance": inst.name, "algorithm": alg, "seed": j % 6, "status": "ok",
                         "restored": score, "feasible": True, "energy": 1.0, "runtime_s": 0.1,
                         "tour": tour, "sigma": [1] * inst.n, "params_key": "k",
                         "history": None})  # fmt: skip
    return insts, rows


def _campaign(spec, algs) -> Campaign:
    insts, rows = _rows(spec)
    refs = pd.DataFrame(columns=["status", "restored", "upper_bound", "tour", "sigma"],
                        index=pd.Index([], name="instance"))  # fmt: skip
    return Campaign("t", pd.DataFrame(rows), insts, refs, algs)


def test_verdicts_hold_mix_and_fail():
    better = list(range(20, 32))  # 12 pairs, CHAPBILM ahead by 1..12 (all distinct)
    rival = [b - d for b, d in zip(better, range(1, 13), strict=True)]
    spec = {(500, "chapbilm"): better, (500, "ha-pbilm"): rival, (500, "ha-pbil"): rival,
            (600, "chapbilm"): better, (600, "ha-pbilm"): rival, (600, "ha-pbil"): better}
    c = _campaign(spec, ["chapbilm", "ha-pbilm", "ha-pbil"])
    tests = c.tests
    assert tests.loc[("chapbilm", "ha-pbilm", "500x500")]["p"] == pytest.approx(2 / 2**12)
    both = ["500x500", "600x600"]
    assert stats.verdict(tests, "chapbilm", "ha-pbilm", both, "all") == "holds"
    assert stats.verdict(tests, "chapbilm", "ha-pbil", both, "all") == "mixed"  # 600: a tie
    assert stats.verdict(tests, "chapbilm", "ha-pbil", ["600x600"], "600x600") == "fails"
    claims = Claims(c)
    # four of the six noncooperative variants did not run: not tested, the two comparisons made
    # still shown (holds for HA-PBILM is "consistent" on two layouts, mixed for HA-PBIL)
    assert claims.verdicts["noncooperative"] == "not tested"
    assert [c.verdict for c in claims.j.of("noncooperative")] == ["consistent", "mixed"]
    assert combine(["holds", "holds"]) == "holds" and combine(["fails"]) == "fails"
    assert combine([]) == "mixed" and combine(["holds", "fails"]) == "mixed"


def test_ahead_everywhere_without_significance_is_mixed():
    idx = pd.MultiIndex.from_tuples([("a", "b", "s1"), ("a", "b", "s2"), ("a", "b", "all")])
    tests = pd.DataFrame({"mean diff": [0.5, 0.2, 0.35], "significant": [False, False, False]},
                         index=idx)  # fmt: skip
    assert stats.verdict(tests, "a", "b", ["s1", "s2"], "all") == "mixed"
    tests.loc[("a", "b", "all"), "significant"] = True
    assert stats.verdict(tests, "a", "b", ["s1", "s2"], "all") == "holds"
    assert stats.verdict(tests, "a", "b", ["s1", "s3"], "all") == "mixed"  # a missing test
    tests["mean diff"] = [-0.5, 0.0, -0.25]  # behind or level everywhere, though significant
    assert stats.verdict(tests, "a", "b", ["s1", "s2"], "all") == "fails"


def test_friedman_ranks_and_critical_difference():
    spec = {}
    for side in (500, 600):
        spec[(side, "chapbilm")] = [30.0] * 12
        spec[(side, "ha-pbilm")] = [20.0] * 12
        spec[(side, "greedy")] = [25.0] * 12
    c = _campaign(spec, ["chapbilm", "ha-pbilm", "greedy"])
    f = c.friedman
    assert f is not None and f.blocks == 4
    assert f.ranks.to_dict() == {"chapbilm": 1.0, "ha-pbilm": 3.0, "greedy": 2.0}
    ref = st.friedmanchisquare([30] * 4, [20] * 4, [25] * 4)
    assert f.statistic == pytest.approx(ref.statistic) and f.p == pytest.approx(ref.pvalue)
    # Nemenyi: q_0.05(3, inf) / sqrt 2 * sqrt(k (k + 1) / (6 N)) = 3.314 / 1.4142 * sqrt(12 / 24)
    assert f.cd == pytest.approx(3.314 / np.sqrt(2) * np.sqrt(0.5), rel=1e-3)


def test_best_at_a_budget_reads_the_history():
    hist = {"evaluations": [[5, 8], [50, 10]]}
    assert stats.best_at(hist, 50.0, 10, 10) == 8
    assert stats.best_at(hist, 50.0, 10, 4) == 0  # nothing found yet
    assert stats.best_at(hist, 50.0, 10, 60) == 10  # stopped within the budget: its final
    assert stats.best_at(None, 1.0, 7, 60) == 7
    assert np.isnan(stats.best_at(None, 100.0, 7, 60))
    assert stats.best_at({"evaluations": [[5, 12]]}, 50.0, 0, 10) == 0  # never above the final


def test_budget_is_the_smallest_cooperative_median():
    sc = pd.DataFrame({"algorithm": ["chapbilm"] * 3 + ["chails"] * 3 + ["greedy"],
                       "evaluations": [100.0, 300, 200, 50, 70, 60, 1], "history": [None] * 7})
    assert stats.budget_of(sc, ["chapbilm", "chails"]) == (60.0, "chails")
    assert stats.budget_of(sc, ["greedy"]) is None  # one evaluation is no search
