"""Numba kernels of the allocation stage: PBIL, MRELS and ILS for fixed tours.

Every kernel works on one tour laid out in *position order*, a
:class:`grassland.core.allocation.TourData` record ``td``: ``q[t]``, ``u[t]`` (unit energy) and
``cap[t]`` of the area visited ``t``-th, ``d`` the ``n + 1`` leg lengths (``d[n]`` the leg home),
and the constants ``mass``, ``k``, ``limit`` (battery) and ``seed_cap``. The parameters travel as
small records too (:class:`PbilSettings`, :class:`IlsSettings`), and method and reading codes are
:class:`~enum.IntEnum` members (:class:`Method`, :class:`Infeasible`, :class:`Selection`), which
numba compiles as integer constants.

The energy of ``sigma`` on that tour is

    E = sum_t u_t sigma_t + k sum_{t<n} d_t (M + L_t) ** 1.5 + k d_n M ** 1.5,
    L_t = sum_{s >= t} q_s sigma_s,

the same formula as :func:`grassland.core.evaluator.evaluate` (which re-scores every final plan).

Randomness inside the kernels is a splitmix64 stream per tour, seeded from the caller's numpy
``Generator``; :mod:`grassland.heuristics.pbil` has a plain-Python copy of the same stream and of
the PBIL loop that the tests compare these kernels against, draw for draw.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numba
import numpy as np

# the one copy of the plan energy and of the cheapest-unit growth (MRELS) lives in the core, as
# does the one builder of a kernel's tour record
from grassland.core.allocation import (
    InstanceArrays,
    TourData,
    grow_cheapest,
    plan_energy,
    tour_data,
)


class Method(IntEnum):
    """The allocation a batch kernel runs (``method`` of :func:`allocate_batch_serial`)."""

    PBILM = 0  # PBIL, then MRELS on its best
    PBIL = 1
    ILS = 2  # ILS with MRELS
    GREEDY = 3  # MRELS from sigma = 1


class Infeasible(IntEnum):
    """What PBIL does with an infeasible sample (the reading ``infeasible``)."""

    BOUNDARY = 0
    REJECT = 1
    DROP = 2
    PENALTY = 3


class Selection(IntEnum):
    """How PBIL picks its elite (the reading ``selection``)."""

    TRUNCATION = 0
    TOURNAMENT = 1


def code(enum: type[IntEnum], name: str) -> int:
    """The kernel code of a reading's name (``code(Infeasible, "reject") == 1``)."""
    return int(enum[name.upper()])


class PbilSettings(NamedTuple):
    """PBIL's parameters as a kernel reads them (from
    :class:`grassland.heuristics.params.HeuristicParams`); ``infeasible`` and ``selection`` are
    :class:`Infeasible` and :class:`Selection` codes."""

    population: int
    iterations: int
    learning_rate: float
    n_elite: int
    infeasible: int
    redraws: int
    selection: int
    tournament_size: int


class IlsSettings(NamedTuple):
    """ILS's parameters as a kernel reads them: the start share, at most ``kicks`` kicks of
    ``strength`` areas, and the per-tour budget in legs (negative: none)."""

    start_share: float
    kicks: int
    strength: int
    tour_budget: int


class BatchOut(NamedTuple):
    """The arrays a batch kernel fills, one row or entry per tour."""

    sigmas: np.ndarray
    restored: np.ndarray
    energy: np.ndarray
    evals: np.ndarray

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
S30 = np.uint64(30)
S27 = np.uint64(27)
S31 = np.uint64(31)
S11 = np.uint64(11)
INV53 = 1.0 / 9007199254740992.0


@numba.njit(cache=True)
def next_u64(state: np.ndarray) -> np.uint64:
    """splitmix64: advance ``state[0]`` and return the next 64-bit output."""
    s = state[0] + GOLDEN
    state[0] = s
    z = (s ^ (s >> S30)) * MIX1
    z = (z ^ (z >> S27)) * MIX2
    return z ^ (z >> S31)


@numba.njit(cache=True)
def uniform(state: np.ndarray) -> float:
    """A float in ``[0, 1)`` with 53 random bits."""
    return float(np.int64(next_u64(state) >> S11)) * INV53


@numba.njit(cache=True)
def randint(state: np.ndarray, high: int) -> int:
    """An integer in ``[0, high)``."""
    v = int(uniform(state) * high)
    return v if v < high else high - 1


