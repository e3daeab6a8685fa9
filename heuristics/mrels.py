"""MRELS, the maximum-residual-energy-based local search (paper, section 4.4).

From a feasible ``sigma`` on a fixed tour, repeatedly add one unit to the area whose extra unit
costs the least energy, while the plan stays within the battery (and the seed capacity). When the
cheapest extra unit does not fit, no other does, so the result is maximal. From ``sigma = 1`` this
is exactly the core's :func:`grassland.core.allocation.greedy_allocation`.

:func:`mrels` runs the numba kernel (:func:`grassland.core.allocation.grow_cheapest`);
:func:`mrels_plain` is a plain-Python copy on the core evaluator, the specification the tests hold
the kernel to.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from grassland.core.allocation import grow_cheapest, tour_data_of
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance


@dataclass(frozen=True)
class MrelsResult:
    """The grown ``sigma`` (aligned with the tour), its restored total, energy and work.

    ``legs``: ``p + 1`` per candidate unit at position ``p`` whose marginal energy was computed;
    ``evaluations = legs / (n + 1)`` (the budget unit of docs/heuristics.md).
    """

    sigma: np.ndarray
    restored: int
    energy: float
    legs: int

    @property
    def evaluations(self) -> float:
        return self.legs / (self.sigma.size + 1)


def mrels(inst: Instance, tour: np.ndarray, sigma: np.ndarray) -> MrelsResult:
    """Grow a feasible ``sigma`` on ``tour`` by MRELS (numba kernel). ``sigma`` is not modified.

    Raises
    ------
    ValueError
        If ``sigma`` is not a feasible plan for ``tour``.
    """
    tour = np.asarray(tour, dtype=np.int64)
    out = np.array(sigma, dtype=np.int64)
    if not evaluate(inst, tour, out).feasible:
        raise ValueError("mrels needs a feasible starting plan")
    energy, legs = grow_cheapest(out, tour_data_of(inst, tour))
    return MrelsResult(out, int(out.sum()), float(energy), int(legs))


def marginal_energy(inst: Instance, tour: Sequence[int], sigma: Sequence[int], p: int) -> float:
    """Extra energy of one more unit at position ``p`` of ``tour`` (plain Python)."""
    ev0 = evaluate(inst, [int(a) for a in tour], list(sigma))
    bumped = list(sigma)
    bumped[p] += 1
    ev1 = evaluate(inst, [int(a) for a in tour], bumped)
    return ev1.total - ev0.total


def mrels_plain(inst: Instance, tour: np.ndarray, sigma: np.ndarray) -> MrelsResult:
    """Plain-Python MRELS on the core evaluator: the specification the kernel is tested against."""
    tour = np.asarray(tour, dtype=np.int64)
    sig = [int(s) for s in sigma]
    legs = 0
    while True:
        ev = evaluate(inst, tour, sig)
        best, best_cost = -1, np.inf
        for p, a in enumerate(tour):
            if sig[p] >= inst.cap[a]:
                continue
            load = sum(inst.q[b] * s for b, s in zip(tour, sig, strict=True))
            if load + inst.q[a] > inst.seed_limit:
                continue
            legs += p + 1
            cost = marginal_energy(inst, tour.tolist(), sig, p)
            if cost < best_cost:
                best, best_cost = p, cost
        if best < 0 or ev.total + best_cost > inst.energy_limit:
            return MrelsResult(np.array(sig, dtype=np.int64), sum(sig), ev.total, legs)
        sig[best] += 1
