"""An algorithm's code, found and loaded: the registry entry and where outside code may run.

An :class:`AlgorithmSpec` names its function by module path (``module:function``, or a ``.py``
file with ``:function``); :meth:`AlgorithmSpec.load` imports it when first run, so the core never
imports a solver folder and a missing optional piece cannot break the others.

Outside code never runs in the process that re-scores its plans. :meth:`AlgorithmSpec.load` of an
outside algorithm imports it in a forked child (the probe that :func:`use_probe` installs:
:func:`grassland.app.runner.probe`, wired in by :mod:`grassland.app`), which reports whether it
loads and which contract it follows, and returns a solver that imports the plugin only when
called; :func:`grassland.app.runner.run` calls it in a fresh supervised child per run. Only a
process marked by :func:`enter_run_process` (a run's child) imports outside code as it loads it.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grassland.app.contracts import PluginError, Solver, checked_solver, contract_of, takes_budget
from grassland.core.errors import InputError
from grassland.core.instance import Instance
from grassland.core.result import Result

#: The entry-point group an installed package declares its algorithms in.
ENTRY_POINT_GROUP = "grassland.algorithms"


#: ``contract`` values: ``rich`` (trusted built-ins), ``simple`` and ``outside-rich`` (checked),
#: ``auto`` (decided from the function).
CONTRACTS = ("rich", "simple", "outside-rich", "auto")


@dataclass(frozen=True)
class AlgorithmSpec:
    """A registry entry: ``target`` is ``"module:function"`` (or a ``.py`` path with
    ``":function"``); ``preset`` is passed as keywords.

    ``contract`` says how the function is called: ``rich`` (the built-ins: ``Instance`` in,
    ``Result`` out, trusted), ``simple`` (dict in, dict out), ``outside-rich`` (the rich contract,
    return checked) or ``auto`` (decided from the function, :func:`contract_of`). ``search_path``
    is a folder to put on ``sys.path`` first, so workers in other processes import it too.
    """

    name: str
    kind: str
    target: str
    description: str
    preset: Mapping[str, Any] = field(default_factory=dict)
    contract: str = "rich"
    search_path: str | None = None
    #: where an entry point comes from: ``"distribution version"`` (part of the run key)
    origin: str | None = None

    def load(self) -> Solver:
        """The solver. An outside algorithm is imported here only in a run's child
        (:func:`enter_run_process`); elsewhere it is checked in a forked child
        (:func:`inspect_outside`, which raises :class:`PluginError`) and the solver returned
        imports it when called."""
        if self.kind == "outside" and not _RUN_PROCESS:
            inspect_outside(self)
            return _deferred(self)
        func = _import_target(self)
        if self.contract == "rich":
            return func
        contract = contract_of(func) if self.contract == "auto" else self.contract
        return checked_solver(func, self.name, contract)


#: True in a run's child (:func:`enter_run_process`): outside algorithms are imported as loaded.
_RUN_PROCESS = False


#: What :func:`inspect_outside` learnt per outside target: contract and module file.
_INSPECTED: dict[tuple[str, str | None], dict[str, Any]] = {}


#: Imports an outside algorithm in a supervised child and says what it is (``{"contract",
#: "file"}``); installed by :func:`use_probe` (the runner's, :func:`grassland.app.runner.probe`).
_PROBE: Callable[[AlgorithmSpec], dict[str, Any]] | None = None


def use_probe(probe: Callable[[AlgorithmSpec], dict[str, Any]]) -> None:
    """Install the probe :func:`inspect_outside` runs outside code with. The runner sits above
    the registry (it runs the registry's algorithms), so it is handed in rather than imported."""
    global _PROBE
    _PROBE = probe


def enter_run_process() -> None:
    """Mark this process as a run's child: outside algorithms are imported here when loaded."""
    global _RUN_PROCESS
    _RUN_PROCESS = True


def inspect_here(spec: AlgorithmSpec) -> dict[str, Any]:
    """Import ``spec`` in this process and say what it is: ``{"contract", "file", "budget"}``
    (the function's module file, or ``None``; whether it honours ``max_evaluations``,
    :func:`~grassland.app.contracts.takes_budget`). Runs in a child
    (:func:`grassland.app.runner.probe`)."""
    func = _import_target(spec)
    contract = contract_of(func) if spec.contract == "auto" else spec.contract
    module = sys.modules.get(getattr(func, "__module__", None) or "")
    file = getattr(module, "__file__", None)
    return {"contract": contract, "file": None if file is None else str(Path(file).resolve()),
            "budget": takes_budget(func, contract)}  # fmt: skip


def inspect_outside(spec: AlgorithmSpec) -> dict[str, Any]:
    """:func:`inspect_here` done in a forked child (once per target and process), so that this
    process never imports the plugin; where ``fork`` is missing, here."""
    key = (spec.target, spec.search_path)
    if key not in _INSPECTED:
        if hasattr(os, "fork"):
            if _PROBE is None:  # pragma: no cover - grassland.app installs it on import
                raise RuntimeError("no probe for outside algorithms: import grassland.app")
            _INSPECTED[key] = _PROBE(spec)
        else:  # pragma: no cover - no fork: the plugin is imported here
            _INSPECTED[key] = inspect_here(spec)
    return _INSPECTED[key]


def inspected(spec: AlgorithmSpec) -> dict[str, Any]:
    """What :func:`inspect_outside` learnt of ``spec`` in this process so far (``{}``: nothing)."""
    return _INSPECTED.get((spec.target, spec.search_path), {})


def _deferred(spec: AlgorithmSpec) -> Solver:
    """A solver that imports the outside algorithm when called (in the process that runs it)."""

    def solver(inst: Instance, *, seed: int, time_limit: float | None, **params: Any) -> Result:
        func = _import_target(spec)
        contract = contract_of(func) if spec.contract == "auto" else spec.contract
        return checked_solver(func, spec.name, contract)(
            inst, seed=seed, time_limit=time_limit, **params
        )

    solver.__name__ = "outside_deferred"
    return solver


def _import_target(spec: AlgorithmSpec) -> Callable[..., Any]:
    module_name, _, func_name = spec.target.rpartition(":")
    try:
        if module_name.lower().endswith(".py"):
            module = _import_file(Path(module_name))
        else:
            if spec.search_path and spec.search_path not in sys.path:
                sys.path.append(spec.search_path)
            module = importlib.import_module(module_name)
        func = getattr(module, func_name)
    except (ImportError, AttributeError) as exc:
        if spec.kind in ("outside", "external"):
            raise PluginError(
                f"algorithm {spec.name!r}: cannot load {spec.target} ({exc})"
            ) from None
        raise InputError(
            f"algorithm {spec.name!r} is not available in this build ({exc})"
        ) from None
    except SyntaxError as exc:
        raise PluginError(
            f"algorithm {spec.name!r}: {exc.filename}:{exc.lineno}: {exc.msg}"
        ) from None
    except SystemExit as exc:
        if spec.kind != "outside":
            raise
        raise PluginError(
            f"algorithm {spec.name!r}: cannot load {spec.target} (importing it called "
            f"sys.exit({exc.code!r}))"
        ) from None
    except Exception as exc:
        if spec.kind != "outside":
            raise
        raise PluginError(f"algorithm {spec.name!r}: cannot load {spec.target} "
                          f"({type(exc).__name__}: {exc})") from None  # fmt: skip
    if not callable(func):
        raise PluginError(f"algorithm {spec.name!r}: {spec.target} is not a function")
    return func  # type: ignore[no-any-return]


def _import_file(path: Path) -> Any:
    """Import a ``.py`` file by path, once per process, under a name made from its path."""
    path = path.resolve()
    key = "_grassland_outside_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
    if key in sys.modules:
        return sys.modules[key]
    if not path.is_file():
        raise ImportError(f"no such file {path}")
    loader_spec = importlib.util.spec_from_file_location(key, path)
    if loader_spec is None or loader_spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(loader_spec)
    if str(path.parent) not in sys.path:  # so the file can import its neighbours
        sys.path.append(str(path.parent))
    sys.modules[key] = module
    # no __pycache__ beside the user's file (nor beside what it imports as it loads): the suite
    # leaves nothing in a plugin's folder, whatever PYTHONDONTWRITEBYTECODE says
    dont_write, sys.dont_write_bytecode = sys.dont_write_bytecode, True
    try:
        loader_spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[key]
        raise
    finally:
        sys.dont_write_bytecode = dont_write
    return module

