"""MRELS worked by hand on a 3-area line, against its plain-Python copy and the core greedy; ILS."""

from __future__ import annotations

import numpy as np
import pytest
from grassland.heuristics.ils import ils
from grassland.heuristics.mrels import mrels, mrels_plain
from grassland.heuristics.params import HeuristicParams
from grassland.heuristics.seeding import allocate, ils_start_share

from grassland.core.allocation import greedy_allocation
from grassland.core.evaluator import evaluate
from grassland.core.instance import UAV, Area, Instance, Seeding, read_instance
from tests.conftest import INSTANCES


def phi(w: float) -> float:
    return w**1.5


def line_instance(battery: float) -> Instance:
    """Base at 0, areas at x = 1, 2, 3 (legs 1, 1, 1, home 3); k = 1, M = 1, q = 1, u = 1, c = 2."""
    return Instance(
        name="line",
        base=(0.0, 0.0),
        battery_capacity=battery,
        areas=tuple(Area(i, float(i), 0.0, 0.5, 2) for i in (1, 2, 3)),
        uav=UAV(mass=1.0, gravity=2.0, air_density=1.0, rotor_area=1.0, rotors=4),
        seeding=Seeding(eta=1.0, gamma=0.0, photo_energy=0.0),
    )


def test_mrels_by_hand() -> None:
    # sigma = 1: loads 3, 2, 1 on the legs out, 0 home:  E = 3 + phi(4) + phi(3) + phi(2) + 3 phi(1)
    e1 = 3 + phi(4) + phi(3) + phi(2) + 3
    # first unit: cheapest at the first area (it rides only the first leg): 1 + phi(5) - phi(4)
    e2 = e1 + 1 + phi(5) - phi(4)
    # area 1 is full (c = 2); next cheapest is area 2: 1 + phi(6) - phi(5) + phi(4) - phi(3)
    e3 = e2 + 1 + phi(6) - phi(5) + phi(4) - phi(3)
    # the last unit (area 3) would cost 1 + phi(7) - phi(6) + phi(5) - phi(4) + phi(3) - phi(2)
    e4 = e3 + 1 + phi(7) - phi(6) + phi(5) - phi(4) + phi(3) - phi(2)
    battery = (e3 + e4) / 2  # room for e3, not e4
    inst = line_instance(battery)
    tour = np.array([0, 1, 2])
    out = mrels(inst, tour, np.ones(3, dtype=np.int64))
    assert out.sigma.tolist() == [2, 2, 1]
    assert out.restored == 5
    assert out.energy == pytest.approx(e3, rel=1e-12)
    assert evaluate(inst, tour, out.sigma).total == pytest.approx(e3, rel=1e-12)
    ref = mrels_plain(inst, tour, np.ones(3, dtype=np.int64))
    assert ref.sigma.tolist() == [2, 2, 1]
    # with room for the last unit too, everything is filled
    assert mrels(line_instance(e4 + 1e-6), tour, np.ones(3)).sigma.tolist() == [2, 2, 2]


def test_mrels_refuses_an_infeasible_start() -> None:
    with pytest.raises(ValueError):
        mrels(line_instance(1.0), np.array([0, 1, 2]), np.ones(3))


@pytest.mark.parametrize("name", ["small-s600-n6-i2", "paper-s900-n15-i1"])
def test_mrels_kernel_equals_plain_copy_and_greedy(name: str) -> None:
    inst = read_instance(INSTANCES / f"{name}.json")
    rng = np.random.default_rng(11)
    for _ in range(4):
        tour = rng.permutation(inst.n)
        fast = mrels(inst, tour, np.ones(inst.n))
        ref = mrels_plain(inst, tour, np.ones(inst.n))
        core = greedy_allocation(inst, tour)
        assert fast.sigma.tolist() == ref.sigma.tolist()
        assert core.sigma is not None and fast.sigma.tolist() == core.sigma.tolist()
        # from a partly filled start MRELS only adds units and stays feasible
        start = np.maximum(1, fast.sigma // 2)
        grown = mrels(inst, tour, start)
        assert (grown.sigma >= start).all()
        assert evaluate(inst, tour, grown.sigma).feasible


def test_ils_start_share_reads_the_paper_bands() -> None:
    shares = {}
    for side in (500, 600, 700, 800, 900, 1000):
        shares[side] = ils_start_share(read_instance(INSTANCES / f"paper-s{side}-n15-i1.json"))
    assert shares == {500: 0.2, 600: 0.2, 700: 0.15, 800: 0.15, 900: 0.1, 1000: 0.1}


def test_ils_is_feasible_seeded_and_at_least_mrels_from_its_start() -> None:
    inst = read_instance(INSTANCES / "paper-s700-n15-i3.json")
    params = HeuristicParams(iterations=30)
    rng = np.random.default_rng(5)
    for seed in range(8):
        tour = rng.permutation(inst.n)
        a = ils(inst, tour, params, np.random.default_rng(seed))
        b = allocate(inst, tour, "ils", params, np.random.default_rng(seed))
        assert a.sigma is not None and b.sigma is not None
        assert a.sigma.tolist() == b.sigma.tolist()
        ev = evaluate(inst, tour, a.sigma)
        assert ev.feasible and ev.restored == a.restored
        start = np.maximum(1, np.floor(0.15 * inst.cap[tour] + 0.5)).astype(np.int64)
        if evaluate(inst, tour, start).feasible:
            assert a.restored >= mrels(inst, tour, start).restored


def test_infeasible_tour_has_no_allocation() -> None:
    inst = line_instance(5.0)  # sigma = 1 already needs ~22
    for method in ("pbilm", "pbil", "ils", "greedy", "exact"):
        rng = np.random.default_rng(0)
        alloc = allocate(inst, np.array([0, 1, 2]), method, HeuristicParams(), rng)
        assert not alloc.feasible
