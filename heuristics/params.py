"""Parameters of the cooperative heuristics: frozen, validated, the paper's defaults.

The defaults are the paper's, section 5.1.3 ("Parameter Settings"): tour neighbourhood 36,
``gen_max`` 91, PBIL population ``NP`` 10, ``T_max`` 80, learning rate ``alpha`` 0.2, elite share
``theta`` 0.3. Fields marked "not in the paper" are this project's choices (docs/heuristics.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, TypeVar

from grassland.core.errors import InputError

T = TypeVar("T")


def _check_int(name: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"parameter {name!r}: expected an integer, got {value!r}")
    if value < low:
        raise InputError(f"parameter {name!r}: must be >= {low}, got {value}")


def _check_open_unit(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"parameter {name!r}: expected a number, got {value!r}")
    if not math.isfinite(value) or not 0.0 < value < 1.0:
        raise InputError(f"parameter {name!r}: must lie in (0, 1), got {value}")


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise InputError(f"parameter {name!r}: expected one of {', '.join(choices)}, got {value!r}")


#: The readings of the paper's vague points (docs/heuristics.md, "Readings"); ``TODAY`` below
#: names commit b0bd558's behaviour. The defaults (infeasible boundary, pbil_model carried,
#: selection truncation, ha_loop sampled, ils_budget pbil) reproduced the paper's Table 6 best
#: (results/bench/readings.md).
INFEASIBLE = ("boundary", "reject", "drop", "penalty")
PBIL_MODELS = ("per_tour", "carried")
SELECTIONS = ("truncation", "tournament")
HA_LOOPS = ("sampled", "full")
ILS_BUDGETS = ("iterations", "pbil")
#: Where CHAPBILM applies MRELS: ``tour`` (default, commit b0bd558) on PBIL's best of every tour
#: allocated and on the current plan after a move; ``best`` only on the best-so-far plan
#: (Algorithm 1, line 16; section 4.4.4's Select-Best-Solution), the tours allocated by PBIL alone.
MRELS_ON = ("tour", "best")
#: The readings of commit b0bd558: with these, every plan is the one that code returned.
TODAY = {
    "infeasible": "boundary",
    "pbil_model": "per_tour",
    "selection": "truncation",
    "ha_loop": "sampled",
    "ils_budget": "iterations",
}


def from_mapping(cls: type[T], params: Mapping[str, Any]) -> T:
    """Build the params dataclass ``cls`` from keywords; unknown or bad values raise InputError."""
    known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(params) - known)
    if unknown:
        raise InputError(
            f"unknown parameter {unknown[0]!r}; known parameters: {', '.join(sorted(known))}"
        )
    return cls(**params)


@dataclass(frozen=True)
class HeuristicParams:
    """Parameters of HA, PBIL, MRELS and ILS and of the cooperative loop (paper, section 5.1.3)."""

    generations: int = 91  # gen_max, section 5.1.3
    neighbourhood: int = 36  # tour neighbourhood size, section 5.1.3
    population: int = 10  # PBIL NP, section 5.1.3
    iterations: int = 80  # PBIL T_max, section 5.1.3 (also the ILS iteration count)
    learning_rate: float = 0.2  # PBIL alpha, section 5.1.3
    elite_share: float = 0.3  # PBIL theta, section 5.1.3
    ils_strength: int = 2  # areas re-drawn per ILS kick (not in the paper)
    threads: int = 1  # numba threads for the neighbourhood batch (not in the paper)
    max_evaluations: int | None = None  # optional counted budget (not in the paper)
    # --- readings of the paper's vague points (docs/heuristics.md, "Readings") ---------------
    infeasible: str = "boundary"  # PBIL's infeasible samples: boundary | reject | drop | penalty
    redraws: int = 10  # "reject": redraws of an infeasible sample before it is dropped
    pbil_model: str = "carried"  # carried (Algorithm 1, l. 2) | per_tour (fresh model per tour)
    selection: str = "truncation"  # PBIL elite: truncation | tournament
    tournament_size: int = 2  # "tournament": contestants per tournament (not in the paper)
    ha_loop: str = "sampled"  # sampled (neighbourhood x generations) | full (section 4.3)
    ils_budget: str = "pbil"  # CHAILS per tour: pbil (population x iterations evaluations) |
    #                           iterations (``iterations`` kicks, commit b0bd558)
    mrels_on: str = "tour"  # CHAPBILM's MRELS: tour (every tour's PBIL best, b0bd558) |
    #                         best (the best-so-far plan only, Algorithm 1 line 16)

    def __post_init__(self) -> None:
        for name in ("generations", "neighbourhood", "population", "iterations", "ils_strength"):
            _check_int(name, getattr(self, name), 1)
        _check_int("threads", self.threads, 1)
        _check_open_unit("learning_rate", self.learning_rate)
        _check_open_unit("elite_share", self.elite_share)
        if self.max_evaluations is not None:
            _check_int("max_evaluations", self.max_evaluations, 1)
        _check_choice("infeasible", self.infeasible, INFEASIBLE)
        _check_int("redraws", self.redraws, 0)
        _check_choice("pbil_model", self.pbil_model, PBIL_MODELS)
        _check_choice("selection", self.selection, SELECTIONS)
        _check_int("tournament_size", self.tournament_size, 1)
        _check_choice("ha_loop", self.ha_loop, HA_LOOPS)
        _check_choice("ils_budget", self.ils_budget, ILS_BUDGETS)
        _check_choice("mrels_on", self.mrels_on, MRELS_ON)

    @property
    def n_elite(self) -> int:
        """Size ``SP = theta * NP`` of the superior sub-population (rounded, at least 1)."""
        return max(1, min(self.population, round(self.elite_share * self.population)))

    @classmethod
    def from_kwargs(cls, params: Mapping[str, Any]) -> HeuristicParams:
        return from_mapping(cls, params)


@dataclass(frozen=True)
class CoopDPParams:
    """Parameters of ``coop-dp`` (beyond the paper; docs/heuristics.md)."""

    restarts: int = 4  # independent local searches (NN tour, its reverse, then random kicks)
    kicks: int = 10  # perturbation + local search rounds per restart (iterated local search)
    polish: int = 8  # best distinct tours re-scored by the exact allocation at the end
    max_evaluations: int | None = None  # optional counted budget: tours scored

    def __post_init__(self) -> None:
        _check_int("restarts", self.restarts, 1)
        _check_int("kicks", self.kicks, 0)
        _check_int("polish", self.polish, 1)
        if self.max_evaluations is not None:
            _check_int("max_evaluations", self.max_evaluations, 1)

    @classmethod
    def from_kwargs(cls, params: Mapping[str, Any]) -> CoopDPParams:
        return from_mapping(cls, params)
