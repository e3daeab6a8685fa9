"""``coop-dp`` (beyond the paper): iterated local search over tours, each tour scored by its
greedy allocation, the best tours finally re-allocated by the exact (Pareto DP) allocation.

- Score of a tour: the greedy allocation (MRELS from ``sigma = 1``, numba), compared
  lexicographically by (restored, least energy): the residual energy breaks the plateaus of the
  integer objective and steers the search to tours that can take more seed.
- Local search: the *full* neighbourhood of the four HA move types (deduplicated; precomputed once
  as position permutations, so ``neighbours = tour[perms]``), scanned in random order in batches;
  the best improving neighbour of the first batch that has one is taken. Stops at a local optimum.
  Above ``FULL_N`` areas the full neighbourhood is too large to hold (``O(N^3)`` entries: 176,000
  permutations of 200 positions took 54 s to build, N = 1000 would need 36 GB), so each batch is
  ``BATCH`` random moves and the descent stops after ``STALL`` batches without an improvement.
- Time: the nearest-neighbour tour's greedy plan (``greedy``'s plan) is the incumbent before any
  limit is looked at, scored by the deadline-aware greedy allocation under a run deadline; a batch
  is scored only while the seconds per tour measured so far say it ends before the time limit.
- Iterated: from each local optimum, ``kicks`` times apply three random moves and descend again;
  the result replaces the incumbent of the restart if it is at least as good.
- Restarts: the nearest-neighbour tour, its reverse, then random tours.
- Polish: the ``polish`` best distinct tours met are allocated by
  :func:`grassland.core.allocation.exact_allocation` (proven best sigma for each), and the best plan
  wins. Greedy is not proven optimal for a fixed tour (tests/core/test_allocation.py measures), so
  this step is what makes the allocation of the returned tour exact.
"""

from __future__ import annotations

import functools
import heapq
import time
from typing import Any

import numpy as np

from grassland.core import budget
from grassland.core.allocation import exact_allocation, greedy_allocation
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance
from grassland.core.result import History, Result, SearchStats, Stats
from grassland.core.tours import nearest_neighbour_tour

from .moves import Move, apply_move, draw_move
from .params import CoopDPParams, HeuristicParams
from .seeding import EvaluationCounter, allocate_batch

BATCH = 64
#: largest N whose full neighbourhood is enumerated (N = 60: about 22,000 permutations)
FULL_N = 60
#: batches of random moves without an improvement that end a sampled descent (above ``FULL_N``)
STALL = 16


def all_moves(n: int) -> list[Move]:
    """Every 2-opt, or-opt, swap and inversion move of a tour of ``n`` areas."""
    moves: list[Move] = []
    for i in range(n):
        for j in range(i + 1, n):
            moves.append(Move("two_opt", i, j=j))
    for length in (1, 2):
        for i in range(n - length + 1):
            for j in range(n - length + 1):
                if j != i:
                    moves.append(Move("or_opt", i, a=length, j=j))
    for la in (1, 2):
        for lb in (1, 2):
            for i in range(n):
                for j in range(i + la, n - lb + 1):
                    moves.append(Move("swap", i, a=la, j=j, b=lb))
    for length in (2, 3):
        for i in range(n - length + 1):
            moves.append(Move("inversion", i, a=length))
    return moves


@functools.lru_cache(maxsize=4)
def neighbourhood_perms(n: int) -> np.ndarray:
    """Distinct non-identity position permutations of :func:`all_moves`, shape ``(M, n)``."""
    if n < 2:
        return np.empty((0, n), dtype=np.int64)
    ident = np.arange(n, dtype=np.int64)
    perms = np.unique(np.stack([apply_move(ident, m) for m in all_moves(n)]), axis=0)
    perms = perms[(perms != ident).any(axis=1)]
    perms.setflags(write=False)  # shared by every run of this process (cached)
    return perms


