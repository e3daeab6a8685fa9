"""The run's budget (deadline and memory) as seen from deep inside a solver.

:func:`grassland.app.algorithms.run` opens a :func:`limits` scope around every algorithm, so code
that does not take a ``time_limit`` argument itself (the exact allocation called by a baseline,
the MILP repair step) still stops at the run's deadline and refuses allocations beyond its memory
budget. Scopes nest: an inner scope can only tighten (the earlier deadline, the smaller budget).
Context variables, not globals: each thread and each task sees its own scope.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any

import numpy as np

from grassland.core.evaluator import evaluate

_DEADLINE: ContextVar[float | None] = ContextVar("grassland_deadline", default=None)
_MEMORY: ContextVar[int | None] = ContextVar("grassland_memory", default=None)
#: Where :func:`publish` sends a run's plan so far (set by the guarded run's child process).
_PUBLISH: ContextVar[Callable[[Any, Any], None] | None] = ContextVar(
    "grassland_publish", default=None
)


class BudgetExceeded(Exception):  # noqa: N818 - it is a stop signal, not an error
    """Raised by :func:`check_memory` when an allocation would not fit the memory budget (the
    guarded run then returns the best plan :func:`publish` was offered, as a ``memory_limit``
    stop)."""


@contextmanager
def limits(time_limit: float | None = None, memory_bytes: int | None = None) -> Iterator[None]:
    """Within the block, the deadline is ``now + time_limit`` and the memory budget
    ``memory_bytes`` (each ``None``: unchanged), or the enclosing scope's, if tighter."""
    tokens = []
    if time_limit is not None:
        new = time.perf_counter() + time_limit
        old = _DEADLINE.get()
        tokens.append((_DEADLINE, _DEADLINE.set(new if old is None else min(old, new))))
    if memory_bytes is not None:
        old_m = _MEMORY.get()
        value = memory_bytes if old_m is None else min(old_m, memory_bytes)
        tokens.append((_MEMORY, _MEMORY.set(value)))  # type: ignore[arg-type]
    try:
        yield
    finally:
        for var, token in reversed(tokens):
            var.reset(token)  # type: ignore[attr-defined]


def deadline() -> float | None:
    """The ``time.perf_counter()`` value at which the current run must stop, or ``None``."""
    return _DEADLINE.get()


def time_left() -> float | None:
    """Seconds until the deadline (may be negative), or ``None`` without one."""
    d = _DEADLINE.get()
    return None if d is None else d - time.perf_counter()


#: Seconds past the deadline that the greedy allocation may still grow its plan, so that a caller
#: that reaches its allocation at the deadline (a baseline whose tour search used the whole
#: limit) gets a greedy plan rather than sigma = 1. Counted from the deadline, not per call, so
#: the whole run overruns by at most this much (well inside the slack max(10 %, 1 s)).
GRACE = 0.1


def expired(grace: float = 0.0) -> bool:
    """Has the current run's deadline (plus ``grace`` seconds) passed?"""
    d = _DEADLINE.get()
    return d is not None and time.perf_counter() >= d + grace


def memory_budget() -> int | None:
    """Bytes the current run may still claim in one allocation, or ``None`` (no budget)."""
    return _MEMORY.get()


def check_memory(nbytes: float, what: str) -> None:
    """Raise :class:`BudgetExceeded` if ``nbytes`` would not fit the run's memory budget."""
    budget = _MEMORY.get()
    if budget is not None and nbytes > budget:
        raise BudgetExceeded(
            f"{what} needs about {nbytes / 2**20:.0f} MB, over the memory limit "
            f"({budget / 2**20:.0f} MB)"
        )


@contextmanager
def publishing(sink: Callable[[Any, Any], None] | None) -> Iterator[None]:
    """Within the block, :func:`publish` hands each plan to ``sink(tour, sigma)``."""
    token = _PUBLISH.set(sink)
    try:
        yield
    finally:
        _PUBLISH.reset(token)


def publish(tour: Any, sigma: Any) -> None:
    """Offer a feasible plan found so far (``tour`` of area indices, ``sigma`` aligned with it).

    A guarded run (:mod:`grassland.app.runner`) keeps the best plan offered and returns it if the
    run has to be killed at its hard stop or is stopped by its memory limit (a ``MemoryError`` or
    :class:`BudgetExceeded`), so a plan found is never replaced by "no plan". The
    caller offers only plans it holds as feasible and better than the last one; the driver
    re-scores the plan with the evaluator like any other. Without a guard: nothing happens.
    """
    sink = _PUBLISH.get()
    if sink is not None and tour is not None and sigma is not None:
        sink(tour, sigma)



#: Where :func:`publish_bound` sends a proven upper bound (set by the guarded run's child).
_PUBLISH_BOUND: ContextVar[Callable[[int], None] | None] = ContextVar(
    "grassland_publish_bound", default=None
)


@contextmanager
def publishing_bounds(sink: Callable[[int], None] | None) -> Iterator[None]:
    """Within the block, :func:`publish_bound` hands each proven bound to ``sink(bound)``."""
    token = _PUBLISH_BOUND.set(sink)
    try:
        yield
    finally:
        _PUBLISH_BOUND.reset(token)


def publish_bound(bound: Any) -> None:
    """Offer a proven upper bound on the units of every plan of the instance (an exact method's
    bound, as soon as it has one). A guarded run keeps the least bound offered and reports it if
    the run is killed at its hard stop or stopped by its memory limit, so a bound proven is never
    lost to the stop. Only bounds that are proofs may be offered. Without a guard: nothing."""
    sink = _PUBLISH_BOUND.get()
    if sink is not None and bound is not None:
        sink(int(bound))


def publishing_active() -> bool:
    """Is a guard listening to :func:`publish` (so that building a plan to offer is worth it)?"""
    return _PUBLISH.get() is not None


def publish_sigma_one(inst: Any, tour: Any) -> None:
    """Offer ``tour`` with one unit per area if that plan is feasible: the cheapest plan a run has
    as soon as it has a tour, before an allocation that may not finish in time."""
    if not publishing_active() or tour is None:
        return
    sigma = np.ones(len(tour), dtype=np.int64)
    if evaluate(inst, np.asarray(tour, dtype=np.int64), sigma).feasible:
        publish(tour, sigma)
