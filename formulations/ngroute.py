"""ng-route Lagrangian upper bound on the restored total, valid at any N (issue 23).

Every plan is a tour visiting each area once; relax it to a *walk* of exactly ``n`` visits from
the base and back, each visit ``g`` sowing ``1 <= s <= c_g`` units, obeying only the ng-route rule
(an area may come back only after the walk has left its neighbourhood memory; Baldacci, Mingozzi
and Roberti 2011). Every elementary tour is such a walk, and its energy is priced exactly as the
core evaluator prices it (seeding and photography ``u_g s``, each leg ``k d (M + load)^1.5`` with
the load of the seeds still on board, the leg home empty), except that loads are rounded *down*
to a grid, which only lowers the energy.

For a price ``lam > 0`` on a unit, ``W(lam) = min over walks (E - lam U)`` is a dynamic
programme over ``(visits, first area, memory, load bin)`` (:mod:`ngroute_kernels`). Every plan has
``E <= E_max``, so ``lam U <= E - W(lam) <= E_max - W(lam)``:

    U <= (E_max - W(lam)) / lam            for every lam > 0,

and the floor of the least value found is an upper bound on the optimum. As a function of
``mu = 1 / lam`` the right side is a maximum of linear functions (one per walk), hence convex: a
golden-section search on ``mu`` finds the best price; any price is valid, so an inexact search only
loses tightness. The seed capacity and the battery (``eta L <= E_max``) cap the load grid.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grassland.core.instance import Instance

from . import ngroute_kernels as kern

#: Relative slack taken off ``W`` before the bound is floored (the DP adds about ``n`` terms in
#: double precision; the evaluator's battery tolerance is in ``inst.energy_limit`` already).
VALUE_RTOL = 1e-9


@dataclass
class NgBound:
    """The bound (``None``: no walk at all, so no plan), the best price and what it cost."""

    bound: int | None
    value: float
    lam: float
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0
    neighbours: int = 0
    bins: int = 0


def neighbourhoods(inst: Instance, size: int) -> np.ndarray:
    """``nb[i]``: area ``i`` first, then its ``size - 1`` nearest areas."""
    n = inst.n
    size = max(1, min(size, n))
    d = inst.dist[1:, 1:]
    nb = np.empty((n, size), dtype=np.int64)
    for i in range(n):
        order = [j for j in np.argsort(d[i], kind="stable") if j != i]
        nb[i, 0] = i
        nb[i, 1:] = order[: size - 1]
    return nb


def _maps(nb: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``nbpos[f, g]``: the bit of ``g`` in ``f``'s memory (``-1``: not a neighbour);
    ``mapbit[f, g, j]``: the bit in ``g``'s memory of ``f``'s ``j``-th neighbour. ``nb`` rows are
    padded with ``-1``."""
    size = nb.shape[1]
    nbpos = np.full((n, n), -1, dtype=np.int64)
    for f in range(n):
        for j in range(size):
            if nb[f, j] >= 0:
                nbpos[f, nb[f, j]] = j
    mapbit = np.full((n, n, size), -1, dtype=np.int64)
    for f in range(n):
        for g in range(n):
            for j in range(size):
                if nb[f, j] >= 0:
                    mapbit[f, g, j] = nbpos[g, nb[f, j]]
    return nbpos, mapbit


def grow_neighbourhoods(nb: np.ndarray, walk: list[tuple[int, int]], limit: int) -> np.ndarray:
    """Decremental state-space relaxation (Righini and Salani 2008) on the ng memory: for every
    area the walk visits twice, remember it at every area visited in between, so that this cycle
    is forbidden next time; a memory never grows beyond ``limit`` areas. Returns the new table
    (wider when needed, padded with ``-1``); equal to ``nb`` when the walk has no repeat."""
    rows = [[int(a) for a in r if a >= 0] for r in nb]
    last: dict[int, int] = {}
    areas = [a for a, _ in walk]
    for pos, a in enumerate(areas):
        if a in last:
            for mid in areas[last[a] + 1: pos]:
                if a not in rows[mid] and len(rows[mid]) < limit:
                    rows[mid].append(a)
        last[a] = pos
    width = max(len(r) for r in rows)
    out = np.full((len(rows), width), -1, dtype=np.int64)
    for i, r in enumerate(rows):
        out[i, : len(r)] = r
    return out


def load_top(inst: Instance) -> float:
    """No walk's total seed load can exceed this (battery and seed capacity)."""
    top = math.inf
    if inst.seeding.eta > 0:
        top = inst.energy_limit / inst.seeding.eta
    top = min(top, inst.seed_limit, float(inst.n * (inst.q * inst.cap).max()))
    return top


