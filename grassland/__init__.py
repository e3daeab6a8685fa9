"""grassland: a benchmark suite for UAV-enabled grassland restoration planning.

The core's public names (``Instance``, ``evaluate``, ``read_instance``, ``exact_allocation``, ...)
are importable from here, so ``from grassland import evaluate`` works without knowing the tree.
They load on first use (PEP 562): ``import grassland`` and the CLI's ``--version``, ``--help`` and
``verify`` need no numba kernel, so they start at once.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._numba_cache import use_user_cache_if_needed

# before anything imports numba: a read-only install tree must not break the kernels' cache
use_user_cache_if_needed()

__version__ = "0.1.0"

#: public name -> the core module that defines it
_EXPORTS = {
    "Allocation": "allocation",
    "exact_allocation": "allocation",
    "greedy_allocation": "allocation",
    "InputError": "errors",
    "Evaluation": "evaluator",
    "energy_batch": "evaluator",
    "evaluate": "evaluator",
    "feasible_batch": "evaluator",
    "UAV": "instance",
    "Area": "instance",
    "Instance": "instance",
    "Seeding": "instance",
    "read_instance": "instance",
    "write_instance": "instance",
    "ExactStats": "result",
    "History": "result",
    "Result": "result",
}

__all__ = sorted(_EXPORTS, key=str.lower)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'grassland' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"grassland.core.{module}"), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


if TYPE_CHECKING:  # what mypy and editors see: the same names, imported eagerly
    from .core.allocation import Allocation as Allocation
    from .core.allocation import exact_allocation as exact_allocation
    from .core.allocation import greedy_allocation as greedy_allocation
    from .core.errors import InputError as InputError
    from .core.evaluator import Evaluation as Evaluation
    from .core.evaluator import energy_batch as energy_batch
    from .core.evaluator import evaluate as evaluate
    from .core.evaluator import feasible_batch as feasible_batch
    from .core.instance import UAV as UAV
    from .core.instance import Area as Area
    from .core.instance import Instance as Instance
    from .core.instance import Seeding as Seeding
    from .core.instance import read_instance as read_instance
    from .core.instance import write_instance as write_instance
    from .core.result import ExactStats as ExactStats
    from .core.result import History as History
    from .core.result import Result as Result
