"""Numba kernels of the exact search beyond 26 areas (:mod:`grassland.formulations.ngexact`).

Two parts:

* :func:`prefix_table`: ``F[j, g, b]``, a lower bound on ``E - lam U - sum_visits pi`` of every
  walk of ``j`` visits that leaves the base and ends with the visit of ``g`` (its seeding
  included), after which at least ``L_b = b delta`` seed is still on board. No subsets: the
  walks may repeat areas (only ``h != g`` between two consecutive visits).
* :func:`expand` and :func:`dominance`: the backward labels ``(S, f, U, L, E)`` of the exact
  search, stored as flat arrays of one stage (no table indexed by subsets), pruned by ``F``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .labelling_kernels import _grow  # one array growth for every dtype, as the labelling's
from .ngroute_kernels import new_memory  # (P & N(g)) | {g}, one kernel for both searches


@njit(cache=True, nogil=True)
def shifts(q: np.ndarray, cap: np.ndarray, cmax: int, delta: float) -> np.ndarray:
    """``floor(q_g s / delta)``, robust to the division's rounding (never above the quotient)."""
    n = q.shape[0]
    shift = np.zeros((n, cmax + 1), dtype=np.int64)
    for g in range(n):
        for s in range(1, cap[g] + 1):
            w = q[g] * s
            t = int(np.floor(w / delta))
            while t > 0 and t * delta > w:
                t -= 1
            shift[g, s] = t
    return shift


@njit(cache=True, nogil=True)
def prefix_first(
    legc0: np.ndarray, mass: float, q: np.ndarray, cost: np.ndarray, cap: np.ndarray,
    delta: float, F1: np.ndarray,
) -> None:
    """``F[1, g, {g}, b] = min_s cost[g, s] + k d(0, g) (M + L_b + q_g s)^1.5``: the take-off leg
    carries what is sown at ``g`` and what is still on board after it."""
    n, npm, nbins = F1.shape
    for g in range(n):
        for b in range(nbins):
            best = np.inf
            for s in range(1, cap[g] + 1):
                x = mass + b * delta + q[g] * s
                v = cost[g, s] + legc0[g] * x * np.sqrt(x)
                if v < best:
                    best = v
            F1[g, 1, b] = best


@njit(cache=True, nogil=True)
def prefix_step(
    Fp: np.ndarray, legc: np.ndarray, mass: float, q: np.ndarray, cost: np.ndarray,
    cap: np.ndarray, delta: float, shift: np.ndarray, nbpos: np.ndarray, mapbit: np.ndarray,
    slope: np.ndarray, g_lo: int, g_hi: int, Fn: np.ndarray,
) -> None:
    """One more visit, forwards: ``Fn[g, P', b] = min cost[g, s] + k d(h, g) (M + L_b + q_g
    s)^1.5 + Fp[h, P, b + floor(q_g s / delta)]`` over ``h != g`` whose memory ``P`` does not
    hold ``g``, with ``P' = (P & N(g)) | {g}`` (the ng rule forwards), for ``g`` in a range.
    ``Fp`` holds the plain tables (not :func:`subset_min`'s).

    ``F[j, g, P, b]`` bounds the walks carrying exactly ``L_b`` after ``g``; the load the walk
    before carries, ``L_b + q_g s``, lies ``r = q_g s - delta floor(q_g s / delta)`` above its
    bin's edge, and the value of a walk is convex in the load it carries with a slope at least
    ``1.5 k len sqrt(M + L)`` (``len >= slope[h] / 1.5 k``, the shortest walk of ``j - 1``
    visits to ``h``), so ``slope[h] sqrt(M + L_b') r`` is added to the looked-up entry."""
    n, npm, nbins = Fp.shape
    for g in range(g_lo, g_hi):
        for h in range(n):
            if h == g:
                continue
            pg = nbpos[h, g]
            c = legc[h, g]
            for p in range(npm):
                if pg >= 0 and (p >> pg) & 1:
                    continue
                prev = Fp[h, p]
                if prev[0] == np.inf:
                    continue  # entries grow with b: the whole row is inf
                p2 = new_memory(p, h, g, mapbit)
                row = Fn[g, p2]
                for s in range(1, cap[g] + 1):
                    sh = shift[g, s]
                    if sh >= nbins:
                        break
                    cs = cost[g, s]
                    w = mass + q[g] * s
                    r = q[g] * s - sh * delta
                    if r < 0.0:
                        r = 0.0
                    sr = slope[h] * r
                    for b in range(nbins - sh):
                        pv = prev[b + sh]
                        if pv == np.inf:
                            break  # and so is the rest of the row
                        x = w + b * delta
                        v = cs + c * x * np.sqrt(x) + pv + sr * np.sqrt(mass + (b + sh) * delta)
                        if v < row[b]:
                            row[b] = v


