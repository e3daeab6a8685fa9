"""HA, the paper's trajectory heuristic (section 4.3): nearest-neighbour start, then
best-improvement over a sampled neighbourhood of 2-opt, or-opt, swap and inversion moves.

:func:`ha_search` is the generic loop: each generation samples ``params.neighbourhood`` neighbours
of the current tour, scores them all with ``score`` (higher is better) and moves to the best one
if it is at least as good (``accept_ties``) or strictly better. The cooperative algorithms score a
tour by its allocation (:mod:`grassland.heuristics.cooperative`); :func:`distance_ha` scores it by
its length alone (the noncooperative baselines).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from grassland.core.instance import Instance
from grassland.core.tours import nearest_neighbour_tour

from .moves import sample_neighbourhood
from .params import HeuristicParams

Score = Callable[[np.ndarray], np.ndarray]


def tour_lengths(inst: Instance, tours: np.ndarray) -> np.ndarray:
    """Closed lengths of many tours at once (shape ``(B, n)`` -> ``(B,)``)."""
    tours = np.atleast_2d(np.asarray(tours, dtype=np.int64))
    b = tours.shape[0]
    zeros = np.zeros((b, 1), dtype=np.int64)
    nodes = np.concatenate((zeros, tours + 1, zeros), axis=1)
    return inst.dist[nodes[:, :-1], nodes[:, 1:]].sum(axis=1)  # type: ignore[no-any-return]


def ha_search(
    start: np.ndarray,
    score: Score,
    params: HeuristicParams,
    rng: np.random.Generator,
    *,
    accept_ties: bool = True,
    on_generation: Callable[[int, np.ndarray, float], None] | None = None,
) -> tuple[np.ndarray, float]:
    """Best-improvement search from ``start`` for ``params.generations`` generations.

    Parameters
    ----------
    score
        Maps a batch of tours ``(B, n)`` to scores ``(B,)``; higher is better.
    on_generation
        Called after each generation with (generation, best tour, best score).

    Returns
    -------
    (tour, score)
        The best tour met and its score.
    """
    current = np.asarray(start, dtype=np.int64).copy()
    current_score = float(score(current[None, :])[0])
    best, best_score = current.copy(), current_score
    for gen in range(params.generations):
        neighbours = sample_neighbourhood(current, params.neighbourhood, rng)
        scores = score(neighbours)
        top = int(np.argmax(scores))  # first best on ties
        s = float(scores[top])
        if s > current_score or (accept_ties and s == current_score):
            current, current_score = neighbours[top].copy(), s
            if s > best_score:
                best, best_score = current.copy(), s
        if on_generation is not None:
            on_generation(gen, best, best_score)
    return best, best_score


def full_descent(start: np.ndarray, score: Score, perms: np.ndarray) -> tuple[np.ndarray, float]:
    """Best improvement over the whole neighbourhood (``tour[perms]``) until none improves.

    The paper's HA as section 4.3 words it (``ha_loop="full"``); strict improvement only.
    """
    current = np.asarray(start, dtype=np.int64).copy()
    current_score = float(score(current[None, :])[0])
    while perms.shape[0]:
        neighbours = current[perms]
        scores = score(neighbours)
        top = int(np.argmax(scores))
        if not scores[top] > current_score:
            break
        current, current_score = neighbours[top].copy(), float(scores[top])
    return current, current_score


def distance_ha(inst: Instance, params: HeuristicParams, rng: np.random.Generator) -> np.ndarray:
    """The paper's HA on tour length alone, from the nearest-neighbour tour.

    ``ha_loop="sampled"``: ``params.generations`` generations of best-improvement over
    ``params.neighbourhood`` sampled neighbours; ``"full"``: best improvement over the whole
    neighbourhood until no neighbour is shorter (no random numbers drawn). Only strictly shorter
    tours are accepted. Returns the shortest tour found (area indices).
    """
    start = nearest_neighbour_tour(inst)
    if params.ha_loop == "full":
        from .coop_dp import neighbourhood_perms  # heavy: the seeding stage's numba kernels

        tour, _ = full_descent(
            start, lambda tours: -tour_lengths(inst, tours), neighbourhood_perms(inst.n)
        )
        return tour
    tour, _ = ha_search(
        start, lambda tours: -tour_lengths(inst, tours), params, rng, accept_ties=False
    )
    return tour
