"""The seeding stage of the heuristics: how many seed units ``sigma`` each area of a fixed tour
gets, by PBIL (+ MRELS), ILS + MRELS, greedy or exact, and the evaluation budget it spends.

``allocate`` is the one entry point the cooperative loop and the noncooperative baselines share;
``allocate_batch`` scores many tours in one numba call (the cooperative loop's hot path, the
kernels of :mod:`grassland.heuristics.kernels`). The allocation of the core model
(:mod:`grassland.core.allocation`: greedy and the exact DP used to score a tour) is what this stage
calls for ``greedy`` and ``exact`` one tour at a time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from grassland.core.allocation import (
    Allocation,
    exact_allocation,
    greedy_allocation,
    instance_arrays,
)
from grassland.core.errors import InputError
from grassland.core.instance import Instance

from . import kernels
from .params import HeuristicParams

METHODS = ("pbilm", "pbil", "ils", "greedy", "exact")
#: The methods with a batch kernel (:class:`grassland.heuristics.kernels.Method`).
BATCH_METHODS = tuple(m.name.lower() for m in kernels.Method)


@dataclass
class EvaluationCounter:
    """Counts plan evaluations in the one budget unit, and tracks the best restored total seen.

    The unit (docs/heuristics.md, "Evaluations"): one full plan scored is one evaluation; work is
    counted in legs touched, a full plan energy touching all ``n + 1`` legs and MRELS's marginal
    energy of a unit at position ``p`` touching ``p + 1`` (so it counts ``(p + 1) / (n + 1)``).
    ``unit`` is ``n + 1``; ``limit`` is the run's ``max_evaluations`` (``None``: no budget).
    ``hook(evaluations, best)`` is called after every :meth:`add_legs`; callers use it to build a
    :class:`grassland.core.result.History`.
    """

    unit: int = 1
    legs: int = 0
    best: int = -1
    limit: int | None = None
    hook: Callable[[float, int], None] | None = field(default=None, repr=False)

    @property
    def evaluations(self) -> float:
        """Evaluations counted so far (full plans, with partial scorings as their fraction)."""
        return self.legs / self.unit

    def add_legs(self, legs: int, restored: int = -1) -> None:
        self.legs += int(legs)
        self.best = max(self.best, int(restored))
        if self.hook is not None:
            self.hook(self.evaluations, self.best)

    def add(self, evaluations: float, restored: int = -1) -> None:
        """Credit ``evaluations`` full plan evaluations."""
        self.add_legs(round(evaluations * self.unit), restored)

    def remaining_legs(self) -> int:
        """Legs left in the budget, or ``-1`` when there is no budget."""
        if self.limit is None:
            return -1
        return max(0, self.limit * self.unit - self.legs)

    def exhausted(self) -> bool:
        return self.limit is not None and self.legs >= self.limit * self.unit


def counter_for(
    inst: Instance, params: HeuristicParams | None = None, **kw: Any
) -> EvaluationCounter:
    """A counter in the unit of ``inst`` (``n + 1`` legs), with the budget of ``params``."""
    limit = None if params is None else params.max_evaluations
    return EvaluationCounter(unit=inst.n + 1, limit=limit, **kw)


def ils_start_share(inst: Instance) -> float:
    """The ILS start ``sigma_i = share * c_i`` (our reading of section 5.1.3; docs/heuristics.md).

    The paper says the start "varies from 20% to 10% in decreasing steps of 5% at intervals of 2"
    over its six scenarios: 20% for c = 10, 15; 15% for c = 20, 25; 10% for c = 30, 35. For other
    capacities the same bands apply to the largest capacity of the instance.
    """
    c = int(inst.cap.max())
    if c <= 15:
        return 0.20
    if c <= 25:
        return 0.15
    return 0.10


def stream_seeds(rng: np.random.Generator, size: int) -> np.ndarray:
    """Seeds of the per-tour splitmix64 streams, drawn from the caller's generator."""
    return rng.integers(0, 2**63 - 1, size=size, dtype=np.int64).astype(np.uint64)


#: ILS kicks of a tour whose only stop is its per-tour budget (``ils_budget="pbil"``).
UNBOUNDED = 2**62


def initial_model(inst: Instance) -> np.ndarray:
    """A carried PBIL model (``pbil_model="carried"``): one row per area, uniform on ``1..c_i``."""
    cmax = int(inst.cap.max())
    model = np.zeros((inst.n, cmax))
    for a, c in enumerate(inst.cap):
        model[a, : int(c)] = 1.0 / int(c)
    return model


