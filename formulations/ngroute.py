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
    prices: np.ndarray | None = None  # the visit prices of the best evaluation
    memory: np.ndarray | None = None  # the grown ng memories (``nb`` rows, padded with -1)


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
                 nb: np.ndarray | None = None, top: float | None = None) -> None:
        self.inst = inst
        n = inst.n
        self.n = n
        self.nb = neighbourhoods(inst, neighbours) if nb is None else nb
        self.size = self.nb.shape[1]
        self.nbpos, self.mapbit = _maps(self.nb, n)
        self.bins = bins
        top = load_top(inst) if top is None else min(float(top), load_top(inst))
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
              prices: np.ndarray | None = None,
              ) -> tuple[float | None, list[tuple[int, int]] | None]:
        """``W(lam, pi)``, the least ``E - lam U - sum_visits pi_g`` over the walks (``inf``: no
        walk; ``None``: stopped by the deadline; ``prices`` = ``pi``, default 0), and with
        ``record`` one walk that attains it, as ``(area, units)`` in visiting order."""
        n, npi, nb = self.n, 1 << self.size, self.bins
        cost = np.outer(self.unit - lam, self.s)
        if prices is not None:
            cost -= np.asarray(prices, dtype=float)[:, None]
        cost = np.ascontiguousarray(cost)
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


def bound_at(inst: Instance, value: float, lam: float,
             prices: np.ndarray | None = None) -> tuple[float, int | None]:
    """The real and the floored bound ``(E_max - sum pi - W) / lam``, ``W`` lowered by a safety
    slack (``prices`` = ``pi``, the visit prices ``W`` was computed with; default none)."""
    if not math.isfinite(value):
        return -math.inf, None
    limit = float(inst.energy_limit)
    total = 0.0 if prices is None else float(np.sum(prices))
    scale = 0.0 if prices is None else float(np.sum(np.abs(prices)))
    safe = value - VALUE_RTOL * (abs(value) + limit + scale)
    real = (limit - total - safe) / lam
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
    final_bins: int | None = 1600,
    lam_guess: float | None = None,
    iterations: int = 8,
    dssr_rounds: int = 6,
    memory_size: int = 10,
    price_rounds: int = 0,
    target: float | None = None,
    units_bound: int | None = None,
    threads: int = 1,
    deadline: float = math.inf,
    max_bytes: int = 4 << 30,
) -> NgBound:
    """The ng-route Lagrangian bound (module docstring).

    ``units_bound``, a known upper bound on the optimum (e.g. the every-tour relaxation's),
    caps the load grid at :func:`plan_load_top` (no plan carries more), so the same bins are
    finer; the cap shrinks with every better bound found here.

    1. golden section on ``mu = 1 / lam`` with the ``neighbours`` nearest areas as memory and a
       grid of ``bins`` loads;
    2. up to ``dssr_rounds + price_rounds`` rounds at the best price that record a walk attaining
       ``W`` and grow the memories where it repeats an area (:func:`grow_neighbourhoods`, at most
       ``memory_size`` areas each); with ``price_rounds`` the rounds also move the *visit prices*
       ``pi`` (a second Lagrangian, on "each area visited once": every tour has
       ``sum_visits pi_g = sum pi``, so ``U <= (E_max - sum pi - W(lam, pi)) / lam`` for every
       ``pi``) by a Polyak subgradient step towards ``target`` (a known plan's units; default 90 %
       of the bound), halving the step after two rounds without a better bound;
    3. the best price (and visit prices) once more on ``final_bins`` loads (finer: tighter) with
       the grown memories (larger memories only remove walks, so any ``pi`` stays valid).

    Every evaluation is a valid bound and the least one wins. An evaluation that would need more
    than ``max_bytes`` is skipped; the deadline is checked between evaluations and stages.
    """
    start = time.perf_counter()
    nb = neighbourhoods(inst, neighbours)
    if lam_guess is None:
        lam_guess = 2.0 * float(inst.battery_capacity) / max(1.0, float(inst.cap.sum()) * 0.35)
    evals: list[dict[str, Any]] = []
    best: tuple[float, int | None, float, float, np.ndarray | None] = (
        math.inf, None, lam_guess, math.inf, None)
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    cap_units = units_bound

    def grid(size: int) -> Programme:
        return Programme(inst, 0, size, nb=nb, top=plan_load_top(inst, cap_units))

    def probe(lam: float, p: Programme, phase: str, record: bool = False,  # type: ignore[no-untyped-def]
              prices: np.ndarray | None = None):
        nonlocal best, cap_units
        t0 = time.perf_counter()
        w, walk = p.value(lam, threads, pool, record=record, deadline=deadline, prices=prices)
        if w is None:  # stopped by the deadline: nothing proved
            return math.inf, None
        real, floor = bound_at(inst, w, lam, prices)
        repeats = None if walk is None else len(walk) - len({a for a, _ in walk})
        evals.append({"phase": phase, "lam": lam, "bins": p.bins, "memory": p.size,
                      "top": round(p.delta * (p.bins - 1), 3),
                      "value": w, "bound": real, "repeats": repeats,
                      "s": round(time.perf_counter() - t0, 3)})
        if real < best[0]:
            best = (real, floor, lam, w, None if prices is None else prices.copy())
        if floor is not None and (cap_units is None or floor < cap_units):
            cap_units = floor  # a valid bound: the next grids need no heavier load
        return real, walk

    try:
        prog = grid(bins)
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
        prices = np.zeros(inst.n) if price_rounds > 0 else None
        theta, stall, last = 1.0, 0, best[0]
        scale = (final_bins or 0) / bins
        t_eval = evals[-1]["s"] if evals else 0.0
        for r in range(dssr_rounds + price_rounds):
            if best[1] is None or time.perf_counter() > deadline:
                break
            # keep time for one more round and for the final grid (estimated from the last round)
            if time.perf_counter() + t_eval * (2.0 + 1.2 * scale) > deadline:
                break
            if programme_bytes(inst.n, nb.shape[1], bins, True) > max_bytes:
                break
            real, walk = probe(lam, grid(bins),
                               "dssr" if r < dssr_rounds else "visits", record=True,
                               prices=prices)
            if walk is None:
                break
            t_eval = evals[-1]["s"]
            grown = grow_neighbourhoods(nb, walk, memory_size)
            counts = np.bincount([a for a, _ in walk], minlength=inst.n)
            grad = (counts - 1.0) / lam  # subgradient of the bound in pi
            norm = float(grad @ grad)
            same = grown.shape == nb.shape and bool((grown == nb).all())
            if prices is None:
                if same:
                    break
            else:
                if norm == 0.0 and same:
                    break  # an elementary walk: no price moves it
                if real < last - 1e-9:
                    last, stall = real, 0
                else:
                    stall += 1
                    if stall >= 2:
                        theta, stall = theta / 2, 0
                goal = 0.9 * best[0] if target is None else min(float(target), best[0])
                if norm > 0.0:
                    step = theta * max(real - goal, 0.01 * real) / norm
                    prices = prices - step * grad
            nb = grown
        if final_bins and best[1] is not None and time.perf_counter() < deadline:
            size = nb.shape[1]
            fine = final_bins
            if math.isfinite(deadline) and t_eval > 0:  # a coarser final grid if time is short
                fit = int(bins * (deadline - time.perf_counter()) / (1.3 * t_eval))
                fine = min(final_bins, fit)
            if fine > bins and programme_bytes(inst.n, size, fine, False) <= max_bytes:
                probe(best[2], grid(fine), "final", prices=best[4])
    finally:
        if pool is not None:
            pool.shutdown()
    return NgBound(bound=best[1], value=best[3], lam=best[2], evaluations=evals,
                   seconds=time.perf_counter() - start, neighbours=int(nb.shape[1]), bins=bins,
                   prices=best[4], memory=nb)


