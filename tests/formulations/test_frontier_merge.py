"""benchmarks/frontier.py: a re-run with a tighter bound keeps the committed row's better plan."""

from __future__ import annotations

from dataclasses import replace

from benchmarks.frontier import _dominates, _merge
from grassland.app.exact_set import read_references
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.formulations.test_frontier import ROOT


def _row(name: str):  # type: ignore[no-untyped-def]
    rows = read_references(ROOT / "results" / "exact" / "uniform.csv")
    return next(r for r in rows if r.instance == name)


def test_merge_keeps_the_better_plan_under_the_tighter_bound() -> None:
    name = "uniform-s500-n30-i1"
    old = replace(_row(name), stats={"commit": "aaaaaaa"})
    inst = read_instance(ROOT / "instances" / f"{name}.json")
    assert old.feasible and old.upper_bound is not None and old.upper_bound > old.restored
    # a new run: a bound one tighter, a plan one unit worse (its own tour is not needed here)
    new = replace(old, restored=old.restored - 1, upper_bound=old.upper_bound - 1,
                  stats={"commit": "bbbbbbb"})
    assert not _dominates(old, new)
    out = _merge(old, new, inst)
    assert out.restored == old.restored and out.tour == old.tour and out.sigma == old.sigma
    assert out.upper_bound == new.upper_bound
    assert out.gap == (new.upper_bound - old.restored) / new.upper_bound
    assert out.stats["commit"] == "bbbbbbb" and out.stats["plan_commit"] == "aaaaaaa"
    ev = evaluate(inst, inst.tour_from_ids(out.tour), out.sigma)
    assert ev.feasible and ev.restored == out.restored
    # the bound meets the kept plan: optimal
    tight = replace(new, upper_bound=old.restored)
    assert _merge(old, tight, inst).exact_status == "optimal"


def test_merge_leaves_the_new_row_when_the_old_plan_is_no_better_or_impossible() -> None:
    name = "uniform-s500-n30-i1"
    old = _row(name)
    inst = read_instance(ROOT / "instances" / f"{name}.json")
    same = replace(old, upper_bound=old.upper_bound - 1)
    assert _merge(old, same, inst) is same
    # an old plan above the new bound contradicts it: never merged (the caller's guard)
    below = replace(old, restored=old.restored - 2, upper_bound=old.restored - 1)
    assert _merge(old, below, inst) is below
    # an old plan that the evaluator rejects is never taken
    broken = replace(old, sigma=[s + 100 for s in old.sigma])
    worse = replace(old, restored=old.restored - 1, upper_bound=old.upper_bound - 1)
    assert _merge(broken, worse, inst) is worse
