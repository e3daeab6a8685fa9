"""Exact search beyond the labelling's 26 areas: backward labels, prefix completion bounds.

The labelling of :mod:`grassland.formulations.labelling` builds tours backwards, a label
``(U, L, E)`` per suffix in bucket ``(S, f)``, and prunes it with completion bounds read from
tables indexed by the subset of areas left: that is what stops it at 26 areas. Here the labels
are the same (exact: a suffix knows its load), stored as flat arrays per stage (no table indexed
by subsets), and the completion bound needs no subset:

``F[j, g, b]`` (:func:`ngexact_kernels.prefix_table`) bounds from below ``E - lam U - sum_visits
pi`` of every walk of ``j`` visits from the base that ends with the visit of ``g`` and still
carries at least ``L_b`` after it. In front of a label at ``f`` with load ``L`` and the areas
``R`` left (``|R| = j``), a plan's prefix is such a walk ending at some ``g`` in ``R`` followed by
the leg ``g -> f`` at exactly ``L``, so its energy is at least

    ``min_{g in R} k d(g, f) (M + L)^1.5 + F[j, g, bin(L)] + lam max(T - U, j) + sum_{i in R} pi_i``

(``lam > 0``, ``U_pre >= T - U`` for a plan of ``T`` units and ``U_pre >= j``; the prefix visits
exactly ``R``, so its visit prices sum to ``sum_R pi``). A label whose energy plus this exceeds
the battery is dropped. The prices ``(lam, pi)`` come from the ng-route bound
(:mod:`grassland.formulations.ngroute`); several tables can be kept, the largest bound is used.

Targets descend from a proven bound: each target proved unreachable is a proven bound
``T - 1``; the first target with a plan is the optimum; reaching the incumbent's own total proves
the incumbent optimal. docs/exact.md has the argument and the measurements.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance

from . import ngexact_kernels as kern
from .ngroute import _chunks, _maps, _run, neighbourhoods, plan_load_top

#: Bytes per stored label: mask, area, units, load, energy, and the history (parent, area, s).
LABEL_BYTES = 8 + 1 + 4 + 8 + 8 + 8 + 1 + 1
#: Labels per expansion chunk: the deadline is checked between chunks.
CHUNK = 50_000
#: Largest ``n`` of the 64-bit keys ``mask * n + f``.
MAX_N = 56
#: Print the width of every stage (diagnostics).
VERBOSE = False


@dataclass
class Tables:
    """The prefix tables of one instance, one per price ``(lam, pi)``, on one load grid."""

    F: np.ndarray  # (tables, n, n, 2^K, bins): ``Z[j, g, Y, b]``, min over memories in Y
    slope: np.ndarray  # (n, n): ``1.5 k`` times the shortest walk of ``j`` visits to ``g``
    nb: np.ndarray  # the memories: ``nb[g]`` is g, then up to K - 1 areas (-1 padded)
    lams: np.ndarray
    pis: np.ndarray  # (tables, n)
    delta: float
    top: float
    seconds: float


@dataclass
class Proof:
    """The outcome of a descent: ``upper_bound`` is proven (``None``: nothing proved), ``plan``
    a plan found at a target (re-scored by the evaluator), ``status`` one of ``optimal`` (a plan
    met the bound), ``bound`` (the descent reached ``stop``: the incumbent is optimal),
    ``time_limit``, ``memory_limit``."""

    status: str
    upper_bound: int | None
    plan: tuple[np.ndarray, np.ndarray] | None
    units: int | None
    targets: list[dict[str, Any]] = field(default_factory=list)
    seconds: float = 0.0
    table_s: float = 0.0


def table_bytes(n: int, width: int, bins: int, tables: int = 1) -> int:
    """Memory of the prefix tables: ``tables`` of ``n x n x 2^width x bins`` float64, and two
    stages of work."""
    return 8 * n * (1 << width) * bins * (n * tables + 2)


def prefix_tables(inst: Instance, prices: list[tuple[float, np.ndarray | None]], bins: int,
                  units_bound: int | None, memory: np.ndarray | None = None, width: int = 8,
                  threads: int = 1, pool: ThreadPoolExecutor | None = None) -> Tables:
    """The prefix tables for every ``(lam, pi)`` with ``lam > 0`` on ``bins`` loads up to the
    heaviest plan of at most ``units_bound`` units (:func:`ngroute.plan_load_top`), with the ng
    memories ``memory`` (default: the ``width`` nearest areas; wider rows are cut to ``width``:
    a smaller memory relaxes more, so it stays valid)."""
    t0 = time.perf_counter()
    n = inst.n
    nb = neighbourhoods(inst, width) if memory is None else np.asarray(memory)[:, :width]
    nb = np.ascontiguousarray(nb, dtype=np.int64)
    k = nb.shape[1]
    nbpos, mapbit = _maps(nb, n)
    top = plan_load_top(inst, units_bound)
    delta = top / (bins - 1) if top > 0 else 1.0
    legc = inst.k * np.ascontiguousarray(inst.dist[1:, 1:], dtype=float)
    legc0 = inst.k * np.ascontiguousarray(inst.dist[0, 1:], dtype=float)
    cap = np.ascontiguousarray(inst.cap, dtype=np.int64)
    s = np.arange(int(cap.max()) + 1, dtype=float)
    unit = np.asarray(inst.unit_energy, dtype=float)
    q = np.ascontiguousarray(inst.q, dtype=float)
    shift = kern.shifts(q, cap, int(cap.max()), delta)
    mass = float(inst.mass)
    out = np.full((len(prices), n, n, 1 << k, bins), np.inf)
    slope = np.ascontiguousarray(kern.walk_slopes(legc, legc0, n)[:n])
    # the walks' slopes are lowered by a hair: their lengths are sums of rounded distances
    slope *= 1.0 - 1e-9
    lams, pis = [], []
    chunks = _chunks(n, threads)
    for t, (lam, pi) in enumerate(prices):
        if not lam > 0:
            raise ValueError(f"ngexact: the battery price must be > 0, got {lam}")
        p = np.zeros(n) if pi is None else np.asarray(pi, dtype=float)
        cost = np.ascontiguousarray(np.outer(unit - lam, s) - p[:, None])
        cur = np.full((n, 1 << k, bins), np.inf)
        kern.prefix_first(legc0, mass, q, cost, cap, delta, cur)
        for j in range(1, n):
            if j > 1:
                nxt = np.full_like(cur, np.inf)
                _run(pool, [(kern.prefix_step, (cur, legc, mass, q, cost, cap, delta, shift,
                                                nbpos, mapbit, slope[j - 1], lo, hi, nxt))
                            for lo, hi in chunks])
                cur = nxt
            out[t, j] = cur
            kern.subset_min(out[t, j], k)
        lams.append(lam)
        pis.append(p)
    return Tables(F=out, slope=slope, nb=nb, lams=np.array(lams, dtype=float),
                  pis=np.ascontiguousarray(np.stack(pis)), delta=delta, top=top,
                  seconds=time.perf_counter() - t0)


class _Search:
    """The constant arrays of the label search of one instance."""

    def __init__(self, inst: Instance, tables: Tables) -> None:
        self.inst = inst
        self.n = inst.n
        self.legc = inst.k * np.ascontiguousarray(inst.dist[1:, 1:], dtype=float)
        self.legc0 = inst.k * np.ascontiguousarray(inst.dist[0, 1:], dtype=float)
        self.q = np.ascontiguousarray(inst.q, dtype=float)
        self.unit = np.ascontiguousarray(inst.unit_energy, dtype=float)
        self.cap = np.ascontiguousarray(inst.cap, dtype=np.int64)
        self.mass = float(inst.mass)
        self.limit = float(inst.energy_limit)
        self.tables = tables
        # the bin of a load, rounded down (a hair below 1 / delta: never a bin above the load)
        self.inv_delta = (1.0 - 1e-12) / tables.delta

    def slack(self, target: int) -> float:
        """Round-off room of the pruning test (the bound only ever errs towards keeping)."""
        t = self.tables
        scale = self.limit + float(np.abs(t.pis).sum(axis=1).max()) + float(t.lams.max()) * (
            target + self.n) * 2
        return 1e-9 * scale

    def stage_one(self, target: int, top: float) -> tuple[np.ndarray, ...]:
        """Suffixes of one area: ``f`` with ``s`` units, then home (the home leg is empty)."""
        n, t = self.n, self.tables
        rows: list[tuple[int, int, int, float, float]] = []
        slack = self.slack(target)
        home = self.legc0 * self.mass**1.5
        for f in range(n):
            for s in range(1, int(self.cap[f]) + 1):
                u, load = s, float(self.q[f]) * s
                if u > target - (n - 1) or load > top:
                    break
                e = float(home[f]) + float(self.unit[f]) * s
                if e > self.limit:
                    break
                mask = np.int64(1) << np.int64(f)
                ok = True
                for k in range(t.F.shape[0]):
                    rest = float(t.pis[k].sum() - t.pis[k, f])
                    c = kern.completion(t.F[k], float(t.lams[k]), rest, self.legc, self.mass,
                                        n - 1, f, mask, load, u, target, self.inv_delta,
                                        t.nb, t.slope, t.delta)
                    if e + c > self.limit + slack:
                        ok = False
                        break
                if ok:
                    rows.append((int(mask), f, u, load, e))
        masks = np.array([r[0] for r in rows], dtype=np.int64)
        fs = np.array([r[1] for r in rows], dtype=np.int8)
        us = np.array([r[2] for r in rows], dtype=np.int32)
        ls = np.array([r[3] for r in rows], dtype=np.float64)
        es = np.array([r[4] for r in rows], dtype=np.float64)
        return masks, fs, us, ls, es, np.full(len(rows), -1, dtype=np.int64), us.astype(np.int8)


def _expand(search: _Search, labels: tuple[np.ndarray, ...], lo: int, hi: int, target: int,
            top: float, slack: float, deadline: float) -> tuple[np.ndarray, ...] | None:
    """The children of the labels ``lo .. hi``; ``None`` when the deadline has passed (then the
    stage is incomplete and proves nothing)."""
    if time.perf_counter() > deadline:
        return None
    t = search.tables
    masks, fs, us, ls, es = labels
    return kern.expand(masks, fs, us, ls, es, lo, hi, search.n, target, top, search.limit,
                       slack, search.legc, search.legc0, search.mass, search.q, search.unit,
                       search.cap, t.F, t.lams, t.pis, search.inv_delta, t.nb, t.slope,
                       t.delta)


def search_target(inst: Instance, search: _Search, target: int, *, threads: int = 1,
                  pool: ThreadPoolExecutor | None = None, deadline: float = math.inf,
                  max_bytes: int = 8 << 30) -> dict[str, Any]:
    """Does any plan restore ``target`` units? ``result`` is ``unreachable`` (proved), ``plan``
    (with ``plan``: ``(tour, sigma)``), ``time_limit`` or ``memory_limit`` (nothing proved)."""
    t0 = time.perf_counter()
    n = search.n
    top = min(search.tables.top, plan_load_top(inst, target))
    slack = search.slack(target)
    masks, fs, us, ls, es, par, ss = search.stage_one(target, top)
    history: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = [(par, fs, ss)]
    created, kept, widest = len(masks), len(masks), len(masks)
    held = LABEL_BYTES * len(masks)
    info: dict[str, Any] = {"target": target}

    def done(result: str, **extra: Any) -> dict[str, Any]:
        info.update(result=result, labels=int(created), labels_kept=int(kept),
                    widest=int(widest), stages=len(history), s=round(time.perf_counter() - t0, 3),
                    **extra)
        return info

    for _stage in range(1, n):
        if len(masks) == 0:
            return done("unreachable")
        if time.perf_counter() > deadline:
            return done("time_limit")
        bounds = list(range(0, len(masks), CHUNK)) + [len(masks)]
        jobs = [(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True) if hi > lo]
        labels = (masks, fs, us, ls, es)
        if pool is None:
            got: list[tuple[np.ndarray, ...] | None] = []
            for lo, hi in jobs:
                got.append(_expand(search, labels, lo, hi, target, top, slack, deadline))
                if got[-1] is None or got[-1][7][0] >= 0:
                    break
        else:
            futs = [pool.submit(_expand, search, labels, lo, hi, target, top, slack, deadline)
                    for lo, hi in jobs]
            got = [f.result() for f in futs]
        parts = [p for p in got if p is not None]
        for part in parts:
            if part[7][0] >= 0:  # a complete plan within the battery
                i, g, s = (int(v) for v in part[7])
                tour, sigma = [g], [s]
                for par_a, f_a, s_a in reversed(history):
                    tour.append(int(f_a[i]))
                    sigma.append(int(s_a[i]))
                    i = int(par_a[i])
                return done("plan", plan=(np.array(tour, dtype=np.int64),
                                          np.array(sigma, dtype=np.int64)))
        if len(parts) < len(jobs):  # a chunk was skipped at the deadline: nothing proved
            return done("time_limit")
        cm = np.concatenate([p[0] for p in parts])
        cf = np.concatenate([p[1] for p in parts])
        cu = np.concatenate([p[2] for p in parts])
        cl = np.concatenate([p[3] for p in parts])
        ce = np.concatenate([p[4] for p in parts])
        cp = np.concatenate([p[5] for p in parts])
        cs = np.concatenate([p[6] for p in parts])
        del parts
        created += len(cm)
        if held + (LABEL_BYTES + 24) * len(cm) > max_bytes:
            return done("memory_limit")
        keys = cm * np.int64(n) + cf.astype(np.int64)
        order = np.lexsort((ce, cl, keys))
        keep = kern.dominance(keys, cu, cl, ce, order)
        sel = order[keep]
        del keys, order, keep
        masks, fs, us, ls, es = cm[sel], cf[sel], cu[sel], cl[sel], ce[sel]
        history.append((cp[sel], fs, cs[sel]))
        kept += len(sel)
        widest = max(widest, len(sel))
        held += LABEL_BYTES * len(sel)
        if VERBOSE:
            print(f"  T={target} stage {len(history)}: created {len(cm)} kept {len(sel)} "
                  f"{time.perf_counter() - t0:.1f}s", flush=True)
    return done("unreachable")


def prove(inst: Instance, *, start: int, stop: int,
          prices: list[tuple[float, np.ndarray | None]], bins: int = 200,
          memory: np.ndarray | None = None, width: int = 8,
          threads: int = 1, deadline: float = math.inf, max_bytes: int = 8 << 30,
          on_bound: Callable[[int], Any] | None = None) -> Proof:
    """Descend the targets ``start, start - 1, ...`` (``start`` a proven bound plus one or the
    proven bound itself) down to ``stop + 1`` (``stop``: the incumbent's units). Every target
    proved unreachable makes ``target - 1`` a proven bound; a plan at a target is optimal."""
    t0 = time.perf_counter()
    if inst.n > MAX_N:
        raise ValueError(f"ngexact: at most {MAX_N} areas, got {inst.n}")
    proof = Proof(status="time_limit" if start > stop else "bound", upper_bound=None,
                  plan=None, units=None)
    if start <= stop:  # the caller's bound meets the incumbent: nothing to search
        return proof
    width = min(width, inst.n)
    need = table_bytes(inst.n, width, bins, len(prices))
    if need > max_bytes // 2:
        proof.status = "memory_limit"
        return proof
    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    try:
        tables = prefix_tables(inst, prices, bins, start, memory, width, threads, pool)
        proof.table_s = round(tables.seconds, 3)
        search = _Search(inst, tables)
        max_bytes -= need
        for target in range(start, stop, -1):
            if time.perf_counter() > deadline:
                proof.status = "time_limit"
                break
            info = search_target(inst, search, target, threads=threads, pool=pool,
                                 deadline=deadline, max_bytes=max_bytes)
            plan = info.pop("plan", None)
            proof.targets.append(info)
            if info["result"] == "unreachable":
                proof.upper_bound = target - 1
                proof.status = "bound"
                if on_bound is not None:
                    on_bound(target - 1)
                continue
            if info["result"] == "plan":
                ev = evaluate(inst, plan[0], plan[1])
                if not ev.feasible:  # round-off at the battery's edge: nothing proved here
                    info["result"] = "plan_rejected"
                    proof.status = "time_limit"
                    break
                proof.plan, proof.units = plan, int(ev.restored)
                proof.upper_bound = target if proof.upper_bound is None else proof.upper_bound
                proof.status = "optimal" if proof.upper_bound == proof.units else "plan"
                break
            proof.status = info["result"]
            break
    finally:
        if pool is not None:
            pool.shutdown()
    proof.seconds = time.perf_counter() - t0
    return proof
