"""Proven shortest tours for small instances: Held-Karp dynamic programme (and brute force).

These are the references the shortest-tour tests and the tour benchmark compare OR-Tools and the
distance-only HA against. Both work on the instance's float distances (no integer scaling), so
they are the exact optimum of the closed tour base -> every restorable area once -> base.
"""

from __future__ import annotations

import itertools

import numpy as np

from grassland.core.errors import InputError
from grassland.core.instance import Instance
from grassland.core.tours import shortest_tour, tour_length

#: Held-Karp keeps ``2**n * n`` labels; 16 areas is ~1 M labels (8 MB), still well under a second.
HELD_KARP_MAX_N = 16
#: Brute force enumerates ``(n - 1)! / 1`` tours up to reversal; only meant to check Held-Karp.
BRUTE_FORCE_MAX_N = 9


def held_karp_tour(inst: Instance) -> np.ndarray:
    """The shortest closed tour from the base through every restorable area (Held-Karp DP).

    The dynamic programme is the project's one copy, :func:`grassland.core.tours.shortest_tour`
    (shared with the labelling search's completion bound). Ties are broken towards the lowest
    area index, so the result is deterministic.

    Returns
    -------
    numpy.ndarray
        Area indices in visiting order (one of the two directions of the optimum).
    """
    n = inst.n
    if n > HELD_KARP_MAX_N:
        raise InputError(f"Held-Karp is limited to {HELD_KARP_MAX_N} areas, instance has {n}")
    return shortest_tour(inst)


def brute_force_tour(inst: Instance) -> np.ndarray:
    """The shortest tour by trying every permutation (``n <= 9``); a check of Held-Karp.

    Ties go to the lexicographically first permutation.
    """
    n = inst.n
    if n > BRUTE_FORCE_MAX_N:
        raise InputError(f"brute force is limited to {BRUTE_FORCE_MAX_N} areas, instance has {n}")
    best: tuple[int, ...] | None = None
    best_len = np.inf
    for perm in itertools.permutations(range(n)):
        length = tour_length(inst, np.array(perm, dtype=np.int64))
        if length < best_len:
            best, best_len = perm, length
    assert best is not None
    return np.array(best, dtype=np.int64)
