"""Certified optima by resource-constrained labelling (issue 7).

The GRP (docs/model.md) is solved as a sequence of feasibility questions: *is there a plan that
restores at least ``T`` units?* By default (``schedule="descend"``) ``T`` starts at the root bound
and drops by one after each target proved unreachable: the first target with a plan is the
optimum, and a stopped run keeps the lowest target it proved unreachable (minus one) as its upper
bound. With ``schedule="ascend"``, ``T = incumbent + 1``, raised after each plan found; when the
search proves that no plan reaches ``T``, the incumbent (``T - 1``) is optimal. Every plan found
is re-scored by the core evaluator.

The search builds tours **backwards** from the return to the base. A label at bucket
``(S, f)``, with ``S`` the set of areas already placed at the end of the tour and ``f`` the first
of them, holds ``(U, L, E)``: units sown in the suffix, the seed load carried into ``f`` and the
energy of the suffix (its seeding and photography, Eqs. 5-6, and the flight of the legs out of
``f`` back to the base, Eqs. 1, 8-9). Prepending area ``g`` with ``sigma_g = s`` gives
``(U + s, L + q_g s, E + k d(g, f) (M + L)^1.5 + (eta q_g + e_ap) s)``: the load carried into
``f`` is exactly what the leg ``g -> f`` carries. Stage ``m`` holds every suffix of ``m`` areas.

What keeps the label count small:

* **Dominance** in a bucket: ``U >=``, ``L <=``, ``E <=`` (any completion of the dominated label
  completes the other with no more energy and no fewer units); and, when the seed capacity cannot
  bind, **load dominance**: a heavier label with ``U >=`` dominates if its energy margin covers
  the extra flight any completion could cost it (``kern.load_dominates``).
* **Unit cap**: a suffix keeps at most ``T - |remaining areas|`` units. A plan with more than
  ``T`` units can be cut down to exactly ``T`` (lower ``sigma`` lowers both the work and every
  load), and in a plan with exactly ``T`` units every suffix obeys the cap.
* **Completion bound** (name ``hk-radial-extras``): the energy still needed by the prefix, i.e.
  the remaining areas ``R`` and the flight from the base through ``R`` to ``f``, is at least

  - ``sum_{i in R} u_i`` (one unit per area);
  - ``k * integral_0^H (M + L + Q_R(x))^1.5 dx``: ``H`` is the exact shortest path from the base
    through ``R`` to ``f`` (a Held-Karp table, built once), and the load at distance ``x`` along
    the path is at least ``L`` plus the seeds ``Q_R(x)`` of the areas ``i`` with
    ``d(0, i) > x`` (no area is reached before its radial distance);
  - the cheapest ``T - U - |R|`` units beyond one per area, priced area by area at
    ``u_i + 1.5 k sqrt(M + L) q_i d(0, i)`` (convexity of the power term, carried at least
    ``d(0, i)``), at most ``c_i - 1`` of them at area ``i``; then again with tangents at the
    load the cheapest fill puts on board, on top of the load-path table's one-unit flight
    (docs/labelling.md has every part of the bound).

  The first two parts grow with ``s``, so the loop over ``sigma_g`` stops as soon as they alone
  exceed the battery.

Exactness: the bounds and the dominance never remove the last witness of a plan with ``T`` units
(see ``docs/labelling.md``); every plan the search returns is re-scored by
:func:`grassland.core.evaluator.evaluate`. Tests compare the optima with brute force and the MILP.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grassland.core import budget
from grassland.core.allocation import exact_allocation
from grassland.core.errors import InputError
from grassland.core.evaluator import evaluate
from grassland.core.instance import Instance
from grassland.core.result import ExactStats, Result
from grassland.core.tours import held_karp_table, nearest_neighbour_tour

from . import labelling_kernels as kern

BOUND_NAME = "hk-radial-extras"
#: The compact Held-Karp table holds ``2^(n-1) n`` entries and the load-path table ``2^n`` per
#: row: float64 up to ``kern.FLOAT64_MAX_AREAS`` areas (176 MB + 134 MB at 21), float32 above
#: (1.7 GB + 1.1 GB at 25); the memory guard of :func:`solve_labelling` refuses what would not fit.
MAX_AREAS = 26
#: Relative slack on the battery when *pruning* (never when accepting a plan): the bound and the
#: evaluator add the same terms in different orders.
PRUNE_RTOL = 1e-12
#: Orders of the feasibility targets (see :func:`solve_labelling`).
SCHEDULES = ("descend", "ascend")
#: Load dominance (a heavier label may dominate a lighter one; docs/labelling.md), used when the
#: seed capacity cannot bind.
LOAD_DOMINANCE = True


@dataclass
class _Search:
    """Outcome of one feasibility search for a target ``T``."""

    status: str  # "found", "proved", "time_limit", "memory_limit"
    tour: np.ndarray | None = None
    sigma: np.ndarray | None = None
    created: int = 0
    kept: int = 0
    peak_bytes: int = 0
    stage_labels: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class _Data:
    """The instance as the kernels read it."""

    n: int
    q: np.ndarray
    u: np.ndarray
    cap: np.ndarray
    dist: np.ndarray
    order_d0: np.ndarray
    hk: np.ndarray
    tab: np.ndarray
    tab_loads: np.ndarray
    arrive: np.ndarray
    mass: float
    k: float
    limit: float
    prune_limit: float
    seed_cap: float
    load_dominance: bool = False

    @property
    def model(self) -> Any:
        """The same data as the kernels' :data:`~.labelling_kernels.Model` record."""
        return kern.Model(
            self.q, self.u, self.cap, self.dist, self.order_d0, self.hk, self.tab,
            self.tab_loads, self.arrive, self.mass, self.k, self.limit, self.prune_limit,
            self.seed_cap, self.n, self.load_dominance,
        )


