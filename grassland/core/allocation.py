"""The best allocation for a fixed tour, greedy and exact: part of scoring a tour, so in the core.

For a fixed tour the energy is

    E(sigma) = sum_p sigma_p u_p + k sum_t d_t (M + L_t) ** 1.5,   L_t = sum_{s >= t} q_s sigma_s,

convex in sigma. :func:`greedy_allocation` starts at ``sigma = 1`` and adds the unit whose marginal
energy is least while it fits. :func:`exact_allocation` is a dynamic programme over the tour from
its end, keeping per unit count the Pareto front of (seed load carried in, energy of the suffix); it
proves the best ``sum sigma`` for the tour. Greedy is a heuristic: the weighted loads ``q_s`` make E
not M-convex, so greedy optimality is measured by the tests, not assumed.

The exact allocation honours the run's budget (:mod:`grassland.core.budget`): at the deadline, or
when a stage would need more memory than the budget allows, it returns the greedy allocation
marked ``proven=False`` (a plan found is never replaced by "no feasible plan").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from grassland.core import budget
from grassland.core.evaluator import energy_batch
from grassland.core.instance import Instance

#: Bytes the dynamic programme holds per candidate label while it filters a stage (the label
#: arrays, their sorted copies and the bound's temporaries), for the memory guard.
BYTES_PER_CANDIDATE = 160


@dataclass(frozen=True)
class Allocation:
    """``sigma`` aligned with the tour, restored total and energy; ``sigma`` None if infeasible."""

    sigma: np.ndarray | None
    restored: int
    energy: float
    #: False when the run's budget stopped the allocation early: the greedy growth at its deadline
    #: (a feasible plan with fewer units), or the exact allocation (greedy's plan, not proven best)
    proven: bool = True

    @property
    def feasible(self) -> bool:
        return self.sigma is not None


class InstanceArrays(NamedTuple):
    """What the allocation kernels read of an instance, as numba-ready arrays and floats.

    ``q``, ``u`` (unit energy), ``cap`` per area index; ``dist`` the ``(n + 1, n + 1)`` distance
    matrix (node 0 the base); ``limit`` the battery, ``seed_cap`` the seed capacity with its
    tolerance (:attr:`grassland.core.instance.Instance.seed_limit`). Built by
    :func:`instance_arrays`; :func:`tour_data` cuts one tour out of it.
    """

    q: np.ndarray
    u: np.ndarray
    cap: np.ndarray
    dist: np.ndarray
    mass: float
    k: float
    limit: float
    seed_cap: float


class TourData(NamedTuple):
    """One tour in *position order*, the first argument of every allocation kernel.

    ``q[t]``, ``u[t]`` and ``cap[t]`` of the area visited ``t``-th, ``d`` the ``n + 1`` leg
    lengths (``d[n]`` the leg home), and the instance's constants (:class:`InstanceArrays`).
    Built only by :func:`tour_data`, in Python and inside the batch kernels alike.
    """

    q: np.ndarray
    u: np.ndarray
    d: np.ndarray
    cap: np.ndarray
    mass: float
    k: float
    limit: float
    seed_cap: float


def instance_arrays(inst: Instance) -> InstanceArrays:
    """The :class:`InstanceArrays` of ``inst`` (contiguous arrays, plain floats)."""
    return InstanceArrays(
        np.ascontiguousarray(inst.q),
        np.ascontiguousarray(inst.unit_energy),
        np.ascontiguousarray(inst.cap),
        np.ascontiguousarray(inst.dist),
        float(inst.mass),
        float(inst.k),
        float(inst.energy_limit),
        float(inst.seed_limit),
    )


@numba.njit(cache=True)
def tour_data(arrays: InstanceArrays, tour: np.ndarray) -> TourData:
    """The :class:`TourData` of ``tour`` (area indices, int64): the one place it is built."""
    n = tour.shape[0]
    q = np.empty(n)
    u = np.empty(n)
    cap = np.empty(n, dtype=np.int64)
    d = np.empty(n + 1)
    prev = 0
    for t in range(n):
        a = tour[t]
        q[t] = arrays.q[a]
        u[t] = arrays.u[a]
        cap[t] = arrays.cap[a]
        d[t] = arrays.dist[prev, a + 1]
        prev = a + 1
    d[n] = arrays.dist[prev, 0]
    return TourData(q, u, d, cap, arrays.mass, arrays.k, arrays.limit, arrays.seed_cap)


def tour_data_of(inst: Instance, tour: np.ndarray) -> TourData:
    """:func:`tour_data` of ``tour`` on ``inst`` (from Python)."""
    return tour_data(instance_arrays(inst), np.ascontiguousarray(tour, dtype=np.int64))


@numba.njit(cache=True)
def plan_energy(sigma: np.ndarray, td: TourData) -> tuple[float, float]:
    """(energy, take-off seed load) of ``sigma`` on the tour ``td``."""
    q, u, d, mass, k = td.q, td.u, td.d, td.mass, td.k
    n = q.shape[0]
    load = 0.0
    e = 0.0
    for t in range(n - 1, -1, -1):
        load += q[t] * sigma[t]
        w = mass + load
        e += u[t] * sigma[t] + k * d[t] * w * np.sqrt(w)
    return e + k * d[n] * mass * np.sqrt(mass), load


@numba.njit(cache=True)
def growth_state(sigma: np.ndarray, td: TourData) -> tuple[np.ndarray, np.ndarray]:
    """The state :func:`grow_steps` keeps between steps: ``loads[t]``, the seed load carried into
    position ``t`` (everything sown from ``t`` on), and ``pw[t] = (M + loads[t]) ** 1.5``."""
    q, mass = td.q, td.mass
    n = q.shape[0]
    loads = np.empty(n)
    pw = np.empty(n)  # (M + L_t) ** 1.5 of each leg, computed as below, kept between steps
    acc = 0.0
    for t in range(n - 1, -1, -1):
        acc += q[t] * sigma[t]
        loads[t] = acc
        w0 = mass + acc
        pw[t] = w0 * np.sqrt(w0)
    return loads, pw


@numba.njit(cache=True)
def grow_steps(
    sigma: np.ndarray,
    loads: np.ndarray,
    pw: np.ndarray,
    energy: float,
    td: TourData,
    max_steps: int,
) -> tuple[float, int, bool]:
    """At most ``max_steps`` units of :func:`grow_cheapest` (all of them if ``max_steps < 0``).

    ``sigma``, ``loads``, ``pw`` (:func:`growth_state`) and ``energy`` are the state, updated in
    place, so that growing in several calls adds exactly the units of one call, in the same order
    and with the same rounding. Returns (energy, legs, finished): ``legs`` as in
    :func:`grow_cheapest`; ``finished`` is False when the step budget ran out before the cheapest
    unit stopped fitting.
    """
    q, u, d, cap, mass, k = td.q, td.u, td.d, td.cap, td.mass, td.k
    limit, seed_cap = td.limit, td.seed_cap
    n = q.shape[0]
    evals = 0
    steps = 0
    while max_steps < 0 or steps < max_steps:
        best = -1
        best_cost = np.inf
        for p in range(n):
            if sigma[p] >= cap[p] or loads[0] + q[p] > seed_cap:
                continue
            evals += p + 1
            cost = u[p]
            qp = q[p]
            for t in range(p + 1):
                w1 = mass + loads[t] + qp
                cost += k * d[t] * (w1 * np.sqrt(w1) - pw[t])
                if cost >= best_cost:  # every term is >= 0: this unit cannot be the cheapest
                    break
            if cost < best_cost:
                best_cost = cost
                best = p
        if best < 0 or energy + best_cost > limit:
            return energy, evals, True
        sigma[best] += 1
        energy += best_cost
        for t in range(best + 1):
            loads[t] += q[best]
            w0 = mass + loads[t]
            pw[t] = w0 * np.sqrt(w0)
        steps += 1
    return energy, evals, False


@numba.njit(cache=True)
def grow_cheapest(sigma: np.ndarray, td: TourData) -> tuple[float, int]:
    """Grow ``sigma`` in place: add the unit of least marginal energy while the plan stays feasible.

    This is MRELS, and the greedy allocation when started from ``sigma = 1``.

    ``sigma`` must be feasible on entry. Ties go to the earliest position. Returns (energy,
    legs): the work in legs touched, ``p + 1`` for each candidate unit at position ``p`` whose
    marginal energy is computed (a full plan energy touches ``n + 1`` legs; the heuristics count
    ``legs / (n + 1)`` evaluations, docs/heuristics.md).
    """
    loads, pw = growth_state(sigma, td)
    energy, _ = plan_energy(sigma, td)
    energy, evals, _ = grow_steps(sigma, loads, pw, energy, td, -1)
    return energy, evals


#: Work of one chunk of the greedy growth between two looks at the clock: ``n^2`` flops per unit,
#: so at N = 1000 four units (~10-20 ms), at N = 50 1600 units.
_CHUNK_WORK = 4_000_000


def greedy_allocation(inst: Instance, tour: np.ndarray) -> Allocation:
    """Greedy allocation (MRELS from ``sigma = 1``): repeatedly add the cheapest feasible unit.

    Ties go to the earliest position. Returns an infeasible :class:`Allocation` when even
    ``sigma = 1`` everywhere breaks the battery or the seed capacity. Under a run's deadline
    (:mod:`grassland.core.budget`) the growth looks at the clock every few units and, once the
    deadline plus :data:`grassland.core.budget.GRACE` has passed, returns the feasible plan it has
    (``proven=False``): each unit costs up to ``O(N^2)``, so with thousands of units at N = 1000
    the full growth takes seconds.
    """
    tour = np.asarray(tour, dtype=np.int64)
    td = tour_data_of(inst, tour)
    sigma = np.ones(tour.size, dtype=np.int64)
    energy, load = plan_energy(sigma, td)
    if energy > td.limit or load > td.seed_cap:
        return Allocation(None, 0, float(energy))
    if budget.deadline() is None:
        energy, _ = grow_cheapest(sigma, td)
        return Allocation(sigma, int(sigma.sum()), float(energy))
    loads, pw = growth_state(sigma, td)
    energy, _ = plan_energy(sigma, td)
    chunk = max(1, _CHUNK_WORK // max(1, tour.size * tour.size))
    while True:
        energy, _, finished = grow_steps(sigma, loads, pw, energy, td, chunk)
        if finished:
            return Allocation(sigma, int(sigma.sum()), float(energy))
        if budget.expired(budget.GRACE):
            return Allocation(sigma, int(sigma.sum()), float(energy), proven=False)


class _Stop(Exception):  # noqa: N818 - control flow inside exact_allocation
    pass


def _check_deadline() -> None:
    if budget.expired():
        raise _Stop


def exact_allocation(inst: Instance, tour: np.ndarray, lower: int | None = None) -> Allocation:
    """Provably best allocation for ``tour``: dynamic programme from the end of the tour.

    A label of the suffix starting at position ``p`` is (units, seed load carried into ``p``,
    energy of the suffix: its seeding and photography and the legs out of ``p .. n-1``). Labels with
    the same units are pruned by Pareto dominance on (load, energy); a label whose cheapest
    completion (``sigma = 1`` on the prefix) breaks the battery, or that cannot beat the incumbent
    even with full capacity on the prefix, is dropped. The incumbent is the greedy allocation (or
    ``lower`` restored units, if larger), so the DP proves or improves it. ``sigma_p`` never goes
    beyond ``1 + (E_max - E(sigma = 1)) / u_p``: every unit costs at least its seeding energy.

    Returns
    -------
    Allocation
        The best sigma (aligned with ``tour``), or an infeasible allocation. If the run's deadline
        passes or a stage would break its memory budget (:mod:`grassland.core.budget`), the
        greedy allocation with ``proven=False``.
    """
    tour = np.asarray(tour, dtype=np.int64)
    greedy = greedy_allocation(inst, tour)
    if not greedy.feasible:
        return greedy
    try:
        return _exact_dp(inst, tour, greedy, lower)
    except (_Stop, budget.BudgetExceeded):
        return Allocation(greedy.sigma, greedy.restored, greedy.energy, proven=False)


def _exact_dp(
    inst: Instance, tour: np.ndarray, greedy: Allocation, lower: int | None
) -> Allocation:
    n = tour.size
    td = tour_data_of(inst, tour)
    q, u, d, mass, k, limit, seed_cap = td.q, td.u, td.d, td.mass, td.k, td.limit, td.seed_cap
    # units beyond what the battery can pay for are never feasible: clip the capacities
    spare = limit - float(plan_energy(np.ones(n, dtype=np.int64), td)[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        # one unit of slack against rounding: the energy test below is the exact one
        by_battery = np.where(u > 0, 2.0 + np.floor(np.maximum(spare, 0.0) / u), np.inf)
    cap = np.minimum(inst.cap[tour], np.minimum(by_battery, 2**62)).astype(np.int64)
    best_units = max(greedy.restored, lower or 0)
    cap_prefix = np.concatenate(([0], np.cumsum(cap)))  # cap_prefix[p] = sum of cap[:p]
    q_prefix = np.concatenate(([0.0], np.cumsum(q)))

    def prefix_lb(p: int, load: np.ndarray) -> np.ndarray:
        """Least energy of legs 0..p and the prefix 0..p-1 given the load carried into p."""
        lb = k * d[p] * (mass + load) ** 1.5 + u[:p].sum()
        for t in range(p):
            lb = lb + k * d[t] * (mass + load + (q_prefix[p] - q_prefix[t])) ** 1.5
            if t % 32 == 31:
                _check_deadline()
        return lb

    # labels: units, load, energy, and the choice trail to rebuild sigma
    units = np.array([0], dtype=np.int64)
    load = np.array([0.0])
    energy = np.array([k * d[n] * mass**1.5])
    trail: list[tuple[np.ndarray, np.ndarray]] = []  # per stage: (parent index, s)
    for p in range(n - 1, -1, -1):
        _check_deadline()
        budget.check_memory(
            float(units.size) * float(cap[p]) * BYTES_PER_CANDIDATE, "the exact allocation"
        )
        s_vals = np.arange(1, cap[p] + 1)
        # leg out of p carries the suffix load (already in `load`); it joins the energy here
        base_e = energy + (k * d[p + 1] * (mass + load) ** 1.5 if p + 1 < n else 0.0)
        nu = (units[:, None] + s_vals[None, :]).ravel()
        nl = (load[:, None] + q[p] * s_vals[None, :]).ravel()
        ne = (base_e[:, None] + u[p] * s_vals[None, :]).ravel()
        parent = np.repeat(np.arange(units.size), s_vals.size)
        ss = np.tile(s_vals, units.size)
        keep = (nl + q_prefix[p] <= seed_cap) & (nu + cap_prefix[p] > best_units)
        keep &= ne + prefix_lb(p, nl) <= limit
        nu, nl, ne, parent, ss = nu[keep], nl[keep], ne[keep], parent[keep], ss[keep]
        # Pareto filter per unit count: sort by (units, load, energy), keep strictly lower energy
        order = np.lexsort((ne, nl, nu))
        nu, nl, ne, parent, ss = nu[order], nl[order], ne[order], parent[order], ss[order]
        keep = np.zeros(nu.size, dtype=bool)
        start = 0
        while start < nu.size:
            stop = int(np.searchsorted(nu, nu[start], side="right"))
            run = np.minimum.accumulate(ne[start:stop])
            first = np.ones(stop - start, dtype=bool)
            first[1:] = ne[start + 1 : stop] < run[:-1]
            keep[start:stop] = first
            start = stop
        units, load, energy = nu[keep], nl[keep], ne[keep]
        trail.append((parent[keep], ss[keep]))
        if units.size == 0:
            break
    if units.size == 0:
        return greedy
    total = energy + k * d[0] * (mass + load) ** 1.5
    ok = total <= limit
    if not ok.any():
        return greedy
    cand = np.flatnonzero(ok)
    best = cand[np.lexsort((total[cand], -units[cand]))[0]]
    if units[best] <= greedy.restored:
        return greedy
    sigma = np.empty(n, dtype=np.int64)
    idx = int(best)
    for stage, (parents, s_taken) in enumerate(reversed(trail)):
        sigma[stage] = s_taken[idx]
        idx = int(parents[idx])
    return Allocation(sigma, int(units[best]), float(total[best]))


def min_energy(inst: Instance, tour: np.ndarray) -> float:
    """Energy of ``tour`` with ``sigma = 1`` everywhere: the cheapest plan on that tour."""
    tour = np.asarray(tour, dtype=np.int64)
    return float(energy_batch(inst, tour, np.ones((1, tour.size)))[0])