@njit(cache=True, nogil=True)
def walk_slopes(legc: np.ndarray, legc0: np.ndarray, stages: int) -> np.ndarray:
    """``1.5 k A[j, g]``, ``A[j, g]`` the shortest walk of ``j`` visits from the base ending at
    ``g`` (consecutive visits distinct): every leg of a prefix carries the suffix's load, so
    the prefix's value grows with that load at a rate at least ``1.5 k A sqrt(M + L)``."""
    n = legc0.shape[0]
    A = np.full((stages + 1, n), np.inf)
    A[0, :] = 0.0
    for g in range(n):
        A[1, g] = legc0[g]
    for j in range(2, stages + 1):
        for g in range(n):
            best = np.inf
            for h in range(n):
                if h != g and A[j - 1, h] + legc[h, g] < best:
                    best = A[j - 1, h] + legc[h, g]
            A[j, g] = best
    return 1.5 * A


@njit(cache=True, nogil=True)
def subset_min(Fj: np.ndarray, width: int) -> None:
    """In place, ``Z[g, Y, b] = min_{P subset of Y} F[g, P, b]`` (a sum-over-subsets pass): then
    ``Z[g, ~X]`` is the least ``F`` over the memories disjoint from ``X``."""
    n, npm, nbins = Fj.shape
    for g in range(n):
        for k in range(width):
            bit = 1 << k
            for y in range(npm):
                if y & bit:
                    a = Fj[g, y]
                    c = Fj[g, y ^ bit]
                    for b in range(nbins):
                        if c[b] < a[b]:
                            a[b] = c[b]


@njit(cache=True, nogil=True)
def completion(
    Z: np.ndarray, lam: float, pi_rest: float, legc: np.ndarray, mass: float, j: int,
    f: int, mask: np.int64, load: float, units: int, target: int, inv_delta: float,
    nb: np.ndarray, slope: np.ndarray, delta: float,
) -> float:
    """A lower bound on the energy of every prefix of ``j`` visits (the areas not in ``mask``)
    in front of a suffix that starts at ``f`` with ``load`` on board and ``units`` sown, when the
    plan reaches ``target``: ``min_{g not in mask} k d(g, f) (M + load)^1.5 + Z[j, g, the
    memories disjoint from mask, bin(load)] + lam max(target - units, j) + sum_{i not in mask}
    pi_i`` (``Z`` from :func:`subset_min`; a true prefix ends at some ``g`` of ``R`` and its
    memory holds only areas it visited), with the slope term of :func:`prefix_step` for the
    load above the bin's edge."""
    n = legc.shape[0]
    nbins = Z.shape[3]
    width = nb.shape[1]
    full = Z.shape[2] - 1
    b = int(load * inv_delta)
    if b >= nbins:
        return np.inf
    x = mass + load
    leg = x * np.sqrt(x)
    r = load - b * delta
    if r < 0.0:
        r = 0.0
    rs = r * np.sqrt(mass + b * delta)
    best = np.inf
    for g in range(n):
        if (mask >> g) & 1:
            continue
        xs = 0
        for k in range(1, width):
            a = nb[g, k]
            if a >= 0 and (mask >> a) & 1:
                xs |= 1 << k
        v = legc[g, f] * leg + Z[j, g, full & ~xs, b] + slope[j, g] * rs
        if v < best:
            best = v
    need = target - units
    if need < j:
        need = j
    return best + lam * need + pi_rest


