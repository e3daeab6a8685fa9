"""The packing engine of the multi-trip search (issue 27): its energy is the evaluator's, every
plan it builds is feasible and complete, and it is deterministic by seed."""

from __future__ import annotations

import numpy as np
import pytest
from grassland.heuristics import multitrip as mt

from grassland import evaluate
from grassland.field.geo import parse_areas, project_site
from grassland.field.model import FieldModel
from grassland.field.profiles import PROFILES
from grassland.field.synthetic import random_site

T40 = PROFILES["agras-t40"]


def _model(seed: int, n: int | None = None, spread: tuple[float, float] = (100.0, 1500.0),
           radius: tuple[float, float] = (8.0, 20.0)) -> FieldModel:  # fmt: skip
    fc, base = random_site(seed, n=n, spread_m=spread, radius_m=radius)
    return FieldModel(project_site(parse_areas(fc), base, T40.circle_radius_m), T40)


def _core(model: FieldModel, eng: mt._Engine, order: np.ndarray, sig: np.ndarray):  # type: ignore[no-untyped-def]
    members = [eng.idx[int(a)] for a in order]
    key = sorted(members)
    inst = model.instance(key, [model.capacity(i) for i in key], "t")
    tour = np.array([key.index(i) for i in members], dtype=np.int64)
    return evaluate(inst, tour, np.asarray(sig, dtype=np.int64))


def _check_plan(model: FieldModel, eng: mt._Engine, plan: mt.Packed) -> None:
    done = np.zeros(eng.cap.size, dtype=np.int64)
    for order, sig in plan:
        ev = _core(model, eng, order, sig)
        assert ev.feasible, ev.violations
        assert ev.total <= model.battery  # inside the exact battery, not only its tolerance
        assert len(set(order.tolist())) == order.size
        np.add.at(done, order, sig)
    assert (done == eng.cap).all()


def test_trip_energy_is_the_evaluators() -> None:
    m = _model(7001, n=40)
    eng = mt._Engine(m)
    rng = np.random.default_rng(0)
    for _ in range(50):
        size = int(rng.integers(1, 9))
        order = rng.choice(eng.cap.size, size=size, replace=False).astype(np.int64)
        sig = np.array([int(rng.integers(1, eng.cap[a] + 1)) for a in order], dtype=np.int64)
        e, load = mt._trip_energy(eng.arr, order, sig, size)
        ev = _core(m, eng, order, sig)
        assert e == pytest.approx(ev.total, rel=1e-12)
        assert load == pytest.approx(ev.loads[0], rel=1e-12)


def test_add_takes_the_most_circles_that_fit() -> None:
    """A far area joined to a trip: the count added is the largest one the evaluator accepts."""
    m = _model(7002, n=30)
    eng = mt._Engine(m)
    far = int(np.argmax(eng.radius * (eng.cap > 3)))
    order = np.empty(2, dtype=np.int64)
    sig = np.empty(2, dtype=np.int64)
    to, ts = np.empty(3, dtype=np.int64), np.empty(3, dtype=np.int64)
    x = mt._add(eng.arr, order, sig, 0, far, int(eng.cap[far]), to, ts)
    assert x >= 1
    brute = max(
        s
        for s in range(1, int(eng.cap[far]) + 1)
        if _core(m, eng, np.array([far]), np.array([s])).feasible
    )
    assert x == brute


@pytest.mark.parametrize("mode", [0, 1])
def test_every_construction_is_feasible_and_complete(mode: int) -> None:
    m = _model(7003, n=60)
    eng = mt._Engine(m)
    seq = np.argsort(eng.bearing, kind="stable").astype(np.int64)
    plan = eng.build(eng.cap, mode, seq=seq if mode == 0 else None)
    _check_plan(m, eng, plan)


def test_reduce_and_rebuild_keep_the_plan_feasible_and_complete() -> None:
    m = _model(7004, n=50)
    eng = mt._Engine(m)
    rng = np.random.default_rng(3)
    plan = min(eng.sweeps(eng.cap, rng, 4), key=eng.key)
    plan = eng.reduce(plan, 1)
    _check_plan(m, eng, plan)
    for _ in range(10):
        group = mt._neighbours(eng, plan, int(rng.integers(len(plan))), min(3, len(plan)))
        new = eng.rebuild(plan, group, rng)
        if new is not None:
            assert eng.potential(new) < eng.potential(plan)
            plan = new
        _check_plan(m, eng, plan)