@numba.njit(cache=True)
def _draw(row: np.ndarray, cum: np.ndarray, cap: np.ndarray, state: np.ndarray) -> None:
    """One roulette sample: ``row[t] = v + 1`` with ``v`` the first value with ``cum[t, v] > r``.

    A linear scan from ``v = 0``: the same ``v`` as a bisection (``cum`` is non-decreasing), and
    faster here because PBIL's mass soon sits on the low values (about 20 % less time per run
    than the bisection of commit b0bd558, benchmarks/readings.py).
    """
    for t in range(row.shape[0]):
        hi = cap[t] - 1
        r = uniform(state) * cum[t, hi]
        lo = 0
        while lo < hi and cum[t, lo] <= r:
            lo += 1
        row[t] = lo + 1


@numba.njit(cache=True)
def pbil_tour(
    td: TourData,
    pbil: PbilSettings,
    local_search: bool,
    prob: np.ndarray,
    init: bool,
    budget: int,
    state: np.ndarray,
    out_sigma: np.ndarray,
) -> tuple[int, float, int]:
    """PBIL over sigma for one tour (paper, section 4.4), optionally followed by MRELS.

    The probability matrix ``prob[t, v]`` is the chance of ``sigma_t = v + 1``; with ``init`` it is
    set uniform over ``1..c_t`` (Eq. 14), otherwise it is the caller's (carried) model and is
    updated in place. Each iteration samples ``population`` vectors by roulette. A sample that
    breaks the battery (or the seed capacity) is handled by the reading ``pbil.infeasible``
    (:class:`Infeasible`):

    - ``BOUNDARY``: pulled towards ``sigma = 1`` along the segment between them,
      ``sigma' = 1 + floor(lam (sigma - 1))``, ``lam`` where the chord of the (convex) energy meets
      the limit, so ``sigma'`` is feasible (commit b0bd558);
    - ``REJECT``: redrawn from the model up to ``redraws`` times; still infeasible: dropped;
    - ``DROP``: kept in the population but out of the elite (an elite of fewer members);
    - ``PENALTY``: ranked below every feasible member by its relative excess energy.

    Members are keyed by restored total plus ``0.5 * residual / E_max`` (ties: lower energy).
    Elite (``pbil.selection``, :class:`Selection`): ``TRUNCATION`` the ``n_elite`` best keys,
    ``TOURNAMENT`` ``n_elite`` tournaments of ``tournament_size`` members drawn with replacement
    (winners may repeat). ``prob`` moves to the
    elite's frequencies, ``P <- (1 - alpha) P + alpha mean(one-hot elite)`` (Eq. 15; no update
    for an empty elite). The best feasible member of the run is kept.

    ``budget``: legs this call may use (negative: no limit); checked before every sample, a run
    that hits it returns its best so far (without the closing MRELS, whose climb from an early
    best could overshoot the budget by hundreds of evaluations). Work is counted in legs: a full
    plan energy costs ``n + 1`` (docs/heuristics.md). Writes ``out_sigma`` and returns (restored,
    energy, legs); restored is ``-1`` if even ``sigma = 1`` is infeasible.
    """
    cap, limit, seed_cap = td.cap, td.limit, td.seed_cap
    population, iterations, learning_rate, n_elite = (
        pbil.population, pbil.iterations, pbil.learning_rate, pbil.n_elite
    )
    infeasible, redraws, tournament_size = pbil.infeasible, pbil.redraws, pbil.tournament_size
    n = td.q.shape[0]
    full = n + 1
    out_sigma[:] = 1
    e1, load1 = plan_energy(out_sigma, td)
    if e1 > limit or load1 > seed_cap:
        return -1, e1, full
    cmax = prob.shape[1]
    if init:
        for t in range(n):
            for v in range(cmax):
                prob[t, v] = 1.0 / cap[t] if v < cap[t] else 0.0
    cum = np.empty((n, cmax))
    samples = np.empty((population, n), dtype=np.int64)
    raw = np.empty(n, dtype=np.int64)
    keys = np.empty(population)
    feasible = np.zeros(population, dtype=np.bool_)
    chosen = np.zeros(population, dtype=np.bool_)
    elite = np.empty(n_elite, dtype=np.int64)
    last = np.zeros(n, dtype=np.int64)
    last_e, last_load, have_last = 0.0, 0.0, False
    best_restored = n
    best_energy = e1
    used = full
    keep = 1.0 - learning_rate
    stopped = False
    for _ in range(iterations):
        for t in range(n):
            acc = 0.0
            for v in range(cap[t]):
                acc += prob[t, v]
                cum[t, v] = acc
        for m in range(population):
            if budget >= 0 and used >= budget:
                stopped = True
                break
            row = samples[m]
            _draw(row, cum, cap, state)
            # a concentrated model draws the same vector again and again: its energy is the one
            # just computed (still counted: the unit is a plan scored, not the arithmetic done)
            same = have_last
            if same:
                for t in range(n):
                    if row[t] != last[t]:
                        same = False
                        break
            if same:
                e, load = last_e, last_load
            else:
                e, load = plan_energy(row, td)
                last[:] = row
                last_e, last_load = e, load
                have_last = True
            used += full
            ok = e <= limit and load <= seed_cap
            if not ok and infeasible == Infeasible.BOUNDARY:
                lam = 1.0
                if e > limit:
                    lam = (limit - e1) / (e - e1)
                if load > seed_cap:
                    lam = min(lam, (seed_cap - load1) / (load - load1))
                raw[:] = row
                while True:
                    for t in range(n):
                        row[t] = 1 + int((raw[t] - 1) * lam)
                    e, load = plan_energy(row, td)
                    used += full
                    if e <= limit and load <= seed_cap:
                        break
                    lam *= 0.999  # only when rounding put the chord point a hair over
                ok = True
            elif not ok and infeasible == Infeasible.REJECT:
                for _r in range(redraws):
                    if budget >= 0 and used >= budget:
                        break
                    _draw(row, cum, cap, state)
                    e, load = plan_energy(row, td)
                    used += full
                    if e <= limit and load <= seed_cap:
                        ok = True
                        break
            feasible[m] = ok
            if ok:
                restored = 0
                for t in range(n):
                    restored += row[t]
                keys[m] = restored + 0.5 * (limit - e) / limit
                if restored > best_restored or (restored == best_restored and e < best_energy):
                    best_restored = restored
                    best_energy = e
                    out_sigma[:] = row
            else:
                excess = 0.0
                if e > limit:
                    excess += (e - limit) / limit
                if load > seed_cap:
                    excess += (load - seed_cap) / seed_cap
                keys[m] = -excess  # below every feasible key (those are >= n)
        if stopped:
            break
        # the elite, then Eq. (15); selecting first does not change the arithmetic of the update
        size = 0
        if pbil.selection == Selection.TRUNCATION:
            chosen[:] = False
            for _e in range(n_elite):
                top = -1
                for m in range(population):
                    if chosen[m] or (infeasible != Infeasible.PENALTY and not feasible[m]):
                        continue
                    if top < 0 or keys[m] > keys[top]:
                        top = m
                if top < 0:
                    break
                chosen[top] = True
                elite[size] = top
                size += 1
        else:
            for _e in range(n_elite):
                top = -1
                for _c in range(tournament_size):
                    m = randint(state, population)
                    if top < 0 or keys[m] > keys[top]:
                        top = m
                if infeasible == Infeasible.PENALTY or feasible[top]:
                    elite[size] = top
                    size += 1
        if size == 0:
            continue
        step = learning_rate / size
        for t in range(n):
            for v in range(cap[t]):
                x = prob[t, v] * keep
                # a carried model's dead values decay for thousands of iterations into subnormal
                # floats, which are many times slower; below 1e-200 a value changes no draw (it
                # would take a uniform draw below 1e-200), so it is set to zero
                prob[t, v] = x if x > 1e-200 else 0.0
        for i in range(size):
            for t in range(n):
                prob[t, samples[elite[i], t] - 1] += step
    if local_search and not stopped:  # a spent budget returns PBIL's best as it is
        best_energy, extra = grow_cheapest(out_sigma, td)
        used += extra
        best_restored = 0
        for t in range(n):
            best_restored += out_sigma[t]
    return best_restored, best_energy, used


