"""Numba kernels of the exact labelling algorithm (see :mod:`.labelling` for the method).

Areas are numbered ``0 .. n-1``; a set of areas is a bit mask. Distance node ``a + 1`` is area
``a`` and node 0 the base. A *stage* holds the labels of every suffix with the same number of
areas, grouped in buckets ``(mask, f)``: ``mask`` the set of areas placed at the end of the tour,
``f`` the first area of that suffix (``f == n`` stands for the base, used only by the empty suffix
of stage 0). A label is ``(U, L, E)``: units sown in the suffix, seed load carried into ``f`` and
energy of the suffix (its seeding, photography and the legs out of ``f`` up to the base).

The kernels release the GIL so that a stage's expansion runs on several Python threads. The
Held-Karp table ``hk`` is the compact one of :func:`grassland.core.tours.held_karp_table`
(float64 up to 21 areas, float32 rounded down above); so are the rows of the load-path table
``tab`` (at least one row at every N).
"""

from __future__ import annotations

from collections import namedtuple
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numba
import numpy as np

from grassland.core.tours import hk_index, popcount, prefix_popcount


@numba.njit(cache=True)
def layer_ranks(n: int) -> np.ndarray:
    """``rank[mask]``: the position of ``mask`` among the masks of its popcount, in increasing
    order (the order :func:`_next_same_popcount` walks them in)."""
    rank = np.empty(1 << n, dtype=np.int32)
    seen = np.zeros(n + 1, dtype=np.int64)
    for m in range(1 << n):
        c = popcount(m)
        rank[m] = seen[c]
        seen[c] += 1
    return rank


