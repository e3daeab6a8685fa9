"""Shortest tours of the noncooperative baselines against the proven shortest tour.

The proven shortest tour is Held-Karp's (checked here against brute force). OR-Tools works on
distances scaled to integers (``round(d * scale)``), so even its scaled optimum may be longer than
the float optimum by the rounding of the ``n + 1`` legs: the stated tolerance is
``(n + 1) / scale`` units.
HA is a heuristic: the test states how often it finds the optimum on the shipped small set and
bounds how far it may miss.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from grassland.baselines.exact_tour import brute_force_tour, held_karp_tour
from grassland.baselines.ortools_tour import (
    OrToolsParams,
    clear_cache,
    ortools_tour,
    solve_ortools_tour,
)
from grassland.heuristics.ha import distance_ha
from grassland.heuristics.params import HeuristicParams

from grassland.core.errors import InputError
from grassland.core.generator import generate
from grassland.core.instance import read_instance
from grassland.core.tours import tour_length
from tests.conftest import hand_instance

INSTANCES = Path(__file__).resolve().parents[2] / "instances"
SMALL = sorted(INSTANCES.glob("small-*.json"))
#: a counted stop well above what the shipped small set needs (50 solutions found all 180 optima)
TEST_ORTOOLS = OrToolsParams(solution_limit=50)


def _is_permutation(tour: np.ndarray, n: int) -> bool:
    return sorted(int(a) for a in tour) == list(range(n))


@pytest.mark.parametrize("seed", range(1, 9))
def test_held_karp_matches_brute_force(seed: int) -> None:
    inst = generate(700, 2 + seed % 7, 1000 + seed)
    hk, bf = held_karp_tour(inst), brute_force_tour(inst)
    assert _is_permutation(hk, inst.n)
    assert tour_length(inst, hk) == pytest.approx(tour_length(inst, bf), rel=1e-12)


def test_held_karp_on_hand_instance() -> None:
    # base (0,0), A(3,4), B(3,0), C(0,4): the square 0-B-A-C-0 has length 3 + 4 + 3 + 4 = 14
    inst = hand_instance(3)
    tour = held_karp_tour(inst)
    assert tour_length(inst, tour) == pytest.approx(14.0)
    assert tour.tolist() in ([1, 0, 2], [2, 0, 1])


def test_exact_tours_refuse_large_instances() -> None:
    inst = generate(500, 17, 3)
    with pytest.raises(InputError):
        held_karp_tour(inst)
    with pytest.raises(InputError):
        brute_force_tour(inst)


def test_shortest_tours_on_the_small_set() -> None:
    """OR-Tools and HA against Held-Karp on all 180 shipped small instances."""
    assert len(SMALL) == 180
    ortools_hits = ha_hits = 0
    ha_worst = 0.0
    for path in SMALL:
        inst = read_instance(path)
        best = tour_length(inst, held_karp_tour(inst))
        ort = solve_ortools_tour(inst, TEST_ORTOOLS)
        assert _is_permutation(ort.tour, inst.n)
        assert ort.stop == "solution_limit"
        assert ort.length == pytest.approx(tour_length(inst, ort.tour))
        assert ort.length <= best + (inst.n + 1) / TEST_ORTOOLS.scale, path.name
        ortools_hits += ort.length <= best * (1 + 1e-9)
        ha = distance_ha(inst, HeuristicParams(), np.random.default_rng(0))
        assert _is_permutation(ha, inst.n)
        gap = tour_length(inst, ha) / best - 1.0
        ha_worst = max(ha_worst, gap)
        ha_hits += gap <= 1e-9
    print(
        f"\nshortest tour found: OR-Tools {ortools_hits}/{len(SMALL)}, HA {ha_hits}/{len(SMALL)} "
        f"(HA worst gap {100 * ha_worst:.3f} %)"
    )
    # measured when written: OR-Tools 180/180, HA 174/180 with worst gap 0.37 %
    assert ortools_hits == len(SMALL)
    assert ha_hits >= 0.9 * len(SMALL)
    assert ha_worst <= 0.01


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_ortools_on_unseen_n15(seed: int) -> None:
    inst = generate(1000, 15, 5000 + seed)
    ort = solve_ortools_tour(inst, TEST_ORTOOLS)
    best = tour_length(inst, held_karp_tour(inst))
    assert _is_permutation(ort.tour, inst.n)
    assert ort.length <= best + (inst.n + 1) / TEST_ORTOOLS.scale


def test_ortools_counted_stop_is_deterministic() -> None:
    inst = generate(900, 12, 77)
    a = solve_ortools_tour(inst, OrToolsParams(solution_limit=30))
    b = solve_ortools_tour(inst, OrToolsParams(solution_limit=30))
    assert a.tour.tolist() == b.tour.tolist()
    assert a.scaled_cost == b.scaled_cost


def test_ortools_scaled_cost_is_the_rounded_distances() -> None:
    inst = generate(600, 9, 4)
    params = OrToolsParams(solution_limit=30, scale=1000)
    ort = solve_ortools_tour(inst, params)
    nodes = np.concatenate(([0], ort.tour + 1, [0]))
    scaled = np.rint(inst.dist * 1000).astype(np.int64)
    assert ort.scaled_cost == int(scaled[nodes[:-1], nodes[1:]].sum())


def test_ortools_cache() -> None:
    inst = generate(800, 10, 31)
    clear_cache()
    first, cached_first = ortools_tour(inst, TEST_ORTOOLS)
    second, cached_second = ortools_tour(inst, TEST_ORTOOLS)
    assert (cached_first, cached_second) == (False, True)
    assert second.tour.tolist() == first.tour.tolist()
    _, uncached = ortools_tour(inst, TEST_ORTOOLS, cache=False)
    assert not uncached
    clear_cache()


def test_one_area_tour() -> None:
    inst = hand_instance(1)
    assert held_karp_tour(inst).tolist() == [0]
    assert solve_ortools_tour(inst, TEST_ORTOOLS).tour.tolist() == [0]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"solution_limit": 0},
        {"solution_limit": 2.5},
        {"time_limit": 0},
        {"time_limit": float("inf")},
        {"scale": 0},
        {"first_solution": "NOPE"},
        {"metaheuristic": "UNSET"},
    ],
)
def test_bad_ortools_params(kwargs: dict[str, object]) -> None:
    with pytest.raises(InputError):
        OrToolsParams(**kwargs)  # type: ignore[arg-type]
