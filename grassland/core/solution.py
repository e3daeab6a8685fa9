"""Solution files (``grassland-solution/1``, docs/formats.md): build from a result, read, check.

Every solution written goes through :func:`build_solution`, which re-scores the plan with the core
evaluator: a plan that fails it is written with ``"feasible": false`` and its violations.

Re-scoring happens where no outside code ran. The application runs outside algorithms in child
processes, so the process that re-scores never imported them; when it had to run one here (no
``fork``, or ``GRASSLAND_ISOLATION=0``), it calls :func:`distrust_this_process` and from then on
:func:`rescore` evaluates every plan in a fresh interpreter (``python -m grassland.core.solution``),
where a plugin that replaced :func:`evaluate` at import changes nothing.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from grassland.core.errors import InputError
from grassland.core.evaluator import Evaluation, evaluate
from grassland.core.instance import MAX_FILE_BYTES, Instance, dumps_instance, parse_instance, show
from grassland.core.io import atomic_write_text, json_default, loads_strict, read_text
from grassland.core.result import Result

FORMAT = "grassland-solution/1"

#: False once outside code has run in this process (:func:`distrust_this_process`).
_TRUSTED = True


def distrust_this_process() -> None:
    """Outside code runs (or ran) in this process: re-score every plan in a clean one."""
    global _TRUSTED
    _TRUSTED = False


def process_trusted() -> bool:
    return _TRUSTED


def rescore(inst: Instance, tour: np.ndarray, sigma: np.ndarray) -> Evaluation:
    """:func:`evaluate`, here while no outside code ran in this process, else in a fresh
    interpreter that never imported it."""
    if _TRUSTED:
        return evaluate(inst, tour, sigma)
    return evaluate_clean(inst, tour, sigma)


def evaluate_clean(inst: Instance, tour: np.ndarray, sigma: np.ndarray) -> Evaluation:
    """:func:`evaluate` in a new ``python -m grassland.core.solution`` process."""
    plan = {"tour": [int(a) for a in tour], "sigma": [int(s) for s in sigma]}
    request = json.dumps({"instance": dumps_instance(inst), **plan})
    proc = subprocess.run(
        [sys.executable, "-m", "grassland.core.solution"], input=request, capture_output=True,
        text=True, check=False, timeout=600,
    )  # fmt: skip
    if proc.returncode != 0:
        raise RuntimeError(f"re-scoring in a clean process failed: {proc.stderr.strip()[-300:]}")
    fields = json.loads(proc.stdout)
    for key in ("loads", "legs", "violations"):
        fields[key] = tuple(fields[key])
    return Evaluation(**fields)


def _rescore_main() -> None:
    """``python -m grassland.core.solution``: a plan on stdin, its evaluation on stdout."""
    request = json.loads(sys.stdin.read())
    inst = parse_instance(request["instance"], "<rescore>")
    ev = evaluate(inst, np.asarray(request["tour"], dtype=np.int64),
                  np.asarray(request["sigma"], dtype=np.int64))  # fmt: skip
    out = {k: getattr(ev, k) for k in Evaluation.__dataclass_fields__}
    sys.stdout.write(json.dumps(out, default=json_default))


def build_solution(
    inst: Instance, algorithm: str, seed: int | None, result: Result
) -> tuple[dict[str, Any], Evaluation | None]:
    """The solution dict of ``result`` on ``inst``, re-scored by :func:`evaluate`: the plan, its
    evaluation, ``stop`` (how the run ended), the exact solver's ``status`` and bounds, then the
    statistics' flat form (:meth:`~grassland.core.result.Stats.to_dict`)."""
    data: dict[str, Any] = {
        "format": FORMAT,
        "instance": inst.name,
        "algorithm": algorithm,
        "seed": seed,
    }
    ev: Evaluation | None = None
    if result.tour is None or result.sigma is None:
        data.update(tour=[], sigma=[], restored=0, feasible=False)
        data["energy"] = {"seeding": 0.0, "photo": 0.0, "flight": 0.0, "total": 0.0}
        data["violations"] = ["no feasible plan found"]
    else:
        tour = np.asarray(result.tour, dtype=np.int64)
        sigma = np.asarray(result.sigma, dtype=np.int64)
        ev = rescore(inst, tour, sigma)
        data.update(
            tour=inst.tour_to_ids(tour),
            sigma=[int(s) for s in sigma],
            restored=ev.restored,
            feasible=ev.feasible,
            energy=ev.energy_dict(),
        )
        if not ev.feasible:
            data["violations"] = list(ev.violations)
    data["skipped"] = [{"id": i, "reason": r} for i, r in inst.skipped]
    data["runtime_s"] = float(result.runtime_s)
    if result.stop is not None:  # how the run ended; a reference read back is no run
        data["stop"] = result.stop
    if result.exact is not None:
        data.update(result.exact.to_dict())
    for key, value in result.stats.to_dict().items():
        data.setdefault(key, value)
    if result.history is not None:
        data["history"] = result.history.to_dict()
    return data, ev