@numba.njit(cache=True, inline="always")
def _next_same_popcount(z: int) -> int:
    """The next larger integer with the same number of set bits (Gosper's hack)."""
    c = z & -z
    r = z + c
    return (((r ^ z) >> 2) // c) | r


@numba.njit(cache=True, inline="always")
def _slot_out(z: int, j: int) -> int:
    """Slot of area ``j`` (not in ``z``) among the areas outside ``z``, in increasing order."""
    return popcount(~z & ((1 << j) - 1))


@numba.njit(cache=True)
def _layer_width(n: int) -> int:
    """Entries of the largest layer of ``go``: ``max_k C(n, k) (n - k)``, at least ``n``."""
    width = n
    c = 1
    for k in range(1, n + 1):
        c = c * (n - k + 1) // k
        if c * (n - k) > width:
            width = c * (n - k)
    return width


@numba.njit(cache=True, nogil=True)
def load_path_table(
    dist: np.ndarray,
    q: np.ndarray,
    n: int,
    mass: float,
    load: float,
    rank: np.ndarray,
    out: np.ndarray,
    shrink: float,
) -> None:
    """``out[R]``: least ``sum_legs d (M + load + seeds of R still ahead)^1.5``.

    Over every path from the base through exactly the areas ``R`` with one unit each (the leg
    on to the suffix is not included). ``O(2^n n^2)`` time. The dynamic programme goes layer by
    layer (``|Z|`` areas): ``go[Z, j]``, the least cost from area ``j`` (not in ``Z``) through all
    of ``Z``, is kept for two layers only (float64, about ``2 C(n, n/2) n/2`` entries: 1.1 GB at
    ``n = 25`` instead of ``2^n n``); ``rank`` is :func:`layer_ranks`. Entries are multiplied
    by ``shrink`` before they are stored in ``out`` (``1 - 2^-23`` for a float32 ``out``: the
    stored value never exceeds the double-precision one, so it stays a lower bound).
    """
    width = _layer_width(n)
    prev = np.zeros(width)  # layer 0: from any j through nothing costs 0
    cur = np.zeros(width)
    vals = np.empty(n)
    hs = np.empty(n, dtype=np.int64)
    lb = mass + load
    out[0] = 0.0
    for k in range(1, n + 1):
        z = (1 << k) - 1
        top = 1 << n
        while z < top:
            qs = 0.0
            nh = 0
            for h in range(n):
                if (z >> h) & 1:
                    qs += q[h]
                    zh = z ^ (1 << h)
                    vals[nh] = prev[rank[zh] * (n - k + 1) + _slot_out(zh, h)]
                    hs[nh] = h
                    nh += 1
            pz = (lb + qs) * np.sqrt(lb + qs)
            row = rank[z] * (n - k)
            t = 0
            for j in range(n):
                if (z >> j) & 1:
                    continue
                best = np.inf
                for a in range(nh):
                    v = dist[j + 1, hs[a] + 1] * pz + vals[a]
                    if v < best:
                        best = v
                cur[row + t] = best
                t += 1
            best = np.inf
            for a in range(nh):
                v = dist[0, hs[a] + 1] * pz + vals[a]
                if v < best:
                    best = v
            out[z] = best * shrink
            if z == top - 1:
                break
            z = _next_same_popcount(z)
        prev, cur = cur, prev


def table_dtype(n: int) -> type:
    """float64 tables up to ``FLOAT64_MAX_AREAS`` areas, float32 (rounded down) above."""
    return np.float64 if n <= FLOAT64_MAX_AREAS else np.float32


#: Up to this many areas the tables are float64; above, float32 (half the memory).
FLOAT64_MAX_AREAS = 21


def load_path_scratch_bytes(n: int) -> int:
    """Memory one :func:`load_path_table` call needs beside its output: two float64 layers."""
    return 2 * 8 * int(_layer_width(n))


def load_path_tables(
    dist: np.ndarray, q: np.ndarray, n: int, mass: float, loads: np.ndarray, threads: int = 1,
    pool: Any = None,
) -> np.ndarray:
    """:func:`load_path_table` for every load of ``loads`` (rows), on ``threads`` threads, or as
    jobs of ``pool`` (a ``concurrent.futures`` executor whose other jobs share its threads)."""
    if pool is None and threads > 1:
        with ThreadPoolExecutor(threads) as own:
            return load_path_tables(dist, q, n, mass, loads, pool=own)
    dtype = table_dtype(n)
    shrink = 1.0 if dtype == np.float64 else 1.0 - 2.0**-23
    tab: np.ndarray = np.zeros((loads.shape[0], 1 << n), dtype=dtype)
    if loads.shape[0] == 0:
        return tab
    rank = layer_ranks(n)
    if pool is None:
        for b in range(loads.shape[0]):
            load_path_table(dist, q, n, mass, float(loads[b]), rank, tab[b], shrink)
        return tab
    futures = [
        pool.submit(load_path_table, dist, q, n, mass, float(loads[b]), rank, tab[b], shrink)
        for b in range(loads.shape[0])
    ]
    for f in futures:
        f.result()
    return tab


@numba.njit(cache=True)
def next_masks(prev_masks: np.ndarray, prev_alive: np.ndarray, n: int) -> np.ndarray:
    """Sorted masks of the next stage: every ``mask | g`` of a previous mask that has labels."""
    seen = np.zeros(1 << n, dtype=np.bool_)
    count = 0
    for i in range(prev_masks.shape[0]):
        if not prev_alive[i]:
            continue
        m = prev_masks[i]
        for g in range(n):
            if (m >> g) & 1:
                continue
            nm = m | (1 << g)
            if not seen[nm]:
                seen[nm] = True
                count += 1
    out = np.empty(count, dtype=np.int64)
    c = 0
    for nm in range(1 << n):
        if seen[nm]:
            out[c] = nm
            c += 1
    return out


@numba.njit(cache=True, inline="always")
def _pow15(x: float) -> float:
    return x * np.sqrt(x)


@numba.njit(cache=True)
def _grow(a: np.ndarray, need: int) -> np.ndarray:
    """``a`` itself if it holds ``need`` entries, else a copy at least twice as long (its first
    ``len(a)`` entries kept). One function for every dtype: numba compiles one version per
    array type it is called with (int16, int32, int64, float64 here)."""
    if need <= a.shape[0]:
        return a
    b = np.empty(max(need, 2 * a.shape[0]), dtype=a.dtype)
    b[: a.shape[0]] = a
    return b


@numba.njit(cache=True, inline="always")
def _insert_sorted(keys: np.ndarray, vals: np.ndarray, n: int, key: float, val) -> None:  # type: ignore[no-untyped-def]
    """Insert ``(key, val)`` into the first ``n`` entries of ``keys``/``vals``, sorted by key."""
    j = n
    while j > 0 and keys[j - 1] > key:
        keys[j] = keys[j - 1]
        vals[j] = vals[j - 1]
        j -= 1
    keys[j] = key
    vals[j] = val


@numba.njit(cache=True)
def extras_bound(
    need: int,
    price: np.ndarray,
    r_ec: np.ndarray,
    r: int,
    cost: np.ndarray,
    room: np.ndarray,
) -> float:
    """Least energy of ``need`` units beyond one per remaining area, priced area by area.

    ``price[i]`` is a lower bound on the energy of one more unit at remaining area ``i`` and
    ``r_ec[i]`` its room ``c_i - 1``: fill the cheapest first. ``inf`` when the room is too small.
    ``cost``/``room`` are scratch.
    """
    for i in range(r):
        _insert_sorted(cost, room, i, price[i], r_ec[i])
    total = 0.0
    left = need
    for i in range(r):
        take = room[i] if room[i] < left else left
        total += take * cost[i]
        left -= take
        if left == 0:
            return total
    return np.inf


@numba.njit(cache=True)
def extras_fill(
    need: int, price: np.ndarray, r_ec: np.ndarray, r: int, take: np.ndarray
) -> None:
    """The cheapest-first fill of :func:`extras_bound` per area: ``take[i]`` extras at ``i``."""
    for i in range(r):
        take[i] = 0
    left = need
    while left > 0:
        best = -1
        for i in range(r):
            if take[i] < r_ec[i] and (best < 0 or price[i] < price[best]):
                best = i
        if best < 0:
            return
        t = r_ec[best] - take[best]
        if t > left:
            t = left
        take[best] += t
        left -= t


#: Most areas whose extras :func:`extras_position_bound` assigns to visiting ranks (a subset DP
#: of ``2^K K`` steps); a fill that uses more areas keeps the plain bound.
POSITION_MAX_AREAS = 8


@numba.njit(cache=True, nogil=True)
def arrival_bounds(hk: np.ndarray, n: int) -> np.ndarray:
    """``A[j, i]``: the shortest path from the base through at least ``j`` areas ending at ``i``.

    An area that a path from the base visits ``j``-th or later is reached after at least
    ``A[j, i]``: the least entry ``(mask, i)`` of the compact Held-Karp table ``hk`` over the
    masks of popcount ``j`` or more (``A[1, i] = d(0, i)`` up to the table's rounding down).
    Row 0 is 0.
    """
    out = np.full((n + 1, n), np.inf)
    out[0, :] = 0.0
    for mask in range(1, 1 << n):
        pc = popcount(mask)
        slot = prefix_popcount(mask)
        t = 0
        for i in range(n):
            if (mask >> i) & 1:
                if hk[slot + t] < out[pc, i]:
                    out[pc, i] = hk[slot + t]
                t += 1
    # "at least j areas": the least over j' >= j (the same with the triangle inequality, but
    # then it does not rest on it, nor on rounding)
    for j in range(n - 1, 0, -1):
        for i in range(n):
            if out[j + 1, i] < out[j, i]:
                out[j, i] = out[j + 1, i]
    return out


@numba.njit(cache=True, inline="always")
def _slope_integral(
    x: float, r: int, end: np.ndarray, acc: np.ndarray, sz: np.ndarray, tail_sz: float
) -> float:
    """Integral from 0 to ``x`` of a step function: ``sz[j]`` on ``(end[j - 1], end[j]]``."""
    if x > end[r - 1]:
        return acc[r - 1] + (x - end[r - 1]) * tail_sz
    lo = 0
    hi = r - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if end[mid] >= x:
            hi = mid
        else:
            lo = mid + 1
    return acc[lo] - (end[lo] - x) * sz[lo]


@numba.njit(cache=True)
def _lagrangian(
    lam: float,
    need: int,
    nc: int,
    price: np.ndarray,
    idx: np.ndarray,
    pr: np.ndarray,
    r_ec: np.ndarray,
    dp: np.ndarray,
) -> float:
    """``lam need - max_rank sum room (lam - p)^+`` over the candidates cheaper than ``lam``."""
    na = 0
    for c in range(nc):
        if price[idx[c]] >= lam:
            break
        na += 1
    dp[0] = 0.0
    for m in range(1, 1 << na):
        pc = popcount(m) - 1
        v = -1.0
        for c in range(na):
            if (m >> c) & 1:
                g = lam - pr[c, pc]
                w = dp[m ^ (1 << c)] + (r_ec[idx[c]] * g if g > 0.0 else 0.0)
                if w > v:
                    v = w
        dp[m] = v
    return lam * need - dp[(1 << na) - 1]


@numba.njit(cache=True)
def extras_position_bound(
    need: int,
    price: np.ndarray,
    r_ec: np.ndarray,
    r_u: np.ndarray,
    r_q: np.ndarray,
    r_area: np.ndarray,
    d_rad: np.ndarray,
    arrive: np.ndarray,
    end: np.ndarray,
    acc: np.ndarray,
    sz: np.ndarray,
    nseg: int,
    tail_sz: float,
    r: int,
    idx: np.ndarray,
    pr: np.ndarray,
    dp: np.ndarray,
    bp: np.ndarray,
) -> float:
    """A lower bound on the extras' energy that knows the areas with extras are visited in turn.

    Remaining area ``i`` (radial order, area ``r_area[i]``, radial distance ``d_rad[i]``) prices
    one more unit at ``price[i] = r_u[i] + r_q[i] S(d_rad[i])``: its seeding plus the slope
    integral ``S`` of its weight from the base to its radial distance (``S`` is given by its
    values ``acc`` at the ends ``end[:nseg]`` of its steps, the steps ``sz`` and the slope
    ``tail_sz`` beyond). The area with extras that the path visits ``j``-th among them (``j = 0,
    1, ...``) is at least its ``j + 1``-th area, so its extras ride at least
    ``arrive[j + 1, area]`` (:func:`arrival_bounds`): price
    ``p(i, j) = r_u[i] + r_q[i] S(max(d_rad[i], arrive[j + 1, r_area[i]]))``. For any ``lam``
    (weak duality of the fill) the least energy of ``need`` extras is at least ``lam need -
    max_rank sum_i room_i (lam - p(i, rank(i)))^+`` over one-to-one rankings of the areas with
    ``price[i] < lam`` (those above ``lam`` gain nothing at any rank); the best ranking is a
    subset DP over at most :data:`POSITION_MAX_AREAS` areas. ``lam`` is searched (ternary, over
    the sorted breaks ``p(i, j)``) between the marginal price of the cheapest-first fill and
    the next area's price. At least the plain cheapest-first fill (:func:`extras_bound`),
    ``inf`` when the room is too small. ``idx``, ``pr``, ``dp``, ``bp``: scratch. (The caller
    tries the plain fill on the same prices first, with :func:`extras_bound`: its direct sort is
    cheaper, and it prunes most labels before this one is needed.)
    """
    for i in range(r):  # indices by increasing price
        c = price[i]
        j = i
        while j > 0 and price[idx[j - 1]] > c:
            idx[j] = idx[j - 1]
            j -= 1
        idx[j] = i
    left = need
    plain = 0.0
    last = -1
    nfill = 0
    for t in range(r):
        a = idx[t]
        if r_ec[a] == 0:
            continue
        take = r_ec[a] if r_ec[a] < left else left
        plain += take * price[a]
        left -= take
        last = t
        nfill += 1
        if left == 0:
            break
    if left > 0:
        return np.inf
    if need == 0:
        return 0.0
    lam_lo = price[idx[last]]
    lam_hi = np.inf
    for t in range(last + 1, r):
        if r_ec[idx[t]] > 0:
            lam_hi = price[idx[t]]
            break
    # the areas that can gain at the largest lam tried (price < lam_hi), then their prices at
    # every rank they can take
    nc = 0
    for t in range(r):
        a = idx[t]
        if price[a] >= lam_hi:
            break
        if r_ec[a] == 0:
            continue
        if nc == POSITION_MAX_AREAS:
            return plain
        idx[nc] = a  # idx[:nc] now lists the candidates (their sorted order is kept)
        nc += 1
    for c in range(nc):
        a = idx[c]
        for j in range(nc):
            x = arrive[j + 1, r_area[a]] if j + 1 < arrive.shape[0] else np.inf
            if x < d_rad[a]:  # its radial distance holds anyway: then p(a, 0) = price[a]
                x = d_rad[a]
            if x < np.inf:
                pr[c, j] = r_u[a] + r_q[a] * _slope_integral(x, nseg, end, acc, sz, tail_sz)
            else:
                pr[c, j] = np.inf
    # B(lam) = lam need - F(lam) is concave (F, a max of convex functions, is convex) and
    # piecewise linear with breaks at the prices p(c, j): search its breaks in [lam_lo, lam_hi]
    # (every lam gives a valid bound, so an inexact search only loses tightness)
    nb = 1
    bp[0] = lam_lo
    for c in range(nc):
        for j in range(nc):
            v = pr[c, j]
            if lam_lo < v < lam_hi:
                bp[nb] = v
                nb += 1
    if lam_hi < np.inf:
        bp[nb] = lam_hi
        nb += 1
    bps = np.sort(bp[:nb])
    best = plain
    lo = 0
    hi = nb - 1
    while hi - lo > 2:
        m1 = lo + (hi - lo) // 3
        m2 = hi - (hi - lo) // 3
        b1 = _lagrangian(bps[m1], need, nc, price, idx, pr, r_ec, dp)
        b2 = _lagrangian(bps[m2], need, nc, price, idx, pr, r_ec, dp)
        if b1 > best:
            best = b1
        if b2 > best:
            best = b2
        if b1 < b2:
            lo = m1 + 1
        elif b1 > b2:
            hi = m2 - 1
        else:
            lo = m1
            hi = m2
    for t in range(lo, hi + 1):
        b = _lagrangian(bps[t], need, nc, price, idx, pr, r_ec, dp)
        if b > best:
            best = b
    return best


@numba.njit(cache=True, inline="always")
def flight_room(e_b: float, u_b: int, target: int, r: int, u_rest: float, u_min: float,
                limit: float) -> float:
    """Most energy a completion of a label ``(U, E) = (u_b, e_b)`` that reaches ``target`` can
    spend in flight: the battery less ``E``, one unit of work at each of the ``r`` remaining areas
    (``u_rest``) and the missing ``target - u_b - r`` units at the cheapest work ``u_min``."""
    need = target - u_b - r
    room = limit - e_b - u_rest
    if need > 0:
        room -= need * u_min
    return room if room > 0.0 else 0.0


@numba.njit(cache=True, inline="always")
def load_dominates(u_a: int, l_a: float, e_a: float, u_b: int, l_b: float, e_b: float,
                   mass: float, room_b: float) -> bool:
    """Load dominance (valid when the seed capacity cannot bind): label ``A`` dominates ``B`` of
    its bucket if ``U_A >= U_B`` and ``E_A + rho F_B <= E_B``, ``rho = ((M + L_A) / (M + L_B))^1.5
    - 1`` and ``F_B = room_b`` (:func:`flight_room`). Every leg of a completion carries
    ``L + X`` (``X >= 0``) and its cost grows from ``B`` to ``A`` by at most the factor ``rho + 1``
    (the ratio falls with ``X``), so any completion of ``B`` within the battery that reaches the
    target costs no more behind ``A``. With ``L_A <= L_B`` this is the plain rule."""
    if u_a < u_b:
        return False
    if l_a <= l_b:
        return e_a <= e_b
    x = (mass + l_a) / (mass + l_b)
    return e_a + (x * np.sqrt(x) - 1.0) * room_b <= e_b


#: The instance and the bound's tables as :func:`expand_stage` reads them (built once per search
#: by :mod:`.labelling`): ``q``, ``u`` (work of one unit), ``cap``, ``dist``, ``order_d0`` (areas
#: by radial distance), ``hk`` (compact Held-Karp table), ``tab`` and ``tab_loads`` (load-path
#: table and its loads), ``arrive`` (:func:`arrival_bounds`), ``mass``, ``k``, ``limit`` (the
#: battery), ``prune_limit`` (with the pruning slack), ``seed_cap``, ``n`` and ``load_dominance``.
Model = namedtuple(
    "Model",
    "q u cap dist order_d0 hk tab tab_loads arrive mass k limit prune_limit seed_cap n "
    "load_dominance",
)
#: Five label arrays that grow together: units, load, energy, parent index and sigma.
_Labels = namedtuple("_Labels", "u l e par sig")
#: What one new mask knows about its remaining areas ``R`` (the same for all its buckets):
#: per remaining area in radial order (``r_u`` work at sigma 1, ``r_q = 1.5 k q``, ``r_qq = q``,
#: ``r_ec = c - 1`` room for extras, ``r_area``, ``end_d`` radial distance), the radial load
#: segments (``seg_len``, ``seg_q``), ``ext_floor[need]`` (a floor of the extras part for the whole
#: mask) and the scalars of the bound.
_Rest = namedtuple(
    "_Rest",
    "r_u r_q r_qq r_ec r_area end_d seg_len seg_q ext_floor rest r nseg d_far u_rest q_rest plen "
    "q_min u_min u_cap room_total",
)
#: Scratch of the extras pricings, allocated once per call (contents never carried over).
_Work = namedtuple(
    "_Work",
    "price cost room take xh acc_d sz_d p_idx p_pr p_dp p_bp ev_pos ev_w m_end m_acc m_sz price4",
)

@numba.njit(cache=True, inline="always")
def _new_labels(size: int) -> Any:
    """Empty label arrays of ``size`` entries (int32 units, float loads and energies, int64
    parents, int16 sigmas: 11 bytes per label are what the reconstruction keeps)."""
    return _Labels(
        np.empty(size, dtype=np.int32),
        np.empty(size),
        np.empty(size),
        np.empty(size, dtype=np.int64),
        np.empty(size, dtype=np.int16),
    )


@numba.njit(cache=True, inline="always")
def _grow_labels(b: Any, need: int) -> Any:
    """The five arrays of ``b`` with room for ``need`` labels (the kept entries copied)."""
    return _Labels(_grow(b.u, need), _grow(b.l, need), _grow(b.e, need), _grow(b.par, need),
                   _grow(b.sig, need))


@numba.njit(cache=True, inline="always")
def _work_arrays(n: int) -> Any:
    """The scratch of the bound's pricings (:data:`_Work`) for ``n`` areas."""
    return _Work(
        np.empty(n),
        np.empty(n),
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(n, dtype=np.int64),
        np.empty((POSITION_MAX_AREAS, POSITION_MAX_AREAS)),
        np.empty(1 << POSITION_MAX_AREAS),
        np.empty(POSITION_MAX_AREAS * POSITION_MAX_AREAS + 2),
        np.empty(n),
        np.empty(n),
        np.empty(2 * n),
        np.empty(2 * n),
        np.empty(2 * n),
        np.empty(n),
    )


@numba.njit(cache=True, inline="always")
def _remaining(
    mask: int, target: int, md: Any, d0: np.ndarray, rs: Any, w: Any, ext_floor: np.ndarray
) -> Any:
    """The remaining areas ``R`` of a new ``mask`` and the parts of the bound that depend on
    ``R`` only (:data:`_Rest`; the arrays of ``rs`` are reused, ``ext_floor`` grown if needed).

    Why the parts are valid for every label of the mask: the radial segments (area ``i`` is
    reached no earlier than ``d(0, i)`` along any path, so the stretch ``[d_(j-1), d_(j))``
    carries at least the seeds still ahead), the shortest path through ``R`` (the Held-Karp
    table's least entry over the last area), the unit cap ``T - |R|`` and the extras floor:
    every suffix of ``mask`` carries at least ``q(mask)``, so prices at that load are below the
    prices of any label here.
    """
    n = md.n
    q = md.q
    u = md.u
    order_d0 = md.order_d0
    r_u, r_q, r_qq, r_ec, r_area, end_d = rs.r_u, rs.r_q, rs.r_qq, rs.r_ec, rs.r_area, rs.end_d
    seg_len, seg_q = rs.seg_len, rs.seg_q
    rest = ((1 << n) - 1) & ~mask
    # the remaining areas: their work at sigma = 1, seeds, and data of the two bounds
    r = 0
    u_rest = 0.0
    q_rest = 0.0
    for idx in range(n):
        i = order_d0[idx]  # radial order: r_* align with the segments below
        if (rest >> i) & 1:
            u_rest += u[i]
            q_rest += q[i]
            r_u[r] = u[i]
            r_q[r] = 1.5 * md.k * q[i]
            r_qq[r] = q[i]
            r_ec[r] = md.cap[i] - 1
            r_area[r] = i
            end_d[r] = d0[i]
            r += 1
    # radial load bound: area i is reached no earlier than d(0, i) along the path, so the
    # stretch [d_(j-1), d_(j)) carries at least the seeds of the areas still ahead
    nseg = 0
    last = 0.0
    q_ahead = q_rest
    for idx in range(n):
        i = order_d0[idx]
        if (rest >> i) & 1:
            seg_len[nseg] = d0[i] - last
            seg_q[nseg] = q_ahead
            q_ahead -= q[i]
            last = d0[i]
            nseg += 1
    # shortest path from the base through the remaining areas (for the slope of ``tab``)
    plen = 0.0
    if r > 0:
        plen = np.inf
        slot = prefix_popcount(rest)
        for t in range(r):
            if md.hk[slot + t] < plen:
                plen = md.hk[slot + t]
    q_min = np.inf  # lightest remaining unit: what a seed capacity leaves room for
    for t in range(r):
        if r_qq[t] < q_min:
            q_min = r_qq[t]
    u_cap = target - r  # a suffix never needs more units than the target leaves it
    u_min = np.inf  # cheapest work of one more unit at a remaining area
    for t in range(r):
        if r_u[t] < u_min:
            u_min = r_u[t]
    # a cheap floor of the extras part for the whole mask: every suffix of ``mask`` carries
    # at least q(mask), so prices at that load are below the prices of any label here
    q_mask = 0.0
    for i in range(n):
        if (mask >> i) & 1:
            q_mask += q[i]
    price, cost, room = w.price, w.cost, w.room
    room_total = 0
    acc = 0.0
    for j in range(r):
        acc += seg_len[j] * np.sqrt(md.mass + q_mask + seg_q[j])
        price[j] = r_u[j] + r_q[j] * acc
        room_total += r_ec[j]
    if ext_floor.shape[0] < room_total + 1:
        ext_floor = np.empty(2 * room_total + 1)
    for need in range(room_total + 1):
        ext_floor[need] = 0.0
    # fill by increasing price: ext_floor[need] = cheapest ``need`` extras
    extras_bound(0, price, r_ec, r, cost, room)  # sorts into cost/room
    c = 1
    for j in range(r):
        for _t in range(room[j]):
            ext_floor[c] = ext_floor[c - 1] + cost[j]
            c += 1
    return _Rest(r_u, r_q, r_qq, r_ec, r_area, end_d, seg_len, seg_q, ext_floor, rest, r, nseg,
                 last, u_rest, q_rest, plen, q_min, u_min, u_cap, room_total)


@numba.njit(cache=True, inline="always")
def _entry_legs(rest: int, r: int, d_far: float, g: int, hk: np.ndarray, dist: np.ndarray,
                n: int) -> tuple[float, float]:
    """``(tail, last_leg)`` of the new first area ``g``: how much longer than the farthest
    radial distance ``d_far`` the shortest path from the base through ``R`` (``rest``, ``r``
    areas) to ``g`` is (flown at least at the label's load), and the cheapest leg into ``g``
    from an area of ``R`` (the path through ``R`` enters ``g`` from one of them). Both are lower
    bounds for every order of ``R``."""
    if r > 0:
        tail = hk[hk_index(rest | (1 << g), g)] - d_far
        if tail < 0.0:
            tail = 0.0
    else:
        tail = 0.0
    last_leg = np.inf  # the path through R enters g from some area of R
    for i in range(n):
        if (rest >> i) & 1 and dist[i + 1, g + 1] < last_leg:
            last_leg = dist[i + 1, g + 1]
    return tail, last_leg


@numba.njit(cache=True, inline="always")
def _table_flight(tab: np.ndarray, tab_loads: np.ndarray, rest: int, plen: float, mass: float,
                  l2: float, last_leg: float) -> float:
    """The one-unit flight through ``R`` into ``g`` by the load-path table (divided by ``k``).

    The row at the largest tabulated load ``<= l2``, raised linearly to ``l2`` by its tangent
    slope over the shortest path ``plen`` through ``R`` (convexity of ``(M + x)^1.5``: a tangent
    lies below), plus the cheapest leg into ``g`` at load ``l2``. Valid for any order of ``R``,
    and it grows with ``l2`` (so with ``s``)."""
    nb = tab_loads.shape[0]
    l_top = tab_loads[nb - 1]
    bi = int((nb - 1) * np.sqrt(l2 / l_top)) if l2 < l_top else nb - 1
    while bi + 1 < nb and tab_loads[bi + 1] <= l2:
        bi += 1
    while bi > 0 and tab_loads[bi] > l2:
        bi -= 1
    lo_b = tab_loads[bi]
    slope = 1.5 * np.sqrt(mass + lo_b)
    path = tab[bi, rest] + slope * (l2 - lo_b) * plen
    path += last_leg * _pow15(mass + l2)
    return path


@numba.njit(cache=True, inline="always")
def _radial_flight(seg_len: np.ndarray, seg_q: np.ndarray, nseg: int, mass: float, l2: float,
                   tail: float) -> float:
    """The one-unit flight by the radial load profile (divided by ``k``): each segment carries
    at least ``l2`` plus the seeds of the areas farther out, and the path's length beyond the
    farthest radial distance (``tail``) at least ``l2``. Grows with ``l2``."""
    rad = tail * _pow15(mass + l2)
    for j in range(nseg):
        rad += seg_len[j] * _pow15(mass + l2 + seg_q[j])
    return rad


@numba.njit(cache=True, inline="always")
def _first_pricing(price: np.ndarray, seg_len: np.ndarray, seg_q: np.ndarray, r_u: np.ndarray,
                   r_q: np.ndarray, r: int, mass: float, l2: float) -> None:
    """``price[j]``: one more unit at the ``j``-th nearest remaining area. It is carried
    through segments ``0..j``, each already carrying its load bound, so by convexity it costs
    at least ``1.5 k sqrt(M + load) q`` per unit of distance, plus its work ``r_u``."""
    acc = 0.0
    for j in range(r):
        acc += seg_len[j] * np.sqrt(mass + l2 + seg_q[j])
        price[j] = r_u[j] + r_q[j] * acc


@numba.njit(cache=True, inline="always")
def _dominance(c: Any, ncand: int, o: Any, count: int, target: int,
               sufmin: np.ndarray) -> tuple[Any, int]:
    """Append the candidates that no other candidate dominates (units ``>=``, load ``<=``,
    energy ``<=``) to ``o`` from ``count`` on; returns ``o`` (grown if needed) and the new
    count. In load order a candidate is dominated iff a kept one has units ``>=`` and energy
    ``<=``; ``sufmin[v]`` is the least energy of the kept labels with units ``>= v``. Safe: any
    completion of the dominated label applied to the dominating one uses no more energy (energy
    grows with the carried load) and restores no fewer units."""
    cu, cl, ce, cpar, csig = c.u, c.l, c.e, c.par, c.sig
    order = np.argsort(cl[:ncand])
    umin = target
    for ci in range(ncand):
        if cu[ci] < umin:
            umin = cu[ci]
    for v in range(umin, target + 1):
        sufmin[v] = np.inf
    need_room = count + ncand
    if need_room > o.u.shape[0]:
        o = _grow_labels(o, need_room)
    ou, ol, oe, opar, osig = o.u, o.l, o.e, o.par, o.sig
    for oi in range(ncand):
        ci = order[oi]
        uu = cu[ci]
        ee = ce[ci]
        if sufmin[uu] <= ee:
            continue
        v = uu
        while v >= umin and sufmin[v] > ee:
            sufmin[v] = ee
            v -= 1
        ou[count] = uu
        ol[count] = cl[ci]
        oe[count] = ee
        opar[count] = cpar[ci]
        osig[count] = csig[ci]
        count += 1
    return o, count


@numba.njit(cache=True, inline="always")
def _load_dominance(o: Any, count0: int, count: int, keep2: np.ndarray, rs: Any, md: Any,
                    target: int) -> tuple[int, np.ndarray]:
    """Drop the survivors of the plain rule in ``o[count0:count]`` that a heavier survivor
    load-dominates (:func:`load_dominates`; only when the seed capacity cannot bind). Scanned in
    decreasing load, each against the (up to 64) nearest heavier survivors; a label the plain
    rule removed is dominated by whatever removed its dominator, so a kept label always stands
    for it. Returns the new count and the scratch ``keep2`` (grown if needed)."""
    ou, ol, oe, opar, osig = o.u, o.l, o.e, o.par, o.sig
    r, u_rest, u_min = rs.r, rs.u_rest, rs.u_min
    mass, prune_limit = md.mass, md.prune_limit
    if keep2.shape[0] < count - count0:
        keep2 = np.empty(2 * (count - count0), dtype=np.int64)
    nk = 0
    for bi_ in range(count - 1, count0 - 1, -1):
        ub = ou[bi_]
        lb_ = ol[bi_]
        eb = oe[bi_]
        room_b = flight_room(eb, ub, target, r, u_rest, u_min, prune_limit)
        dom = False
        lo_t = nk - 64
        if lo_t < 0:
            lo_t = 0
        for t in range(nk - 1, lo_t - 1, -1):
            a = keep2[t]
            if load_dominates(ou[a], ol[a], oe[a], ub, lb_, eb, mass, room_b):
                dom = True
                break
        if not dom:
            keep2[nk] = bi_
            nk += 1
    if nk < count - count0:
        for t in range(nk):
            src = keep2[nk - 1 - t]
            dst = count0 + t
            ou[dst] = ou[src]
            ol[dst] = ol[src]
            oe[dst] = oe[src]
            opar[dst] = opar[src]
            osig[dst] = osig[src]
        count = count0 + nk
    return count, keep2


@numba.njit(cache=True, nogil=True)
def expand_stage(masks: np.ndarray, parents: Any, md: Any, target: int):  # type: ignore[no-untyped-def]
    """Labels of the next stage for the new ``masks`` (pull: each new bucket reads its parents).

    ``parents`` is ``(prev_pos, prev_off, U, L, E)`` of the previous stage (``prev_pos[mask]``:
    its position there, ``-1`` when absent; ``prev_off``: its bucket offsets), ``md`` the
    :data:`Model`. The steps, per new mask: its remaining areas and the parts of the bound that
    depend on them alone (:func:`_remaining`); per bucket ``(mask, g)``: the entry legs into
    ``g`` (:func:`_entry_legs`), every label of the buckets ``(mask - g, f)`` extended by ``g``
    with ``sigma_g = s`` and kept if its completion bound fits the battery (in the loop below:
    the one-unit flight by :func:`_table_flight` and :func:`_radial_flight`, then the extras'
    four pricings, :func:`_first_pricing` first), then dominance (:func:`_dominance`, then
    :func:`_load_dominance` when it is on).

    The per-label pricings stay in the loop, not in helpers: numba inlines a helper's array
    arguments with a reference count each, and the second and fourth pricings (15-17 arrays,
    reached for most labels) cost 4-17 % more CPU as helpers (measured on large-s900-n20-i2,
    docs/labelling.md, "Code layout").

    Returns
    -------
    tuple
        ``off`` (bucket offsets, ``len(masks) * (n + 1) + 1``; bucket ``mi * (n + 1) + g``),
        ``U``, ``L``, ``E``, ``parent`` (index into the previous stage) and ``sig`` (sigma of the
        bucket's first area) of the kept labels, and the number of labels created (passed the
        bound, before dominance).
    """
    n = md.n
    stride = n + 1
    k, mass, limit, prune_limit, seed_cap = md.k, md.mass, md.limit, md.prune_limit, md.seed_cap
    q, u, cap, dist, hk, tab, tab_loads = md.q, md.u, md.cap, md.dist, md.hk, md.tab, md.tab_loads
    arrive = md.arrive
    prev_pos, prev_off, p_u, p_l, p_e = parents
    nm = masks.shape[0]
    off = np.zeros(nm * stride + 1, dtype=np.int64)
    o = _new_labels(1024)
    cu, cl, ce, cpar, csig = _new_labels(1024)
    sufmin = np.empty(target + 2)
    rs = _Rest(np.empty(n), np.empty(n), np.empty(n), np.empty(n, dtype=np.int64),
               np.empty(n, dtype=np.int64), np.empty(n), np.empty(n + 1), np.empty(n + 1),
               np.empty(1024), 0, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    r_u, r_q, r_qq, r_ec, r_area, end_d = rs.r_u, rs.r_q, rs.r_qq, rs.r_ec, rs.r_area, rs.end_d
    seg_len, seg_q = rs.seg_len, rs.seg_q
    w = _work_arrays(n)
    (price, cost, room, take, xh, acc_d, sz_d, p_idx, p_pr, p_dp, p_bp, ev_pos, ev_w, m_end,
     m_acc, m_sz, price4) = w
    keep2 = np.empty(1024, dtype=np.int64)
    d0 = dist[0, 1:]
    count = 0
    created = 0
    for mi in range(nm):
        mask = masks[mi]
        rs = _remaining(mask, target, md, d0, rs, w, rs.ext_floor)
        r, rest, nseg, plen, u_rest, q_rest = rs.r, rs.rest, rs.nseg, rs.plen, rs.u_rest, rs.q_rest
        q_min, u_cap, room_total, d_far = rs.q_min, rs.u_cap, rs.room_total, rs.d_far
        ext_floor = rs.ext_floor
        for g in range(stride):
            off[mi * stride + g] = count
            if g == n or not (mask >> g) & 1:
                continue
            p = prev_pos[mask ^ (1 << g)]
            if p < 0:
                continue
            # the candidates of bucket (mask, g): every label of the buckets (mask - g, f) with g
            # prepended at each sigma_g = s that the unit cap (s <= T - |R| - U), the seed
            # capacity and the completion bound allow
            tail, last_leg = _entry_legs(rest, r, d_far, g, hk, dist, n)
            qg = q[g]
            ug = u[g]
            ncand = 0
            for f in range(stride):
                lo = prev_off[p * stride + f]
                hi = prev_off[p * stride + f + 1]
                if lo == hi:
                    continue
                node_f = 0 if f == n else f + 1
                leg = k * dist[g + 1, node_f]
                for li in range(lo, hi):
                    uu = p_u[li]
                    ll = p_l[li]
                    smax = cap[g]
                    if u_cap - uu < smax:
                        smax = u_cap - uu
                    if smax < 1:
                        continue
                    e_leg = p_e[li] + leg * _pow15(mass + ll)
                    for s in range(1, smax + 1):
                        l2 = ll + qg * s
                        if l2 + q_rest > seed_cap:
                            break
                        e2 = e_leg + ug * s
                        if r == 0:  # the leg home must fit the battery, the units the target
                            if e2 + k * d0[g] * _pow15(mass + l2) > limit:
                                break
                            if uu + s < target:
                                continue
                        else:
                            # one unit per remaining area and the one-unit flight grow with s:
                            # a cut there ends the loop over s
                            path = _table_flight(tab, tab_loads, rest, plen, mass, l2, last_leg)
                            lb = e2 + u_rest + k * path
                            if lb > prune_limit:
                                break
                            rad = _radial_flight(seg_len, seg_q, nseg, mass, l2, tail)
                            if rad > path:
                                lb = e2 + u_rest + k * rad
                                if lb > prune_limit:
                                    break
                            # the missing units: room, the mask's floor, the seed capacity
                            # (each extra at least q_min) and the four pricings skip this s
                            need = target - uu - s - r
                            if need > room_total:
                                continue
                            if need > 0 and lb + ext_floor[need] > prune_limit:
                                continue
                            if need > 0 and l2 + q_rest + need * q_min > seed_cap:
                                continue  # the extras cannot all be lighter than q_min
                            if need > 0:
                                # the four pricings of the extras (docs/labelling.md), each a
                                # valid lower bound, from the cheapest to compute
                                _first_pricing(price, seg_len, seg_q, r_u, r_q, r, mass, l2)
                                ext = extras_bound(need, price, r_ec, r, cost, room)
                                if lb + ext > prune_limit:
                                    continue
                                # second pricing: tangents at the load the cheapest fill puts
                                # on each segment (a tangent of a convex function lies below it)
                                extras_fill(need, price, r_ec, r, take)
                                x_hat = 0.0
                                for j in range(r - 1, -1, -1):
                                    x_hat += take[j] * r_qq[j]
                                    xh[j] = x_hat
                                base2 = tail * _pow15(mass + l2)
                                acc = 0.0
                                for j in range(r):
                                    z = mass + l2 + seg_q[j] + xh[j]
                                    sz = np.sqrt(z)
                                    base2 += seg_len[j] * (z * sz - 1.5 * sz * xh[j])
                                    acc += seg_len[j] * sz
                                    acc_d[j] = acc
                                    sz_d[j] = sz
                                    price[j] = r_u[j] + r_q[j] * acc
                                lb2 = e2 + u_rest + k * base2
                                if path > rad:
                                    lb2 += k * (path - rad)
                                ext2 = extras_bound(need, price, r_ec, r, cost, room)
                                if lb2 + ext2 > prune_limit:
                                    continue
                                tail_sz = np.sqrt(mass + l2)
                                ext3 = extras_position_bound(
                                    need, price, r_ec, r_u, r_q, r_area, end_d, arrive, end_d,
                                    acc_d, sz_d, r, tail_sz, r, p_idx, p_pr, p_dp, p_bp,
                                )
                                if lb2 + ext3 > prune_limit:
                                    continue
                                # fourth: tangents at the first fill's extras carried to
                                # ranked arrivals (any tangent point is valid; the constant
                                # part f(z) - f'(z) X - f(y) <= 0 may be cut at any length at
                                # least the farthest area's)
                                nf = 0
                                for j in range(r):
                                    if take[j] > 0:
                                        x = arrive[nf + 1, r_area[j]]
                                        if x < end_d[j]:
                                            x = end_d[j]
                                        _insert_sorted(ev_pos, ev_w, nf, x, take[j] * r_qq[j])
                                        nf += 1
                                x_on = xh[0]
                                y_on = seg_q[0]
                                at = 0.0
                                acc = 0.0
                                const4 = 0.0
                                n_m = 0
                                ri = 0
                                fi = 0
                                while ri < r or fi < nf:
                                    nxt = end_d[ri] if ri < r else np.inf
                                    if fi < nf and ev_pos[fi] < nxt:
                                        nxt = ev_pos[fi]
                                    y = mass + l2 + y_on
                                    z = y + x_on
                                    sz = np.sqrt(z)
                                    dx = nxt - at
                                    const4 += dx * (z * sz - 1.5 * sz * x_on - y * np.sqrt(y))
                                    acc += dx * sz
                                    m_end[n_m] = nxt
                                    m_acc[n_m] = acc
                                    m_sz[n_m] = sz
                                    n_m += 1
                                    at = nxt
                                    while ri < r and end_d[ri] <= at:
                                        price4[ri] = r_u[ri] + r_q[ri] * acc
                                        y_on -= r_qq[ri]
                                        ri += 1
                                    while fi < nf and ev_pos[fi] <= at:
                                        x_on -= ev_w[fi]
                                        fi += 1
                                lb4 = e2 + u_rest + k * ((path if path > rad else rad) + const4)
                                ext4 = extras_position_bound(
                                    need, price4, r_ec, r_u, r_q, r_area, end_d, arrive, m_end,
                                    m_acc, m_sz, n_m, tail_sz, r, p_idx, p_pr, p_dp, p_bp,
                                )
                                if lb4 + ext4 > prune_limit:
                                    continue
                        if ncand >= cu.shape[0]:
                            cu, cl, ce, cpar, csig = _grow_labels(
                                _Labels(cu, cl, ce, cpar, csig), ncand + 1
                            )
                        cu[ncand] = uu + s
                        cl[ncand] = l2
                        ce[ncand] = e2
                        cpar[ncand] = li
                        csig[ncand] = s
                        ncand += 1
            created += ncand
            if ncand == 0:
                continue
            count0 = count
            o, count = _dominance(_Labels(cu, cl, ce, cpar, csig), ncand, o, count, target, sufmin)
            if md.load_dominance and count - count0 > 1:
                count, keep2 = _load_dominance(o, count0, count, keep2, rs, md, target)
    off[nm * stride] = count
    return (
        off,
        o.u[:count].copy(),
        o.l[:count].copy(),
        o.e[:count].copy(),
        o.par[:count].copy(),
        o.sig[:count].copy(),
        created,
    )


@numba.njit(cache=True, nogil=True)
def expand(
    masks: np.ndarray,
    prev_pos: np.ndarray,
    prev_off: np.ndarray,
    p_u: np.ndarray,
    p_l: np.ndarray,
    p_e: np.ndarray,
    q: np.ndarray,
    u: np.ndarray,
    cap: np.ndarray,
    dist: np.ndarray,
    order_d0: np.ndarray,
    hk: np.ndarray,
    tab: np.ndarray,
    tab_loads: np.ndarray,
    arrive: np.ndarray,
    mass: float,
    k: float,
    limit: float,
    prune_limit: float,
    seed_cap: float,
    target: int,
    n: int,
    load_dominance: bool,
):  # type: ignore[no-untyped-def]
    """:func:`expand_stage` with its parts spelt out (the signature of the kernel before its
    parameters were grouped; :mod:`.labelling` calls :func:`expand_stage`)."""
    md = Model(q, u, cap, dist, order_d0, hk, tab, tab_loads, arrive, mass, k, limit,
               prune_limit, seed_cap, n, load_dominance)
    return expand_stage(masks, (prev_pos, prev_off, p_u, p_l, p_e), md, target)