# --- cells by exact units (``cells="units"``): no price on the battery ----------------------

#: The two ways of indexing the cells: a load grid with a battery price, or the exact units.
CELLS = ("load", "units")


def units_feasible(inst: Instance, closing: np.ndarray, prices: np.ndarray | None) -> np.ndarray:
    """``closing[U] <= E_max - sum pi`` with ``closing`` lowered by the safety slack: the unit
    totals some walk may reach within the battery (every plan's total is among them)."""
    limit = float(inst.energy_limit)
    total = 0.0 if prices is None else float(np.sum(prices))
    scale = 0.0 if prices is None else float(np.sum(np.abs(prices)))
    finite = np.isfinite(closing)
    safe = np.where(finite, closing - VALUE_RTOL * (np.abs(np.where(finite, closing, 0.0))
                                                   + limit + scale), np.inf)
    return safe <= limit - total


class UnitsProgramme(Programme):
    """The ng-route tables with cells ``(visits, first area, memory, exact units U)``.

    ``units_cap`` is a known upper bound on every plan's total (default: the sum of the
    capacities); no suffix needs more than ``units_cap`` minus one unit per visit still to come.
    """

    def __init__(self, inst: Instance, nb: np.ndarray, units_cap: int | None = None) -> None:
        cap_sum = int(inst.cap.sum())
        ucap = cap_sum if units_cap is None else max(0, min(int(units_cap), cap_sum))
        super().__init__(inst, 0, ucap + 1, nb=nb)
        self.units_cap = ucap
        self.top = load_top(inst)

    def units_value(self, threads: int = 1, pool: ThreadPoolExecutor | None = None,
                    record: bool = False, deadline: float = math.inf,
                    prices: np.ndarray | None = None,
                    ) -> tuple[np.ndarray | None, list[tuple[int, int]] | None]:
        """``closing[U]``: the least ``E - sum_visits pi_g`` over the walks of exactly ``U``
        units (``inf``: none within the battery; ``None``: stopped by the deadline), and with
        ``record`` a walk attaining it at the largest ``U`` within the battery."""
        inst, n, npi, nu = self.inst, self.n, 1 << self.size, self.bins
        pr = np.zeros(n) if prices is None else np.asarray(prices, dtype=float)
        cost = np.ascontiguousarray(np.outer(self.unit, self.s) - pr[:, None])
        # cells that cannot be completed within the battery are dropped: every further visit
        # costs at least the cheapest priced unit, the take-off leg at least the nearest one empty
        limit = float(inst.energy_limit) - float(pr.sum())
        limit += 2 * VALUE_RTOL * (abs(limit) + float(inst.energy_limit) + float(np.abs(pr).sum()))
        cmin = float(np.min(cost[:, 1]))
        mass = float(inst.mass)
        take_off = float(self.legc0.min()) * mass**1.5

        def vmax(m: int) -> float:
            return limit - (n - m) * cmin - take_off + 1e-9 * abs(limit)

        V = np.full((n, npi, nu), np.inf)
        LV = np.full((n, npi, nu), np.inf)
        alive = np.zeros((n, npi), dtype=np.bool_)
        shape = (n, npi, nu) if record else (1, 1, 1)
        pars_a: list[np.ndarray] = []
        pars_v: list[np.ndarray] = [np.zeros(shape, dtype=np.int32)]
        q, top, ucap = self.q, float(self.top), self.units_cap
        kern.first_stage_units(self.home, q, cost, self.cap, top, ucap - (n - 1), vmax(1),
                               V, LV, alive, pars_v[0], record)
        A = np.empty_like(V)
        LA = np.empty_like(V)
        alive_a = np.zeros_like(alive)
        pool_chunks = _chunks(n, threads)
        for m in range(2, n + 1):
            if time.perf_counter() > deadline:
                return None, None
            par_a = np.zeros(shape, dtype=np.int32)
            par_v = np.zeros(shape, dtype=np.int32)
            A.fill(np.inf)
            LA.fill(np.inf)
            alive_a[:] = False
            _run(pool, [(kern.legs_phase, (V, LV, alive, self.nbpos, self.mapbit, self.legc,
                                           mass, lo, hi, A, LA, alive_a, par_a, record))
                        for lo, hi in pool_chunks])
            V.fill(np.inf)
            LV.fill(np.inf)
            alive[:] = False
            umax, vm = ucap - (n - m), vmax(m)
            _run(pool, [(kern.seed_phase_units, (A, LA, alive_a, q, cost, self.cap, top, umax,
                                                 vm, lo, hi, V, LV, alive, par_v, record))
                        for lo, hi in pool_chunks])
            if record:
                pars_a.append(par_a)
                pars_v.append(par_v)
        closing = np.full(nu, np.inf)
        bf = np.full(nu, -1, dtype=np.int64)
        bp = np.full(nu, -1, dtype=np.int64)
        kern.close_units(V, LV, alive, self.legc0, mass, closing, bf, bp)
        if not record:
            return closing, None
        ok = np.flatnonzero(units_feasible(inst, closing, prices))
        if ok.size == 0:
            return closing, None
        u = int(ok[-1])
        f, p, b = int(bf[u]), int(bp[u]), u
        walk: list[tuple[int, int]] = []
        for m in range(n - 1, -1, -1):
            code = int(pars_v[m][f, p, b])
            walk.append((f, code % 64))
            if m == 0:
                break
            b = code // 64
            code = int(pars_a[m - 1][f, p, b])
            f, p = code // npi, code % npi
        return closing, walk