class _Scorer:
    """Greedy-allocation scores of tour batches, with a counter and the best tours met."""

    def __init__(self, inst: Instance, counter: EvaluationCounter, keep: int) -> None:
        self.inst = inst
        self.counter = counter
        self.params = HeuristicParams()
        self.rng = np.random.default_rng(0)  # the greedy kernel draws nothing; required by API
        self.keep = keep
        # min-heap of (key, tour bytes, greedy sigma bytes, restored, energy): the polish set, with
        # the greedy plan kept, since a polish cut short by the deadline may return less
        self.top: list[tuple[float, bytes, bytes, int, float]] = []
        self.seen: set[bytes] = set()
        self.seconds = 0.0  # time spent scoring, and the tours scored: the cost of one tour
        self.scored = 0
        self.out_of_memory = False  # a batch hit the memory limit: the search stops there

    def key(self, restored: np.ndarray, energy: np.ndarray) -> np.ndarray:
        limit = self.inst.energy_limit
        return np.where(restored >= 0, restored + 0.5 * (limit - energy) / limit, -1.0)

    def per_tour(self) -> float:
        """Seconds one tour's greedy allocation has taken on average (0 before the first)."""
        return self.seconds / self.scored if self.scored else 0.0

    def __call__(self, tours: np.ndarray) -> np.ndarray:
        # the counter is credited with each greedy allocation's work (one full plan for sigma = 1,
        # then MRELS's marginal steps at their fraction); its budget leaves later tours unscored
        start = time.perf_counter()
        try:
            restored, sigmas, energy = allocate_batch(
                self.inst, tours, "greedy", self.params, self.rng, self.counter
            )
        except MemoryError:
            # the batch kernel's work arrays grow with the capacities (N = 1000, c = 10^6 breaks
            # a 4 GB limit): stop searching and keep the plans met so far (the incumbent's is
            # the deadline-aware greedy allocation's), rather than lose them all
            self.out_of_memory = True
            return np.full(tours.shape[0], -1.0)
        self.seconds += time.perf_counter() - start
        self.scored += tours.shape[0]
        keys = self.key(restored, energy)
        self.remember(tours, keys, sigmas, restored, energy)
        return keys  # type: ignore[no-any-return]

    def remember(
        self,
        tours: np.ndarray,
        keys: np.ndarray,
        sigmas: np.ndarray,
        restored: np.ndarray,
        energy: np.ndarray,
    ) -> None:
        """Keep the ``keep`` best distinct tours met (the polish set) with their greedy plans."""
        for b in np.argsort(-keys)[: self.keep]:
            if keys[b] < 0:
                break
            raw = tours[b].tobytes()
            if raw in self.seen:
                continue
            entry = (
                float(keys[b]),
                raw,
                np.asarray(sigmas[b], dtype=np.int64).tobytes(),
                int(restored[b]),
                float(energy[b]),
            )
            if len(self.top) < self.keep:
                heapq.heappush(self.top, entry)
                self.seen.add(raw)
            elif keys[b] > self.top[0][0]:
                old = heapq.heapreplace(self.top, entry)
                self.seen.discard(old[1])
                self.seen.add(raw)

    def incumbent(self, tour: np.ndarray) -> float:
        """Score ``tour`` first: by the deadline-aware greedy allocation under a run deadline
        (the batch kernel does not look at the clock, and one greedy plan takes seconds at
        N = 1000 with large capacities), else as any batch."""
        if budget.deadline() is None:
            key = float(self(tour[None, :])[0])
            if not self.out_of_memory:
                return key
        start = time.perf_counter()
        alloc = greedy_allocation(self.inst, tour)
        self.seconds += time.perf_counter() - start
        self.scored += 1
        self.counter.add(1, alloc.restored if alloc.feasible else -1)
        restored = np.array([alloc.restored if alloc.feasible else -1], dtype=np.int64)
        energy = np.array([alloc.energy], dtype=np.float64)
        keys = self.key(restored, energy)
        sigma = alloc.sigma if alloc.sigma is not None else np.ones(tour.size, dtype=np.int64)
        self.remember(tour[None, :], keys, sigma[None, :], restored, energy)
        return float(keys[0])


class _Offer:
    """Publishes the best greedy plan met so far to the run's guard when it has improved."""

    def __init__(self, score: _Scorer) -> None:
        self.score = score
        self.last = -np.inf

    def __call__(self) -> None:
        if not self.score.top or not budget.publishing_active():
            return
        key, raw, sigma_raw, _, _ = max(self.score.top)
        if key > self.last:
            self.last = key
            budget.publish(
                np.frombuffer(raw, dtype=np.int64), np.frombuffer(sigma_raw, dtype=np.int64)
            )


def _descend(
    tour: np.ndarray,
    key: float,
    perms: np.ndarray | None,
    score: _Scorer,
    rng: np.random.Generator,
    budget_left: Any,
) -> tuple[np.ndarray, float]:
    """Local search to a local optimum of the full neighbourhood (batched first improvement);
    ``perms is None``: of sampled batches (``STALL`` batches without an improvement)."""
    if perms is None:
        return _descend_sampled(tour, key, score, rng, budget_left)
    if perms.shape[0] == 0:
        return tour, key
    improved = True
    while improved and budget_left(BATCH):
        improved = False
        order = rng.permutation(perms.shape[0])
        for start in range(0, order.size, BATCH):
            neighbours = tour[perms[order[start : start + BATCH]]]
            keys = score(neighbours)
            top = int(np.argmax(keys))
            if keys[top] > key:
                tour, key = neighbours[top].copy(), float(keys[top])
                improved = True
                break
            if not budget_left(BATCH):
                break
    return tour, key