def dumps_solution(data: dict[str, Any]) -> str:
    return json.dumps(data, indent=2, allow_nan=False, default=json_default) + "\n"


def write_solution(data: dict[str, Any], path: str | Path) -> None:
    atomic_write_text(path, dumps_solution(data))


def parse_plan(
    inst: Instance, text: str, source: str = "<string>"
) -> tuple[np.ndarray, np.ndarray]:
    """Read the plan of a solution file as (tour indices, sigma), checked against ``inst``.

    Raises :class:`InputError` for anything that is not a plan of ``inst``: bad JSON, wrong format,
    another instance, a tour that misses, repeats or names an unknown area, sigma out of range or
    not an integer. Energy feasibility is *not* checked here: that is the evaluator's verdict.
    """
    data = loads_strict(text, source)
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a JSON object")
    if data.get("format") != FORMAT:
        raise InputError(
            f"{source}: format: expected {FORMAT!r}, got {data.get('format')!r}"[:240]
        )
    if data.get("instance") != inst.name:
        raise InputError(
            f"{source}: instance: solution is for {data.get('instance')!r}"[:240]
            + f", not {inst.name!r}"
        )
    for key in ("tour", "sigma"):
        if key not in data:
            raise InputError(f"{source}: {key}: missing field")
        if not isinstance(data[key], list):
            raise InputError(f"{source}: {key}: expected a list")
    tour_ids, sigma = data["tour"], data["sigma"]
    if len(tour_ids) != len(sigma):
        raise InputError(
            f"{source}: sigma has {len(sigma)} values but tour has {len(tour_ids)} areas"
        )
    skipped = {i for i, _ in inst.skipped}
    seen: set[int] = set()
    ids = set(inst.ids.tolist())
    for pos, area_id in enumerate(tour_ids):
        if isinstance(area_id, bool) or not isinstance(area_id, int):
            raise InputError(
                f"{source}: tour[{pos}]: expected an area id, got {area_id!r}"[:240]
            )
        if area_id in skipped:
            raise InputError(
                f"{source}: tour[{pos}]: area id {area_id} is skipped (not restorable)"
            )
        if area_id not in ids:
            raise InputError(f"{source}: tour[{pos}]: unknown area id {area_id}")
        if area_id in seen:
            raise InputError(f"{source}: tour[{pos}]: area id {area_id} is visited twice")
        seen.add(area_id)
    missing = sorted(ids - seen)
    if tour_ids and missing:
        raise InputError(f"{source}: tour: misses area id(s) {missing}")
    tour = inst.tour_from_ids(tour_ids) if tour_ids else np.zeros(0, dtype=np.int64)
    out = np.zeros(len(sigma), dtype=np.int64)
    for pos, s in enumerate(sigma):
        if isinstance(s, bool) or not isinstance(s, int | float):
            raise InputError(f"{source}: sigma[{pos}]: expected an integer, got {s!r}"[:240])
        cap = int(inst.cap[tour[pos]])
        if isinstance(s, float) and (not math.isfinite(s) or float(s) != int(s)):
            raise InputError(f"{source}: sigma[{pos}]: expected an integer, got {s!r}")
        if not 1 <= s <= cap:
            raise InputError(
                f"{source}: sigma[{pos}] (area id {tour_ids[pos]}): {show(s)} outside [1, {cap}]"
            )
        out[pos] = int(s)
    return tour, out


def read_plan(inst: Instance, path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    return parse_plan(inst, read_text(path, MAX_FILE_BYTES), str(path))


if __name__ == "__main__":
    _rescore_main()