def kernel_settings(
    inst: Instance, params: HeuristicParams, n: int
) -> tuple[kernels.PbilSettings, kernels.IlsSettings]:
    """The kernels' parameter records for tours of ``n`` areas of ``inst`` under ``params``."""
    if params.ils_budget == "pbil":  # as many evaluations per tour as PBIL's NP x T_max
        kicks, ils_budget = UNBOUNDED, params.population * params.iterations * (n + 1)
    else:  # T_max kicks, whatever they cost (commit b0bd558)
        kicks, ils_budget = params.iterations, -1
    pbil = kernels.PbilSettings(
        params.population,
        params.iterations,
        float(params.learning_rate),
        params.n_elite,
        kernels.code(kernels.Infeasible, params.infeasible),
        params.redraws,
        kernels.code(kernels.Selection, params.selection),
        params.tournament_size,
    )
    ils = kernels.IlsSettings(ils_start_share(inst), kicks, params.ils_strength, ils_budget)
    return pbil, ils


def allocate_batch(
    inst: Instance,
    tours: np.ndarray,
    method: str,
    params: HeuristicParams,
    rng: np.random.Generator,
    counter: EvaluationCounter | None = None,
    *,
    model: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Allocate every tour of ``tours`` (shape ``(B, n)``) with a heuristic ``method``.

    Parameters
    ----------
    counter
        Credited with the work of each tour (legs); its budget (``limit``) stops the batch: a
        tour met with no budget left is not allocated (``restored = -1``).
    model
        The carried PBIL model (:func:`initial_model`), read and updated in place, tour after
        tour; ``None``: every tour starts a fresh uniform model (``pbil_model="per_tour"``).

    Returns
    -------
    (restored, sigmas, energy)
        ``restored[b]`` is ``-1`` where no feasible sigma was found for tour ``b``;
        ``sigmas[b]`` is aligned with ``tours[b]``.
    """
    if method not in BATCH_METHODS:
        raise InputError(f"allocation method {method!r} has no batch kernel")
    tours = np.ascontiguousarray(np.atleast_2d(tours), dtype=np.int64)
    b, n = tours.shape
    out = kernels.BatchOut(
        np.ones((b, n), dtype=np.int64),
        np.empty(b, dtype=np.int64),
        np.empty(b),
        np.empty(b, dtype=np.int64),
    )
    seeds = stream_seeds(rng, b)
    carried = model is not None
    if model is None:
        model = np.zeros((1, int(inst.cap.max())))
    budget = np.array([-1 if counter is None else counter.remaining_legs()], dtype=np.int64)
    pbil, ils = kernel_settings(inst, params, n)
    args = (
        kernels.code(kernels.Method, method), tours, seeds, instance_arrays(inst), pbil, ils,
        carried, model, budget, out,
    )
    if params.threads > 1 and b > 1 and not carried and budget[0] < 0:
        numba.set_num_threads(min(params.threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
        kernels.allocate_batch_parallel(*args)
    else:  # a carried model and a budget are consumed tour after tour
        kernels.allocate_batch_serial(*args)
    if counter is not None:
        for r, ev in zip(out.restored, out.evals, strict=True):
            counter.add_legs(int(ev), int(r))
    return out.restored, out.sigmas, out.energy


def allocate(inst: Instance, tour: np.ndarray, method: str, params: HeuristicParams,
             rng: np.random.Generator, counter: EvaluationCounter | None = None, *,
             model: np.ndarray | None = None) -> Allocation:  # fmt: skip
    """Best sigma found for a fixed ``tour`` by ``method`` (the parameters of
    :func:`allocate_batch`, for one tour, and also ``greedy`` and ``exact``).

    Parameters
    ----------
    method
        ``"pbilm"`` (PBIL then MRELS on its best), ``"pbil"``, ``"ils"`` (ILS with MRELS),
        ``"greedy"`` (MRELS from sigma = 1) or ``"exact"`` (the core's Pareto DP).
    params
        :class:`HeuristicParams`; PBIL uses population, iterations, learning rate, elite share;
        ILS uses iterations and ``ils_strength``.
    rng
        The caller's generator; one draw seeds the kernel's stream.
    counter
        Optional :class:`EvaluationCounter`, credited with the plan evaluations used; its budget
        stops the allocation.
    model
        A carried PBIL model (see :func:`allocate_batch`).

    Returns
    -------
    grassland.core.allocation.Allocation
        ``sigma`` aligned with ``tour`` (``None`` when nothing feasible was found).
    """
    if method not in METHODS:
        raise InputError(f"unknown allocation method {method!r}; choose from {', '.join(METHODS)}")
    tour = np.asarray(tour, dtype=np.int64)
    if method in ("greedy", "exact"):
        alloc = (greedy_allocation if method == "greedy" else exact_allocation)(inst, tour)
        if counter is not None:  # one plan scored; the DP's own work is not a plan evaluation
            counter.add(1, alloc.restored if alloc.feasible else -1)
        return alloc
    restored, sigmas, energy = allocate_batch(
        inst, tour[None, :], method, params, rng, counter, model=model
    )
    if restored[0] < 0:
        return Allocation(None, 0, float(energy[0]))
    return Allocation(sigmas[0].copy(), int(restored[0]), float(energy[0]))