@numba.njit(cache=True)
def _repair(sigma: np.ndarray, td: TourData, budget: int) -> tuple[bool, float, int]:
    """Drop, one unit at a time, the unit whose removal saves most energy until feasible.

    Returns (feasible, energy, legs); every plan energy computed costs ``n + 1`` legs. A
    ``budget`` (legs, negative: none) spent before the plan is feasible ends the repair as failed.
    """
    n = td.q.shape[0]
    full = n + 1
    used = 0
    while True:
        e, load = plan_energy(sigma, td)
        used += full
        if e <= td.limit and load <= td.seed_cap:
            return True, e, used
        if budget >= 0 and used >= budget:
            return False, e, used
        best = -1
        best_saving = -1.0
        for p in range(n):
            if sigma[p] <= 1:
                continue
            sigma[p] -= 1
            e2, _ = plan_energy(sigma, td)
            sigma[p] += 1
            used += full
            if e - e2 > best_saving:
                best_saving = e - e2
                best = p
        if best < 0:
            return False, e, used
        sigma[best] -= 1


@numba.njit(cache=True)
def ils_tour(
    td: TourData, ils: IlsSettings, budget: int, state: np.ndarray, out_sigma: np.ndarray
) -> tuple[int, float, int]:
    """Iterated local search with MRELS for one tour (the paper's CHAILS allocation).

    Start: ``sigma_t = max(1, round(ils.start_share * c_t))`` (repaired if infeasible), then
    MRELS. Each of at most ``ils.kicks`` iterations re-draws ``ils.strength`` random areas
    uniformly in ``1..c_t`` (the kick), repairs the plan by dropping the units that save most
    energy, climbs with MRELS, and accepts the result if it restores at least as much (ties: lower
    energy).
    ``ils.tour_budget`` (legs, negative: none; ``ils_budget="pbil"``) is checked before every kick;
    the run's ``budget`` (legs left, negative: none) also inside the repairs, so that a budgeted
    run stops within one repair round of it. Returns (restored, energy, legs).
    """
    cap, tour_budget = td.cap, ils.tour_budget
    n = td.q.shape[0]
    cur = np.empty(n, dtype=np.int64)
    for t in range(n):
        cur[t] = min(cap[t], max(1, int(np.floor(ils.start_share * cap[t] + 0.5))))
    ok, cur_e, used = _repair(cur, td, budget)
    if not ok:
        out_sigma[:] = cur
        return -1, cur_e, used
    cur_e, extra = grow_cheapest(cur, td)
    used += extra
    cur_r = 0
    for t in range(n):
        cur_r += cur[t]
    cand = np.empty(n, dtype=np.int64)
    for _ in range(ils.kicks):
        if (tour_budget >= 0 and used >= tour_budget) or (budget >= 0 and used >= budget):
            break
        cand[:] = cur
        for _s in range(ils.strength):
            t = randint(state, n)
            cand[t] = 1 + randint(state, cap[t])
        ok, e, extra = _repair(cand, td, budget - used if budget >= 0 else -1)
        used += extra
        if not ok:
            continue
        e, extra = grow_cheapest(cand, td)
        used += extra
        r = 0
        for t in range(n):
            r += cand[t]
        if r > cur_r or (r == cur_r and e <= cur_e):
            cur[:] = cand
            cur_r = r
            cur_e = e
    out_sigma[:] = cur
    return cur_r, cur_e, used