def ng_units_bound(
    inst: Instance,
    *,
    neighbours: int = 8,
    rounds: int = 30,
    dssr_rounds: int = 6,
    memory_size: int = 10,
    units_cap: int | None = None,
    target_units: int | None = None,
    threads: int = 1,
    deadline: float = math.inf,
    max_bytes: int = 4 << 30,
) -> NgBound:
    """The ng-route bound with cells by exact units (``cells="units"``): no battery price.

    Each evaluation gives ``closing[U]``, a lower bound on ``E - sum pi`` of every walk (so every
    plan) with ``U`` units; the bound is the largest ``U`` with ``closing[U] <= E_max - sum pi``.
    Up to ``rounds`` recorded evaluations: the walk attaining ``closing[B]`` at the bound ``B``
    grows the memories where it repeats an area (DSSR, the first ``dssr_rounds`` rounds memories
    only; at most ``memory_size`` areas each), and the visit prices ``pi`` take a Polyak step
    that raises ``L_B(pi) = closing[B] + sum pi`` (a lower bound on the energy of every plan of
    ``B`` units, concave in ``pi`` with subgradient ``1 - x_g``) towards a target just above
    ``E_max``; the step halves after two rounds without a better bound. ``units_cap`` is a known
    upper bound (e.g. the every-tour relaxation's); ``target_units`` a known plan's units (the
    rounds stop when the bound meets it). ``lam`` of the result is 0 (no battery price).
    """
    start = time.perf_counter()
    nb = neighbourhoods(inst, neighbours)
    evals: list[dict[str, Any]] = []
    best_bound: int | None = None  # from the evaluations only
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    limit = float(inst.energy_limit)
    prices = np.zeros(inst.n)
    theta, stall = 1.0, 0
    ucap = units_cap
    try:
        for r in range(rounds):
            if time.perf_counter() > deadline:
                break
            prog = UnitsProgramme(inst, nb, ucap)
            if programme_bytes(inst.n, nb.shape[1], prog.bins, True) > max_bytes:
                break
            t0 = time.perf_counter()
            pr = prices if r >= dssr_rounds or prices.any() else None
            closing, walk = prog.units_value(threads, pool, record=True, deadline=deadline,
                                             prices=pr)
            if closing is None:
                break
            ok = np.flatnonzero(units_feasible(inst, closing, pr))
            bound = int(ok[-1]) if ok.size else None
            repeats = None if walk is None else len(walk) - len({a for a, _ in walk})
            evals.append({"phase": "units-dssr" if r < dssr_rounds else "units-visits",
                          "lam": 0.0, "bins": prog.bins, "memory": prog.size,
                          "value": float(closing[bound]) if bound is not None else math.inf,
                          "bound": bound, "repeats": repeats,
                          "s": round(time.perf_counter() - t0, 3)})
            if bound is None:  # no walk within the battery: no plan at all
                best_bound = None
                break
            improved = best_bound is None or bound < best_bound
            if improved:
                best_bound = bound
                ucap = bound  # later evaluations need no cell above it
            if target_units is not None and best_bound is not None \
                    and best_bound <= target_units:
                break
            if walk is None:
                break
            grown = grow_neighbourhoods(nb, walk, memory_size)
            same = grown.shape == nb.shape and bool((grown == nb).all())
            counts = np.bincount([a for a, _ in walk], minlength=inst.n)
            grad = 1.0 - counts  # ascent direction of L_B in pi
            norm = float(grad @ grad)
            if r >= dssr_rounds - 1 or same:
                if norm == 0.0 and same:
                    break  # an elementary walk: neither memories nor prices move it
                if improved:
                    stall = 0
                else:
                    stall += 1
                    if stall >= 2:
                        theta, stall = theta / 2, 0
                lb = float(closing[bound]) + float(prices.sum() if pr is not None else 0.0)
                # one unit's energy above the battery: the energy B + 1 units would need
                goal = limit * (1.0 + 1.0 / max(bound, 1))
                if norm > 0.0:
                    prices = prices + theta * max(goal - lb, 1e-3 * limit) / norm * grad
            nb = grown
    finally:
        if pool is not None:
            pool.shutdown()
    return NgBound(bound=best_bound, value=math.nan, lam=0.0, evaluations=evals,
                   seconds=time.perf_counter() - start, neighbours=int(nb.shape[1]),
                   bins=0 if not evals else int(evals[-1]["bins"]))


def plan_load_top(inst: Instance, units_bound: int | None) -> float:
    """No plan of at most ``units_bound`` units takes off with more seed than this: one unit at
    every area (``sigma >= 1``), the rest on the heaviest units first (a knapsack solved
    greedily, exact for unit sizes); at most :func:`load_top`. With ``units_bound`` below ``n``
    there is no plan at all (0)."""
    top = load_top(inst)
    if units_bound is None:
        return top
    extra = int(units_bound) - inst.n
    if extra < 0:
        return 0.0
    load = float(inst.q.sum())
    for g in np.argsort(-inst.q, kind="stable"):
        take = min(extra, int(inst.cap[g]) - 1)
        load += take * float(inst.q[g])
        extra -= take
        if extra <= 0:
            break
    # the products above are exact to a few ulps; a relative hair of room keeps every plan in
    return min(top, load * (1.0 + 1e-9))
