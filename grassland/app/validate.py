"""Every value a user gives the CLI, checked in one place before any work starts.

Each function returns the checked value or raises :class:`~grassland.core.errors.InputError` with
one line naming the flag. ``solve`` and ``compare`` call the same functions, so a value one
accepts the other accepts too. Algorithm parameters (``--param``) are checked by each algorithm's
own frozen parameter dataclass where it has one (``HeuristicParams``, ``CoopDPParams``, the
baselines' settings, the exact solver's ``check_params``), after generic checks (names, types,
sizes) that hold for every algorithm.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from grassland.app import algorithms
from grassland.core.errors import InputError
from grassland.core.instance import MAX_AREAS, Instance, show
from grassland.core.io import check_writable, same_file
from grassland.heuristics.params import CoopDPParams, HeuristicParams

#: Seeds are 63-bit: numpy's generators and the store take them as signed 64-bit integers.
SEED_LIMIT = 2**63
#: The longest time limit accepted (seconds; about 115 days): beyond it, OR-Tools' and HiGHS'
#: millisecond counters overflow.
MAX_TIME_LIMIT = 1e7
#: Runs per instance in a campaign, worker processes.
MAX_RUNS = 100_000
MAX_JOBS = 100_000
#: Integer algorithm parameters (generations, population, ...) and threads.
MAX_INT_PARAM = 10**9
MAX_THREADS = 256
#: Smallest memory limit: below it the program cannot even start a run.
MIN_MEMORY = 256 * 2**20
#: Default memory limit: this share of the machine's physical memory.
DEFAULT_MEMORY_SHARE = 0.75


def seed(value: Any, flag: str = "--seed") -> int:
    """An integer in ``[0, 2**63)``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{flag}: expected an integer, got {value!r}"[:200])
    if not 0 <= value < SEED_LIMIT:
        raise InputError(f"{flag}: must be an integer in [0, 2**63), got {show(value)}")
    return value


def time_limit(value: Any, flag: str = "--time-limit") -> float | None:
    """``None`` or a finite number of seconds in ``(0, MAX_TIME_LIMIT]``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{flag}: expected a number of seconds, got {value!r}"[:200])
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{flag}: must be a finite number of seconds > 0, got {show(value)}")
    if value > MAX_TIME_LIMIT:
        raise InputError(f"{flag}: at most {MAX_TIME_LIMIT:g} s, got {show(value)}")
    return float(value)


def count(value: Any, flag: str, low: int = 1, high: int = MAX_INT_PARAM) -> int:
    """An integer in ``[low, high]``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{flag}: expected an integer, got {value!r}"[:200])
    if not low <= value <= high:
        raise InputError(f"{flag}: must be an integer in [{low}, {high}], got {show(value)}")
    return value


def areas(value: Any, flag: str = "--n") -> int:
    """A number of areas: ``1 .. MAX_AREAS``."""
    return count(value, flag, 1, MAX_AREAS)


# --- memory -------------------------------------------------------------------------------------

_UNITS = {"": 2**30, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def physical_memory() -> int | None:
    """Bytes of physical memory, or ``None`` when the system does not say."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def default_memory_limit() -> int:
    """:data:`DEFAULT_MEMORY_SHARE` of the physical memory (8 GB if unknown)."""
    total = physical_memory()
    return int(DEFAULT_MEMORY_SHARE * total) if total else 8 * 2**30


def memory_limit(text: Any, flag: str = "--memory-limit") -> int:
    """Bytes from ``"4G"``, ``"512M"``, ``"2.5"`` (GB) or ``"none"`` (the physical memory)."""
    raw = str(text).strip().lower()
    if raw in ("none", "off", "unlimited"):
        return physical_memory() or 2**62
    m = re.fullmatch(r"(\d+(?:\.\d*)?|\.\d+)\s*([kmgt]?)b?", raw)
    if m is None:
        raise InputError(f"{flag}: expected a size such as 4G or 512M, got {str(text)!r}"[:200])
    value = float(m.group(1)) * _UNITS[m.group(2)]
    if not math.isfinite(value) or value < MIN_MEMORY:
        raise InputError(f"{flag}: at least {MIN_MEMORY // 2**20} MB, got {text}")
    if value > 2**50:
        raise InputError(f"{flag}: at most 1024 TB, got {text}")
    return int(value)


# --- algorithms and their parameters -----------------------------------------------------------


def algorithm(name: Any, flag: str = "--algorithm", load: bool = True) -> str:
    """A registered algorithm that this build can load, or an outside one
    (:func:`grassland.app.algorithms.resolve`); returns its registry name. ``load=False`` skips
    importing a built-in's solver (``solve --time-limit``: its run's child imports it, inside
    the budget); outside targets are always checked."""
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{flag}: expected an algorithm name")
    spec = algorithms.get(name)  # unknown, not installed or a bad target: a clean error
    if load or not builtin(spec.name):
        spec.load()
    return spec.name


def builtin(name: str) -> bool:
    """Is ``name`` one of the suite's own algorithms (registered, code under ``grassland.``)?"""
    spec = algorithms.REGISTRY.get(name)
    return (
        spec is not None
        and spec.kind not in ("outside", "external")
        and spec.target.startswith("grassland.")
    )


