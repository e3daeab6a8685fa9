"""Greedy against exact allocation on many random tours, both under the convex relaxation.

What this measures (no proof either way): on every random tour tried here greedy restores no more
than the exact DP (it cannot), the exact DP never exceeds the tangent bound nor the cvxpy
relaxation bound. How often greedy falls short is measured by ``benchmarks.heuristics``
(results/bench/heuristics_allocation.md) and reported in docs/heuristics.md.
"""

from __future__ import annotations

import numpy as np
import pytest
from grassland.formulations.enumeration import tangent_bounds
from grassland.formulations.relaxation import build_relaxation, relaxation_bound

from grassland.core.allocation import exact_allocation, greedy_allocation
from grassland.core.evaluator import evaluate
from grassland.core.instance import read_instance
from tests.conftest import INSTANCES

NAMES = [f"paper-s{s}-n15-i{i}" for s in (500, 700, 900, 1000) for i in (1, 4)] + [
    f"small-s{s}-n8-i2" for s in (500, 600, 800, 1000)
]


def test_greedy_versus_exact() -> None:
    rng = np.random.default_rng(42)
    tried = equal = 0
    for name in NAMES:
        inst = read_instance(INSTANCES / f"{name}.json")
        tours = np.array([rng.permutation(inst.n) for _ in range(15)])
        for tour in tours:
            g, e = greedy_allocation(inst, tour), exact_allocation(inst, tour)
            assert g.feasible == e.feasible
            if not e.feasible:
                continue
            assert e.sigma is not None and evaluate(inst, tour, e.sigma).feasible
            assert g.restored <= e.restored
            tried += 1
            equal += int(g.restored == e.restored)
        feasible = [t for t in tours if greedy_allocation(inst, t).feasible]
        if feasible:
            sig = np.array([greedy_allocation(inst, t).sigma for t in feasible])
            ub = tangent_bounds(inst, np.array(feasible), sig)
            exact = np.array([exact_allocation(inst, t).restored for t in feasible])
            assert (exact <= ub).all()
    assert tried >= 100
    # greedy matched the exact DP on `equal` of `tried` tours: measured in the bench, not asserted


@pytest.mark.parametrize("name", ["paper-s600-n15-i2", "paper-s1000-n15-i5", "small-s700-n8-i1"])
def test_relaxation_bounds_both(name: str) -> None:
    inst = read_instance(INSTANCES / f"{name}.json")
    rng = np.random.default_rng(1)
    for _ in range(2):
        tour = rng.permutation(inst.n)
        e = exact_allocation(inst, tour)
        rb = relaxation_bound(inst, tour)
        if not e.feasible:
            continue
        assert rb.bound is not None and rb.value is not None
        assert greedy_allocation(inst, tour).restored <= e.restored <= rb.bound
        assert rb.value <= float(inst.cap.sum()) + 1e-6


def test_relaxation_builder_does_not_solve() -> None:
    inst = read_instance(INSTANCES / "small-s500-n5-i1.json")
    problem, sigma = build_relaxation(inst, np.arange(inst.n))
    assert problem.status is None and sigma.shape == (inst.n,)
    assert problem.is_dcp()


def test_tour_data_is_the_tour_in_position_order() -> None:
    """The one builder of the kernels' tour record cuts exactly the tour's values out of the
    instance (the same numbers the evaluator uses), so a kernel sees what the evaluator scores."""
    from grassland.core.allocation import plan_energy, tour_data_of
    from grassland.core.evaluator import tour_legs

    inst = read_instance(INSTANCES / "paper-s800-n15-i3.json")
    tour = np.random.default_rng(5).permutation(inst.n)
    td = tour_data_of(inst, tour)
    assert td.q.tolist() == inst.q[tour].tolist()
    assert td.u.tolist() == inst.unit_energy[tour].tolist()
    assert td.cap.tolist() == inst.cap[tour].tolist() and td.cap.dtype == np.int64
    assert td.d.tolist() == tour_legs(inst, tour).tolist()
    assert (td.mass, td.k, td.limit, td.seed_cap) == (
        inst.mass, inst.k, inst.energy_limit, inst.seed_limit
    )
    sigma = np.ones(inst.n, dtype=np.int64)
    energy, load = plan_energy(sigma, td)
    assert energy == pytest.approx(evaluate(inst, tour, sigma).total, rel=1e-12)
    assert load == pytest.approx(float(inst.q.sum()), rel=1e-12)
