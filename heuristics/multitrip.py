"""Multi-trip search: trips of one battery each until every area is restored; a lower bound;
several UAVs. Runs on any :class:`Sites` (a plain core instance through :class:`InstanceSites`,
or the field model of ``grassland field plan``); it imports only the core.

Method (``--until-done``), all in the core model's units and scored by the one evaluator:

1. **The packing engine** (:func:`_pack`, numba kernels on the arrays of one instance of every
   restorable area): sweep-and-split constructions (areas by bearing from the base, each trip
   takes the next areas while they fit, the last in part) and grown ones (farthest open area
   first, then cheapest detour), each area joined where it costs least energy; trip removal by
   moving circles into the other trips; rebuilds of groups of neighbouring trips, kept when
   they fly fewer trips or gather spare energy into fewer trips at no more energy.
2. **The pilot method** (:func:`_pilot_plan`, sites of at most :data:`PILOT_MAX_AREAS` areas,
   kept if better): single-trip solves by the registry algorithm chosen by rollout, perturbed
   restarts, greedy reduction, re-planning of 2 and 3 trips, an energy polish of each order.
3. On small sites, the registry algorithm re-orders each packed trip where it saves energy.

:func:`trip_lower_bound` is the bound the trip count is measured against (docs/field.md).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numba
import numpy as np
from scipy.sparse import csc_array, hstack

from grassland.core import budget
from grassland.core.allocation import InstanceArrays, greedy_allocation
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
    """``trips >= max(by_seed, by_energy, by_cover)``; the pieces are kept for the report."""

    by_energy: int
    by_seed: int
    by_cover: int = 0  # the set-covering relaxation (:func:`cover_lower_bound`), 0 if not run

    @property
    def trips(self) -> int:
        return max(self.by_energy, self.by_seed, self.by_cover, 1)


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
    - Spread (issue 27): a trip's room is also capped by :func:`_anchor_work`, the most work a
      trip whose farthest area is ``p`` can do once the triangle through the base, ``p`` and
      each other area it serves is paid for; a trip reaching a level gets the best cap of any
      anchor at least that far. The cap never exceeds the radial room, so the count only grows.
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
    order = np.argsort(-d0, kind="stable")
    # the most work a trip reaching the level of order[j] can do: the best anchor at least as far
    best_work = np.maximum.accumulate(_anchor_work(inst, d0, work)[order])
    for j, a in enumerate(order):
        left = float(work[a])
        capacity = inst.battery_capacity - float(f[a])
        if capacity <= 0:
            raise InputError(
                f"area {inst.ids[a]} is out of reach: the round trip alone needs more than the "
                "usable battery"
            )
        capacity = min(capacity, float(best_work[j]))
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


def _anchor_work(inst: Instance, d0: np.ndarray, work: np.ndarray) -> np.ndarray:
    """The most work one trip whose farthest area is ``p`` can do, for every ``p``.

    Every other area ``v`` of the trip lies no farther (``d_v <= d_p``), and a closed tour
    through the base, ``p`` and ``v`` is at least the triangle's perimeter
    ``s(p, v) = d_p + d_v + |p v|``. So a trip whose areas all have ``s(p, v) <= s`` has at
    most ``E_max - k M^1.5 s`` left for work, and no more work than those areas hold: the trip
    does at most ``max_s min(work within s, E_max - k M^1.5 s)`` (at ``s = 2 d_p`` the energy
    term is the radial bound's own room).
    """
    n = d0.size
    out = np.zeros(n)
    per_metre = inst.k * inst.mass**1.5
    for p in range(n):
        near = np.flatnonzero(d0 <= d0[p])
        s = d0[p] + d0[near] + inst.dist[p + 1, near + 1]
        by = np.argsort(s, kind="stable")
        held = np.cumsum(work[near][by])
        room = inst.battery_capacity - per_metre * s[by]
        out[p] = max(0.0, float(np.minimum(held, room).max()))
    return out


@numba.njit(cache=True, inline="always")
def _knapsack_value(
    order: np.ndarray, weight: np.ndarray, room: float, s: np.ndarray, t: float, cap: np.ndarray,
    pi: np.ndarray,
) -> float:  # fmt: skip
    """The fractional knapsack of :func:`_price`: the areas ``v`` with ``s[v] <= t`` in
    ``order`` (best ``pi / weight`` first), up to ``cap[v]`` circles of ``weight[v]`` each into
    ``room``; returns the ``pi``-weight packed."""
    val = 0.0
    for j in range(order.size):
        v = order[j]
        if s[v] > t or room <= 0.0:
            continue
        x = min(cap[v], room / weight[v])
        val += x * pi[v]
        room -= x * weight[v]
    return val


@numba.njit(cache=True)
def _price(
    d0: np.ndarray, dist: np.ndarray, u: np.ndarray, q: np.ndarray, pi: np.ndarray,
    cap: np.ndarray, per_metre: float, battery: float, hopper: float, by_u: np.ndarray,
    by_q: np.ndarray, out_sig: np.ndarray, out_val: np.ndarray,
) -> float:  # fmt: skip
    """The most circles, weighted by ``pi``, that any one trip can sow, bounded from above
    (:func:`cover_lower_bound`): for every anchor ``p`` (the trip's farthest area) and every
    spread ``s`` (one of the triangles ``s(p, v)``), the better of two fractional knapsacks over
    the areas ``v`` with ``d_v <= d_p`` and ``s(p, v) <= s``: circles of weight ``u_v`` into
    the room ``battery - per_metre s``, and of weight ``q_v`` into the hopper. ``by_u``,
    ``by_q``: the areas by ``pi / u`` and ``pi / q``, best first. Row ``p`` of ``out_sig`` gets
    the energy knapsack's circles of ``p``'s best spread (scaled into the hopper), ``out_val``
    their weight: the columns the relaxation adds."""
    n = d0.size
    best = 0.0
    s = np.empty(n)
    for p in range(n):
        out_val[p] = 0.0
        for v in range(n):
            s[v] = d0[p] + d0[v] + dist[p + 1, v + 1] if d0[v] <= d0[p] else np.inf
        levels = np.sort(s)
        top, top_s, top_q = -1.0, 0.0, False
        for k in range(n):
            t = levels[k]
            if t == np.inf or battery - per_metre * t <= 0.0:
                break
            if k + 1 < n and levels[k + 1] == t:
                continue
            val_u = _knapsack_value(by_u, u, battery - per_metre * t, s, t, cap, pi)
            val_q = _knapsack_value(by_q, q, hopper, s, t, cap, pi) if hopper < np.inf else np.inf
            val = min(val_u, val_q)
            if val > top:
                top, top_s, top_q = val, t, val_q < val_u
        if top < 0.0:
            continue
        best = max(best, top)
        # the column of p's best spread: the binding knapsack's circles (the one of the lower
        # value), scaled into the other constraint
        energy_room = battery - per_metre * top_s
        order, weight = (by_q, q) if top_q else (by_u, u)
        room = hopper if top_q else energy_room
        seed = energy = 0.0
        for v in range(n):
            out_sig[p, v] = 0.0
        for j in range(n):
            v = order[j]
            if s[v] > top_s or room <= 0.0:
                continue
            x = min(cap[v], room / weight[v])
            out_sig[p, v] = x
            room -= x * weight[v]
            seed += x * q[v]
            energy += x * u[v]
        scale = 1.0
        if seed > hopper:
            scale = hopper / seed
        if energy * scale > energy_room:
            scale = energy_room / energy
        val = 0.0
        for v in range(n):
            out_sig[p, v] *= scale
            val += out_sig[p, v] * pi[v]
        out_val[p] = val
    return best


#: The column generation of :func:`cover_lower_bound`: at most this many rounds (a counted
#: budget, so the bound does not depend on the machine's load); seconds only under a time limit.
COVER_ROUNDS = 300


def cover_lower_bound(
    inst: Instance, trips: Sequence[tuple[np.ndarray, np.ndarray]] = (),
    seconds: float | None = None,
) -> int:  # fmt: skip
    """A lower bound on the trips that sow every circle of ``inst`` (its capacities), by the
    LP duality of set covering (docs/field.md, "Lower bound", *cover*).

    A plan is trips ``j`` with circles ``sigma_j`` and ``sum_j sigma_j >= cap``. For any
    weights ``pi >= 0`` on the circles of each area and any ``U`` at least ``pi . sigma_j``
    for every feasible trip, the plan has ``#trips >= (pi . cap) / U`` (sum the inequalities).
    ``U`` comes from :func:`_price`'s relaxation of a trip: with ``p`` its farthest area and
    ``s`` the largest triangle ``s(p, v) = d_p + d_v + |p v|`` over its areas, it flies at least
    ``s`` (a closed tour through the base, ``p`` and ``v``) at no less than the empty mass, each
    circle of ``v`` costs at least ``u_v`` (its work plus its seed carried over ``d_v`` at the
    power's tangent), within the battery and the hopper; a fractional knapsack bounds that.
    The weights are the duals of the covering LP over ``trips`` (feasible trips, compact area
    indices, e.g. the packing's) and over the relaxation's own best columns, added round after
    round (column generation) until none improves it, or :data:`COVER_ROUNDS` (or ``seconds``)
    run out: every round's ``(pi . cap) / U`` is valid, the best is kept."""

    n = inst.n
    cap = np.asarray(inst.cap, dtype=float)
    d0 = np.ascontiguousarray(inst.dist[0, 1:], dtype=float)
    dist = np.ascontiguousarray(inst.dist, dtype=float)
    q = np.ascontiguousarray(inst.q, dtype=float)
    u = np.ascontiguousarray(inst.unit_energy + inst.k * d0 * 1.5 * math.sqrt(inst.mass) * q)
    per_metre = float(inst.k * inst.mass**1.5)
    battery = float(inst.battery_capacity)
    hopper = math.inf if inst.seed_capacity is None else float(inst.seed_capacity)
    # deferred: 0.55 s, and only when the packing stays above the other bounds (HiGHS through
    # scipy: the heuristics' import contract keeps solver packages such as highspy out)
    from scipy.optimize import linprog

    mats: list[csc_array] = []

    def add(columns: Sequence[tuple[np.ndarray, np.ndarray]]) -> None:
        """Columns (rows, values) of the covering LP, each of cost 1 (a trip)."""
        if not columns:
            return
        rows = np.concatenate([r for r, _ in columns]).astype(np.int64)
        cols = np.concatenate([np.full(r.size, j) for j, (r, _) in enumerate(columns)])
        vals = np.concatenate([v for _, v in columns]).astype(float)
        mats.append(csc_array((vals, (rows, cols)), shape=(n, len(columns))))

    # one column per area, so the LP is always feasible: the most of its circles a trip to it
    # alone could sow in the relaxation; then the feasible trips given
    alone = np.minimum(cap, np.maximum(0.0, battery - 2.0 * per_metre * d0) / u)
    if hopper < math.inf:
        alone = np.minimum(alone, hopper / q)
    add([(np.array([v]), np.array([alone[v]])) for v in range(n) if alone[v] > 0.0])
    add([(np.asarray(o), np.asarray(s, dtype=float)) for o, s in trips])
    out_sig = np.zeros((n, n))
    out_val = np.zeros(n)
    pi = 1.0 / np.maximum(cap, 1.0)
    best = 0.0
    start = time.perf_counter()
    for rnd in range(COVER_ROUNDS):
        by_u = np.argsort(-pi / u, kind="stable")
        by_q = np.argsort(-pi / q, kind="stable")
        top = _price(d0, dist, u, q, pi, cap, per_metre, battery, hopper, by_u, by_q,
                     out_sig, out_val)  # fmt: skip
        if top <= 0.0:
            break
        if rnd > 0:
            best = max(best, float(pi @ cap) / top)
        new = out_sig[out_val > (1.0 + 1e-7 if rnd > 0 else -1.0)]
        late = seconds is not None and time.perf_counter() - start > seconds
        if rnd > 0 and (new.shape[0] == 0 or late):
            break
        add([(np.flatnonzero(c > 0.0), c[c > 0.0]) for c in new if (c > 0.0).any()])
        a = hstack(mats).tocsc()
        res = linprog(np.ones(a.shape[1]), A_ub=-a, b_ub=-cap, bounds=(0, None),
                      method="highs")  # fmt: skip
        if res.status != 0:  # pragma: no cover - the singleton columns keep it feasible
            break
        pi = np.maximum(0.0, -np.asarray(res.ineqlin.marginals, dtype=float))
        # the LP over the columns so far is at least the relaxation's optimum, which is at least
        # every bound to come: once their ceilings meet, no round can raise the bound
        if rnd > 0 and math.ceil(best - 1e-6) >= math.ceil(float(res.fun) - 1e-6):
            break
    # the duals are a floating-point LP's: the bound is rounded up only past 1e-6
    return math.ceil(best - 1e-6)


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


def _pilot_plan(
    model: FieldModel,
    solver: Solver,
    algorithm: str,
    seed: int,
    time_limit: float | None,
    restarts: int,
    bound: LowerBound,
    sc: _Scorer,
) -> list[Trip]:
    """Steps 1-3 of the pilot method (rollouts, restarts, reduction, group rebuilds): a trip
    better than the packing on some small sites, far too slow on large ones."""
    remaining = np.zeros(model.size, dtype=np.int64)
    for i in model.restorable:
        remaining[i] = model.capacity(i)
    distance = sc.priority.copy()
    rng = np.random.default_rng(seed)
    best: tuple[tuple[int, float], list[Trip]] | None = None
    for r in range(restarts + 1):
        if r > 0 and _late():
            break
        sc.priority = distance if r == 0 else distance * rng.uniform(0.7, 1.3, distance.size)
        trips = _sequence(model, remaining, sc, solver if r == 0 else None, algorithm, seed,
                          time_limit)  # fmt: skip
        if len(trips) > bound.trips:
            trips = reduce_trips(trips, model)
        key = (len(trips), sum(sc.evaluate(t.members, t.sigma).total for t in trips))
        if best is None or key < best[0]:
            best = (key, trips)
        if len(best[1]) == bound.trips:
            break
    assert best is not None
    sc.priority = distance
    trips = best[1]
    if len(trips) > bound.trips and not _late():
        trips = rebuild_groups(trips, model, sc)
    return [t if _late() else polish_order(t, model, sc) for t in trips]


#: Sites of at most this many restorable areas also run the pilot method (:func:`_pilot_plan`)
#: and keep it when it flies fewer trips (or as many with less energy) than the packing.
PILOT_MAX_AREAS = 30


def _by_solver(
    trip: Trip, model: FieldModel, solver: Solver, algorithm: str, seed: int,
    time_limit: float | None, sc: _Scorer,
) -> Trip:  # fmt: skip
    """The registry algorithm on the trip's own instance (capacities = the trip's sigma): its
    plan replaces the trip's order when it sows every circle of the trip with less energy."""
    members = sorted(trip.members)
    caps = dict(zip(trip.members, trip.sigma, strict=True))
    inst = model.instance(members, [caps[i] for i in members], "trip")
    tour, sigma = solver(inst, seed, time_limit)
    if tour is None or sigma is None:
        return trip
    ev = evaluate(inst, tour, sigma)
    if not ev.feasible or ev.restored < trip.restored:
        return trip
    if ev.total >= sc.evaluate(trip.members, trip.sigma).total - 1e-9 * ev.total:
        return trip
    order = tuple(members[int(a)] for a in tour)
    return Trip(order, tuple(int(x) for x in sigma), algorithm)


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

    The packing (:func:`_pack`: sweep-and-split and grown constructions, reduction, rebuilds of
    neighbouring trips) plans the whole site; on sites of at most :data:`PILOT_MAX_AREAS` areas
    the pilot method (with ``restarts`` perturbed restarts) runs too and the better plan is kept;
    then the registry algorithm re-orders each trip where it saves energy. Every trip is
    re-scored by the core evaluator.
    """
    start = time.perf_counter()
    d = budget.deadline()
    if d is not None:
        _START.get(d)  # the plan's time starts now
    check_reachable(model)
    bound = trip_lower_bound(model)
    if progress is not None:
        progress(f"planning every trip: at least {bound.trips} (lower bound)")
    sc = _Scorer(model)
    packed, eng, built = _pack(model, bound.trips, seed, progress)
    if len(packed) > bound.trips and not _late():
        left = budget.time_left()
        cover = cover_lower_bound(
            eng.instance, list(eng.pool.values()),
            None if left is None else 0.25 * left,
        )  # fmt: skip
        bound = replace(bound, by_cover=cover)
        if progress is not None and cover > max(bound.by_energy, bound.by_seed):
            progress(f"lower bound raised to {bound.trips} by set covering")
    trips = [
        Trip(tuple(eng.idx[int(a)] for a in o), tuple(int(x) for x in s), "packing")
        for o, s in packed
    ]

    def key(plan: list[Trip]) -> tuple[int, float]:
        return len(plan), sum(sc.evaluate(t.members, t.sigma).total for t in plan)

    if len(model.restorable) <= PILOT_MAX_AREAS and len(trips) > bound.trips and not _late():
        pilot = _pilot_plan(model, solver, algorithm, seed, time_limit, restarts, bound, sc)
        if key(pilot) < key(trips):
            trips = pilot
    if len(model.restorable) <= PILOT_MAX_AREAS:  # on large sites it never saved energy
        trips = [
            t if _late() or t.source != "packing"
            else _by_solver(t, model, solver, algorithm, seed + k, time_limit, sc)
            for k, t in enumerate(trips)
        ]  # fmt: skip
    for t in trips:  # the one evaluator has the last word
        ev = sc.evaluate(t.members, t.sigma)
        if not ev.feasible:  # pragma: no cover - the engine works inside the exact battery
            raise AssertionError(f"internal error: a planned trip is infeasible: {ev.violations}")
    if progress is not None:
        progress(f"plan: {len(trips)} trips (lower bound {bound.trips})")
    return MultiTripResult(tuple(trips), bound, built, time.perf_counter() - start)


# --- the packing engine: numba kernels of the whole multi-trip plan (issue 27) ---------------
#
# Large sites (hundreds of areas) cannot afford a core ``Instance`` per candidate trip. The
# engine works on the full instance's arrays (:class:`~grassland.core.allocation.InstanceArrays`
# of every restorable area, the battery and the hopper exactly, without the evaluator's 1e-9
# tolerance, so every plan it accepts passes the evaluator), and scores a trip with
# :func:`_trip_energy`, the evaluator's formula. Areas are "compact" indices 0 .. R - 1 (the
# restorable areas in site order); a trip is ``order`` (compact indices) and ``sig`` aligned.


@numba.njit(cache=True)
def _trip_energy(
    arr: InstanceArrays, order: np.ndarray, sig: np.ndarray, n: int
) -> tuple[float, float]:
    """(energy, take-off seed) of the first ``n`` stops of ``order`` with ``sig``: the formula of
    :func:`grassland.core.evaluator.evaluate` (load falls at each stop, the leg home is empty)."""
    load = 0.0
    for t in range(n):
        load += arr.q[order[t]] * sig[t]
    takeoff = load
    e = 0.0
    prev = 0
    for t in range(n):
        a = order[t]
        w = arr.mass + load
        e += arr.u[a] * sig[t] + arr.k * arr.dist[prev, a + 1] * w * np.sqrt(w)
        load -= arr.q[a] * sig[t]
        prev = a + 1
    m = arr.mass
    return e + arr.k * arr.dist[prev, 0] * m * np.sqrt(m), takeoff


@numba.njit(cache=True)
def _fits(arr: InstanceArrays, order: np.ndarray, sig: np.ndarray, n: int) -> bool:
    e, load = _trip_energy(arr, order, sig, n)
    return e <= arr.limit and load <= arr.seed_cap


@numba.njit(cache=True)
def _inserted(order: np.ndarray, sig: np.ndarray, n: int, pos: int, a: int, x: int,
              to: np.ndarray, ts: np.ndarray) -> None:  # fmt: skip
    """``to``, ``ts`` = the trip with area ``a`` (``x`` circles) inserted before stop ``pos``."""
    for t in range(pos):
        to[t] = order[t]
        ts[t] = sig[t]
    to[pos] = a
    ts[pos] = x
    for t in range(pos, n):
        to[t + 1] = order[t]
        ts[t + 1] = sig[t]


@numba.njit(cache=True)
def _improve_order(arr: InstanceArrays, order: np.ndarray, sig: np.ndarray, n: int) -> float:
    """Least-energy visiting order by 2-opt (segment reversal) and relocation of one stop, first
    improvement, sigma fixed; the trip is changed in place. Returns its energy."""
    best, _ = _trip_energy(arr, order, sig, n)
    to = np.empty(n, dtype=np.int64)
    ts = np.empty(n, dtype=np.int64)
    improved = True
    while improved:
        improved = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                for move in range(2):
                    for t in range(n):
                        to[t] = order[t]
                        ts[t] = sig[t]
                    if move == 0:  # reverse i..j
                        for t in range(j - i + 1):
                            to[i + t] = order[j - t]
                            ts[i + t] = sig[j - t]
                    else:  # stop i moved to after stop j
                        for t in range(i, j):
                            to[t] = order[t + 1]
                            ts[t] = sig[t + 1]
                        to[j] = order[i]
                        ts[j] = sig[i]
                    e, _ = _trip_energy(arr, to, ts, n)
                    if e < best - 1e-9 * abs(best):
                        best = e
                        for t in range(n):
                            order[t] = to[t]
                            sig[t] = ts[t]
                        improved = True
    return best


@numba.njit(cache=True)
def _add(arr: InstanceArrays, order: np.ndarray, sig: np.ndarray, n: int, a: int, r: int,
         to: np.ndarray, ts: np.ndarray) -> int:  # fmt: skip
    """Insert area ``a`` into the trip where it costs least: all ``r`` circles if they fit, else
    the most that fit (bisection on the count). Returns the circles added (0: not even one);
    the trip (``order``, ``sig``, now ``n + 1`` stops) is changed only when it is not 0."""
    best_pos, best_e = -1, np.inf
    for pos in range(n + 1):
        _inserted(order, sig, n, pos, a, r, to, ts)
        e, load = _trip_energy(arr, to, ts, n + 1)
        if e <= arr.limit and load <= arr.seed_cap and e < best_e:
            best_pos, best_e = pos, e
    x = r
    if best_pos < 0:  # not all of it: the most circles at the position cheapest for one
        for pos in range(n + 1):
            _inserted(order, sig, n, pos, a, 1, to, ts)
            e, load = _trip_energy(arr, to, ts, n + 1)
            if e <= arr.limit and load <= arr.seed_cap and e < best_e:
                best_pos, best_e = pos, e
        if best_pos < 0:
            return 0
        lo, hi = 1, r - 1
        while lo < hi:
            mid = (lo + hi + 1) // 2
            _inserted(order, sig, n, best_pos, a, mid, to, ts)
            if _fits(arr, to, ts, n + 1):
                lo = mid
            else:
                hi = mid - 1
        x = lo
    _inserted(order, sig, n, best_pos, a, x, to, ts)
    for t in range(n + 1):
        order[t] = to[t]
        sig[t] = ts[t]
    return x


@numba.njit(cache=True)
def _build(arr: InstanceArrays, rem0: np.ndarray, mode: int, seq: np.ndarray, prio: np.ndarray,
           out_m: np.ndarray, out_s: np.ndarray, starts: np.ndarray) -> int:  # fmt: skip
    """Trips until ``rem0`` is sown; returns their count (-1: an area one trip cannot reach).

    ``mode`` 0 (*sweep and split*): the areas in the order ``seq`` (e.g. by bearing from the base),
    each trip takes the next areas while they fit, the last one possibly in part (its rest opens
    the next trip). ``mode`` 1 (*grow*): each trip starts at the open area of highest ``prio`` and
    adds, cheapest distance detour first, the open areas that still fit (the last in part). In
    both, an area joins where it costs least energy, and before a trip is closed its order is
    improved once and the join retried. Trip ``t`` is ``out_m[starts[t]:starts[t + 1]]`` with
    sigma ``out_s[...]``.
    """
    r_n = rem0.shape[0]
    rem = rem0.copy()
    left = 0
    for i in range(r_n):
        left += rem[i]
    order = np.empty(r_n + 1, dtype=np.int64)
    sig = np.empty(r_n + 1, dtype=np.int64)
    to = np.empty(r_n + 2, dtype=np.int64)
    ts = np.empty(r_n + 2, dtype=np.int64)
    in_trip = np.zeros(r_n, dtype=np.bool_)
    trips = 0
    w = 0
    starts[0] = 0
    p = 0  # mode 0: the position in seq
    while left > 0:
        n = 0
        polished = False
        while True:  # grow one trip
            a = -1
            if mode == 0:
                while p < seq.shape[0] and rem[seq[p]] == 0:
                    p += 1
                if p < seq.shape[0]:
                    a = seq[p]
            elif n == 0:
                best = -np.inf
                for i in range(r_n):
                    if rem[i] > 0 and prio[i] > best:
                        best, a = prio[i], i
            else:
                best = np.inf
                for i in range(r_n):
                    if rem[i] == 0 or in_trip[i]:
                        continue
                    dmin = np.inf
                    prev = 0
                    for t in range(n + 1):
                        nxt = 0 if t == n else order[t] + 1
                        dd = arr.dist[prev, i + 1] + arr.dist[i + 1, nxt] - arr.dist[prev, nxt]
                        if dd < dmin:
                            dmin = dd
                        prev = nxt
                    if dmin < best:
                        best, a = dmin, i
            if a < 0:
                break
            x = _add(arr, order, sig, n, a, rem[a], to, ts)
            if x == 0 and n > 0 and not polished:
                _improve_order(arr, order, sig, n)
                polished = True
                x = _add(arr, order, sig, n, a, rem[a], to, ts)
            if x == 0:
                if n == 0:
                    return -1
                break
            n += 1
            in_trip[a] = True
            full = x == rem[a]
            rem[a] -= x
            left -= x
            if not full:
                break
        _improve_order(arr, order, sig, n)
        for t in range(n):
            out_m[w] = order[t]
            out_s[w] = sig[t]
            in_trip[order[t]] = False
            w += 1
        trips += 1
        starts[trips] = w
    return trips


Packed = list[tuple[np.ndarray, np.ndarray]]  # trips as (order, sigma), compact area indices


class _Engine:
    """The arrays of every restorable area of a site, and the constructions and moves on them."""

    def __init__(self, model: FieldModel) -> None:
        self.idx = tuple(int(i) for i in model.restorable)
        caps = [model.capacity(i) for i in self.idx]
        inst = model.instance(list(self.idx), caps, "packing")
        self.instance = inst
        self.arr = InstanceArrays(
            np.ascontiguousarray(inst.q, dtype=float),
            np.ascontiguousarray(inst.unit_energy, dtype=float),
            np.ascontiguousarray(inst.cap, dtype=np.int64),
            np.ascontiguousarray(inst.dist, dtype=float),
            float(inst.mass),
            float(inst.k),
            float(inst.battery_capacity),  # exact: the evaluator allows 1e-9 more
            math.inf if inst.seed_capacity is None else float(inst.seed_capacity),
        )
        xy = np.array([model.centre(i) for i in self.idx], dtype=float).reshape(-1, 2)
        self.bearing = np.arctan2(xy[:, 1], xy[:, 0])
        self.radius = np.ascontiguousarray(inst.dist[0, 1:])
        self.cap = np.array(caps, dtype=np.int64)
        self.builds = 0  # kernel calls, for the statistics
        # every distinct feasible trip seen (key: its areas and circles): the first columns
        # of the covering bound (:func:`cover_lower_bound`)
        self.pool: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def remember(self, plan: Packed) -> None:
        """Add the trips of ``plan`` to the pool (each fits the battery and the hopper)."""
        for o, s in plan:
            if len(self.pool) >= POOL_MAX:
                return
            by = np.argsort(o, kind="stable")
            key = np.concatenate((o[by], s[by])).tobytes()
            if key not in self.pool:
                self.pool[key] = (o.copy(), s.copy())

    def build(self, rem: np.ndarray, mode: int, seq: np.ndarray | None = None,
              prio: np.ndarray | None = None) -> Packed:  # fmt: skip
        """:func:`_build` on the circles ``rem`` (compact indices)."""
        r = self.cap.size
        size = r + int(rem.sum()) + 1
        out_m = np.empty(size, dtype=np.int64)
        out_s = np.empty(size, dtype=np.int64)
        starts = np.empty(size + 1, dtype=np.int64)
        seq_ = np.zeros(0, dtype=np.int64) if seq is None else np.ascontiguousarray(seq, np.int64)
        prio_ = self.radius if prio is None else np.ascontiguousarray(prio, dtype=float)
        trips = _build(self.arr, np.ascontiguousarray(rem, dtype=np.int64), mode, seq_, prio_,
                       out_m, out_s, starts)  # fmt: skip
        self.builds += 1
        if trips < 0:
            raise InputError("no feasible trip found")  # unreachable after check_reachable
        plan = [
            (out_m[starts[t] : starts[t + 1]].copy(), out_s[starts[t] : starts[t + 1]].copy())
            for t in range(trips)
        ]
        self.remember(plan)
        return plan

    def energy(self, trip: tuple[np.ndarray, np.ndarray]) -> float:
        return float(_trip_energy(self.arr, trip[0], trip[1], trip[0].size)[0])

    def fits(self, order: np.ndarray, sig: np.ndarray) -> bool:
        return bool(_fits(self.arr, order, sig, order.size))

    def key(self, plan: Packed) -> tuple[int, float]:
        """Fewest trips, then least energy."""
        return len(plan), sum(self.energy(t) for t in plan)

    def potential(self, plan: Packed) -> tuple[int, float]:
        """Fewest trips, then least energy minus ``SLACK_WEIGHT`` times the sum of the squared
        spare energies over the battery: of two plans of equal energy, the one whose spare
        energy sits in fewer trips is preferred, as it is nearer to emptying one."""
        e = np.array([self.energy(t) for t in plan])
        spare = self.arr.limit - e
        return len(plan), float(e.sum() - SLACK_WEIGHT * (spare**2).sum() / self.arr.limit)

    def sweeps(self, rem: np.ndarray, rng: np.random.Generator, count: int) -> list[Packed]:
        """Sweep-and-split plans: the open areas by bearing from the base, ``count`` starting
        bearings (evenly spread, the first at the widest gap between two areas), both ways."""
        open_ = np.flatnonzero(rem > 0)
        seq = open_[np.argsort(self.bearing[open_], kind="stable")]
        if seq.size == 0:
            return []
        ang = self.bearing[seq]
        gaps = np.diff(np.concatenate((ang, [ang[0] + 2 * math.pi])))
        first = (int(np.argmax(gaps)) + 1) % seq.size
        shifts = {first} | {
            (first + int(s)) % seq.size
            for s in np.linspace(0, seq.size, num=min(count, seq.size), endpoint=False)
        }
        out = []
        for s in sorted(shifts):
            rolled = np.roll(seq, -s)
            out.append(self.build(rem, 0, seq=rolled))
            out.append(self.build(rem, 0, seq=rolled[::-1].copy()))
        return out

    def grows(self, rem: np.ndarray, rng: np.random.Generator, count: int) -> list[Packed]:
        """Grown plans: farthest open area first (then ``count - 1`` with the distances each
        times a factor drawn in [0.7, 1.3])."""
        out = [self.build(rem, 1)]
        for _ in range(count - 1):
            out.append(
                self.build(rem, 1, prio=self.radius * rng.uniform(0.7, 1.3, self.radius.size))
            )
        return out

    def absorb(self, plan: Packed, victim: int) -> Packed | None:
        """Every circle of ``plan[victim]`` moved into the other trips, or None."""
        others = [(o.copy(), s.copy()) for k, (o, s) in enumerate(plan) if k != victim]
        for a, units in zip(*plan[victim], strict=True):
            a, left = int(a), int(units)
            # trips already visiting the area, as many circles each as fit
            for o, s in others:
                if left == 0:
                    break
                hit = np.flatnonzero(o == a)
                if hit.size == 0:
                    continue
                p = int(hit[0])
                lo, hi = 0, left
                while lo < hi:
                    mid = (lo + hi + 1) // 2
                    s[p] += mid
                    ok = self.fits(o, s)
                    s[p] -= mid
                    if ok:
                        lo = mid
                    else:
                        hi = mid - 1
                s[p] += lo
                left -= lo
            # then the area inserted where the most circles fit (least energy on ties)
            while left > 0:
                best: tuple[int, float, int, np.ndarray, np.ndarray] | None = None
                for k, (o, s) in enumerate(others):
                    if (o == a).any():
                        continue
                    o2 = np.empty(o.size + 1, dtype=np.int64)
                    s2 = np.empty(o.size + 1, dtype=np.int64)
                    o2[: o.size], s2[: o.size] = o, s
                    to = np.empty(o.size + 2, dtype=np.int64)
                    ts = np.empty(o.size + 2, dtype=np.int64)
                    x = int(_add(self.arr, o2, s2, o.size, a, left, to, ts))
                    if x == 0:
                        continue
                    e = self.energy((o2, s2))
                    if best is None or (x, -e) > (best[0], -best[1]):
                        best = (x, e, k, o2, s2)
                if best is None:
                    return None
                x, _, k, o2, s2 = best
                _improve_order(self.arr, o2, s2, o2.size)
                others[k] = (o2, s2)
                left -= x
        return others

    def reduce(self, plan: Packed, floor: int) -> Packed:
        """Drop trips whose circles fit into the others, fewest circles first, down to ``floor``."""
        changed = True
        while changed and len(plan) > floor:
            changed = False
            for victim in sorted(range(len(plan)), key=lambda k: (int(plan[k][1].sum()), k)):
                if _late():
                    return plan
                merged = self.absorb(plan, victim)
                if merged is not None:
                    plan, changed = merged, True
                    break
        return plan

    def rebuild(
        self, plan: Packed, group: Sequence[int], rng: np.random.Generator
    ) -> Packed | None:
        """The circles of the trips ``group`` planned again (sweeps and grows on them alone);
        the plan with that group replaced if it flies fewer trips or, as many, less energy."""
        rem = np.zeros(self.cap.size, dtype=np.int64)
        for k in group:
            np.add.at(rem, plan[k][0], plan[k][1])
        old = self.potential([plan[k] for k in group])
        best: tuple[tuple[int, float], Packed] | None = None
        for cand in self.sweeps(rem, rng, 4) + self.grows(rem, rng, 3):
            key = self.potential(cand)
            if best is None or key < best[0]:
                best = (key, cand)
        assert best is not None
        if best[0][0] >= len(group):  # no fewer trips yet: can the last ones be absorbed?
            reduced = self.reduce(best[1], 1)
            best = (self.potential(reduced), reduced)
        if best[0][0] < old[0] or (
            best[0][0] == old[0] and best[0][1] < old[1] - 1e-9 * self.arr.limit
        ):
            return [t for k, t in enumerate(plan) if k not in group] + best[1]
        return None


#: The packing's counted budget (a time limit stops it sooner): at most this many rebuilds of
#: neighbouring trips, and it stops after ``PACK_STALL`` in a row that saved no trip.
PACK_REBUILDS = 400
PACK_STALL = 120
#: The weight of concentrated spare energy in the rebuilds' acceptance (:meth:`_Engine.potential`).
SLACK_WEIGHT = 1.0
#: The largest group of neighbouring trips a rebuild re-plans together.
GROUP_MAX = 5


def _trip_bearing(eng: _Engine, trip: tuple[np.ndarray, np.ndarray]) -> float:
    w = trip[1].astype(float)
    b = eng.bearing[trip[0]]
    return float(np.arctan2((w * np.sin(b)).sum(), (w * np.cos(b)).sum()))


def _neighbours(eng: _Engine, plan: Packed, anchor: int, size: int) -> list[int]:
    """``anchor`` and the ``size - 1`` trips whose mean bearings are nearest to its own."""
    b = np.array([_trip_bearing(eng, t) for t in plan])
    gap = np.abs(np.angle(np.exp(1j * (b - b[anchor]))))
    return [int(k) for k in np.argsort(gap, kind="stable")[:size]]


def _pack(
    model: FieldModel, bound: int, seed: int, progress: Progress = None
) -> tuple[Packed, _Engine, int]:
    """The engine's plan: the best of the sweep and grow constructions, reduced, then rebuilt
    in groups of 2-4 neighbouring trips (fewer trips, or as many with less energy, kept).
    Returns (plan, engine, trips of the best construction)."""
    eng = _Engine(model)
    rng = np.random.default_rng(seed)
    cands = eng.sweeps(eng.cap, rng, 16) + eng.grows(eng.cap, rng, 8)
    best = min(cands, key=eng.key)
    first = len(best)
    if progress is not None:
        progress(f"packing: {first} trips by construction (sweep and split, grow)")
    best = eng.reduce(best, bound)
    stall = 0
    for _ in range(PACK_REBUILDS):
        if len(best) <= bound or stall >= PACK_STALL or _late(PILOT_SHARE) or len(best) < 2:
            break
        # half the groups hold the trip of least energy (the one to empty), the others anywhere
        size = int(rng.integers(2, GROUP_MAX + 1))
        anchor = int(rng.integers(len(best)))
        if rng.random() < 0.5:
            anchor = int(np.argmin([eng.energy(t) for t in best]))
        group = _neighbours(eng, best, anchor, min(size, len(best)))
        new = eng.rebuild(best, group, rng)
        if new is None:
            stall += 1
            continue
        new = eng.reduce(new, bound) if len(new) > bound else new
        eng.remember(new)
        stall = 0 if len(new) < len(best) else stall + 1
        best = new
    eng.remember(best)
    return best, eng, first


#: The most trips kept for the covering bound's first columns (:func:`cover_lower_bound`).
POOL_MAX = 20_000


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
