"""grassland: a benchmark suite for UAV-enabled grassland restoration planning."""

from .allocation import Allocation, exact_allocation, greedy_allocation
from .errors import InputError
from .evaluator import Evaluation, energy_batch, evaluate, feasible_batch
from .instance import UAV, Area, Instance, Seeding, read_instance, write_instance
from .result import History, Result

__version__ = "0.1.0"

__all__ = [
    "UAV",
    "Allocation",
    "Area",
    "Evaluation",
    "History",
    "InputError",
    "Instance",
    "Result",
    "Seeding",
    "energy_batch",
    "evaluate",
    "exact_allocation",
    "feasible_batch",
    "greedy_allocation",
    "read_instance",
    "write_instance",
]