@pytest.mark.slow
def test_a_large_site_is_planned_complete_and_at_most_as_the_construction() -> None:
    """120 patches: every trip feasible, every circle sown once, never more trips than the
    best construction, never fewer than the bound; the same seed gives the same plan."""
    m = _model(7005, n=120)
    solver = lambda inst, seed, tl: (None, None)  # noqa: E731 - the packing alone
    res = mt.plan_until_done(m, solver, "none", seed=1)
    sc = mt._Scorer(m)
    done = {i: 0 for i in m.restorable}
    for t in res.trips:
        assert sc.feasible(t.members, t.sigma)
        for i, s in zip(t.members, t.sigma, strict=True):
            done[i] += s
    assert done == {i: m.capacity(i) for i in m.restorable}
    assert res.bound.trips <= len(res.trips) <= res.construction_trips
    again = mt.plan_until_done(m, solver, "none", seed=1)
    assert again.trips == res.trips


def test_the_spread_cap_counts_areas_on_opposite_sides() -> None:
    """Two small patches 1.6 km east and west of the base: their work fits one battery's radial
    room (the radial bound says 1 trip), but no trip can fly to both (6.4 km at the empty mass
    is more than the usable battery), so the bound says 2, which the planner flies."""
    lon0, lat0 = 116.0, 43.0
    dlon = 1600.0 / (111_320.0 * np.cos(np.radians(lat0)))
    fc = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"id": k + 1, "degradation": 0.5, "radius_m": 10.0},
                "geometry": {"type": "Point", "coordinates": [lon0 + sign * dlon, lat0]},
            }
            for k, sign in enumerate((1.0, -1.0))
        ],
    }
    m = FieldModel(project_site(parse_areas(fc), (lon0, lat0), 4.0), T40)
    idx = list(m.restorable)
    inst = m.instance(idx, [m.capacity(i) for i in idx], "two")
    assert inst.k * inst.mass**1.5 * 4 * 1600.0 > m.battery  # no trip reaches both
    d0 = inst.dist[0, 1:]
    work = inst.cap * (inst.unit_energy + inst.k * d0 * 1.5 * np.sqrt(inst.mass) * inst.q)
    radial_room = m.battery - inst.k * 2 * d0.max() * inst.mass**1.5
    assert work.sum() < radial_room  # the radial bound alone would allow one trip
    assert mt._anchor_work(inst, d0, work) == pytest.approx(work)  # each anchor: itself only
    assert mt.trip_lower_bound(m).trips == 2
    res = mt.plan_until_done(m, lambda i, s, t: (None, None), "none")
    assert len(res.trips) == 2


# --- the set-covering lower bound against brute force (issue 27) -----------------------------

import dataclasses  # noqa: E402
import itertools  # noqa: E402

import numba  # noqa: E402
from scipy.optimize import Bounds, LinearConstraint, milp  # noqa: E402


@numba.njit(cache=False)
def _least_energy(q, u, dist, mass, k, sig):  # type: ignore[no-untyped-def]
    """The least energy of a trip sowing ``sig`` (every order of its areas: Held-Karp, exact
    because the load after a set of stops is fixed by the set): the evaluator's formula."""
    n = sig.size
    full = 0
    for a in range(n):
        if sig[a] > 0:
            full |= 1 << a
    best = np.full((1 << n, n), np.inf)
    total = 0.0
    for a in range(n):
        total += q[a] * sig[a]
    for a in range(n):
        if sig[a] > 0:
            w = mass + total
            best[1 << a, a] = u[a] * sig[a] + k * dist[0, a + 1] * w * np.sqrt(w)
    for s in range(1, 1 << n):
        if s & full != s:
            continue
        left = total
        for a in range(n):
            if s >> a & 1:
                left -= q[a] * sig[a]
        w = mass + left
        for a in range(n):
            if not s >> a & 1 or best[s, a] == np.inf:
                continue
            for b in range(n):
                if sig[b] == 0 or s >> b & 1:
                    continue
                e = best[s, a] + u[b] * sig[b] + k * dist[a + 1, b + 1] * w * np.sqrt(w)
                if e < best[s | 1 << b, b]:
                    best[s | 1 << b, b] = e
    out = np.inf
    for a in range(n):
        e = best[full, a] + k * dist[a + 1, 0] * mass * np.sqrt(mass)
        if e < out:
            out = e
    return out


