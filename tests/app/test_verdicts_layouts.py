"""The layout as the unit of inference (issue 24): the helpers of the claims' verdicts."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as st

from grassland.app.report import stats
from grassland.app.report.claims import judge


def test_layout_of_drops_the_scenario_only() -> None:
    assert stats.layout_of("paper-s500-n15-i3") == "paper-n15-i3"
    assert stats.layout_of("paper-s1000-n15-i3") == "paper-n15-i3"
    assert stats.layout_of("heldout-s700-n15-i20041") == "heldout-n15-i20041"


def test_five_layouts_cannot_reach_alpha() -> None:
    assert stats.least_p(5) == pytest.approx(0.0625)
    assert stats.least_p(5) == pytest.approx(st.wilcoxon(np.arange(1.0, 6.0)).pvalue)
    assert stats.least_p(20) < 1e-5 and stats.least_p(0) == 1.0


def test_verdict_words() -> None:
    assert stats.beats_verdict([True, True], True) == "holds"
    assert stats.beats_verdict([True, True], False) == "consistent"
    assert stats.beats_verdict([True, False], True) == "mixed"
    assert stats.beats_verdict([False, False], True) == "fails"
    assert stats.beats_verdict([], True) == "mixed"
    assert stats.combine_verdicts(["holds", "consistent"]) == "consistent"
    assert stats.combine_verdicts(["holds", "holds"]) == "holds"
    assert stats.combine_verdicts(["fails", "consistent"]) == "mixed"
    assert stats.combine_verdicts([]) == "mixed"
    assert stats.exception_verdict([False, False], True) == "holds"
    assert stats.exception_verdict([True, True], True) == "fails"
    assert stats.exception_verdict([True, False], True) == "mixed"
    assert stats.exception_verdict([False, False], False) == "consistent"


def _means(n_layouts: int, gap: float, sides: tuple[int, ...] = (500, 600)) -> pd.DataFrame:
    rows = []
    rng = np.random.default_rng(1)
    for s in sides:
        for k in range(n_layouts):
            inst = f"t-s{s}-n15-i{k + 1}"
            base = 30.0 + rng.normal()
            for alg, v in (("chapbilm", base + gap + 0.01 * k), ("ha-pbilm", base)):
                rows.append({"instance": inst, "side": s, "layout": stats.layout_of(inst),
                             "algorithm": alg, "mean": v})  # fmt: skip
    return pd.DataFrame(rows)


def test_runs_and_scalings_are_not_units() -> None:
    """Five layouts, each in two scenarios: one joint test on five units, p = 0.0625 at best;
    twenty layouts: it holds."""
    few = judge(_means(5, 2.0))
    c = few.of("noncooperative")[0]
    assert c.layouts == 5 and c.p == pytest.approx(0.0625) and c.verdict == "consistent"
    many = judge(_means(20, 2.0))
    assert many.of("noncooperative")[0].verdict == "holds"
    behind = judge(_means(20, -2.0))
    assert behind.of("noncooperative")[0].verdict == "fails"


def test_per_layout_differences_average_the_scalings() -> None:
    m = _means(3, 1.0)
    d = stats.layout_differences(m, "chapbilm", "ha-pbilm", [500, 600])
    assert len(d) == 3
    assert d["d"].to_numpy() == pytest.approx([1.0, 1.01, 1.02])


def test_bootstrap_interval_brackets_the_estimate() -> None:
    a = np.array([33.0, 40, 51, 58, 66, 70])
    b = np.array([30.0, 37, 45, 50, 55, 60])
    lo, hi = stats.bootstrap_improvement(a, b)
    est = 100 * (a.sum() - b.sum()) / b.sum()
    assert lo <= est <= hi and lo > 0
    assert stats.bootstrap_improvement(a[:1], b[:1]) == (pytest.approx(np.nan, nan_ok=True),) * 2
