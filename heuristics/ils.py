"""ILS with MRELS, the allocation stage of CHAILS (paper, section 5.1.2 and 5.1.3).

The kernel is :func:`grassland.heuristics.kernels.ils_tour`:

1. start (our reading of the garbled rule of section 5.1.3, see :func:`ils_start_share`):
   ``sigma_i = max(1, round(share * c_i))`` with share 20 % / 15 % / 10 % for capacities up to
   15 / 25 / above (the paper's scenarios in pairs: 500-600, 700-800, 900-1000); repaired if it
   breaks the battery, then climbed with MRELS;
2. each of ``params.iterations`` iterations: re-draw ``params.ils_strength`` random areas
   uniformly in ``1..c_i`` (the kick), repair by dropping the unit that saves most energy until
   feasible, climb with MRELS, accept if the restored total is at least as large (ties: lower
   energy).
"""

from __future__ import annotations

import numpy as np

from grassland.core.allocation import Allocation
from grassland.core.instance import Instance

from .params import HeuristicParams
from .seeding import EvaluationCounter, allocate, ils_start_share

__all__ = ["ils", "ils_start_share"]


def ils(
    inst: Instance,
    tour: np.ndarray,
    params: HeuristicParams,
    rng: np.random.Generator,
    counter: EvaluationCounter | None = None,
) -> Allocation:
    """ILS + MRELS allocation of a fixed ``tour``."""
    return allocate(inst, tour, "ils", params, rng, counter)
