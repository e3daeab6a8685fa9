"""Convex relaxations of the GRP in cvxpy (docs/exact.md): for a fixed tour, and for every tour.

*Fixed tour.* With ``sigma`` continuous in ``[1, c]`` the problem

    max  sum_p sigma_p
    s.t. sum_p u_p sigma_p + k sum_{t<n} d_t (M + L_t) ** 1.5 + k d_n M ** 1.5 <= E_max,
         L_t = sum_{s >= t} q_s sigma_s,      sum_p q_p sigma_p <= Q (if a seed capacity is given)

is convex: ``(M + L) ** 1.5`` is convex and increasing for ``L >= 0`` and ``L`` is linear in
``sigma``, so ``cp.power(M + L, 1.5)`` under a ``<=`` is DCP (a power cone). Its optimum bounds
every integer allocation of the tour from above, and so does its floor.

*Every tour* (:func:`global_upper_bound`, the bound of the exact solver at any N). No area ``i``
is reached before the UAV has flown ``d(0, i)``, so at distance ``x`` along any tour the load is
at least ``Q(x) = sum_{i: d(0, i) > x} q_i sigma_i`` (the seeds of the areas farther from the
base than ``x``), and the tour is at least ``H`` long, ``H`` a lower bound on the shortest closed
tour (Held-Karp's 1-tree bound). Hence every plan's flight is at least

    k [ integral_0^{d_max} (M + Q(x)) ** 1.5 dx + (H - d_max) M ** 1.5 ],

a sum of powers of linear functions of ``sigma`` over the radial segments: convex. Maximising
``sum sigma`` under that energy (and the seed capacity) is a convex programme whose optimum bounds
the optimum of the GRP from above for every tour at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from grassland.core.evaluator import tour_legs
from grassland.core.instance import Instance
from grassland.core.tours import (
    held_karp_table,
    nearest_neighbour_tour,
    prefix_popcount,
    tour_length,
)


@dataclass(frozen=True)
class RelaxationBound:
    """Optimum of the relaxation (``None`` if infeasible), its floor, and the solver status."""

    value: float | None
    bound: int | None
    status: str


def build_relaxation(inst: Instance, tour: np.ndarray) -> tuple[cp.Problem, cp.Variable]:
    """The cvxpy problem of the relaxation for ``tour`` and its ``sigma`` variable (not solved)."""
    tour = np.asarray(tour, dtype=np.int64)
    n = tour.size
    q, u, cap = inst.q[tour], inst.unit_energy[tour], inst.cap[tour].astype(float)
    d = tour_legs(inst, tour)
    sigma = cp.Variable(n, name="sigma")
    suffix = np.triu(np.ones((n, n)))  # L = suffix @ (q * sigma): L_t sums positions s >= t
    loads = suffix @ cp.multiply(q, sigma)
    flight = inst.k * (d[:n] @ cp.power(inst.mass + loads, 1.5) + d[n] * inst.mass**1.5)
    constraints = [sigma >= 1, sigma <= cap, u @ sigma + flight <= inst.energy_limit]
    if inst.seed_capacity is not None:
        constraints.append(q @ sigma <= inst.seed_capacity)
    return cp.Problem(cp.Maximize(cp.sum(sigma)), constraints), sigma


def relaxation_bound(inst: Instance, tour: np.ndarray, solver: str = "CLARABEL") -> RelaxationBound:
    """Solve the relaxation of ``tour``; ``bound`` is ``floor(value + 1e-6)``.

    The small slack absorbs the solver's tolerance so that an integer optimum that meets the
    relaxation exactly is not cut off by a value a hair below it.
    """
    problem, _ = build_relaxation(inst, tour)
    problem.solve(solver=solver)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        return RelaxationBound(None, None, str(problem.status))
    value = float(problem.value)
    return RelaxationBound(value, int(math.floor(value + 1e-6)), str(problem.status))


#: Relative and absolute slack added to a relaxation's optimum before the floor: the conic solver
#: stops within about 1e-8 of the optimum, and a bound a hair too low would be invalid.
FLOOR_RTOL = 1e-6


def _floor(value: float) -> int:
    return int(math.floor(value * (1.0 + FLOOR_RTOL) + FLOOR_RTOL))


def _one_tree(dist: np.ndarray, pi: np.ndarray) -> tuple[float, np.ndarray]:
    """Least 1-tree under ``d_ij + pi_i + pi_j`` (node 0 special) and the node degrees."""
    m = dist.shape[0]
    w = dist + pi[:, None] + pi[None, :]
    deg = np.zeros(m, dtype=np.int64)
    # minimum spanning tree of nodes 1..m-1 (Prim)
    in_tree = np.zeros(m, dtype=bool)
    in_tree[0] = True
    in_tree[1] = True
    best = w[1].copy()
    link = np.full(m, 1, dtype=np.int64)
    total = 0.0
    for _ in range(m - 2):
        cand = np.where(in_tree, np.inf, best)
        j = int(np.argmin(cand))
        total += float(cand[j])
        deg[j] += 1
        deg[link[j]] += 1
        in_tree[j] = True
        closer = w[j] < best
        best = np.where(closer, w[j], best)
        link = np.where(closer, j, link)
    two = np.argsort(w[0, 1:], kind="stable")[:2] + 1
    total += float(w[0, two].sum())
    deg[0] += 2
    deg[two] += 1
    return total - 2.0 * float(pi.sum()), deg


def tour_length_lower_bound(inst: Instance, iterations: int = 200) -> float:
    """A lower bound on the shortest closed tour from the base through every restorable area.

    Exact (Held-Karp, :func:`grassland.core.tours.held_karp_table`) up to 12 areas; above, the
    Held-Karp 1-tree bound: every tour is a 1-tree, and for any node penalties ``pi`` the least
    1-tree under ``d_ij + pi_i + pi_j`` minus ``2 sum pi`` is at most the shortest tour, so the
    subgradient steps only change how tight the bound is, never its validity. The result is
    shrunk by ``1e-9`` relative against rounding.
    """
    n = inst.n
    dist = np.asarray(inst.dist, dtype=float)
    if n == 0:
        return 0.0
    if n <= 2:
        return float(tour_length(inst, np.arange(n)))
    if n <= 12:
        table = held_karp_table(dist, n)
        base = prefix_popcount((1 << n) - 1)
        return float((table[base : base + n] + dist[1:, 0]).min()) * (1.0 - 1e-9)
    pi = np.zeros(n + 1)
    best, _ = _one_tree(dist, pi)
    # Polyak-like steps towards a tour-length estimate (the nearest-neighbour tour)
    target = float(tour_length(inst, nearest_neighbour_tour(inst)))
    scale = 2.0
    stall = 0
    for _ in range(iterations):
        value, deg = _one_tree(dist, pi)
        if value > best + 1e-12 * abs(best):
            best, stall = value, 0
        else:
            stall += 1
            if stall >= 20:
                scale /= 2.0
                stall = 0
        g = (deg - 2).astype(float)
        norm = float(g @ g)
        if norm == 0.0:  # the 1-tree is a tour: the bound is the optimum
            best = max(best, value)
            break
        pi = pi + scale * (target - value) / norm * g
    return best * (1.0 - 1e-9)


@dataclass(frozen=True)
class GlobalBound:
    """The every-tour relaxation: its optimum, floor, solver status and the tour bound it used."""

    value: float | None
    bound: int | None
    status: str
    tour_lower_bound: float


def arrival_lower_bounds(inst: Instance) -> np.ndarray:
    """``P[j]``: no tour reaches its ``(j+1)``-th area before flying ``P[j]``.

    The first area is at least the nearest area's ``d(0, i)`` away; every later area is entered
    from another area, over at least its nearest-neighbour distance among the areas, and ``j``
    distinct areas' nearest-neighbour distances sum to at least the ``j`` smallest of them.
    """
    n = inst.n
    d0 = np.asarray(inst.dist[0, 1:], dtype=float)
    if n == 1:
        return d0.copy()
    between = np.asarray(inst.dist[1:, 1:], dtype=float) + np.diag(np.full(n, np.inf))
    nn = np.sort(between.min(axis=1))
    return float(d0.min()) + np.concatenate(([0.0], np.cumsum(nn[: n - 1])))


def build_global_relaxation(inst: Instance, tour_lb: float) -> tuple[cp.Problem, cp.Variable]:
    """The cvxpy problem of the every-tour relaxation (module docstring), not solved.

    On every stretch ``[a, b)`` of the flight the load is at least the larger of the radial bound
    (the seeds of the areas with ``d(0, i) >= b``, a linear function of ``sigma``) and a count
    bound: before ``P[j]`` (:func:`arrival_lower_bounds`) fewer than ``j + 1`` areas have been
    reached, so at least ``n - j`` are still ahead, carrying at least their ``n - j`` smallest
    ``q_i`` (one unit each). The stretches run from 0 to the tour-length bound ``tour_lb``.
    """
    n = inst.n
    d0 = np.asarray(inst.dist[0, 1:], dtype=float)
    order = np.argsort(d0, kind="stable")
    radii = d0[order]
    arrive = arrival_lower_bounds(inst)
    q_small = np.sort(inst.q)
    # seeds of the n - j lightest areas, j = 0..n (the count bound once j areas may be reached)
    lightest = np.concatenate((np.cumsum(q_small[::-1])[::-1], [0.0]))
    cuts = np.unique(np.concatenate(([0.0], radii, arrive, [max(tour_lb, 0.0)])))
    cuts = cuts[cuts <= max(tour_lb, float(radii[-1]))]
    sigma = cp.Variable(n, name="sigma")
    q_sorted = cp.multiply(inst.q[order], sigma[order])
    lengths, rows, floors = [], [], []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if b <= a:
            continue
        # areas not reached before b: radial d(0, i) >= b (the stretch ends no later than them)
        first_ahead = int(np.searchsorted(radii, b, side="left"))
        reached = int(np.searchsorted(arrive, a, side="right"))  # at most this many by a
        rows.append(first_ahead)
        floors.append(lightest[min(reached, n)])
        lengths.append(b - a)
    cap = inst.cap.astype(float)
    flight: cp.Expression | float = 0.0
    if lengths:
        ahead = np.zeros((len(rows), n))
        for r, first in enumerate(rows):
            ahead[r, first:] = 1.0
        radial = ahead @ q_sorted
        load = cp.maximum(radial, np.array(floors))
        flight = inst.k * (np.array(lengths) @ cp.power(inst.mass + load, 1.5))
    covered = float(cuts[-1]) if lengths else 0.0
    flight = flight + inst.k * max(tour_lb - covered, 0.0) * inst.mass**1.5
    constraints = [
        sigma >= 1,
        sigma <= cap,
        inst.unit_energy @ sigma + flight <= inst.energy_limit,
    ]
    if inst.seed_capacity is not None:
        constraints.append(inst.q @ sigma <= inst.seed_limit)
    return cp.Problem(cp.Maximize(cp.sum(sigma)), constraints), sigma


def global_upper_bound(inst: Instance, solver: str = "CLARABEL") -> GlobalBound:
    """An upper bound on the optimum of ``inst`` valid for every tour, at any N.

    ``bound`` is the floor of the relaxation's optimum (with the slack of ``FLOOR_RTOL``), at most
    ``sum c_i``; ``None`` with status ``infeasible`` when even one unit everywhere cannot fit (then
    the instance has no plan).
    """
    tour_lb = tour_length_lower_bound(inst)
    problem, _ = build_global_relaxation(inst, tour_lb)
    try:
        problem.solve(solver=solver)
    except cp.SolverError:
        problem.solve(solver="SCS", eps=1e-9, max_iters=100_000)
    if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
        return GlobalBound(None, None, "infeasible", tour_lb)
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        # no certificate: fall back to the capacities, always valid
        return GlobalBound(None, int(inst.cap.sum()), str(problem.status), tour_lb)
    value = float(problem.value)
    return GlobalBound(value, min(_floor(value), int(inst.cap.sum())), str(problem.status), tour_lb)
