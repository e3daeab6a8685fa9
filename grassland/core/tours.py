"""Tour helpers of the core model: the nearest-neighbour start used by every tour search, and the
Held-Karp dynamic programme (shortest paths over subsets) shared by the exact shortest tour of
``baselines/exact_tour.py`` and the completion bound of ``formulations/labelling.py``."""

from __future__ import annotations

import numba
import numpy as np

from grassland.core.instance import Instance


def nearest_neighbour_tour(inst: Instance) -> np.ndarray:
    """Greedy tour from the base: always fly to the closest unvisited area (ties: lowest index)."""
    unvisited = list(range(inst.n))
    tour: list[int] = []
    node = 0
    while unvisited:
        nxt = min(unvisited, key=lambda a: (inst.dist[node, a + 1], a))
        tour.append(nxt)
        unvisited.remove(nxt)
        node = nxt + 1
    return np.array(tour, dtype=np.int64)


def tour_length(inst: Instance, tour: np.ndarray) -> float:
    """Closed tour length from the base and back."""
    nodes = np.concatenate(([0], np.asarray(tour, dtype=np.int64) + 1, [0]))
    return float(inst.dist[nodes[:-1], nodes[1:]].sum())


# --- Held-Karp: shortest paths from the base over subsets (one copy for the whole project) -------
#
# The table is *compact*: only the entries ``(mask, j)`` with ``j`` in ``mask`` are stored, in mask
# order and, inside a mask, in increasing ``j``. Entry ``(mask, j)`` sits at
# ``prefix_popcount(mask) + popcount(mask & ((1 << j) - 1))``: half the memory of a ``2^n x n``
# array, which is what lets the labelling search reach N = 25 (1.7 GB in float32).


@numba.njit(cache=True, inline="always")
def popcount(x: int) -> int:
    """Number of set bits of a non-negative 64-bit integer."""
    c = 0
    while x:
        x &= x - 1
        c += 1
    return c


@numba.njit(cache=True, inline="always")
def prefix_popcount(m: int) -> int:
    """``sum(popcount(x) for x in range(m))``: the first compact slot of mask ``m``."""
    total = 0
    b = 0
    while (m >> b) > 0:
        total += (m >> (b + 1)) << b
        extra = (m & ((1 << (b + 1)) - 1)) - (1 << b)
        if extra > 0:
            total += extra
        b += 1
    return total


@numba.njit(cache=True, inline="always")
def hk_index(mask: int, j: int) -> int:
    """Slot of ``(mask, j)`` (``j`` in ``mask``) in a compact Held-Karp table."""
    return prefix_popcount(mask) + popcount(mask & ((1 << j) - 1))


@numba.njit(cache=True, nogil=True)
def _held_karp_fill(dist: np.ndarray, n: int, out: np.ndarray, shrink: float) -> None:
    full = 1 << n
    for mask in range(1, full):
        slot = prefix_popcount(mask)
        for j in range(n):
            if not (mask >> j) & 1:
                continue
            prev = mask ^ (1 << j)
            if prev == 0:
                best = dist[0, j + 1]
            else:
                base = prefix_popcount(prev)
                best = np.inf
                r = 0
                for i in range(n):
                    if (prev >> i) & 1:
                        v = out[base + r] + dist[i + 1, j + 1]
                        r += 1
                        if v < best:
                            best = v
            out[slot] = best * shrink
            slot += 1


def held_karp_table(dist: np.ndarray, n: int, dtype: type = np.float64) -> np.ndarray:
    """Compact table of shortest paths from the base (node 0) through ``mask``, ending at ``j``.

    ``dist`` is the ``(n + 1) x (n + 1)`` matrix of an instance (node ``a + 1`` is area ``a``).
    With ``dtype=np.float64`` the entries are the exact dynamic programme in double precision.
    With ``np.float32`` (half the memory) every entry is shrunk by ``1 - 2^-23`` before it is
    rounded, so it never exceeds the double-precision value: still a lower bound, off by at most
    about ``n * 2e-7`` relative. ``O(2^n n^2)`` time, ``2^(n-1) n`` entries.
    """
    out: np.ndarray = np.empty((1 << max(n - 1, 0)) * n, dtype=dtype)
    shrink = 1.0 if np.dtype(dtype) == np.float64 else 1.0 - 2.0**-23
    _held_karp_fill(np.ascontiguousarray(dist, dtype=np.float64), n, out, shrink)
    return out


def shortest_tour(inst: Instance) -> np.ndarray:
    """A shortest closed tour from the base through every restorable area (Held-Karp).

    Ties go to the lowest area index, both for the last area of the tour and for every parent.
    """
    n = inst.n
    if n == 1:
        return np.zeros(1, dtype=np.int64)
    dist = np.ascontiguousarray(inst.dist, dtype=np.float64)
    table = held_karp_table(dist, n)
    full = (1 << n) - 1
    base = prefix_popcount(full)
    closing = table[base : base + n] + dist[1:, 0]
    last = int(np.argmin(closing))
    tour = [last]
    mask = full
    while len(tour) < n:
        value = table[hk_index(mask, last)]
        mask ^= 1 << last
        cand = [
            (table[hk_index(mask, i)] + dist[i + 1, last + 1], i)
            for i in range(n)
            if (mask >> i) & 1
        ]
        last = next(i for v, i in cand if v == value)
        tour.append(last)
    return np.array(tour[::-1], dtype=np.int64)
