"""Compile the numba kernels once, ahead of time: ``python -m grassland.app.compile``.

Numba compiles a ``cache=True`` kernel on its first call and keeps the machine code on disk
(beside the sources, or in the user folder that :mod:`grassland._numba_cache` chooses), so every
later process loads it in milliseconds. Without this step the first ``solve`` or the first run of
a campaign pays the compilation (about 30-60 s of CPU), which also throws off the campaign's first
time estimate. ``make venv`` runs it once per machine; it runs every built-in algorithm (and the
exact solver's labelling search) on small fixed instances, so each kernel is compiled with the
argument types real runs use. Safe to run again: kernels already cached only load.
"""

from __future__ import annotations

import sys
import time

from grassland.app import algorithms
from grassland.core.instance import Area, Instance
from grassland.formulations.labelling import root_upper_bound, solve_labelling


def _tiny(n: int) -> Instance:
    areas = tuple(Area(i + 1, 30.0 * (1 + i % 3), 40.0 * (1 + i // 3), 0.4 + 0.05 * (i % 5), 3)
                  for i in range(n))  # fmt: skip
    return Instance(name=f"compile-{n}", base=(0.0, 0.0), battery_capacity=4.0e6, areas=areas)


def main(argv: list[str] | None = None) -> int:
    quiet = "-q" in (sys.argv[1:] if argv is None else argv)
    start = time.perf_counter()
    runs: list[tuple[str, dict[str, object]]] = [(name, {}) for name in algorithms.REGISTRY]
    runs.append(("exact", {"method": "labelling"}))
    failed = []
    for name, params in runs:
        t = time.perf_counter()
        for inst in (_tiny(3), _tiny(7)):
            try:
                algorithms.run(name, inst, seed=0, time_limit=30.0, params=params)
            except Exception as exc:  # noqa: BLE001 - a kernel that fails here fails in its run
                failed.append(f"{name}: {type(exc).__name__}: {exc}")
                break
        if not quiet:
            print(f"compiled {name}{' (labelling)' if params else ''} in "
                  f"{time.perf_counter() - t:.1f} s", flush=True)  # fmt: skip
    # the labelling search's own kernels (expansion, bounds) run only on larger instances
    t = time.perf_counter()
    try:
        inst = _tiny(10)
        root_upper_bound(inst)
        solve_labelling(inst, None)
    except Exception as exc:  # noqa: BLE001
        failed.append(f"labelling: {type(exc).__name__}: {exc}")
    if not quiet:
        print(f"compiled the labelling search in {time.perf_counter() - t:.1f} s", flush=True)
    for line in failed:
        print(f"grassland compile: {line}", file=sys.stderr)
    print(f"numba kernels compiled and cached in {time.perf_counter() - start:.1f} s")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
