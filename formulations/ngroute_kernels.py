"""Numba kernels of the ng-route Lagrangian bound (:mod:`grassland.formulations.ngroute`).

State of the backward dynamic programme after ``m`` visits: ``V[f, P, b]``, the least value of
``E - lam U`` over the suffixes (non-elementary walks of ``m`` visits, the ng-route rule below)
that start at area ``f``, remember the subset ``P`` of ``f``'s neighbourhood (a bit mask over
``nb[f]``, bit 0 = ``f`` itself) and carry a seed load of at least ``b * delta`` into ``f``.

Prepending ``g`` (a leg ``g -> f`` carrying the suffix's load, then ``s`` units at ``g``) is
allowed when ``g`` is not remembered by ``P``; the new memory is ``(P & N(g)) | {g}``
(Baldacci, Mingozzi and Roberti 2011, read backwards). Loads are kept on a grid, always rounded
*down* (``shift`` is a floor), and every leg is priced at the grid load, which is at most the
true one: since the power ``(M + L)^1.5`` grows with ``L``, every value is a lower bound.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def new_memory(pi: int, f: int, g: int, mapbit: np.ndarray) -> int:
    """``(P & N(g)) | {g}`` in ``g``'s local bits, ``P`` in ``f``'s."""
    out = 1
    j = 0
    m = pi
    while m:
        if m & 1:
            t = mapbit[f, g, j]
            if t >= 0:
                out |= 1 << t
        m >>= 1
        j += 1
    return out


@njit(cache=True, nogil=True)
def legs_phase(
    V: np.ndarray, LV: np.ndarray, alive: np.ndarray, nbpos: np.ndarray, mapbit: np.ndarray,
    legc: np.ndarray, mass: float, g_lo: int, g_hi: int, A: np.ndarray, LA: np.ndarray,
    alive_a: np.ndarray, par_a: np.ndarray, record: bool,
) -> None:
    """``A[g, P', b] = min_f V[f, P, b] + k d(g, f) (M + LV[f, P, b])^1.5`` for ``g`` in a range;
    ``LA`` the least of the loads ``LV`` that reach the bin (each a lower bound of its walks)."""
    n, npi, nb = V.shape
    for g in range(g_lo, g_hi):
        for f in range(n):
            if f == g:
                continue
            pg = nbpos[f, g]
            c = legc[g, f]
            for pi in range(npi):
                if not alive[f, pi]:
                    continue
                if pg >= 0 and (pi >> pg) & 1:
                    continue
                npi2 = new_memory(pi, f, g, mapbit)
                alive_a[g, npi2] = True
                row = V[f, pi]
                lrow = LV[f, pi]
                arow = A[g, npi2]
                larow = LA[g, npi2]
                for b in range(nb):
                    if row[b] == np.inf:
                        continue
                    x = mass + lrow[b]
                    v = row[b] + c * x * np.sqrt(x)
                    if v < arow[b]:
                        arow[b] = v
                        if record:
                            par_a[g, npi2, b] = f * npi + pi
                    if lrow[b] < larow[b]:
                        larow[b] = lrow[b]


@njit(cache=True, nogil=True)
def seed_phase(
    A: np.ndarray, LA: np.ndarray, alive_a: np.ndarray, q: np.ndarray, inv_delta: float,
    cost: np.ndarray, cap: np.ndarray, g_lo: int, g_hi: int, V: np.ndarray, LV: np.ndarray,
    alive: np.ndarray, par_v: np.ndarray, record: bool,
) -> None:
    """``s`` units at ``g``: the value ``A + cost[g, s]`` and the load ``LA + q_g s`` go to the
    bin of that load; each bin keeps the least value and the least load that reach it."""
    n, npi, nb = A.shape
    for g in range(g_lo, g_hi):
        for pi in range(npi):
            if not alive_a[g, pi]:
                continue
            arow = A[g, pi]
            larow = LA[g, pi]
            vrow = V[g, pi]
            lvrow = LV[g, pi]
            for b in range(nb):
                if arow[b] == np.inf:
                    continue
                for s in range(1, cap[g] + 1):
                    load = larow[b] + q[g] * s
                    nbin = int(load * inv_delta)
                    if nbin >= nb:
                        break
                    v = arow[b] + cost[g, s]
                    if v < vrow[nbin]:
                        vrow[nbin] = v
                        if record:
                            par_v[g, pi, nbin] = b * 64 + s
                    if load < lvrow[nbin]:
                        lvrow[nbin] = load
            for b in range(nb):
                if vrow[b] < np.inf:
                    alive[g, pi] = True
                    break


@njit(cache=True, nogil=True)
def first_stage(
    home: np.ndarray, q: np.ndarray, inv_delta: float, cost: np.ndarray, cap: np.ndarray,
    V: np.ndarray, LV: np.ndarray, alive: np.ndarray, par_v: np.ndarray, record: bool,
) -> None:
    """One visit: ``f`` with ``s`` units, then home (the home leg carries nothing)."""
    n, npi, nb = V.shape
    for f in range(n):
        for s in range(1, cap[f] + 1):
            load = q[f] * s
            nbin = int(load * inv_delta)
            if nbin >= nb:
                break
            v = home[f] + cost[f, s]
            if v < V[f, 1, nbin]:
                V[f, 1, nbin] = v
                if record:
                    par_v[f, 1, nbin] = s
            if load < LV[f, 1, nbin]:
                LV[f, 1, nbin] = load
            alive[f, 1] = True


@njit(cache=True, nogil=True)
def close(V: np.ndarray, LV: np.ndarray, alive: np.ndarray, legc0: np.ndarray,
          mass: float) -> tuple[float, int, int, int]:
    """The least ``V + k d(0, f) (M + b delta)^1.5``: the take-off leg carries the whole load."""
    n, npi, nb = V.shape
    best = np.inf
    bf, bp, bb = -1, -1, -1
    for f in range(n):
        for pi in range(npi):
            if not alive[f, pi]:
                continue
            row = V[f, pi]
            for b in range(nb):
                if row[b] == np.inf:
                    continue
                x = mass + LV[f, pi, b]
                v = row[b] + legc0[f] * x * np.sqrt(x)
                if v < best:
                    best = v
                    bf, bp, bb = f, pi, b
    return best, bf, bp, bb