def algorithm_list(text: str, flag: str = "--algorithms") -> list[str]:
    """Comma-separated names: each known, none twice."""
    texts = [a.strip() for a in text.split(",") if a.strip()]
    if not texts:
        raise InputError(f"{flag}: no algorithm named")
    names: list[str] = []
    for item in texts:
        name = algorithm(item, flag)  # an outside target resolves to its registry name
        if name in names:
            raise InputError(f"{flag}: {name!r} is named twice; name each algorithm once")
        names.append(name)
    return names


def _param_value(key: str, value: Any, where: str) -> None:
    """Generic checks that hold for every algorithm's parameters."""
    if not isinstance(key, str) or not key.isidentifier():
        raise InputError(f"{where}: {str(key)!r} is not a parameter name"[:200])
    if isinstance(value, bool) or value is None or isinstance(value, str):
        if isinstance(value, str) and len(value) > 200:
            raise InputError(f"{where}: {key}: value too long ({len(value)} characters)")
        return
    if isinstance(value, int):
        high = MAX_THREADS if key == "threads" else MAX_INT_PARAM
        if abs(value) > high:
            raise InputError(f"{where}: {key}: too large, at most {high}, got {show(value)}")
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"{where}: {key}: must be a finite number, got {value!r}")
        return
    raise InputError(
        f"{where}: {key}: expected a number, a string, true/false or null, "
        f"got {type(value).__name__}"
    )


def _family_check(name: str, params: Mapping[str, Any], limit: float | None) -> None:
    """The algorithm's own validation of its parameters (imported lazily, as the registry is)."""
    spec = algorithms.get(name)
    target = spec.target
    kwargs = {**spec.preset, **params}
    if target == "grassland.heuristics.cooperative:solve":
        from grassland.heuristics.cooperative import ALLOCATIONS  # heavy: numba kernels

        allocation = kwargs.pop("allocation", "pbilm")
        if allocation not in ALLOCATIONS:
            raise InputError(
                f"allocation: expected one of {', '.join(ALLOCATIONS)}, got {allocation!r}"
            )
        HeuristicParams.from_kwargs(kwargs)
    elif target == "grassland.baselines.noncooperative:solve":
        from grassland.baselines.noncooperative import parse_settings  # heavy: OR-Tools, numba

        if kwargs.get("allocation") == "dp" and "max_evaluations" in params:
            # one exact allocation per direction: nothing to budget, so refused (as by greedy
            # and exact) rather than accepted and ignored
            raise InputError(
                "takes no max_evaluations (one exact allocation per direction: nothing to budget)"
            )
        parse_settings(kwargs, limit)
    elif target == "grassland.heuristics.coop_dp:solve":
        CoopDPParams.from_kwargs(kwargs)
    elif target == "grassland.heuristics.greedy:greedy":
        if kwargs:
            raise InputError(f"takes no parameters, got {', '.join(sorted(kwargs))}")
    elif target == "grassland.app.warm_start:solve_exact":
        from grassland.app.warm_start import INCUMBENTS  # heavy: numba kernels
        from grassland.formulations.exact import check_params  # heavy: numba kernels, HiGHS

        incumbent = kwargs.pop("incumbent", "auto")
        if incumbent not in INCUMBENTS:
            raise InputError(
                f"incumbent must be one of {', '.join(INCUMBENTS)}, got {incumbent!r}"
            )
        check_params(kwargs)
    # any other target (a plugin) validates its own parameters when it runs


def params(
    name: str, values: Mapping[str, Any], limit: float | None = None, family: bool = True
) -> dict[str, Any]:
    """``values`` checked for algorithm ``name`` (with the run's time limit ``limit``);
    ``family=False`` does the generic checks only (the algorithm's own check imports its
    solver: ``solve --time-limit`` leaves it to the run's child)."""
    where = f"algorithm {name!r}"
    for key, value in values.items():
        _param_value(key, value, f"{where}: --param")
    if not family:
        return dict(values)
    try:
        _family_check(name, values, limit)
    except InputError as exc:
        text = str(exc)
        if text.startswith(where):
            raise
        raise InputError(f"{where}: {text}") from None
    except (TypeError, ValueError) as exc:  # a dataclass that refused a keyword
        raise InputError(f"{where}: {exc}") from None
    return dict(values)


# --- files ----------------------------------------------------------------------------------


def output_file(path: Path, inputs: Iterable[Path] = (), flag: str = "--out") -> Path:
    """An output file that can be written and is none of the ``inputs``."""
    for inp in inputs:
        if same_file(path, inp):
            raise InputError(f"{flag}: {path} is also an input file; choose another output name")
    check_writable(path, flag)
    return path


def output_dir(path: Path, flag: str = "--out-dir") -> Path:
    """A folder that exists or can be created (its closest existing ancestor is a folder)."""
    if path.exists() and not path.is_dir():
        raise InputError(f"{flag}: {path} exists and is not a folder")
    ancestor = path
    while not ancestor.exists():
        if ancestor.parent == ancestor:
            break
        ancestor = ancestor.parent
    if ancestor.exists() and not ancestor.is_dir():
        raise InputError(f"{flag}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"{flag}: {ancestor} is not writable")
    return path


def unique_instance_names(instances: Sequence[Instance], files: Sequence[Path]) -> None:
    """Refuse two instance files with the same ``name``: their runs would share store keys."""
    first: dict[str, Path] = {}
    for inst, path in zip(instances, files, strict=True):
        if inst.name in first:
            raise InputError(
                f"instance name {inst.name!r} is used by both {first[inst.name]} and {path}; "
                "names must be unique within a campaign"
            )
        first[inst.name] = path