def _descend_sampled(
    tour: np.ndarray, key: float, score: _Scorer, rng: np.random.Generator, budget_left: Any
) -> tuple[np.ndarray, float]:
    n = tour.size
    if n < 2:
        return tour, key
    stall = 0
    while stall < STALL and budget_left(BATCH):
        neighbours = np.stack([apply_move(tour, draw_move(rng, n)) for _ in range(BATCH)])
        keys = score(neighbours)
        top = int(np.argmax(keys))
        if keys[top] > key:
            tour, key, stall = neighbours[top].copy(), float(keys[top]), 0
        else:
            stall += 1
    return tour, key


def solve(inst: Instance, *, seed: int, time_limit: float | None = None, **params: Any) -> Result:
    """Run ``coop-dp``; ``params`` are the fields of :class:`CoopDPParams`."""
    p = CoopDPParams.from_kwargs(params)
    start_time = time.perf_counter()
    rng = np.random.default_rng(seed)
    history = History()
    budgeted = p.max_evaluations is not None
    # under a budget the polish (one plan scored per polished tour) is paid for first
    search_budget = None if p.max_evaluations is None else max(1, p.max_evaluations - p.polish)
    counter = EvaluationCounter(unit=inst.n + 1, limit=search_budget)
    score = _Scorer(inst, counter, p.polish)

    def budget_left(tours: int = 1) -> bool:
        """Budget left, and time for ``tours`` more greedy allocations at the measured cost."""
        if counter.exhausted() or score.out_of_memory:
            return False
        if time_limit is None:
            return True
        return time.perf_counter() - start_time + tours * score.per_tour() < time_limit

    nn = nearest_neighbour_tour(inst)
    # the incumbent before any limit is looked at: greedy's plan on the nearest-neighbour tour
    # (what ``greedy`` returns) enters the polish set, so a run stopped at once by its time limit
    # or budget still returns that plan, never "no feasible plan" where greedy has one
    nn_key = score.incumbent(nn)
    offer = _Offer(score)
    offer()
    perms = neighbourhood_perms(inst.n) if inst.n <= FULL_N and budget_left() else None
    best_key = nn_key if nn_key >= 0 else -np.inf
    rounds = 0
    restart = 0
    while budgeted or restart < p.restarts:  # under a budget: random restarts until it is spent
        if not budget_left():
            break
        if restart == 0:
            tour, key = nn.copy(), nn_key
        else:
            if restart == 1:
                tour = nn[::-1].copy()
            else:
                tour = rng.permutation(inst.n).astype(np.int64)
            key = float(score(tour[None, :])[0])
        tour, key = _descend(tour, key, perms, score, rng, budget_left)
        for _kick in range(p.kicks):
            if not budget_left() or inst.n < 2:
                break
            cand = tour
            for _m in range(3):
                cand = apply_move(cand, draw_move(rng, inst.n))
            cand_key = float(score(cand[None, :])[0])
            cand, cand_key = _descend(cand, cand_key, perms, score, rng, budget_left)
            if cand_key >= key:
                tour, key = cand, cand_key
            rounds += 1
            best_key = max(best_key, key)
            history.generations.append(max(int(np.floor(best_key)), 0))
            history.evaluations.append(
                (round(counter.evaluations), max(int(np.floor(best_key)), 0))
            )
        best_key = max(best_key, key)
        restart += 1
        offer()

    best_tour: np.ndarray | None = None
    best_sigma: np.ndarray | None = None
    best_r, best_e = -1, np.inf
    for _key, raw, sigma_raw, greedy_r, greedy_e in sorted(score.top, reverse=True):
        tour = np.frombuffer(raw, dtype=np.int64).copy()
        alloc = exact_allocation(inst, tour, lower=None)
        counter.add(1)  # the polished plan scored (the DP's labels are not plan evaluations)
        # the exact plan, or the greedy plan met in the search when the deadline cut the DP (and
        # the greedy allocation behind it) short of it: the best plan so far is never lost
        plans = []
        if alloc.feasible and alloc.sigma is not None:
            plans.append((alloc.restored, alloc.energy, alloc.sigma))
        if not (alloc.feasible and alloc.proven):
            plans.append((greedy_r, greedy_e, np.frombuffer(sigma_raw, dtype=np.int64).copy()))
        for r, e, sigma in plans:
            if r > best_r or (r == best_r and e < best_e):
                best_tour, best_sigma, best_r, best_e = tour, sigma, r, e
    stats = Stats(evaluations=round(counter.evaluations, 3), search=SearchStats(
        rounds=rounds, restarts_run=restart, polished=len(score.top),
        greedy_best=int(np.floor(best_key)) if best_key >= 0 else None,
        search_out_of_memory=bool(score.out_of_memory),
    ))  # fmt: skip
    if best_tour is None or best_sigma is None:
        return Result(None, None, time.perf_counter() - start_time, history, stats)
    if not evaluate(inst, best_tour, best_sigma).feasible:  # never expected: exact DP is exact
        return Result(None, None, time.perf_counter() - start_time, history, stats)
    history.evaluations.append((round(counter.evaluations), best_r))
    return Result(best_tour, best_sigma, time.perf_counter() - start_time, history, stats)