@njit(cache=True, nogil=True)
def expand(
    masks: np.ndarray, fs: np.ndarray, Us: np.ndarray, Ls: np.ndarray, Es: np.ndarray,
    lo: int, hi: int, n: int, target: int, top: float, limit: float, slack: float,
    legc: np.ndarray, legc0: np.ndarray, mass: float, q: np.ndarray, unit: np.ndarray,
    cap: np.ndarray, tables: np.ndarray, lams: np.ndarray, pis: np.ndarray,
    inv_delta: float, nb: np.ndarray, slope: np.ndarray, delta: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
           np.ndarray, np.ndarray]:
    """Prepend every area ``g`` not in ``S`` with every ``s`` to the labels ``lo .. hi`` of one
    stage (``m = |S|`` areas placed); keep the children no completion bound rules out.

    Returns the children ``(mask, f, U, L, E, parent, s)`` and ``found``: ``[parent, g, s]`` of
    a complete plan (all areas placed, take-off leg within the battery, ``U >= target``), or
    ``[-1, -1, -1]``. The unit cap: a child keeps at most ``target - (areas left)`` units.
    """
    size = max(16, 4 * (hi - lo))
    om = np.empty(size, dtype=np.int64)
    of = np.empty(size, dtype=np.int8)
    ou = np.empty(size, dtype=np.int32)
    ol = np.empty(size, dtype=np.float64)
    oe = np.empty(size, dtype=np.float64)
    op = np.empty(size, dtype=np.int64)
    os_ = np.empty(size, dtype=np.int8)
    found = np.full(3, -1, dtype=np.int64)
    cnt = 0
    ntab = tables.shape[0]
    pi_all = np.zeros(ntab)
    for t in range(ntab):
        pi_all[t] = pis[t].sum()
    for i in range(lo, hi):
        mask = masks[i]
        f = fs[i]
        m = 0
        mm = mask
        while mm:
            m += mm & 1
            mm >>= 1
        left = n - m - 1  # areas still to place after the child's g
        x = mass + Ls[i]
        leg_in = x * np.sqrt(x)
        rest0 = pi_all.copy()  # the visit prices of the areas not in S, per table
        mm = mask
        k = 0
        while mm:
            if mm & 1:
                for t in range(ntab):
                    rest0[t] -= pis[t, k]
            mm >>= 1
            k += 1
        for g in range(n):
            if (mask >> g) & 1:
                continue
            e0 = Es[i] + legc[g, f] * leg_in
            nmask = mask | (np.int64(1) << g)
            for s in range(1, cap[g] + 1):
                u = Us[i] + s
                if u > target - left:
                    break
                load = Ls[i] + q[g] * s
                if load > top:
                    break
                e = e0 + unit[g] * s
                if e > limit:
                    break
                if left == 0:
                    y = mass + load
                    if e + legc0[g] * y * np.sqrt(y) <= limit and u >= target:
                        found[0] = i
                        found[1] = g
                        found[2] = s
                        return om[:cnt], of[:cnt], ou[:cnt], ol[:cnt], oe[:cnt], op[:cnt], \
                            os_[:cnt], found
                    continue
                pruned = False
                for t in range(ntab):
                    rest = rest0[t] - pis[t, g]
                    c = completion(tables[t], lams[t], rest, legc, mass, left, g, nmask,
                                   load, u, target, inv_delta, nb, slope, delta)
                    if e + c > limit + slack:
                        pruned = True
                        break
                if pruned:
                    continue
                if cnt == size:
                    size *= 2
                    om = _grow(om, size)
                    of = _grow(of, size)
                    ou = _grow(ou, size)
                    ol = _grow(ol, size)
                    oe = _grow(oe, size)
                    op = _grow(op, size)
                    os_ = _grow(os_, size)
                om[cnt] = nmask
                of[cnt] = g
                ou[cnt] = u
                ol[cnt] = load
                oe[cnt] = e
                op[cnt] = i
                os_[cnt] = s
                cnt += 1
    return om[:cnt], of[:cnt], ou[:cnt], ol[:cnt], oe[:cnt], op[:cnt], os_[:cnt], found


@njit(cache=True, nogil=True)
def dominance(keys: np.ndarray, Us: np.ndarray, Ls: np.ndarray, Es: np.ndarray,
              order: np.ndarray) -> np.ndarray:
    """``keep[i]``: label ``order[i]`` is not dominated in its bucket (same ``key`` = ``(S, f)``):
    no kept label before it has ``U >=``, ``L <=`` and ``E <=`` (``order`` sorts by key, then
    load, then energy, so every earlier label of the bucket is at most as heavy)."""
    m = order.shape[0]
    keep = np.zeros(m, dtype=np.bool_)
    start = 0
    kept = np.empty(m, dtype=np.int64)
    while start < m:
        key = keys[order[start]]
        end = start
        while end < m and keys[order[end]] == key:
            end += 1
        nk = 0
        for a in range(start, end):
            i = order[a]
            dom = False
            for c in range(nk):
                k = kept[c]
                if Us[k] >= Us[i] and Es[k] <= Es[i]:
                    dom = True
                    break
            if not dom:
                keep[a] = True
                kept[nk] = i
                nk += 1
        start = end
    return keep