def _fewest_trips(inst) -> int:  # type: ignore[no-untyped-def]
    """The optimum: every feasible trip enumerated (all circle vectors, best order), then the
    fewest covering every circle (an exact integer program over that complete list)."""
    cap = np.asarray(inst.cap, dtype=np.int64)
    q, u = np.asarray(inst.q, float), np.asarray(inst.unit_energy, float)
    dist = np.asarray(inst.dist, float)
    hopper = np.inf if inst.seed_capacity is None else inst.seed_capacity
    cols = []
    for sig in itertools.product(*(range(c + 1) for c in cap)):
        s = np.array(sig, dtype=np.int64)
        if s.sum() == 0 or float(q @ s) > hopper:
            continue
        if _least_energy(q, u, dist, float(inst.mass), float(inst.k), s) <= inst.battery_capacity:
            cols.append(s)
    a = np.array(cols, dtype=float).T
    res = milp(np.ones(a.shape[1]), constraints=LinearConstraint(a, lb=cap, ub=np.inf),
               integrality=np.ones(a.shape[1]), bounds=Bounds(0, np.inf))  # fmt: skip
    assert res.status == 0
    return round(res.fun)


@pytest.mark.slow  # 4-12 s: numba compiles the brute force, 24 exact programs
def test_the_cover_bound_never_exceeds_the_optimum_on_tiny_sites() -> None:
    """5-8 patches, 1-3 circles each, batteries from roomy to tight: the fewest trips found by
    brute force is never below the set-covering bound, nor below the energy and seed bounds;
    it equals the optimum on most of them and is above the energy bound on some."""
    tight = above = cases = 0
    for seed in range(8):
        n = 5 + seed % 4
        fc, base = random_site(9100 + seed, n=n, spread_m=(100.0, 500.0), radius_m=(8.0, 14.0))
        for scale in (0.22, 0.3, 0.45):
            prof = dataclasses.replace(T40, battery_j=T40.battery_j * scale)
            m = FieldModel(project_site(parse_areas(fc), base, prof.circle_radius_m), prof)
            idx = list(m.restorable)
            rng = np.random.default_rng(seed)
            caps = [int(min(m.capacity(i), rng.integers(1, 4 if len(idx) <= 6 else 3)))
                    for i in idx]  # fmt: skip
            inst = m.instance(idx, caps, "tiny")
            d0 = inst.dist[0, 1:]
            if (inst.k * 2 * d0 * inst.mass**1.5 + inst.unit_energy
                    > inst.battery_capacity).any():  # fmt: skip
                continue  # an area out of reach: no plan to compare with
            opt = _fewest_trips(inst)
            cover = mt.cover_lower_bound(inst)
            remaining = np.zeros(m.size, dtype=np.int64)
            remaining[idx] = caps
            radial = mt.trip_lower_bound(m, remaining).trips
            assert cover <= opt, (seed, scale, cover, opt)
            assert radial <= opt, (seed, scale, radial, opt)
            cases += 1
            tight += cover == opt
            above += cover > radial
    # measured: 24 cases, optima 1-4, the cover bound = optimum on 20, above the other on 3
    assert cases >= 20
    assert tight >= cases // 2 and above >= 1, (tight, above, cases)


def test_the_cover_bound_sees_the_flight_between_directions() -> None:
    """A generated 50-patch site (benchmark family p50, site 0): the energy bound says 5 trips,
    the set-covering bound 6 (the packing flies 7), on the plain instance alone."""
    m = _model(50_000, n=50)
    idx = list(m.restorable)
    inst = m.instance(idx, [m.capacity(i) for i in idx], "p50")
    radial = mt.trip_lower_bound(m)
    cover = mt.cover_lower_bound(inst)
    assert cover >= radial.trips + 1, (cover, radial)
    res = mt.plan_until_done(m, lambda i, s, t: (None, None), "none")
    assert res.bound.by_cover == cover
    assert res.bound.trips <= len(res.trips)
