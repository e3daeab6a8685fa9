"""Trips until done: feasible, complete, near the lower bound; greedy reduction; LPT makespan."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grassland import evaluate
from grassland.app import algorithms
from grassland.field.geo import parse_areas, project_site
from grassland.field.model import FieldModel
from grassland.field.profiles import PROFILES
from grassland.field.synthetic import random_site
from grassland.field.trips import (
    Trip,
    _fill_far_first,
    _Scorer,
    assign_lpt,
    plan_until_done,
    reduce_trips,
    trip_lower_bound,
)

T40 = PROFILES["agras-t40"]


def _model(seed: int, **kw: object) -> FieldModel:
    fc, base = random_site(seed, **kw)  # type: ignore[arg-type]
    return FieldModel(project_site(parse_areas(fc), base, T40.circle_radius_m), T40)


def _solver(name: str):  # type: ignore[no-untyped-def]
    def solve(inst, seed, time_limit):  # type: ignore[no-untyped-def]
        r = algorithms.run(name, inst, seed=seed, time_limit=time_limit)
        return r.tour, r.sigma

    return solve


def _one_area_model(distance_m: float, radius_m: float) -> FieldModel:
    """One round patch due east of the base."""
    lon0, lat0 = 116.0, 43.0
    dlon = distance_m / (111_320.0 * math.cos(math.radians(lat0)))
    fc = {
        "type": "Feature",
        "properties": {"degradation": 0.5, "radius_m": radius_m},
        "geometry": {"type": "Point", "coordinates": [lon0 + dlon, lat0]},
    }
    return FieldModel(project_site(parse_areas(fc), (lon0, lat0), 4.0), T40)


@pytest.mark.parametrize(("distance", "radius"), [(300.0, 60.0), (900.0, 45.0), (150.0, 25.0)])
def test_one_area_needs_exactly_its_share_of_single_trips(distance: float, radius: float) -> None:
    """Alone, an area is flown in trips of the most circles one battery can take there; the
    planner finds that count and the bound does not exceed it."""
    m = _one_area_model(distance, radius)
    cap = m.capacity(0)
    per_trip = _fill_far_first(m, [0], np.array([cap]), _Scorer(m))
    assert per_trip is not None
    need = math.ceil(cap / per_trip[0])
    res = plan_until_done(m, _solver("greedy"), "greedy")
    assert len(res.trips) == need
    assert res.bound.trips <= need
    assert sum(t.restored for t in res.trips) == cap


@pytest.mark.parametrize("seed", [1001, 1002, 1003])
def test_until_done_on_unseen_sites(seed: int) -> None:
    m = _model(seed)
    res = plan_until_done(m, _solver("coop-dp"), "coop-dp", seed=0)
    sc = _Scorer(m)
    restored = np.zeros(len(m.site.areas), dtype=np.int64)
    for trip in res.trips:
        ev = sc.evaluate(trip.members, trip.sigma)
        assert ev.feasible, ev.violations
        assert ev.total <= T40.usable_energy_j * (1 + 1e-9)
        assert m.kg(ev.loads[0]) <= T40.hopper_kg * (1 + 1e-9)  # type: ignore[operator]
        for i, s in zip(trip.members, trip.sigma, strict=True):
            restored[i] += s
    for i, a in enumerate(m.site.areas):
        assert restored[i] == (a.capacity if i in m.restorable else 0)
    assert res.bound.trips <= len(res.trips) <= res.bound.trips + 1


def test_until_done_is_deterministic() -> None:
    m = _model(1004)
    a = plan_until_done(m, _solver("coop-dp"), "coop-dp", seed=5)
    b = plan_until_done(m, _solver("coop-dp"), "coop-dp", seed=5)
    assert a.trips == b.trips


def test_lower_bound_counts_seed_and_energy() -> None:
    m = _model(1005)
    lb = trip_lower_bound(m)
    inst = m.instance(list(m.restorable), [m.capacity(i) for i in m.restorable], "all")
    seed = float((inst.q * inst.cap).sum()) * m.mass_unit_kg
    assert lb.by_seed == math.ceil(seed / m.seed_cap_kg)  # type: ignore[operator]
    work = float((inst.unit_energy * inst.cap).sum())
    assert lb.by_energy >= math.ceil(work / m.battery)  # at least the work alone
    assert lb.trips == max(lb.by_energy, lb.by_seed)


def test_reduction_merges_a_trip_that_fits_elsewhere() -> None:
    m = _one_area_model(120.0, 60.0)
    sc = _Scorer(m)
    cap = m.capacity(0)
    full = _fill_far_first(m, [0], np.array([cap]), sc)
    assert full is not None and full[0] > 12
    small = [Trip((0,), (5,), "t"), Trip((0,), (5,), "t"), Trip((0,), (full[0] - 10,), "t")]
    merged = reduce_trips(small, m)
    assert len(merged) == 1 and merged[0].restored == full[0]
    assert sc.feasible(merged[0].members, merged[0].sigma)


def test_lpt_assignment_and_makespan() -> None:
    owner, makespan = assign_lpt([5.0, 4.0, 3.0, 3.0, 2.0], 2)
    # 5 -> uav 1; 4 -> uav 2; 3 -> uav 2 (7); 3 -> uav 1 (8); 2 -> uav 2 (9)
    assert owner == [1, 2, 2, 1, 2] and makespan == 9.0
    owner, makespan = assign_lpt([5.0, 4.0, 3.0], 2, turnaround=1.0)
    # 5 -> 1; 4 -> 2; 3 -> uav 2 at 4 + 1 + 3 = 8 (uav 1 would end at 9)
    assert owner == [1, 2, 2] and makespan == 8.0
    assert assign_lpt([3.0, 2.0], 5) == ([1, 2], 3.0)


def test_every_trip_of_the_paper_profile_passes_the_evaluator() -> None:
    fc, base = random_site(1006)
    m = FieldModel(project_site(parse_areas(fc), base, 5.0), PROFILES["paper"])
    res = plan_until_done(m, _solver("greedy"), "greedy")
    for trip in res.trips:
        members = sorted(trip.members)
        inst = m.instance(members, [m.capacity(i) for i in members], "t")
        tour = np.array([members.index(i) for i in trip.members])
        assert evaluate(inst, tour, np.array(trip.sigma)).feasible
    assert sum(t.restored for t in res.trips) == sum(m.capacity(i) for i in m.restorable)


def test_the_multitrip_search_runs_on_a_plain_instance() -> None:
    """grassland.heuristics.multitrip needs no GIS: a core instance through InstanceSites."""
    from grassland.heuristics.multitrip import InstanceSites
    from grassland.heuristics.multitrip import plan_until_done as plain_plan

    from grassland import evaluate
    from grassland.core.instance import Instance

    m = _model(1005)
    full: Instance = m.instance(list(m.restorable), [m.capacity(i) for i in m.restorable], "p")
    sites = InstanceSites(full)
    assert sites.size == len(m.restorable)

    def solver(inst: Instance, seed: int, tl: float | None) -> tuple[None, None]:
        return None, None  # the constructions alone

    res = plain_plan(sites, solver, "none", restarts=2)
    done = [0] * sites.size
    for t in res.trips:
        members = sorted(t.members)
        inst = sites.instance(members, [sites.capacity(i) for i in members], "t")
        tour = np.array([members.index(i) for i in t.members], dtype=np.int64)
        assert evaluate(inst, tour, np.array(t.sigma, dtype=np.int64)).feasible
        for i, s in zip(t.members, t.sigma, strict=True):
            done[i] += s
    assert done == [sites.capacity(i) for i in range(sites.size)]
    assert len(res.trips) >= res.bound.trips