class Programme:
    """The tables of one instance for a fixed neighbourhood size and load grid."""

    def __init__(self, inst: Instance, neighbours: int, bins: int,
                 nb: np.ndarray | None = None) -> None:
        self.inst = inst
        n = inst.n
        self.n = n
        self.nb = neighbourhoods(inst, neighbours) if nb is None else nb
        self.size = self.nb.shape[1]
        self.nbpos, self.mapbit = _maps(self.nb, n)
        self.bins = bins
        top = load_top(inst)
        self.delta = top / (bins - 1) if top > 0 else 1.0
        self.legc = inst.k * np.ascontiguousarray(inst.dist[1:, 1:], dtype=float)
        self.legc0 = inst.k * np.ascontiguousarray(inst.dist[0, 1:], dtype=float)
        self.home = self.legc0 * inst.mass**1.5
        s = np.arange(int(inst.cap.max()) + 1)
        self.cap = np.ascontiguousarray(inst.cap, dtype=np.int64)
        self.unit = np.ascontiguousarray(inst.unit_energy, dtype=float)
        self.s = s.astype(float)
        self.q = np.ascontiguousarray(inst.q, dtype=float)

    def value(self, lam: float, threads: int = 1, pool: ThreadPoolExecutor | None = None,
              record: bool = False, deadline: float = math.inf,
              ) -> tuple[float | None, list[tuple[int, int]] | None]:
        """``W(lam)``, the least ``E - lam U`` over the walks (``inf``: no walk; ``None``: stopped
        by the deadline), and with ``record`` one walk that attains it, as ``(area, units)`` in
        visiting order."""
        n, npi, nb = self.n, 1 << self.size, self.bins
        cost = np.ascontiguousarray(np.outer(self.unit - lam, self.s))
        V = np.full((n, npi, nb), np.inf)
        LV = np.full((n, npi, nb), np.inf)
        alive = np.zeros((n, npi), dtype=np.bool_)
        q, inv, mass = self.q, 1.0 / self.delta, float(self.inst.mass)
        shape = (n, npi, nb) if record else (1, 1, 1)
        pars_a: list[np.ndarray] = []
        pars_v: list[np.ndarray] = [np.zeros(shape, dtype=np.int32)]
        kern.first_stage(self.home, q, inv, cost, self.cap, V, LV, alive, pars_v[0], record)
        A = np.empty_like(V)
        LA = np.empty_like(V)
        alive_a = np.zeros_like(alive)
        chunks = _chunks(n, threads)
        for _ in range(1, n):
            if time.perf_counter() > deadline:
                return None, None
            par_a = np.zeros(shape, dtype=np.int32)
            par_v = np.zeros(shape, dtype=np.int32)
            A.fill(np.inf)
            LA.fill(np.inf)
            alive_a[:] = False
            _run(pool, [(kern.legs_phase, (V, LV, alive, self.nbpos, self.mapbit, self.legc,
                                           mass, lo, hi, A, LA, alive_a, par_a, record))
                        for lo, hi in chunks])
            V.fill(np.inf)
            LV.fill(np.inf)
            alive[:] = False
            _run(pool, [(kern.seed_phase, (A, LA, alive_a, q, inv, cost, self.cap, lo, hi, V,
                                           LV, alive, par_v, record)) for lo, hi in chunks])
            if record:
                pars_a.append(par_a)
                pars_v.append(par_v)
        w, f, pi, b = kern.close(V, LV, alive, self.legc0, mass)
        if not record or f < 0:
            return float(w), None
        walk: list[tuple[int, int]] = []
        for m in range(n - 1, -1, -1):
            code = int(pars_v[m][f, pi, b])
            s_units = code % 64
            walk.append((f, s_units))
            if m == 0:
                break
            b = code // 64
            code = int(pars_a[m - 1][f, pi, b])
            f, pi = code // npi, code % npi
        return float(w), walk