def _table_rows(n: int) -> int:
    """Rows of the load-path table: each costs ``O(2^n n^2)`` time and ``2^n`` entries."""
    return 24 if n <= 16 else 8


def table_bytes(n: int, threads: int = 1) -> int:
    """Memory of the bound's tables and the search's per-mask arrays for ``n`` areas.

    The compact Held-Karp table, the load-path table (with, while it is built, its layer ranks
    and two float64 layers per building thread), and the search's mask position (int64) and
    "seen" (bool) arrays.
    """
    full = 1 << n
    item = np.dtype(kern.table_dtype(n)).itemsize
    hk = (full // 2) * n * item
    rows = _table_rows(n)
    building = full * 4 + min(threads, rows) * kern.load_path_scratch_bytes(n)
    return hk + rows * full * item + building + full * 9


#: Seconds per ``2^n n^2`` of the Held-Karp table and per ``2^n n^2 / 4`` of a load-path row,
#: measured on the shared 2-core machine (51 s for the Held-Karp table at N = 25, 0.26 s a row
#: at N = 20): :func:`table_seconds` estimates the tables' build time from them.
HK_SECONDS, ROW_SECONDS = 2.4e-9, 2.5e-9


def table_seconds(n: int, threads: int = 1) -> float:
    """Estimated wall clock to build the tables for ``n`` areas: the Held-Karp table and the rows
    are single-threaded jobs shared by ``threads`` threads (no less than the Held-Karp job)."""
    work = float(1 << n) * n * n
    rows = _table_rows(n)
    hk, row = HK_SECONDS * work, ROW_SECONDS * work / 4
    return max(hk, (hk + row * rows) / max(1, min(threads, rows + 1)))


def _data(inst: Instance, threads: int = 1) -> _Data:
    n = inst.n
    dist = np.ascontiguousarray(inst.dist, dtype=float)
    q = np.ascontiguousarray(inst.q, dtype=float)
    cap = np.ascontiguousarray(inst.cap, dtype=np.int64)
    top = float((q * cap).sum())  # no suffix carries more, nor more than the battery can sow
    if inst.seeding.eta > 0:
        top = min(top, inst.energy_limit / inst.seeding.eta)
    breakpoints = _table_rows(n)
    tab_loads = top * (np.arange(breakpoints) / (breakpoints - 1)) ** 2
    # one pool for all the tables, the Held-Karp job first: on two threads one thread builds it
    # (51 s at N = 25) while the other builds rows (about 13 s each), then both finish the rows
    with ThreadPoolExecutor(max(threads, 1)) as pool:
        hk_job = pool.submit(held_karp_table, dist, n, kern.table_dtype(n))
        tab = kern.load_path_tables(dist, q, n, float(inst.mass), tab_loads, pool=pool)
        hk = hk_job.result()
    return _Data(
        n=n,
        q=np.ascontiguousarray(inst.q, dtype=float),
        u=np.ascontiguousarray(inst.unit_energy, dtype=float),
        cap=np.ascontiguousarray(inst.cap, dtype=np.int64),
        dist=dist,
        order_d0=np.argsort(dist[0, 1:], kind="stable").astype(np.int64),
        hk=hk,
        tab=tab,
        tab_loads=tab_loads,
        arrive=kern.arrival_bounds(hk, n),
        mass=float(inst.mass),
        k=float(inst.k),
        limit=float(inst.energy_limit),
        prune_limit=float(inst.energy_limit) * (1.0 + PRUNE_RTOL),
        seed_cap=inst.seed_limit,
        load_dominance=LOAD_DOMINANCE and inst.seed_limit >= top,
    )


def _expand(data: _Data, masks: np.ndarray, prev: dict[str, Any], pos: np.ndarray, target: int):  # type: ignore[no-untyped-def]
    parents = (pos, prev["off"], prev["U"], prev["L"], prev["E"])
    return kern.expand_stage(masks, parents, data.model, target)


def _stage0(n: int) -> dict[str, Any]:
    off = np.zeros(n + 2, dtype=np.int64)
    off[n + 1] = 1  # bucket (mask 0, base) holds the empty suffix
    return {
        "masks": np.zeros(1, dtype=np.int64),
        "off": off,
        "U": np.zeros(1, dtype=np.int32),
        "L": np.zeros(1),
        "E": np.zeros(1),
        "parent": np.full(1, -1, dtype=np.int64),
        "sig": np.zeros(1, dtype=np.int16),
    }


def _parts(  # type: ignore[no-untyped-def]
    data: _Data,
    chunks: list[np.ndarray],
    prev: dict[str, Any],
    pos: np.ndarray,
    target: int,
    pool: ThreadPoolExecutor | None,
):
    """The expanded chunks of a stage, in order (on the pool's threads when there is one)."""
    if pool is None:
        for chunk in chunks:
            yield _expand(data, chunk, prev, pos, target)
        return
    futures = [pool.submit(_expand, data, chunk, prev, pos, target) for chunk in chunks]
    try:
        for fut in futures:
            yield fut.result()
    finally:  # stopped early: drop the chunks not yet started
        for fut in futures:
            fut.cancel()


def _search(
    data: _Data,
    target: int,
    deadline: float,
    threads: int,
    memory_limit: float,
    pool: ThreadPoolExecutor | None,
) -> _Search:
    """Prove that no plan restores ``target`` units, or return one that does.

    Memory: every stored label keeps its parent (int64), its ``sigma`` (int16) and its first area
    (int8) until the end, for the plan's reconstruction; ``U, L, E`` (20 bytes) and the bucket
    offsets live for two stages only. The estimate (tables included) is checked after every chunk
    of a stage, so a stage that would overflow stops the search early (status ``memory_limit``).
    """
    n = data.n
    stride = n + 1
    pos = np.full(1 << n, -1, dtype=np.int64)
    pos[0] = 0
    stages = [_stage0(n)]
    stages[0]["first"] = np.full(1, n, dtype=np.int8)
    out = _Search("proved")
    fixed = data.hk.nbytes + data.tab.nbytes + pos.nbytes + (1 << n)  # + next_masks' "seen"
    kept_bytes = 0  # parent, sigma and first area of every stored label: 11 bytes each
    prev_bytes = 0  # U, L, E, offsets and masks of the previous stage
    for _m in range(1, n + 1):
        prev = stages[-1]
        # bucket offsets are per (mask, f); a mask is alive if any of its buckets has labels
        per_mask = prev["off"][stride :: stride] - prev["off"][0:-1:stride]
        alive = per_mask > 0
        masks = kern.next_masks(prev["masks"], alive, n)
        if masks.size == 0:
            break
        # chunks of about 4000 masks, smaller when the parents hold many labels: the time and
        # memory limits are checked between chunks, and at N = 25 a chunk of 4000 masks can
        # take minutes
        work = int(prev["U"].size) * max(n - _m + 1, 1)
        pieces = max(4 * threads, masks.size // 4000, work // 2_000_000)
        pieces = max(1, min(masks.size, pieces))
        chunks = np.array_split(masks, pieces)
        parts: list[Any] = []
        part_bytes = 0
        stop = None
        for part in _parts(data, chunks, prev, pos, target, pool):
            parts.append(part)
            part_bytes += sum(int(a.nbytes) for a in part[:6])
            live = fixed + kept_bytes + prev_bytes + part_bytes
            out.peak_bytes = max(out.peak_bytes, live)
            if live > memory_limit:
                stop = "memory_limit"
            elif time.perf_counter() > deadline:
                stop = "time_limit"
            if stop:
                break
        if stop:
            out.status = stop
            return out
        offs, total = [], 0
        for part in parts:
            offs.append(part[0][:-1] + total)
            total += int(part[0][-1])
        off = np.concatenate(offs + [np.array([total], dtype=np.int64)])
        stage = {
            "masks": masks,
            "off": off,
            "U": np.concatenate([p[1] for p in parts]),
            "L": np.concatenate([p[2] for p in parts]),
            "E": np.concatenate([p[3] for p in parts]),
            "parent": np.concatenate([p[4] for p in parts]),
            "sig": np.concatenate([p[5] for p in parts]),
        }
        counts = np.diff(off)
        stage["first"] = (np.repeat(np.arange(counts.size) % stride, counts)).astype(np.int8)
        out.created += sum(int(p[6]) for p in parts)
        del parts
        out.kept += total
        out.stage_labels.append(total)
        # older stages keep only what the reconstruction needs: parents, sigmas, first areas
        pos[prev["masks"]] = -1
        pos[masks] = np.arange(masks.size)
        for key in ("U", "L", "E", "off", "masks"):
            prev[key] = None
        stages.append(stage)
        kept_bytes += total * 11
        prev_bytes = total * 20 + off.nbytes + masks.nbytes
        out.peak_bytes = max(out.peak_bytes, fixed + kept_bytes + prev_bytes)
        if out.peak_bytes > memory_limit:
            out.status = "memory_limit"
            return out
        if total == 0:
            return out
    last = stages[-1]
    if len(stages) <= n or last["U"].size == 0:
        return out
    # a complete plan with exactly ``target`` units: rebuild it from the parent trail
    idx = int(np.argmin(last["E"]))
    tour, sigma = [], []
    for m in range(n, 0, -1):
        st = stages[m]
        tour.append(int(st["first"][idx]))
        sigma.append(int(st["sig"][idx]))
        idx = int(st["parent"][idx])
    out.status = "found"
    out.tour = np.array(tour, dtype=np.int64)
    out.sigma = np.array(sigma, dtype=np.int64)
    return out


def root_upper_bound(inst: Instance, data: _Data | None = None) -> int:
    """Largest ``T`` whose one-area suffixes are not all cut by the completion bound.

    A valid upper bound on the optimum (``n - 1`` if even ``T = n`` is cut: then no plan exists).
    """
    data = data or _data(inst)
    n = data.n
    prev = _stage0(n)
    pos = np.full(1 << n, -1, dtype=np.int64)
    pos[0] = 0
    masks = np.array([1 << g for g in range(n)], dtype=np.int64)
    lo, hi = n - 1, int(data.cap.sum())  # lo: "may be reachable" is known up to lo
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if int(_expand(data, masks, prev, pos, mid)[0][-1]) > 0:
            lo = mid
        else:
            hi = mid - 1
    return lo


def stopped_upper_bound(inst: Instance, data: _Data | None = None) -> tuple[int, str]:
    """The bound reported when a search stops unproved, and where it comes from.

    The tighter of the root bound (:func:`root_upper_bound`, when the tables were built) and the
    every-tour convex relaxation of :func:`grassland.formulations.relaxation.global_upper_bound`.
    """
    relax = _relaxation_bound(inst)
    options: list[tuple[int, str]] = []
    if relax.bound is not None:
        options.append((relax.bound, "relaxation"))
    elif relax.status == "infeasible":
        options.append((inst.n - 1, "relaxation"))  # even one unit everywhere cannot fit
    if data is not None:
        options.append((root_upper_bound(inst, data), "root"))
    if not options:
        return int(inst.cap.sum()), "capacities"
    return min(options)


def _relaxation_bound(inst: Instance) -> Any:
    """The every-tour convex relaxation's bound
    (:func:`grassland.formulations.relaxation.global_upper_bound`)."""
    # imported on use: cvxpy is heavy, and exact.py imports this module for its constants
    from grassland.formulations.relaxation import global_upper_bound as relaxation_bound

    return relaxation_bound(inst)


def _internal_incumbent(inst: Instance) -> tuple[np.ndarray, np.ndarray] | None:
    """Best exact allocation over the nearest-neighbour tour and its reverse."""
    best: tuple[np.ndarray, np.ndarray] | None = None
    best_units = -1
    nn = nearest_neighbour_tour(inst)
    for tour in (nn, nn[::-1].copy()):
        alloc = exact_allocation(inst, tour)
        if alloc.sigma is not None and alloc.restored > best_units:
            best, best_units = (tour, alloc.sigma), alloc.restored
    return best


def _check_plan(inst: Instance, tour: Any, sigma: Any) -> int | None:
    ev = evaluate(inst, list(map(int, tour)), list(map(int, sigma)))
    return int(ev.restored) if ev.feasible else None


def best_candidate(
    inst: Instance, candidates: Any
) -> tuple[tuple[np.ndarray, np.ndarray] | None, int, int]:
    """The best plan the core evaluator accepts among ``candidates`` ((tour, sigma) or ``None``):
    ``(plan or None, its units or -1, how many were rejected)``; the first of equals wins."""
    best: tuple[np.ndarray, np.ndarray] | None = None
    best_units, rejected = -1, 0
    for cand in candidates:
        if cand is None:
            continue
        tour, sigma = np.asarray(cand[0], dtype=np.int64), np.asarray(cand[1], dtype=np.int64)
        units = _check_plan(inst, tour, sigma)
        if units is None:
            rejected += 1
        elif units > best_units:
            best, best_units = (tour, sigma), units
    return best, best_units, rejected


@dataclass
class _Run:
    """What one call of :func:`solve_labelling` knows so far; :func:`_result` turns it into the
    result and its ``stats`` (built there, once)."""

    inst: Instance
    threads: int
    schedule: str
    start: float
    cpu_start: float
    deadline: float
    limit_bytes: float  # the memory guard (the run's memory limit caps it)
    need: int  # the tables' estimated bytes
    best: tuple[np.ndarray, np.ndarray] | None
    best_units: int
    incumbent_restored: int | None
    incumbent_rejected: int
    relaxed: Any = None  # the every-tour relaxation's result
    data: _Data | None = None
    status: str = "optimal"  # "optimal" while searching; "optimal_relaxation" etc. on a shortcut
    target: int = 0
    peak: int = 0  # what was held: nothing until the tables are built
    created: int = 0
    kept: int = 0
    round_targets: list[int] = field(default_factory=list)
    round_seconds: list[float] = field(default_factory=list)
    proved_below: int | None = None  # descend: the lowest target proved unreachable so far
    target_proved: int | None = None  # the target the last search proved unreachable
    tables_skipped: str | None = None


def _check_arguments(n: int, threads: int, schedule: str, time_limit: float | None) -> None:
    if n > MAX_AREAS:
        raise InputError(f"labelling: at most {MAX_AREAS} restorable areas, got {n}")
    if threads < 1:
        raise InputError(f"labelling: threads must be >= 1, got {threads}")
    if schedule not in SCHEDULES:
        raise InputError(
            f"labelling: schedule must be one of {', '.join(SCHEDULES)}, got {schedule!r}"
        )
    if time_limit is not None and not time_limit > 0:
        raise InputError(f"labelling: time_limit must be > 0, got {time_limit}")


def _setup(
    inst: Instance,
    incumbent: tuple[Any, Any] | None,
    time_limit: float | None,
    threads: int,
    memory_limit_gb: float,
    schedule: str,
) -> _Run:
    """Step 1: the arguments checked, the clocks started, the best incumbent the evaluator
    accepts (the one handed in or the nearest-neighbour tour's exact allocation) and the memory
    guard."""
    start = time.perf_counter()
    cpu_start = time.process_time()
    _check_arguments(inst.n, threads, schedule, time_limit)
    deadline = math.inf if time_limit is None else start + time_limit
    best, best_units, rejected = best_candidate(inst, (incumbent, _internal_incumbent(inst)))
    # One meaning for both guards: the run's memory limit (``--memory-limit``, the guarded
    # child's hard limit, seen here as the budget scope) caps this soft one, so the search stops
    # cleanly with its bound before the hard limit would end the run without one.
    limit_bytes = memory_limit_gb * 2**30
    run_budget = budget.memory_budget()
    if run_budget is not None:
        limit_bytes = min(limit_bytes, run_budget)
    return _Run(
        inst=inst,
        threads=threads,
        schedule=schedule,
        start=start,
        cpu_start=cpu_start,
        deadline=deadline,
        limit_bytes=limit_bytes,
        need=table_bytes(inst.n, threads),
        best=best,
        best_units=best_units,
        incumbent_restored=best_units if best is not None else None,
        incumbent_rejected=rejected,
        target=max(best_units + 1, inst.n),
    )


def _tables(run: _Run) -> None:
    """Step 2: the bounds before any search. First the every-tour relaxation (well under a
    second; the tables take up to a minute): it may already meet the incumbent (then the
    incumbent is optimal) or prove there is no plan. Then the tables, unless they would not fit
    the memory guard or could not be built in the time left (no deadline check runs while they
    are built): the search then stops at once with the relaxation bound rather than be killed
    without any bound. Then the root bound, which may meet the incumbent too."""
    run.relaxed = _relaxation_bound(run.inst)
    relaxed = run.relaxed
    if relaxed.status == "infeasible" and run.best is None:
        run.status = "infeasible_relaxation"
    elif relaxed.bound is not None and run.best_units >= relaxed.bound:
        run.status = "optimal_relaxation"
    elif run.need > run.limit_bytes:
        run.status = "memory_limit"  # the tables alone would not fit: fail cleanly, with the bound
    elif time.perf_counter() + (build := table_seconds(run.inst.n, run.threads)) > run.deadline:
        run.status = "time_limit"
        run.tables_skipped = (
            f"about {build:.1f} s to build the tables, "
            f"{max(run.deadline - time.perf_counter(), 0.0):.1f} s left"
        )
    else:
        run.data = _data(run.inst, run.threads)
        run.peak = run.need
        _first_target(run, root_upper_bound(run.inst, run.data))


def _first_target(run: _Run, root: int) -> None:
    """Step 3, the target schedule's start: ``descend`` from the root bound (no plan reaches
    ``root + 1``), ``ascend`` from the incumbent plus one (set by :func:`_setup`)."""
    if run.best is not None and root <= run.best_units:
        run.status = "optimal_root"  # milliseconds: the incumbent already meets the root bound
    elif time.perf_counter() > run.deadline:
        run.status = "time_limit"
    elif run.schedule == "descend":
        run.target = max(root, run.inst.n)


def _after_plan(run: _Run, res: _Search) -> bool:
    """Step 3, the schedule after a search found a plan for ``run.target``: the plan re-scored
    by the core evaluator (a disagreement is a bug, never a result) and re-allocated exactly on
    its tour (it may take more units than the target asked for). ``descend``: every target above
    was proved unreachable (the first by the root bound), so the plan is optimal; ``ascend``:
    the next target is its total plus one. Returns whether to search again."""
    inst = run.inst
    assert res.tour is not None and res.sigma is not None
    units = _check_plan(inst, res.tour, res.sigma)
    if units is None or units < run.target:
        raise RuntimeError(
            f"labelling: a plan for target {run.target} failed the evaluator on "
            f"{inst.name}; this is a bug"
        )
    run.best, run.best_units = (res.tour, res.sigma), units
    alloc = exact_allocation(inst, res.tour)
    if alloc.sigma is not None:
        more = _check_plan(inst, res.tour, alloc.sigma)
        if more is not None and more > run.best_units:
            run.best, run.best_units = (res.tour, alloc.sigma), more
    if run.schedule == "descend":
        if run.best_units > run.target:
            raise RuntimeError(
                f"labelling: a plan of {run.best_units} units above the proved bound "
                f"{run.target} on {inst.name}; this is a bug"
            )
        run.target = run.best_units + 1  # proved unreachable before (or by the root)
        run.target_proved = run.target
        return False
    run.target = run.best_units + 1
    if run.relaxed.bound is not None and run.best_units >= run.relaxed.bound:
        run.status = "optimal_relaxation"  # the new plan meets the relaxation
        return False
    return True


def _after_proof(run: _Run) -> bool:
    """Step 3, the schedule after ``run.target`` was proved unreachable: ``descend`` goes one
    lower while that is above both the incumbent and one unit everywhere; otherwise the proof
    is the last (optimal with a plan, infeasible without). Returns whether to search again."""
    if run.schedule == "descend" and run.target - 1 > max(run.best_units, run.inst.n - 1):
        run.proved_below = run.target
        run.target -= 1
        return True
    run.target_proved = run.target
    run.status = "optimal" if run.best is not None else "infeasible"
    return False


def _one_target(run: _Run, pool: ThreadPoolExecutor | None) -> bool:
    """Step 4: one feasibility search for ``run.target``, its counts added to the run; returns
    whether the schedule asks for another."""
    assert run.data is not None
    round_start = time.perf_counter()
    res = _search(run.data, run.target, run.deadline, run.threads, run.limit_bytes, pool)
    run.created += res.created
    run.kept += res.kept
    run.peak = max(run.peak, res.peak_bytes)
    run.round_targets.append(run.target)
    run.round_seconds.append(round(time.perf_counter() - round_start, 3))
    if res.status == "found":
        return _after_plan(run, res)
    if res.status == "proved":
        return _after_proof(run)
    run.status = res.status  # time_limit or memory_limit
    return False


def _result(run: _Run) -> Result:
    """Step 5: the status and both bounds, the ``stats`` written in one place, the result.

    A shortcut (relaxation or root bound met, relaxation infeasible) proves the incumbent; a
    finished schedule proves ``target - 1``; a stopped run takes the tightest valid bound (the
    lowest target ``descend`` proved unreachable minus one, the root bound or the relaxation),
    and is optimal after all when its plan meets it.
    """
    inst, best, best_units = run.inst, run.best, run.best_units
    status = run.status
    target_proved = run.target_proved
    lowest = None
    shortcut = status in ("optimal_relaxation", "infeasible_relaxation", "optimal_root")
    if shortcut:
        status, source = status.split("_")
        upper = None if best is None else best_units
        target_proved = inst.n if best is None else best_units + 1
    elif status in ("optimal", "infeasible"):
        upper = run.target - 1 if best is not None else None
        source = "proof"
    else:
        target_proved = None
        upper, source = stopped_upper_bound(inst, run.data)
        if run.proved_below is not None and run.proved_below - 1 < upper:
            upper, source = run.proved_below - 1, "search"
            lowest = run.proved_below
        if best is not None and upper < best_units:
            raise RuntimeError(f"labelling: bound {upper} below a feasible plan on {inst.name}")
        if best is not None and upper == best_units:
            # stopped, but the plan meets a proven bound: that is a proof after all
            status, upper = "optimal", best_units
            target_proved = best_units + 1
    stats: dict[str, Any] = {
        "bound": BOUND_NAME,
        "method": "labelling",
        "threads": run.threads,
        "incumbent_restored": run.incumbent_restored,
        "incumbent_rejected": run.incumbent_rejected,
    }
    if run.tables_skipped is not None:
        stats["tables_skipped"] = run.tables_skipped
    if run.round_targets:
        stats["round_targets"] = run.round_targets
        stats["round_seconds"] = run.round_seconds
    if shortcut:  # the keys in the order they always had
        stats["upper_bound_source"] = source
        stats["target_proved_infeasible"] = target_proved
    else:
        stats["target_proved_infeasible"] = target_proved
        stats["upper_bound_source"] = source
    if lowest is not None:
        stats["lowest_target_proved_infeasible"] = lowest
    stats.update(
        labels=run.created,
        labels_kept=run.kept,
        rounds=len(run.round_targets),
        peak_memory_mb=round(run.peak / 2**20, 1),
        tables_mb=round(run.need / 2**20, 1),
        cpu_s=round(time.process_time() - run.cpu_start, 3),
    )
    return Result(
        tour=None if best is None else best[0],
        sigma=None if best is None else best[1],
        runtime_s=time.perf_counter() - run.start,
        stats=stats,
        exact=ExactStats(status, upper, best_units if best is not None else None, "labelling"),
    )


def solve_labelling(
    inst: Instance,
    incumbent: tuple[Any, Any] | None,
    time_limit: float | None = None,
    threads: int = 1,
    *,
    memory_limit_gb: float = 6.0,
    schedule: str = "descend",
) -> Result:
    """Proven optimum of ``inst`` by backward labelling: a sequence of feasibility searches.

    Parameters
    ----------
    inst
        The instance (at most ``MAX_AREAS`` restorable areas).
    incumbent
        ``None`` or a feasible ``(tour, sigma)`` in area indices. A good one (``coop-dp``) makes
        the proof much faster; an infeasible one is ignored (and counted in ``stats``).
    time_limit
        Seconds of wall clock, or ``None``.
    threads
        Python threads expanding a stage (the kernels release the GIL).
    memory_limit_gb
        Stop with ``memory_limit`` when the tables and stored labels would need more (checked
        before the tables are built and after every chunk of a stage). The default, 6 GB of
        estimated data, keeps the whole process under 8 GB. The run's memory limit
        (``--memory-limit``, :mod:`grassland.core.budget`) lowers it when it is smaller.
    schedule
        The order of the targets. ``"descend"`` (default): from the root bound down, one less
        after each target proved unreachable; the first target with a plan is the optimum, and a
        stopped run keeps the lowest target proved unreachable (minus one) as its upper bound.
        ``"ascend"``: ``T = incumbent + 1``, raised after each plan found (the proof of the last
        target alone, but a stopped run has only the root and relaxation bounds).

    Returns
    -------
    Result
        The best plan, ``exact`` (status ``optimal``, ``infeasible``, ``time_limit`` or
        ``memory_limit``, both bounds and the gap) and ``stats``: ``target_proved_infeasible``,
        ``labels`` (created: passed the bound, summed over rounds), ``labels_kept``, ``bound``,
        ``rounds``, ``peak_memory_mb`` (labels and tables held), ``cpu_s`` (process CPU time,
        all threads: the machine is shared).
    """
    run = _setup(inst, incumbent, time_limit, threads, memory_limit_gb, schedule)
    _tables(run)
    pool = ThreadPoolExecutor(threads) if threads > 1 and run.data is not None else None
    try:
        searching = run.data is not None and run.status == "optimal"
        while searching:
            searching = _one_target(run, pool)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    return _result(run)
