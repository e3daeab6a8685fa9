"""The algorithm registry (docs/plugins.md): one name, one entry; variants are presets.

Entries name their function by module path and are imported only when run
(:class:`~grassland.app.plugins.AlgorithmSpec`), so the core never imports a solver folder and a
missing optional piece cannot break the others.

Algorithms from outside the package come in three ways, none of which edits the package:

- a target given on the command line, resolved by :func:`resolve`: ``module:function``, a path to
  a ``.py`` file (``/path/myalg.py:solve``, or ``/path/myalg.py`` for its ``solve``), or
  ``exec:COMMAND`` (an external program, :mod:`grassland.app.external`), each optionally named
  ``NAME=TARGET``;
- an installed package that declares an entry point in the group ``grassland.algorithms``
  (``name = "module:function"``), registered when this module is imported;
- :func:`register` from a script.

How an outside function is called and what it must return is :mod:`grassland.app.contracts`;
how its code is loaded (never in the process that re-scores its plans) is
:mod:`grassland.app.plugins`. Their public names are importable from here too.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import re
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from grassland.app import external
from grassland.app.contracts import (  # noqa: F401 - re-exported: the names' old home
    CountingEvaluator,
    EvaluationsExhausted,
    PluginError,
    Solver,
    checked_result,
    contract_of,
    history_from,
    result_from_dict,
)
from grassland.app.plugins import (  # noqa: F401 - re-exported: the names' old home
    CONTRACTS,
    ENTRY_POINT_GROUP,
    AlgorithmSpec,
    enter_run_process,
    inspect_here,
    inspect_outside,
    inspected,
)
from grassland.core import budget
from grassland.core.errors import InputError
from grassland.core.instance import Instance
from grassland.core.result import Result


def run_source(spec: AlgorithmSpec) -> dict[str, Any] | None:
    """What, besides its parameters, defines a run of ``spec``: ``None`` for the built-ins (their
    run keys stay as they are); for an ``exec:`` program the command (and the sha256 of each
    file it names, such as its script); for a ``.py`` file or a module the target and the
    sha256 of the file; for an entry point its distribution and version. Part of a campaign's
    run key: a changed plugin is a new run."""
    if spec.kind == "external":
        command = str(spec.preset.get("command", ""))
        out: dict[str, Any] = {"command": command}
        files = {}
        try:
            words = shlex.split(command)
        except ValueError:
            words = []
        for i, word in enumerate(words):  # its script, or the program itself when a path
            program = i == 0 and "/" in word and not Path(word).name.startswith("python")
            if "{" in word or not (word.endswith(".py") or program):
                continue
            digest = _sha256(Path(word))
            if digest is not None:
                files[word] = digest
        if files:
            out["files"] = files
        return out
    if spec.kind != "outside":
        return None
    out = {"target": spec.target}
    if spec.origin is not None:
        out["distribution"] = spec.origin
        return out
    module = spec.target.rpartition(":")[0]
    if module.lower().endswith(".py"):
        file: str | None = module
    else:
        file = inspected(spec).get("file")
        if file is None:
            with contextlib.suppress(InputError):
                file = inspect_outside(spec).get("file")
    digest = None if file is None else _sha256(Path(file))
    if digest is not None:
        out["sha256"] = digest
    return out


def _sha256(path: Path) -> str | None:
    try:
        if not path.is_file():
            return None
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


REGISTRY: dict[str, AlgorithmSpec] = {}


def register(spec: AlgorithmSpec) -> AlgorithmSpec:
    """Add ``spec``; a duplicate name is a programming error and is refused."""
    if spec.name in REGISTRY:
        raise ValueError(f"algorithm {spec.name!r} is already registered")
    if spec.contract not in CONTRACTS:
        raise ValueError(f"algorithm {spec.name!r}: contract must be one of {CONTRACTS}")
    REGISTRY[spec.name] = spec
    return spec


def get(name: str) -> AlgorithmSpec:
    """The entry called ``name``, or the outside algorithm that ``name`` points to
    (:func:`resolve`)."""
    if name in REGISTRY:
        return REGISTRY[name]
    return resolve(name)


def run(
    name: str,
    inst: Instance,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    params: Mapping[str, Any] | None = None,
) -> Result:
    """Run algorithm ``name`` on ``inst``; ``params`` override the preset and the defaults.

    The run's deadline (``time_limit``) is also the budget of :mod:`grassland.core.budget`, so code
    deep inside the solver that takes no limit of its own (the exact allocation) stops with it.
    The result's ``stop`` is the solver's own, else :func:`stop_of`.
    """
    spec = get(name)
    solver = spec.load()
    kwargs = {**spec.preset, **(params or {})}
    start = time.perf_counter()
    with budget.limits(time_limit):
        result = solver(inst, seed=seed, time_limit=time_limit, **kwargs)
    elapsed = time.perf_counter() - start
    if not result.runtime_s:
        result.runtime_s = elapsed
    if result.stop is None:
        result.stop = stop_of(result, time_limit, elapsed, kwargs.get("max_evaluations"))
    return result


def stop_of(
    result: Result, time_limit: float | None, elapsed: float, max_evaluations: Any = None
) -> str:
    """How a run that returned ended, when its solver did not say (:data:`STOPS`): the exact
    solver's ``time_limit`` or ``memory_limit`` status; ``budget`` for a run whose counted
    evaluations reached its ``max_evaluations``; ``time_limit`` for a run that returned at or past
    its time limit (it stopped at its deadline); else ``done``."""
    if result.exact is not None and result.exact.status in ("time_limit", "memory_limit"):
        return result.exact.status
    spent = result.stats.evaluations
    if (isinstance(max_evaluations, int | float) and not isinstance(max_evaluations, bool)
            and spent is not None and spent >= max_evaluations):  # fmt: skip
        return "budget"
    if time_limit is not None and elapsed >= time_limit:
        return "time_limit"
    return "done"


_NAME = re.compile(r"^[A-Za-z][\w.+-]*$")


def _is_path(target: str) -> bool:
    head = target.rsplit(":", 1)[0] if not target.lower().endswith(".py") else target
    return head.lower().endswith(".py") or "/" in head or "\\" in head


def _split_path(target: str) -> tuple[Path, str]:
    if target.lower().endswith(".py"):
        return Path(target), "solve"
    path, _, func = target.rpartition(":")
    if not path.lower().endswith(".py") or not func:
        raise InputError(f"algorithm {target!r}: expected /path/file.py or /path/file.py:function")
    return Path(path), func


def _search_path_for(target: str) -> str | None:
    """The current folder when ``module`` is importable only from there (the ``grassland``
    console script does not put it on ``sys.path``, ``python -m`` does)."""
    module = target.split(":", 1)[0]
    try:
        if importlib.util.find_spec(module.split(".")[0]) is not None:
            return None
    except (ImportError, ValueError):
        pass
    cwd = Path.cwd()
    top = module.split(".")[0]
    if (cwd / f"{top}.py").is_file() or (cwd / top / "__init__.py").is_file():
        return str(cwd)
    return None


def resolve(text: str) -> AlgorithmSpec:
    """The registry entry for ``text``, registering an outside algorithm on first use.

    ``text`` is a registered name, or ``[NAME=]TARGET`` where ``TARGET`` is ``module:function``,
    ``/path/file.py[:function]`` or ``exec:COMMAND``. Without ``NAME`` the algorithm is called
    ``module:function``, the file's stem (``stem:function`` for a function other than
    ``solve``), or ``exec-PROGRAM``. The function is imported here, so a wrong target fails at
    once with one clear message (:class:`InputError`).
    """
    text = text.strip()
    if text in REGISTRY:
        return REGISTRY[text]
    name: str | None = None
    target = text
    head, sep, rest = text.partition("=")
    if sep and _NAME.match(head) and rest:
        name, target = head, rest.strip()
        if target in REGISTRY and REGISTRY[target].kind not in ("outside", "external"):
            raise InputError(f"algorithm {text!r}: {target!r} is a registered name, not a target")
    if target.startswith("exec:"):
        spec = external.spec(target[len("exec:") :], name)
    elif _is_path(target):
        path, func = _split_path(target)
        if not path.is_file():
            raise InputError(f"algorithm {text!r}: no such file {path}")
        default = path.stem if func == "solve" else f"{path.stem}:{func}"
        spec = AlgorithmSpec(name or default, "outside", f"{path.resolve()}:{func}",
                             f"{func} in {path.name}", contract="auto")  # fmt: skip
    elif ":" in target and all(_NAME.match(p) for p in target.split(":", 1)):
        spec = AlgorithmSpec(name or target, "outside", target, f"outside function {target}",
                             contract="auto", search_path=_search_path_for(target))  # fmt: skip
    else:
        raise InputError(
            f"unknown algorithm {text!r}; choose from {', '.join(REGISTRY)}, or give "
            "module:function, /path/file.py[:function] or exec:COMMAND (docs/plugins.md)"
        )
    if spec.name in REGISTRY:
        if REGISTRY[spec.name] == spec:
            return REGISTRY[spec.name]
        raise InputError(
            f"algorithm {text!r}: the name {spec.name!r} is taken; name it with NAME={target}"
        )
    spec.load()  # a wrong module, file or function fails here, before any work
    return register(spec)


def outside_names() -> list[str]:
    """Registered algorithms that come from outside the package."""
    return [n for n, s in REGISTRY.items() if s.kind in ("outside", "external")]


def discover_entry_points(group: str = ENTRY_POINT_GROUP) -> list[str]:
    """Register every algorithm that installed packages declare in ``group``; returns their
    names. A name that is already registered is left alone (the first one wins), with a warning."""
    found: list[str] = []
    try:
        eps: Sequence[Any] = list(entry_points(group=group))
    except Exception:  # noqa: BLE001 - broken metadata of another package must not stop the CLI
        return found
    for ep in eps:
        dist = getattr(getattr(ep, "dist", None), "name", None) or "an installed package"
        version = getattr(getattr(ep, "dist", None), "version", None)
        spec = AlgorithmSpec(ep.name, "outside", ep.value, f"from {dist}", contract="auto",
                             origin=f"{dist} {version}")  # fmt: skip
        if ep.name in REGISTRY:
            if REGISTRY[ep.name] != spec:
                print(f"grassland: warning: {dist} declares algorithm {ep.name!r}, which is "
                      "already registered; ignored", file=sys.stderr)  # fmt: skip
            continue
        register(spec)
        found.append(ep.name)
    return found


_H = "grassland.heuristics"


_B = "grassland.baselines"


for _spec in (
    AlgorithmSpec(
        "chapbilm",
        "cooperative",
        f"{_H}.cooperative:solve",
        "HA move operators scored by PBIL + MRELS (the paper's method)",
        {"allocation": "pbilm"},
    ),
    AlgorithmSpec(
        "chapbil",
        "cooperative",
        f"{_H}.cooperative:solve",
        "HA move operators scored by PBIL",
        {"allocation": "pbil"},
    ),
    AlgorithmSpec(
        "chails",
        "cooperative",
        f"{_H}.cooperative:solve",
        "HA move operators scored by ILS + MRELS",
        {"allocation": "ils"},
    ),
    AlgorithmSpec(
        "ha-pbilm",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "HA tour on distance, then PBIL + MRELS",
        {"tour": "ha", "allocation": "pbilm"},
    ),
    AlgorithmSpec(
        "ha-pbil",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "HA tour on distance, then PBIL",
        {"tour": "ha", "allocation": "pbil"},
    ),
    AlgorithmSpec(
        "ha-ils",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "HA tour on distance, then ILS + MRELS",
        {"tour": "ha", "allocation": "ils"},
    ),
    AlgorithmSpec(
        "ortools-pbilm",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "OR-Tools shortest tour, then PBIL + MRELS",
        {"tour": "ortools", "allocation": "pbilm"},
    ),
    AlgorithmSpec(
        "ortools-pbil",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "OR-Tools shortest tour, then PBIL",
        {"tour": "ortools", "allocation": "pbil"},
    ),
    AlgorithmSpec(
        "ortools-ils",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "OR-Tools shortest tour, then ILS + MRELS",
        {"tour": "ortools", "allocation": "ils"},
    ),
    AlgorithmSpec(
        "exact",
        "exact",
        "grassland.app.warm_start:solve_exact",
        "proven optimum: Pyomo MILP solved by HiGHS with outer approximation",
    ),
    AlgorithmSpec(
        "greedy",
        "reference",
        "grassland.heuristics.greedy:greedy",
        "nearest-neighbour tour, then greedy allocation",
    ),
    AlgorithmSpec(
        "coop-dp",
        "cooperative",
        f"{_H}.coop_dp:solve",
        "tour ILS scored by greedy allocation, best tours re-allocated exactly",
    ),
    AlgorithmSpec(
        "ortools-dp",
        "noncooperative",
        f"{_B}.noncooperative:solve",
        "OR-Tools shortest tour in its better direction, exact allocation",
        {"tour": "ortools", "allocation": "dp"},
    ),
):
    register(_spec)


discover_entry_points()

