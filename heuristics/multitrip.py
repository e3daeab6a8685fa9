"""Multi-trip search: trips of one battery each until every area is restored; a lower bound;
several UAVs. Runs on any :class:`Sites` (a plain core instance through :class:`InstanceSites`,
or the field model of ``grassland field plan``); it imports only the core.

Method (``--until-done``), all in the core model's units and scored by the one evaluator:

1. **A sequence of single-trip solves, chosen by rollout.** While circles remain, candidates for
   the next trip are built around the remaining area farthest from the base (areas added by
   cheapest detour while the trip can still finish them; variants: the last one may stay partial,
   or not; a far area that needs several visits sows an even share). Each candidate's areas with
   their remaining circles as capacities are a normal core instance; the registry algorithm solves
   the first, distance tours with the greedy and a farthest-first allocation give the others.
   Every candidate is scored by the trips and energy a fast construction then needs for the rest
   (pilot method); the best is flown and its circles subtracted.
2. **Restarts** (only while above the lower bound): the construction again with the "farthest"
   order perturbed, seeded; the plan of fewest trips, then least energy, is kept.
3. **Greedy trip reduction.** Trips are tried for removal, fewest circles first: their circles
   move to other trips (first those already visiting the area, then by inserting the area where it
   costs least), unit counts by bisection on the evaluator's energy. Then groups of 2 and 3 trips
   are re-planned together and replaced if fewer trips suffice.
4. **Energy polish.** With the trips fixed, each trip's visiting order is re-optimised for energy
   with its sigma fixed (every order for up to 7 areas, 2-opt and relocation above).

:func:`trip_lower_bound` is the bound the trip count is measured against (docs/field.md).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from grassland.core import budget
from grassland.core.allocation import greedy_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import Evaluation, evaluate
from grassland.core.instance import Instance


class Sites(Protocol):
    """What the multi-trip search needs of a site: areas by index, each with a position and a
    capacity, and the core instance of any subset (remaining circles as capacities)."""

    @property
    def size(self) -> int: ...  # number of areas (indices 0 .. size - 1)

    @property
    def restorable(self) -> tuple[int, ...]: ...  # the indices to restore

    @property
    def battery(self) -> float: ...

    def capacity(self, i: int) -> int: ...

    def centre(self, i: int) -> tuple[float, float]: ...

    def label(self, i: int) -> str: ...  # "area 3 (sandy blowout)", for messages

    def instance(self, members: Sequence[int], caps: Sequence[int], name: str) -> Instance: ...


class InstanceSites:
    """A plain core :class:`~grassland.Instance` as :class:`Sites`: its restorable areas, their
    capacities and coordinates, its constants (no GIS involved)."""

    def __init__(self, inst: Instance) -> None:
        self.inst = inst
        self._areas = tuple(a for a in inst.areas if a.restorable and a.capacity > 0)

    @property
    def size(self) -> int:
        return len(self._areas)

    @property
    def restorable(self) -> tuple[int, ...]:
        return tuple(range(len(self._areas)))

    @property
    def battery(self) -> float:
        return float(self.inst.battery_capacity)

    def capacity(self, i: int) -> int:
        return int(self._areas[i].capacity)

    def centre(self, i: int) -> tuple[float, float]:
        a = self._areas[i]
        return (float(a.x) - self.inst.base[0], float(a.y) - self.inst.base[1])

    def label(self, i: int) -> str:
        return f"area {self._areas[i].id}"

    def instance(self, members: Sequence[int], caps: Sequence[int], name: str) -> Instance:
        areas = tuple(
            replace(self._areas[i], capacity=int(c)) for i, c in zip(members, caps, strict=True)
        )
        return replace(self.inst, name=name, areas=areas)


FieldModel = Sites  # the search was written for the field model; any Sites will do

Solver = Callable[[Instance, int, float | None], tuple[np.ndarray | None, np.ndarray | None]]
Progress = Callable[[str], None] | None


def _late(share: float = 1.0) -> bool:
    """Has the plan's deadline passed (:mod:`grassland.core.budget`)? Past it, the search keeps
    what it has: trips are built by the fast policy only, and the improvements are skipped.
    With ``share`` < 1: has that share of the time from the start of the plan passed (the
    rollout's own deadline, so the fast policy has time to finish the plan)?"""
    d = budget.deadline()
    if d is None:
        return False
    now = time.perf_counter()
    return now >= d if share >= 1.0 else now >= d - (1.0 - share) * (d - _START.get(d))


#: When each plan's deadline was set (its start), so :func:`_late` can take shares of it.
class _Starts:
    def __init__(self) -> None:
        self._start: dict[float, float] = {}

    def get(self, d: float) -> float:
        return self._start.setdefault(d, time.perf_counter())


_START = _Starts()
#: The share of the plan's time limit the pilot method (rollouts) may use; then the fast policy.
PILOT_SHARE = 0.5


@dataclass(frozen=True)
class Trip:
    """One flight from the base and back: areas (site indices) in visiting order and sigma."""

    members: tuple[int, ...]
    sigma: tuple[int, ...]
    source: str  # which method produced the plan: the algorithm name, or "construction"

    @property
    def restored(self) -> int:
        return int(sum(self.sigma))


@dataclass(frozen=True)
class LowerBound:
    """``trips >= max(by_seed, by_energy)``; the pieces are kept for the report."""

    by_energy: int
    by_seed: int

    @property
    def trips(self) -> int:
        return max(self.by_energy, self.by_seed, 1)


# --- scoring helpers ------------------------------------------------------------------------


class _Scorer:
    """Core instances of area subsets (capacities = full capacity) and their evaluations."""

    def __init__(self, model: FieldModel) -> None:
        self.model = model
        self._cache: dict[tuple[int, ...], Instance] = {}
        # the order in which areas count as "far": the distance from the base, perturbed by
        # the restarts of plan_until_done
        self.priority = np.array([float(np.hypot(*model.centre(i))) for i in range(model.size)])

    def instance(self, members: Sequence[int]) -> Instance:
        """The instance of the set ``members`` (areas in site order, whatever the order given)."""
        key = tuple(sorted(members))
        if key not in self._cache:
            caps = [self.model.capacity(i) for i in key]
            self._cache[key] = self.model.instance(key, caps, "trip")
        return self._cache[key]

    def evaluate(self, members: Sequence[int], sigma: Sequence[int]) -> Evaluation:
        """Evaluate ``members`` flown in the order given, with ``sigma`` aligned."""
        inst = self.instance(members)
        pos = {m: k for k, m in enumerate(sorted(members))}
        tour = np.array([pos[m] for m in members], dtype=np.int64)
        return evaluate(inst, tour, np.asarray(sigma, dtype=np.int64))

    def feasible(self, members: Sequence[int], sigma: Sequence[int]) -> bool:
        return self.evaluate(members, sigma).feasible


def _distance_tour(inst: Instance) -> np.ndarray:
    """Nearest-neighbour tour improved by 2-opt on distance (the construction's tour)."""
    n = inst.n
    left = list(range(n))
    tour: list[int] = []
    node = 0
    while left:
        nxt = min(left, key=lambda a: (inst.dist[node, a + 1], a))
        tour.append(nxt)
        left.remove(nxt)
        node = nxt + 1
    nodes = [0] + [a + 1 for a in tour] + [0]
    improved = True
    while improved:
        improved = False
        for i in range(1, len(nodes) - 2):
            for j in range(i + 1, len(nodes) - 1):
                a, b, c, d = nodes[i - 1], nodes[i], nodes[j], nodes[j + 1]
                delta = inst.dist[a, c] + inst.dist[b, d] - inst.dist[a, b] - inst.dist[c, d]
                if delta < -1e-9:
                    nodes[i : j + 1] = nodes[i : j + 1][::-1]
                    improved = True
    return np.array([v - 1 for v in nodes[1:-1]], dtype=np.int64)


def _construct_plan(
    model: FieldModel, members: Sequence[int], remaining: np.ndarray
) -> tuple[list[int], list[int]] | None:
    """Distance tour + greedy allocation (both directions) on ``members`` with caps = remaining."""
    inst = model.instance(members, [int(remaining[i]) for i in members], "trip")
    tour = _distance_tour(inst)
    best: tuple[int, float, np.ndarray, np.ndarray] | None = None
    for t in (tour, tour[::-1].copy()):
        alloc = greedy_allocation(inst, t)
        if alloc.sigma is None:
            continue
        if best is None or (alloc.restored, -alloc.energy) > (best[0], -best[1]):
            best = (alloc.restored, alloc.energy, t, alloc.sigma)
    if best is None:
        return None
    _, _, t, sigma = best
    return [members[int(a)] for a in t], [int(s) for s in sigma]


# --- the lower bound ------------------------------------------------------------------------


def trip_lower_bound(model: FieldModel, remaining: np.ndarray | None = None) -> LowerBound:
    """A lower bound on the number of trips that restore every remaining circle.

    - Seed: every trip takes off with at most the hopper, so ``trips >= ceil(seed / hopper)``.
    - Energy: a trip whose farthest area lies ``D`` from the base flies at least ``2 D`` at no less
      than the empty mass, ``f(D) = 2 k D M^1.5``, so at most ``E_max - f(D)`` is left for work.
      Each circle of area ``i`` needs its sowing and photo energy ``u_i`` plus the carriage of its
      seed over at least ``d_i`` (the flight power's extra for a load ``x`` is at least its tangent
      at zero, ``1.5 sqrt(M) x``). The work of area ``i`` can only be done by trips reaching at
      least ``d_i``. Relaxing circles to divisible work, the fewest such trips is found greedily:
      areas farthest first, a new trip opened at the level of the farthest area still unserved
      (the most room it can have) and filled before the next is opened. That count is the bound.
    """
    idx = list(model.restorable)
    rem = (
        np.array([model.capacity(i) for i in idx], dtype=float)
        if remaining is None
        else np.array([remaining[i] for i in idx], dtype=float)
    )
    inst = model.instance(idx, [model.capacity(i) for i in idx], "bound")
    d0 = inst.dist[0, 1:]
    u = inst.unit_energy + inst.k * d0 * 1.5 * math.sqrt(inst.mass) * inst.q
    work = rem * u
    f = inst.k * 2.0 * d0 * inst.mass**1.5
    trips, room = 0, 0.0
    tol = 1e-9 * inst.battery_capacity
    for a in np.argsort(-d0, kind="stable"):
        left = float(work[a])
        capacity = inst.battery_capacity - float(f[a])
        if capacity <= 0:
            raise InputError(
                f"area {inst.ids[a]} is out of reach: the round trip alone needs more than the "
                "usable battery"
            )
        while left > tol:
            if room <= tol:
                trips += 1
                room = capacity
            used = min(room, left)
            room -= used
            left -= used
    by_seed = 0
    if inst.seed_capacity is not None:
        by_seed = math.ceil(float((rem * inst.q).sum()) / inst.seed_capacity - 1e-9)
    return LowerBound(by_energy=trips, by_seed=by_seed)


# --- planning -------------------------------------------------------------------------------


def check_reachable(model: FieldModel) -> None:
    """Every restorable area must be worth one trip on its own: out and back with one circle."""
    sc = _Scorer(model)
    for i in model.restorable:
        ev = sc.evaluate([i], [1])
        if not ev.feasible:
            raise InputError(
                f"{model.label(i)} is out of reach of this UAV: one circle there and back "
                f"needs {ev.total / 1e6:.3g} MJ, the usable battery is {model.battery / 1e6:.3g} MJ"
            )


def _choose_members(
    model: FieldModel, remaining: np.ndarray, sc: _Scorer, finish_only: bool = False
) -> list[int]:
    """Farthest remaining area first, then cheapest-detour areas while the trip gains circles.

    With ``finish_only`` an area joins only if the trip can still finish every area it holds.
    """
    open_ = [i for i in model.restorable if remaining[i] > 0]
    xy = {i: np.array(model.centre(i)) for i in open_}
    start = max(open_, key=lambda i: (sc.priority[i], -i))
    members = [start]
    plan = _construct_plan(model, members, remaining)
    assert plan is not None  # reachable alone (check_reachable)
    restored = sum(plan[1])
    while restored == sum(int(remaining[i]) for i in members):
        order, _ = plan
        pts = np.array([np.zeros(2)] + [xy[i] for i in order] + [np.zeros(2)])
        rest = [c for c in open_ if c not in members]
        if not rest:
            break
        # cheapest insertion detour of every candidate at once (vectorised: large sites)
        cxy = np.array([xy[c] for c in rest])
        to = np.hypot(cxy[:, None, 0] - pts[None, :, 0], cxy[:, None, 1] - pts[None, :, 1])
        seg = np.hypot(*np.diff(pts, axis=0).T)
        detour = (to[:, :-1] + to[:, 1:] - seg[None, :]).min(axis=1)
        cands = [rest[k] for k in np.lexsort((np.array(rest), detour))]
        for c in cands[:8]:
            trial = _construct_plan(model, sorted(members + [c]), remaining)
            if trial is None or sum(trial[1]) <= restored:
                continue
            if finish_only and sum(trial[1]) < sum(int(remaining[i]) for i in members + [c]):
                continue
            members = sorted(members + [c])
            plan, restored = trial, sum(trial[1])
            break
        else:
            break
    return sorted(members)


def _fill_far_first(
    model: FieldModel, order: Sequence[int], remaining: np.ndarray, sc: _Scorer
) -> list[int] | None:
    """sigma for a fixed visiting order: 1 everywhere, then each area raised as far as it fits,
    the area farthest from the base first (so what is left over lies near the base)."""
    order = list(order)
    sigma = [1] * len(order)
    if not sc.feasible(order, sigma):
        return None
    for p in sorted(range(len(order)), key=lambda p: (-sc.priority[order[p]], order[p])):

        def ok(x: int, p: int = p) -> bool:
            s2 = list(sigma)
            s2[p] += x
            return sc.feasible(order, s2)

        sigma[p] += _max_extra(ok, int(remaining[order[p]]) - 1)
    return sigma


def _base_trip(model: FieldModel, remaining: np.ndarray, sc: _Scorer) -> Trip:
    """The rollout's fast policy: grown members, distance tour, farthest-first fill."""
    members = _choose_members(model, remaining, sc)
    plan = _construct_plan(model, members, remaining)
    assert plan is not None
    sigma = _fill_far_first(model, plan[0], remaining, sc)
    assert sigma is not None
    return Trip(tuple(plan[0]), tuple(sigma), "construction")


def _rollout(model: FieldModel, remaining: np.ndarray, sc: _Scorer) -> tuple[int, float]:
    """(trips, energy) the fast policy needs to restore everything in ``remaining``."""
    rem = remaining.copy()
    trips, energy = 0, 0.0
    while rem.sum() > 0:
        trip = _base_trip(model, rem, sc)
        for i, s in zip(trip.members, trip.sigma, strict=True):
            rem[i] -= s
        trips += 1
        energy += sc.evaluate(trip.members, trip.sigma).total
    return trips, energy


def _candidates(
    model: FieldModel,
    remaining: np.ndarray,
    solver: Solver | None,
    seed: int,
    time_limit: float | None,
    algorithm: str,
    sc: _Scorer,
) -> list[Trip]:
    """Feasible candidate plans for the next trip (the registry algorithm's first)."""
    out: list[Trip] = []
    variants = [(remaining, False), (remaining, True)]
    # a far area that needs several visits anyway: also try sowing an even share of it now, so the
    # last visit is not a long flight for a few circles
    start = max((i for i in model.restorable if remaining[i] > 0),
                key=lambda i: (sc.priority[i], -i))  # fmt: skip
    alone = _fill_far_first(model, [start], remaining, sc)
    if alone is not None and alone[0] < remaining[start]:
        visits = math.ceil(int(remaining[start]) / alone[0])
        limited = remaining.copy()
        limited[start] = math.ceil(int(remaining[start]) / visits)
        variants.append((limited, False))
    for k, (caps, finish_only) in enumerate(variants):
        members = _choose_members(model, caps, sc, finish_only=finish_only)
        tours: list[list[int]] = []
        if k == 0 and solver is not None:  # the registry algorithm on the trip's own instance
            inst = model.instance(members, [int(caps[i]) for i in members], "trip")
            tour, sigma = solver(inst, seed, time_limit)
            if tour is not None and sigma is not None and evaluate(inst, tour, sigma).feasible:
                order = [members[int(a)] for a in tour]
                out.append(Trip(tuple(order), tuple(int(x) for x in sigma), algorithm))
                tours.append(order)
        plan = _construct_plan(model, members, caps)
        if plan is not None:
            out.append(Trip(tuple(plan[0]), tuple(plan[1]), "construction"))
            tours.append(plan[0])
        for order in tours:
            sigma_ff = _fill_far_first(model, order, caps, sc)
            if sigma_ff is not None:
                out.append(Trip(tuple(order), tuple(sigma_ff), "farthest-first fill"))
    unique: dict[tuple[tuple[int, ...], tuple[int, ...]], Trip] = {}
    for t in out:
        if sc.feasible(t.members, t.sigma):
            unique.setdefault((t.members, t.sigma), t)
    return list(unique.values())


def _max_extra(feasible_with: Callable[[int], bool], limit: int) -> int:
    """Largest ``x`` in ``0..limit`` with ``feasible_with(x)`` (monotone), by bisection."""
    lo, hi = 0, limit
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if feasible_with(mid):
            lo = mid
        else:
            hi = mid - 1
    return lo


def _absorb(trips: list[Trip], victim: int, sc: _Scorer) -> list[Trip] | None:
    """Move every circle of ``trips[victim]`` into the other trips, or None if some cannot go."""
    others = [t for k, t in enumerate(trips) if k != victim]
    plans = [(list(t.members), list(t.sigma)) for t in others]
    for area, units in zip(trips[victim].members, trips[victim].sigma, strict=True):
        left = units
        # 1) trips already visiting the area, most spare energy first
        visiting = [k for k, (m, _) in enumerate(plans) if area in m]
        visiting.sort(key=lambda k: sc.evaluate(*plans[k]).total)
        for k in visiting:
            m, s = plans[k]
            pos = m.index(area)

            def ok(x: int, m: list[int] = m, s: list[int] = s, pos: int = pos) -> bool:
                s2 = list(s)
                s2[pos] += x
                return sc.feasible(m, s2)

            x = _max_extra(ok, left)
            s[pos] += x
            left -= x
            if left == 0:
                break
        # 2) insert the area into trips that do not visit it, cheapest energy first
        while left > 0:
            best: tuple[float, int, list[int], list[int]] | None = None
            for k, (m, s) in enumerate(plans):
                if area in m:
                    continue
                for pos in range(len(m) + 1):
                    m2, s2 = m[:pos] + [area] + m[pos:], s[:pos] + [1] + s[pos:]
                    ev = sc.evaluate(m2, s2)
                    if ev.feasible and (best is None or ev.total < best[0]):
                        best = (ev.total, k, m2, s2)
            if best is None:
                return None
            _, k, m2, s2 = best
            pos = m2.index(area)

            def ok2(x: int, m2: list[int] = m2, s2: list[int] = s2, pos: int = pos) -> bool:
                s3 = list(s2)
                s3[pos] += x
                return sc.feasible(m2, s3)

            x = _max_extra(ok2, left - 1)
            s2[pos] += x
            left -= 1 + x
            plans[k] = (m2, s2)
    return [
        Trip(
            tuple(m),
            tuple(s),
            t.source if (list(t.members), list(t.sigma)) == (m, s) else f"{t.source}+reduction",
        )  # fmt: skip
        for t, (m, s) in zip(others, plans, strict=True)
    ]


def reduce_trips(trips: list[Trip], model: FieldModel) -> list[Trip]:
    """Drop trips whose circles fit into the others (fewest circles tried first)."""
    sc = _Scorer(model)
    changed = True
    while changed and len(trips) > 1:
        changed = False
        for victim in sorted(range(len(trips)), key=lambda k: (trips[k].restored, k)):
            if _late():
                return trips
            merged = _absorb(trips, victim, sc)
            if merged is not None:
                trips = merged
                changed = True
                break
    return trips


def polish_order(trip: Trip, model: FieldModel, sc: _Scorer | None = None) -> Trip:
    """The least-energy visiting order for the trip's fixed sigma."""
    sc = sc or _Scorer(model)
    members, sigma = list(trip.members), list(trip.sigma)
    best_e = sc.evaluate(members, sigma).total
    n = len(members)
    if n <= 1:
        return trip
    if n <= 7:
        pairs = list(zip(members, sigma, strict=True))
        for perm in itertools.permutations(range(n)):
            m = [pairs[p][0] for p in perm]
            s = [pairs[p][1] for p in perm]
            e = sc.evaluate(m, s).total
            if e < best_e - 1e-9:
                members, sigma, best_e = m, s, e
    else:
        improved = True
        while improved:
            improved = False
            for i, j in itertools.combinations(range(n), 2):
                for m, s in (
                    (members[:i] + members[i : j + 1][::-1] + members[j + 1 :],
                     sigma[:i] + sigma[i : j + 1][::-1] + sigma[j + 1 :]),
                    (members[:i] + members[i + 1 : j + 1] + [members[i]] + members[j + 1 :],
                     sigma[:i] + sigma[i + 1 : j + 1] + [sigma[i]] + sigma[j + 1 :]),
                ):  # fmt: skip
                    e = sc.evaluate(m, s).total
                    if e < best_e - 1e-9:
                        members, sigma, best_e, improved = m, s, e, True
    if members == list(trip.members):
        return trip
    return Trip(tuple(members), tuple(sigma), trip.source)


def _sequence(
    model: FieldModel,
    remaining: np.ndarray,
    sc: _Scorer,
    solver: Solver | None,
    algorithm: str,
    seed: int,
    time_limit: float | None,
    progress: Progress = None,
) -> list[Trip]:
    """Trips one after another until ``remaining`` is sown; each picked by rollout (pilot method).

    Every candidate for the next trip is scored by the trips and energy that the fast policy
    (:func:`_base_trip`) then needs for the rest; the candidate of fewest trips, then least energy,
    is flown.
    """
    remaining = remaining.copy()
    trips: list[Trip] = []
    total = int(remaining.sum())
    while remaining.sum() > 0:
        best: tuple[tuple[int, float], Trip] | None = None
        if _late(PILOT_SHARE):  # past the rollout's deadline: the fast policy only
            trip = _base_trip(model, remaining, sc)
            best = ((0, 0.0), trip)
        for cand in (
            []
            if best is not None
            else _candidates(model, remaining, solver, seed + len(trips), time_limit, algorithm, sc)
        ):
            rem = remaining.copy()
            for i, x in zip(cand.members, cand.sigma, strict=True):
                rem[i] -= x
            if best is not None and _late(PILOT_SHARE):  # no time to roll the rest out
                break
            more, energy = _rollout(model, rem, sc)
            key = (1 + more, sc.evaluate(cand.members, cand.sigma).total + energy)
            if best is None or key < best[0]:
                best = (key, cand)
        if best is None:
            raise InputError("no feasible trip found")  # unreachable after check_reachable
        trip = best[1]
        for i, x in zip(trip.members, trip.sigma, strict=True):
            remaining[i] -= x
        assert (remaining >= 0).all()
        trips.append(trip)
        if progress is not None:
            left = int(remaining.sum())
            late = " (fast policy: time limit near)" if _late(PILOT_SHARE) else ""
            progress(
                f"trip {len(trips)}: {trip.restored} circles, {total - left} of {total} done{late}"
            )
    return trips


def _groups(trips: Sequence[Trip], size: int) -> list[tuple[int, ...]]:
    """Groups of ``size`` trips to rebuild, those holding the fewest circles first."""
    groups = list(itertools.combinations(range(len(trips)), size))
    if size >= 3 and len(groups) > 300:  # keep big plans affordable: groups with a smallest trip
        small = sorted(range(len(trips)), key=lambda k: (trips[k].restored, k))[:2]
        groups = [g for g in groups if set(g) & set(small)]
    return sorted(groups, key=lambda g: (sum(trips[k].restored for k in g), g))


def rebuild_groups(trips: list[Trip], model: FieldModel, sc: _Scorer) -> list[Trip]:
    """Large-neighbourhood step: re-plan the circles of 2 or 3 trips; keep it if fewer trips fly.

    Repeated until no group of 2 or 3 trips can be flown as fewer trips.
    """
    changed = True
    while changed and len(trips) > 1:
        changed = False
        for size in (2, 3):
            for group in _groups(trips, size):
                if _late():
                    return trips
                demand = np.zeros(model.size, dtype=np.int64)
                for k in group:
                    for i, x in zip(trips[k].members, trips[k].sigma, strict=True):
                        demand[i] += x
                if trip_lower_bound(model, demand).trips >= size:
                    continue  # the bound already says these cannot be fewer
                new = _sequence(model, demand, sc, None, "", 0, None)
                new = reduce_trips(new, model)
                if len(new) < size:
                    trips = [t for k, t in enumerate(trips) if k not in group] + [
                        Trip(t.members, t.sigma, "rebuilt") for t in new
                    ]
                    changed = True
                    break
            if changed:
                break
    return trips


@dataclass(frozen=True)
class MultiTripResult:
    trips: tuple[Trip, ...]
    bound: LowerBound
    construction_trips: int  # after step 1, before reduction
    runtime_s: float


#: Restarts of step 1 when the first plan is above the lower bound (counted, not timed).
RESTARTS = 16


def plan_until_done(
    model: FieldModel,
    solver: Solver,
    algorithm: str,
    seed: int = 0,
    time_limit: float | None = None,
    restarts: int = RESTARTS,
    progress: Progress = None,
) -> MultiTripResult:
    """Trips until every restorable area reaches its capacity (see the module docstring).

    The first construction uses the registry algorithm for its trips. While the plan is above
    the lower bound, up to ``restarts`` more constructions run with the "farthest" order of the
    areas perturbed (each distance times a factor drawn in [0.7, 1.3] from ``seed``); the plan of
    fewest trips, then least energy, is kept.
    """
    start = time.perf_counter()
    d = budget.deadline()
    if d is not None:
        _START.get(d)  # the plan's time starts now
    check_reachable(model)
    bound = trip_lower_bound(model)
    remaining = np.zeros(model.size, dtype=np.int64)
    for i in model.restorable:
        remaining[i] = model.capacity(i)
    sc = _Scorer(model)
    distance = sc.priority.copy()
    rng = np.random.default_rng(seed)
    best: tuple[tuple[int, float], list[Trip]] | None = None
    built = 0
    if progress is not None:
        progress(f"planning every trip: at least {bound.trips} (lower bound)")
    for r in range(restarts + 1):
        if r > 0 and _late():
            break
        sc.priority = distance if r == 0 else distance * rng.uniform(0.7, 1.3, distance.size)
        trips = _sequence(model, remaining, sc, solver if r == 0 else None, algorithm, seed,
                          time_limit, progress if r == 0 else None)  # fmt: skip
        if r == 0:
            built = len(trips)
        if len(trips) > bound.trips:
            trips = reduce_trips(trips, model)
        key = (len(trips), sum(sc.evaluate(t.members, t.sigma).total for t in trips))
        if best is None or key < best[0]:
            best = (key, trips)
        if progress is not None and r == 0:
            progress(f"first plan: {len(trips)} trips; improving")
        if len(best[1]) == bound.trips:
            break
    assert best is not None
    sc.priority = distance
    trips = best[1]
    if len(trips) > bound.trips and not _late():
        trips = rebuild_groups(trips, model, sc)
    trips = [t if _late() else polish_order(t, model, sc) for t in trips]
    return MultiTripResult(tuple(trips), bound, built, time.perf_counter() - start)


# --- several UAVs -----------------------------------------------------------------------------


def assign_lpt(
    durations: Sequence[float], machines: int, turnaround: float = 0.0
) -> tuple[list[int], float]:
    """Longest processing time first: each trip to the UAV that is free first.

    A UAV flying several trips waits ``turnaround`` seconds between two of them (battery swap,
    refill). Returns (the UAV of each trip, numbered from 1; the makespan in seconds).
    """
    if machines < 1:
        raise InputError(f"--uavs: must be >= 1, got {machines}")
    load = [0.0] * machines
    used = [0] * machines
    owner = [0] * len(durations)
    for t in sorted(range(len(durations)), key=lambda t: (-durations[t], t)):
        m = min(range(machines), key=lambda m: (load[m] + (turnaround if used[m] else 0.0), m))
        load[m] += (turnaround if used[m] else 0.0) + durations[t]
        used[m] += 1
        owner[t] = m + 1
    return owner, max(load)
