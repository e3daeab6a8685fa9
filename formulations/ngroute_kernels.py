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


# --- cells indexed by the exact number of units sown (``cells="units"``) --------------------
#
# ``V[f, P, U]``: the least ``E - sum_visits pi_g`` over the suffixes of ``m`` visits that start
# at ``f``, remember ``P`` and sow exactly ``U`` units; ``LV[f, P, U]`` the least exact load among
# them (a different suffix may attain it). The legs are priced at ``LV`` (``legs_phase`` above,
# unchanged): both are lower bounds of every suffix of the cell and the energy grows with the
# load, so by induction every cell is at most the value of each suffix in it. ``U`` is exact, so
# the battery needs no price.


@njit(cache=True, nogil=True)
def first_stage_units(
    home: np.ndarray, q: np.ndarray, cost: np.ndarray, cap: np.ndarray, top: float,
    umax: int, vmax: float, V: np.ndarray, LV: np.ndarray, alive: np.ndarray,
    par_v: np.ndarray, record: bool,
) -> None:
    """One visit: ``f`` with ``s <= umax`` units (load at most ``top``), then home; cells whose
    value exceeds ``vmax`` are dropped (no completion can fit the battery)."""
    n = V.shape[0]
    for f in range(n):
        for s in range(1, cap[f] + 1):
            load = q[f] * s
            if s > umax or load > top:
                break
            v = home[f] + cost[f, s]
            if v > vmax:
                continue
            V[f, 1, s] = v
            LV[f, 1, s] = load
            if record:
                par_v[f, 1, s] = s
            alive[f, 1] = True


@njit(cache=True, nogil=True)
def seed_phase_units(
    A: np.ndarray, LA: np.ndarray, alive_a: np.ndarray, q: np.ndarray, cost: np.ndarray,
    cap: np.ndarray, top: float, umax: int, vmax: float, g_lo: int, g_hi: int, V: np.ndarray,
    LV: np.ndarray, alive: np.ndarray, par_v: np.ndarray, record: bool,
) -> None:
    """``s`` units at ``g``: cell ``U`` goes to cell ``U + s`` (at most ``umax``) with the value
    ``A + cost[g, s]`` and the load ``LA + q_g s`` (at most ``top``, the battery's and the seed
    capacity's cap on any take-off load); values above ``vmax`` are dropped."""
    n, npi, nu = A.shape
    for g in range(g_lo, g_hi):
        for pi in range(npi):
            if not alive_a[g, pi]:
                continue
            arow = A[g, pi]
            larow = LA[g, pi]
            vrow = V[g, pi]
            lvrow = LV[g, pi]
            for u in range(nu):
                if arow[u] == np.inf:
                    continue
                for s in range(1, cap[g] + 1):
                    t = u + s
                    load = larow[u] + q[g] * s
                    if t > umax or load > top:
                        break
                    v = arow[u] + cost[g, s]
                    if v > vmax:
                        continue
                    if v < vrow[t]:
                        vrow[t] = v
                        if record:
                            par_v[g, pi, t] = u * 64 + s
                    if load < lvrow[t]:
                        lvrow[t] = load
            for u in range(nu):
                if vrow[u] < np.inf:
                    alive[g, pi] = True
                    break


@njit(cache=True, nogil=True)
def close_units(V: np.ndarray, LV: np.ndarray, alive: np.ndarray, legc0: np.ndarray,
                mass: float, best: np.ndarray, bf: np.ndarray, bp: np.ndarray) -> None:
    """``best[U]``: the least ``V + k d(0, f) (M + LV)^1.5`` over the cells of ``U`` units (the
    take-off leg carries the whole load), ``bf[U], bp[U]`` the cell attaining it."""
    n, npi, nu = V.shape
    for f in range(n):
        for pi in range(npi):
            if not alive[f, pi]:
                continue
            row = V[f, pi]
            for u in range(nu):
                if row[u] == np.inf:
                    continue
                x = mass + LV[f, pi, u]
                v = row[u] + legc0[f] * x * np.sqrt(x)
                if v < best[u]:
                    best[u] = v
                    bf[u] = f
                    bp[u] = pi