@numba.njit(cache=True)
def _greedy_tour(td: TourData, out_sigma: np.ndarray) -> tuple[int, float, int]:
    """Greedy = MRELS from ``sigma = 1``; returns (restored, energy, legs), restored ``-1`` if
    even ``sigma = 1`` is infeasible."""
    n = td.q.shape[0]
    out_sigma[:] = 1
    e, load = plan_energy(out_sigma, td)
    if e > td.limit or load > td.seed_cap:
        return -1, e, n + 1
    e, used = grow_cheapest(out_sigma, td)
    r = 0
    for t in range(n):
        r += out_sigma[t]
    return r, e, used + n + 1


def _batch_body(
    method: int,
    tours: np.ndarray,
    seeds: np.ndarray,
    arrays: InstanceArrays,
    pbil: PbilSettings,
    ils: IlsSettings,
    carried: bool,
    model: np.ndarray,
    budget: np.ndarray,
    out: BatchOut,
) -> None:
    """Allocate every tour of ``tours`` by ``method`` (:class:`Method`); ``out.evals[b]`` gets the
    legs used on tour ``b``.

    ``budget[0]`` is the legs left for the whole batch (negative: no limit); a tour met with no
    budget left is not allocated (``restored = -1``, 0 legs). ``carried``: PBIL reads and updates
    ``model`` (one row per area, shared by the tours in order); otherwise each tour starts a
    fresh uniform model. Budgets and a carried model need the serial version.
    """
    n_tours, n = tours.shape
    cmax = model.shape[1]
    for b in numba.prange(n_tours):
        tour = tours[b]
        left = budget[0]
        if left == 0:
            out.restored[b] = -1
            out.energy[b] = np.inf
            out.evals[b] = 0
            continue
        td = tour_data(arrays, tour)
        prob = np.empty((n, cmax))
        if carried:
            for t in range(n):
                prob[t, :] = model[tour[t], :]
        state = np.empty(1, dtype=np.uint64)
        state[0] = seeds[b]
        sigma = out.sigmas[b]
        if method == Method.ILS:
            r, e, ev = ils_tour(td, ils, left, state, sigma)
        elif method == Method.GREEDY:
            r, e, ev = _greedy_tour(td, sigma)
        else:
            r, e, ev = pbil_tour(
                td, pbil, method == Method.PBILM, prob, not carried, left, state, sigma
            )
        if carried and method <= Method.PBIL:
            for t in range(n):
                model[tour[t], :] = prob[t, :]
        out.restored[b] = r
        out.energy[b] = e
        out.evals[b] = ev
        if left > 0:
            budget[0] = max(0, left - ev)


#: One tour after another (deterministic, no thread pool).
allocate_batch_serial = numba.njit(cache=True)(_batch_body)
#: Tours spread over numba threads; each tour has its own random stream, so results are the same.
allocate_batch_parallel = numba.njit(cache=True, parallel=True)(_batch_body)
