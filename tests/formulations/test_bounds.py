"""Upper bounds valid at any N: the every-tour convex relaxation and the labelling's root bound.

Every bound is checked against every proven optimum shipped in ``results/exact/*.csv``, and its
ingredients against direct computation: the tour-length bound against Held-Karp, the arrival
bounds and the relaxation's energy against the evaluator on random plans.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from grassland.baselines.exact_tour import held_karp_tour
from grassland.formulations.labelling import root_upper_bound, stopped_upper_bound
from grassland.formulations.relaxation import (
    arrival_lower_bounds,
    build_global_relaxation,
    global_upper_bound,
    tour_length_lower_bound,
)

from grassland.core.evaluator import evaluate, tour_legs
from grassland.core.families import FAMILIES, generate_family
from grassland.core.generator import generate
from grassland.core.instance import read_instance
from grassland.core.tours import tour_length
from tests.conftest import INSTANCES

EXACT = Path(__file__).resolve().parents[2] / "results" / "exact"
REFERENCE_FILES = sorted(p.name for p in EXACT.glob("*.csv"))


def proven(name: str) -> list[tuple[str, int]]:
    """The proven optima of one reference file (the run record: ``exact_status``)."""
    df = pd.read_csv(EXACT / name)
    df = df[df["exact_status"] == "optimal"]
    return [(r.instance, int(r.restored)) for r in df.itertuples()]


def test_the_bound_tests_see_every_proven_reference() -> None:
    """Guards the tests below against an empty read: every shipped proof is in them."""
    counts = {name: len(proven(name)) for name in REFERENCE_FILES}
    assert sum(counts.values()) >= 300, counts
    for family in ("seedcap", "centre", "cluster", "hard"):
        assert counts[f"{family}.csv"] >= 12, counts


# every proven reference: a third of each file (rows 0, 3, 6, ...) in the quick loop, the other
# two thirds (0.1-0.3 s each, 40 s in all) in make test-slow
@pytest.mark.parametrize("part", [0, pytest.param(1, marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", REFERENCE_FILES)
def test_relaxation_never_below_a_proven_optimum(name: str, part: int) -> None:
    rows = [row for i, row in enumerate(proven(name)) if (i % 3 != 0) == bool(part)]
    assert rows
    for inst_name, optimum in rows:
        inst = read_instance(INSTANCES / f"{inst_name}.json")
        bound = global_upper_bound(inst)
        assert bound.bound is not None and bound.bound >= optimum, (inst_name, bound, optimum)


@pytest.mark.parametrize("name", [f for f in REFERENCE_FILES if f.startswith("n")])
def test_root_bound_never_below_a_proven_optimum(name: str) -> None:
    for inst_name, optimum in proven(name):
        inst = read_instance(INSTANCES / f"{inst_name}.json")
        assert root_upper_bound(inst) >= optimum, inst_name


@pytest.mark.slow
@pytest.mark.parametrize("name", [f for f in REFERENCE_FILES if not f.startswith("n")])
def test_root_bound_never_below_a_proven_optimum_large(name: str) -> None:
    """N >= 15 (every reference up to the labelling's 21 areas with tables): 1-20 s each."""
    for inst_name, optimum in proven(name):
        inst = read_instance(INSTANCES / f"{inst_name}.json")
        if inst.n <= 21:
            assert root_upper_bound(inst) >= optimum, inst_name


@pytest.mark.parametrize("seed", range(6))
def test_tour_length_bound_is_below_the_shortest_tour(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(5, 15))
    inst = generate_family(list(FAMILIES)[seed % len(FAMILIES)], 700, n, seed)
    if inst.n < 3:
        return
    best = tour_length(inst, held_karp_tour(inst))
    lb = tour_length_lower_bound(inst)
    assert lb <= best
    assert lb >= 0.85 * best  # the 1-tree bound is close on such layouts (a tightness check)


def test_one_tree_bound_at_scale_is_below_good_tours() -> None:
    inst = generate_family("uniform", 1000, 60, 5)
    lb = tour_length_lower_bound(inst)
    rng = np.random.default_rng(0)
    assert lb <= tour_length(inst, np.argsort(rng.random(inst.n)))
    from grassland.core.tours import nearest_neighbour_tour

    assert 0.7 * tour_length(inst, nearest_neighbour_tour(inst)) <= lb


@pytest.mark.parametrize("family", list(FAMILIES))
def test_relaxation_energy_is_below_every_plan(family: str) -> None:
    """The relaxation's energy at a plan's sigma never exceeds the evaluator's energy."""
    inst = generate_family(family, 900, 30, 7)
    rng = np.random.default_rng(1)
    tour_lb = tour_length_lower_bound(inst)
    problem, sigma = build_global_relaxation(inst, tour_lb)
    energy = problem.constraints[2]
    for _ in range(25):
        tour = rng.permutation(inst.n)
        sig = rng.integers(1, inst.cap[tour] + 1)
        full = np.zeros(inst.n)
        full[tour] = sig
        sigma.value = full
        lower = float(energy.expr.value) + inst.energy_limit  # expr is lhs - rhs
        ev = evaluate(inst, tour, sig)
        assert lower <= ev.total * (1 + 1e-9)


def test_arrival_bounds_are_below_every_tour() -> None:
    inst = generate_family("cluster", 600, 25, 3)
    arrive = arrival_lower_bounds(inst)
    assert np.all(np.diff(arrive) >= 0)
    rng = np.random.default_rng(2)
    for _ in range(200):
        tour = rng.permutation(inst.n)
        legs = tour_legs(inst, tour)
        reached = np.cumsum(legs[:-1])  # distance flown when the j-th area is reached
        assert np.all(reached >= arrive - 1e-9)


def test_bound_on_an_instance_with_no_plan() -> None:
    inst = generate(500, 6, 1).replace(battery_capacity=1e5)  # not even one unit per area fits
    bound = global_upper_bound(inst)
    assert bound.status == "infeasible" and bound.bound is None
    assert stopped_upper_bound(inst) == (inst.n - 1, "relaxation")


def test_bound_respects_the_seed_capacity() -> None:
    inst = generate_family("seedcap", 700, 10, 2)
    free = inst.replace(seed_capacity=None)
    assert global_upper_bound(inst).bound <= global_upper_bound(free).bound
    tight = inst.replace(seed_capacity=float(inst.q.sum()) * (1 + 1e-6))
    assert global_upper_bound(tight).bound == inst.n  # one unit each is all Q allows


@pytest.mark.parametrize("n", [25, 50, 100])
def test_bound_exists_at_any_size(n: int) -> None:
    inst = generate_family("uniform", 1000, n, 1)
    bound = global_upper_bound(inst)
    assert bound.status == "optimal"
    assert n <= bound.bound <= int(inst.cap.sum())
