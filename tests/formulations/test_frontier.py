"""The ng-route Lagrangian bound (formulations/ngroute.py): valid against every proven optimum."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from grassland.formulations import exact
from grassland.formulations.enumeration import brute_force
from grassland.formulations.ngroute import (
    Programme,
    bound_at,
    grow_neighbourhoods,
    neighbourhoods,
    ng_upper_bound,
)

from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance

ROOT = Path(__file__).resolve().parents[2]


def _references(max_n: int, min_n: int = 0) -> list[tuple[str, int]]:
    """``(instance, proven optimum)`` of every optimal row of ``results/exact/*.csv``."""
    out: dict[str, int] = {}
    for path in sorted((ROOT / "results" / "exact").glob("*.csv")):
        with path.open() as fh:
            for row in csv.DictReader(fh):
                if row.get("exact_status") != "optimal" or not row.get("restored"):
                    continue
                name = row["instance"]
                f = ROOT / "instances" / f"{name}.json"
                if not f.exists():
                    continue
                n = int(name.split("-n")[1].split("-")[0])
                if min_n <= n <= max_n:
                    out[name] = int(float(row["restored"]))
    return sorted(out.items())


QUICK = dict(bins=40, final_bins=None, iterations=3, dssr_rounds=1, neighbours=6)


@pytest.mark.parametrize("max_n", [8])
def test_bound_never_below_a_proven_optimum_quick(max_n: int) -> None:
    refs = _references(max_n)
    assert len(refs) >= 120
    for name, opt in refs[::3]:
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        res = ng_upper_bound(inst, **QUICK)  # type: ignore[arg-type]
        assert res.bound is not None and res.bound >= opt, (name, res.bound, opt)


def test_bound_never_below_n10_to_n15_optima() -> None:
    refs = _references(15, 10)
    assert len(refs) >= 60
    for name, opt in refs[::6]:
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        res = ng_upper_bound(inst, **QUICK)  # type: ignore[arg-type]
        assert res.bound is not None and res.bound >= opt, (name, res.bound, opt)


def test_visit_prices_never_below_proven_optima() -> None:
    """The visit-price rounds (a second Lagrangian, any prices valid), with the optimum as the
    Polyak target so the prices move as far as they can: still never below the optimum."""
    refs = _references(15, 5)
    for name, opt in refs[::15]:
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        res = ng_upper_bound(inst, **{**QUICK, "dssr_rounds": 0},  # type: ignore[arg-type]
                             price_rounds=6, target=float(opt))
        assert res.bound is not None and res.bound >= opt, (name, res.bound, opt)
        assert any(e["phase"] == "visits" for e in res.evaluations)


def test_visit_prices_shift_the_value_exactly() -> None:
    """Prices equal on every area move every n-visit walk by the same ``n pi``: same bound."""
    inst = read_instance(ROOT / "instances" / "small-s800-n7-i3.json")
    prog = Programme(inst, 0, 60, nb=neighbourhoods(inst, 4))
    lam = 2.0 * float(inst.battery_capacity) / float(inst.cap.sum())
    w0, _ = prog.value(lam)
    prices = np.full(inst.n, 1234.5)
    w1, _ = prog.value(lam, prices=prices)
    assert w0 is not None and w1 is not None
    assert math.isclose(w1, w0 - inst.n * 1234.5, rel_tol=1e-9, abs_tol=1e-6)
    assert bound_at(inst, w1, lam, prices)[1] == bound_at(inst, w0, lam)[1]


@pytest.mark.slow
def test_bound_never_below_any_proven_optimum() -> None:
    """A third of the shipped proven optima (every third by name, N <= 25, all families; the
    whole list took about 25 minutes), the default settings, the load grid capped at the
    heaviest plan of ``opt`` units (the tightest valid cap, :func:`plan_load_top`)."""
    refs = _references(25)
    assert len(refs) >= 300
    for name, opt in refs[::3]:
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        res = ng_upper_bound(inst, final_bins=400 if inst.n >= 20 else 800, units_bound=opt)
        assert res.bound is not None and res.bound >= opt, (name, res.bound, opt)


def test_bound_at_least_brute_force_on_small() -> None:
    for name in ("small-s500-n5-i1", "small-s1000-n6-i2", "small-s800-n7-i3"):
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        oracle = brute_force(inst)
        res = ng_upper_bound(inst, bins=200, final_bins=1500, neighbours=inst.n)
        assert res.bound is not None and res.bound >= oracle.restored
        # with the whole instance in memory the walks are tours: the bound is close
        assert res.bound <= oracle.restored * 1.06 + 1


def _walk_value(inst, walk: list[tuple[int, int]], lam: float) -> float:  # type: ignore[no-untyped-def]
    """``E - lam U`` of a walk priced exactly as the evaluator prices a plan."""
    load = sum(inst.q[a] * s for a, s in walk)
    e = sum(inst.unit_energy[a] * s for a, s in walk)
    prev = 0
    for a, s in walk:
        e += inst.k * inst.dist[prev, a + 1] * (inst.mass + load) ** 1.5
        load -= inst.q[a] * s
        prev = a + 1
    e += inst.k * inst.dist[prev, 0] * inst.mass**1.5
    return e - lam * sum(s for _, s in walk)


def test_recorded_walk_is_an_ng_walk_priced_from_below() -> None:
    inst = read_instance(ROOT / "instances" / "paper-s700-n15-i2.json")
    prog = Programme(inst, 5, 120)
    lam = 4.0e5
    w, walk = prog.value(lam, record=True)
    assert w is not None and walk is not None and len(walk) == inst.n
    assert all(1 <= s <= inst.cap[a] for a, s in walk)
    assert w <= _walk_value(inst, walk, lam) + 1e-6 * abs(w)
    # the ng rule, read backwards: an area may not come back while it is in the memory
    nb = prog.nb
    memory: set[int] = set()
    for a, _ in reversed(walk):
        assert a not in memory
        memory = {x for x in memory if x in set(nb[a])} | {a}


def test_value_is_a_lower_bound_on_every_tour_of_a_tiny_instance() -> None:
    inst = read_instance(ROOT / "instances" / "small-s600-n5-i4.json")
    lam = 3.0e5
    for size in (1, 3, 5):
        prog = Programme(inst, size, 60)
        w, _ = prog.value(lam)
        assert w is not None
        rng = np.random.default_rng(size)
        for tour in itertools.permutations(range(inst.n)):
            sigma = rng.integers(1, inst.cap[list(tour)] + 1)
            walk = list(zip(tour, map(int, sigma), strict=True))
            assert w <= _walk_value(inst, walk, lam) + 1e-9 * abs(w)


def test_grow_neighbourhoods_forbids_the_cycle() -> None:
    inst = read_instance(ROOT / "instances" / "small-s600-n8-i1.json")
    nb = neighbourhoods(inst, 2)
    walk = [(0, 1), (1, 1), (2, 1), (0, 1), (3, 1), (4, 1), (5, 1), (6, 1)]
    grown = grow_neighbourhoods(nb, walk, 4)
    assert 0 in set(grown[1]) and 0 in set(grown[2])
    same = grow_neighbourhoods(grown, [(i, 1) for i in range(8)], 4)
    assert (same == grown).all()
    assert grow_neighbourhoods(nb, walk, 1).shape[1] <= max(nb.shape[1], 1)


def test_bound_at_rounds_up_and_handles_no_walk() -> None:
    inst = read_instance(ROOT / "instances" / "small-s600-n5-i1.json")
    real, floor = bound_at(inst, -inst.energy_limit, inst.energy_limit)
    assert floor is not None and floor >= 2 and real >= 2.0
    assert bound_at(inst, math.inf, 1.0) == (-math.inf, None)


def test_exact_ngroute_method_plan_rescored_and_bound_valid() -> None:
    inst = read_instance(ROOT / "instances" / "paper-s500-n15-i1.json")
    res = exact.solve(inst, method="ngroute", time_limit=120)
    assert res.exact is not None and res.tour is not None and res.sigma is not None
    ev = evaluate(inst, res.tour, res.sigma)
    assert ev.feasible and ev.restored == res.exact.lower_bound
    assert res.exact.upper_bound is not None and res.exact.upper_bound >= 31  # proven optimum
    assert res.exact.status in ("optimal", "feasible")
    assert res.stats["method"] == "ngroute"
    assert res.stats["upper_bound_source"] in ("ngroute", "relaxation")


def test_exact_ngroute_stopped_keeps_plan_and_bound() -> None:
    inst = read_instance(ROOT / "instances" / "uniform-s500-n30-i1.json")
    res = exact.solve(inst, method="ngroute", time_limit=3.0)
    assert res.exact is not None and res.tour is not None
    assert evaluate(inst, res.tour, res.sigma).feasible
    assert res.exact.upper_bound is not None and res.exact.upper_bound >= res.exact.lower_bound
    assert res.exact.status in ("time_limit", "feasible", "optimal")


def test_auto_picks_ngroute_beyond_the_labelling() -> None:
    inst = read_instance(ROOT / "instances" / "uniform-s500-n30-i1.json")
    assert exact._auto_method(inst) == "ngroute"
    small = read_instance(ROOT / "instances" / "paper-s500-n15-i1.json")
    assert exact._auto_method(small) == "labelling"


def _committed_plans() -> dict[str, int]:
    """The most units of any committed feasible plan per instance, over every ``results/`` CSV
    with ``instance`` and ``restored`` columns (runs, benchmarks and references alike)."""
    best: dict[str, int] = {}
    for path in sorted((ROOT / "results").rglob("*.csv")):
        with path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            if not {"instance", "restored"} <= set(reader.fieldnames or ()):
                continue
            for row in reader:
                if str(row.get("feasible", "")).strip().lower() in ("0", "false"):
                    continue
                try:
                    units = int(float(row["restored"]))
                except (TypeError, ValueError):
                    continue
                best[row["instance"]] = max(best.get(row["instance"], units), units)
    return best


def test_committed_uniform_bounds_above_every_committed_plan() -> None:
    """Every ``results/exact/uniform.csv`` row: ``upper_bound >= restored``, its plan feasible,
    and the bound at least every plan of that instance committed anywhere in ``results/``."""
    plans = _committed_plans()
    with (ROOT / "results" / "exact" / "uniform.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows
    for row in rows:
        name, bound, units = row["instance"], int(row["upper_bound"]), int(row["restored"])
        assert bound >= units, name
        assert bound >= plans[name], (name, bound, plans[name])
        if row["exact_status"] == "optimal":
            assert bound == units, name
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        index = {int(a): k for k, a in enumerate(inst.ids)}
        tour = [index[int(t)] for t in row["tour"].strip("[]").split(",")]
        sigma = [int(s) for s in row["sigma"].strip("[]").split(",")]
        assert evaluate(inst, np.asarray(tour), np.asarray(sigma)).feasible, name
        assert sum(sigma) == units, name