def _chunks(n: int, threads: int) -> list[tuple[int, int]]:
    parts = max(1, min(threads, n)) * (4 if threads > 1 else 1)
    edges = np.linspace(0, n, parts + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def _run(pool: ThreadPoolExecutor | None, jobs: list[tuple[Any, tuple[Any, ...]]]) -> None:
    if pool is None:
        for fn, args in jobs:
            fn(*args)
        return
    for fut in [pool.submit(fn, *args) for fn, args in jobs]:
        fut.result()


def bound_at(inst: Instance, value: float, lam: float) -> tuple[float, int | None]:
    """The real and the floored bound ``(E_max - W) / lam``, ``W`` lowered by a safety slack."""
    if not math.isfinite(value):
        return -math.inf, None
    limit = float(inst.energy_limit)
    safe = value - VALUE_RTOL * (abs(value) + limit)
    real = (limit - safe) / lam
    return real, int(math.floor(real * (1.0 + 1e-12) + 1e-9))


def programme_bytes(n: int, size: int, bins: int, record: bool) -> int:
    """Memory of one evaluation: four float64 tables, and the parents of every stage."""
    cells = n * (1 << size) * bins
    return 4 * 8 * cells + (8 * cells * n if record else 0)


def ng_upper_bound(
    inst: Instance,
    *,
    neighbours: int = 8,
    bins: int = 200,
    final_bins: int | None = 800,
    lam_guess: float | None = None,
    iterations: int = 8,
    dssr_rounds: int = 6,
    memory_size: int = 10,
    threads: int = 1,
    deadline: float = math.inf,
    max_bytes: int = 4 << 30,
) -> NgBound:
    """The ng-route Lagrangian bound (module docstring).

    1. golden section on ``mu = 1 / lam`` with the ``neighbours`` nearest areas as memory and a
       grid of ``bins`` loads;
    2. up to ``dssr_rounds`` rounds at the best price that record a walk attaining ``W`` and grow
       the memories where it repeats an area (:func:`grow_neighbourhoods`, at most
       ``memory_size`` areas each);
    3. the best price once more on ``final_bins`` loads (finer: tighter) with the grown memories.

    Every evaluation is a valid bound and the least one wins. An evaluation that would need more
    than ``max_bytes`` is skipped; the deadline is checked between evaluations and stages.
    """
    start = time.perf_counter()
    nb = neighbourhoods(inst, neighbours)
    if lam_guess is None:
        lam_guess = 2.0 * float(inst.battery_capacity) / max(1.0, float(inst.cap.sum()) * 0.35)
    evals: list[dict[str, Any]] = []
    best: tuple[float, int | None, float, float] = (math.inf, None, lam_guess, math.inf)
    pool = ThreadPoolExecutor(threads) if threads > 1 else None

    def probe(lam: float, p: Programme, phase: str, record: bool = False):  # type: ignore[no-untyped-def]
        nonlocal best
        t0 = time.perf_counter()
        w, walk = p.value(lam, threads, pool, record=record, deadline=deadline)
        if w is None:  # stopped by the deadline: nothing proved
            return math.inf, None
        real, floor = bound_at(inst, w, lam)
        repeats = None if walk is None else len(walk) - len({a for a, _ in walk})
        evals.append({"phase": phase, "lam": lam, "bins": p.bins, "memory": p.size,
                      "value": w, "bound": real, "repeats": repeats,
                      "s": round(time.perf_counter() - t0, 3)})
        if real < best[0]:
            best = (real, floor, lam, w)
        return real, walk

    try:
        prog = Programme(inst, 0, bins, nb=nb)
        lo, hi = 0.25 / lam_guess, 4.0 / lam_guess
        ratio = (math.sqrt(5) - 1) / 2
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        fa, fb = probe(1 / a, prog, "price")[0], probe(1 / b, prog, "price")[0]
        for _ in range(iterations):
            if best[1] is None or time.perf_counter() > deadline:
                break
            if fa <= fb:
                hi, b, fb = b, a, fa
                a = hi - ratio * (hi - lo)
                fa = probe(1 / a, prog, "price")[0]
            else:
                lo, a, fa = a, b, fb
                b = lo + ratio * (hi - lo)
                fb = probe(1 / b, prog, "price")[0]
        lam = best[2]
        for _ in range(dssr_rounds):
            if best[1] is None or time.perf_counter() > deadline:
                break
            if programme_bytes(inst.n, nb.shape[1], bins, True) > max_bytes:
                break
            _, walk = probe(lam, Programme(inst, 0, bins, nb=nb), "dssr", record=True)
            if walk is None:
                break
            grown = grow_neighbourhoods(nb, walk, memory_size)
            if grown.shape == nb.shape and (grown == nb).all():
                break
            nb = grown
        if final_bins and best[1] is not None and time.perf_counter() < deadline:
            size = nb.shape[1]
            if programme_bytes(inst.n, size, final_bins, False) <= max_bytes:
                probe(lam, Programme(inst, 0, final_bins, nb=nb), "final")
    finally:
        if pool is not None:
            pool.shutdown()
    return NgBound(bound=best[1], value=best[3], lam=best[2], evaluations=evals,
                   seconds=time.perf_counter() - start, neighbours=int(nb.shape[1]), bins=bins)
