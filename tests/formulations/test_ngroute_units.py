"""The ng-route bound's load cap and its exact-units cells (formulations/ngroute.py): valid
against proven optima, brute force and the exact price of every tour of a tiny instance."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from grassland.formulations import exact
from grassland.formulations.enumeration import brute_force
from grassland.formulations.ngroute import (
    UnitsProgramme,
    load_top,
    neighbourhoods,
    ng_units_bound,
    ng_upper_bound,
    plan_load_top,
    units_feasible,
)

from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.formulations.test_frontier import QUICK, ROOT, _references, _walk_value

UNITS_QUICK = dict(neighbours=5, rounds=2, dssr_rounds=1)


def _energy(inst, walk: list[tuple[int, int]]) -> float:  # type: ignore[no-untyped-def]
    """The energy of a walk priced exactly as the evaluator prices a plan (``E - 0 U``)."""
    return _walk_value(inst, walk, 0.0)


def test_plan_load_top_holds_every_plan_of_at_most_that_many_units() -> None:
    inst = read_instance(ROOT / "instances" / "small-s800-n7-i3.json")
    rng = np.random.default_rng(0)
    for bound in (inst.n, inst.n + 3, 40, int(inst.cap.sum())):
        top = plan_load_top(inst, bound)
        assert top <= load_top(inst)
        for _ in range(300):
            sigma = rng.integers(1, inst.cap + 1)
            while sigma.sum() > bound:  # trim at random down to the bound
                g = rng.choice(np.flatnonzero(sigma > 1))
                sigma[g] -= 1
            load = float(inst.q @ sigma)
            if inst.seeding.eta * load > inst.energy_limit:
                continue  # its seeding alone breaks the battery: no plan
            assert load <= top
    # the heaviest plan of ``bound`` units attains it (the greedy knapsack is exact here)
    heavy = np.ones(inst.n, dtype=int)
    for g in np.argsort(-inst.q, kind="stable"):
        heavy[g] += min(40 - int(heavy.sum()), int(inst.cap[g]) - 1)
    assert heavy.sum() == 40
    assert abs(float(inst.q @ heavy) - plan_load_top(inst, 40)) <= 1e-6 * plan_load_top(inst, 40)
    assert plan_load_top(inst, inst.n - 1) == 0.0
    assert plan_load_top(inst, None) == load_top(inst)


def test_capped_grid_never_below_proven_optima_even_capped_at_the_optimum() -> None:
    """The load grid capped at the heaviest plan of ``opt`` units (the tightest valid cap)."""
    refs = _references(15, 5)
    assert len(refs) >= 150
    for name, opt in refs[::10]:
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        res = ng_upper_bound(inst, **QUICK, units_bound=opt)  # type: ignore[arg-type]
        assert res.bound is not None and res.bound >= opt, (name, res.bound, opt)


def test_units_bound_never_below_proven_optima() -> None:
    refs = _references(15, 5)
    for name, opt in refs[5::25]:
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        res = ng_units_bound(inst, **UNITS_QUICK)  # type: ignore[arg-type]
        assert res.bound is not None and res.bound >= opt, (name, res.bound, opt)
        capped = ng_units_bound(inst, **UNITS_QUICK, units_cap=opt)  # type: ignore[arg-type]
        assert capped.bound == opt, (name, capped.bound, opt)  # never below, never above the cap


def test_units_bound_at_least_brute_force_on_small() -> None:
    for name in ("small-s500-n5-i1", "small-s1000-n6-i2"):
        inst = read_instance(ROOT / "instances" / f"{name}.json")
        oracle = brute_force(inst)
        res = ng_units_bound(inst, neighbours=inst.n, rounds=3)
        assert res.bound is not None and oracle.restored <= res.bound <= 1.1 * oracle.restored


@pytest.mark.parametrize("size", [1, 3, 5])
def test_units_closing_below_the_exact_price_of_every_tour(size: int) -> None:
    """``closing[U] <= E - sum pi`` of every tour of ``U`` units (random ``sigma``, random
    prices): the least-load rule keeps every cell a lower bound."""
    inst = read_instance(ROOT / "instances" / "small-s600-n5-i4.json")
    rng = np.random.default_rng(size)
    prices = rng.normal(0.0, 2.0e5, inst.n)
    prog = UnitsProgramme(inst, neighbourhoods(inst, size))
    closing, _ = prog.units_value(prices=prices)
    assert closing is not None and closing.shape == (int(inst.cap.sum()) + 1,)
    for tour in itertools.permutations(range(inst.n)):
        for _ in range(3):
            sigma = rng.integers(1, inst.cap[list(tour)] + 1)
            walk = list(zip(tour, map(int, sigma), strict=True))
            e = _energy(inst, walk)
            if e > inst.energy_limit:
                continue  # the cells drop what cannot fit the battery
            u = int(sigma.sum())
            assert closing[u] <= e - prices.sum() + 1e-9 * e, (tour, sigma)
            assert units_feasible(inst, closing, prices)[u]


def test_units_recorded_walk_is_an_ng_walk_at_the_bound() -> None:
    inst = read_instance(ROOT / "instances" / "paper-s700-n15-i2.json")
    prog = UnitsProgramme(inst, neighbourhoods(inst, 5))
    closing, walk = prog.units_value(record=True)
    assert closing is not None and walk is not None and len(walk) == inst.n
    ok = np.flatnonzero(units_feasible(inst, closing, None))
    assert sum(s for _, s in walk) == ok[-1]
    assert all(1 <= s <= inst.cap[a] for a, s in walk)
    assert closing[ok[-1]] <= _energy(inst, walk) * (1 + 1e-9)
    memory: set[int] = set()
    for a, _ in reversed(walk):
        assert a not in memory
        memory = {x for x in memory if x in set(prog.nb[a])} | {a}


def test_exact_ngroute_units_cells_and_bad_value() -> None:
    inst = read_instance(ROOT / "instances" / "small-s800-n7-i3.json")
    res = exact.solve(inst, method="ngroute", ng_cells="units", time_limit=60)
    assert res.exact is not None and res.tour is not None and res.sigma is not None
    ev = evaluate(inst, res.tour, res.sigma)
    assert ev.feasible and ev.restored == res.exact.lower_bound
    assert res.exact.upper_bound is not None and res.exact.upper_bound >= 65  # brute force
    assert res.stats["ng_cells"] == "units"
    with pytest.raises(InputError, match="ng_cells"):
        exact.solve(inst, method="ngroute", ng_cells="bins", time_limit=5)


@pytest.mark.slow
def test_exact_ngroute_units_cells_n15() -> None:
    inst = read_instance(ROOT / "instances" / "paper-s500-n15-i1.json")
    res = exact.solve(inst, method="ngroute", ng_cells="units", time_limit=120)
    assert res.exact is not None and res.tour is not None and res.sigma is not None
    assert evaluate(inst, res.tour, res.sigma).feasible
    assert res.exact.upper_bound is not None and res.exact.upper_bound >= 31  # proven optimum
