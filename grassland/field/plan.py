"""The planning behind ``grassland field plan`` (the parser is in :mod:`grassland.field.cli`).

Everything is read, checked, planned and rendered in memory first; only then are the files
written, each through a temporary file in the output folder and a rename.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import re
import shutil
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from grassland import InputError, Instance, Result
from grassland.app import validate
from grassland.core import budget
from grassland.core.instance import dumps_instance
from grassland.core.solution import build_solution, dumps_solution

from . import guard
from .dem import read_dem
from .geo import parse_base, read_site
from .mission import (
    PLAN_FORMAT,
    TripPlan,
    build_trip_plans,
    dumps,
    kmz_bytes,
    qgc_plan,
    route_geojson,
    trip_kml,
)
from .model import FieldModel
from .nofly import MARGIN_M, apply_no_fly, geofence, read_no_fly
from .profiles import load_profile
from .trips import (
    LowerBound,
    Trip,
    assign_lpt,
    check_reachable,
    plan_until_done,
    trip_lower_bound,
)

MARGIN_NOTE = f"{MARGIN_M:g} m clear"
_TRIP_FILE = re.compile(r"^trip-\d+\.(plan|png|kml|kmz|instance\.json|solution\.json)$")


def _registry() -> Any:
    # deferred: the registry loads every algorithm's kernels, and the inputs are checked first
    from grassland.app import algorithms

    return algorithms


# --- planning -----------------------------------------------------------------------------------


def _single_trip(model: FieldModel, algorithm: str, seed: int, time_limit: float | None) -> Trip:
    inst = model.full_instance()
    result = _registry().run(algorithm, inst, seed=seed, time_limit=time_limit)
    if result.tour is None or result.sigma is None:
        raise _NoPlan(
            f"{algorithm} found no single trip that visits every restorable area ({inst.n}) "
            "within one battery; use --until-done to plan several trips"
        )
    index = {a.id: i for i, a in enumerate(model.site.areas)}
    members = tuple(index[int(inst.ids[a])] for a in result.tour)
    return Trip(members, tuple(int(s) for s in result.sigma), algorithm)


class _NoPlan(Exception):
    """No feasible plan was found (exit 1, not a user mistake)."""


def parse_wind(text: str | None) -> tuple[float, float]:
    """``--wind SPEED,FROM_DEG``: (m/s, degrees the wind blows from, clockwise from north)."""
    if text is None:
        return 0.0, 0.0
    parts = str(text).split(",")
    try:
        speed, from_deg = (float(x) for x in parts)
    except ValueError:
        raise InputError(
            f"--wind: expected SPEED,FROM_DEG (m/s and degrees from north), got {text!r}"
        ) from None
    if not (math.isfinite(speed) and math.isfinite(from_deg)) or speed < 0:
        raise InputError(f"--wind: speed must be a finite number >= 0, got {text!r}")
    return speed, from_deg % 360.0


def check_limits(model: FieldModel) -> None:
    """The profile's operating limits, one line each (exit 2): mission altitude, wind and the
    flight radius (every restorable circle within ``max_radius_m`` of the base)."""
    p = model.profile
    if p.max_altitude_m is not None and p.altitude_m > p.max_altitude_m:
        raise InputError(
            f"profile {p.name}: mission altitude {p.altitude_m:g} m is above its limit of "
            f"{p.max_altitude_m:g} m (max_altitude_m)"
        )
    if p.max_wind_m_s is not None and model.wind_m_s > p.max_wind_m_s:
        raise InputError(
            f"--wind: {model.wind_m_s:g} m/s is beyond the {p.name} wind limit of "
            f"{p.max_wind_m_s:g} m/s (max_wind_m_s): do not fly"
        )
    if p.max_radius_m is not None:
        for i in model.restorable:
            a = model.site.areas[i]
            far = float(np.hypot(*np.asarray(a.circles).T).max())
            if far > p.max_radius_m:
                raise InputError(
                    f"area {a.id} reaches {far:.0f} m from the base, beyond the {p.name} flight "
                    f"radius of {p.max_radius_m:g} m (max_radius_m): move the base or leave the "
                    "area out"
                )


def _check_flags(args: argparse.Namespace) -> int:
    """Check every flag before any work; returns the memory limit in bytes."""
    args.wind_parsed = parse_wind(getattr(args, "wind", None))
    _registry().get(args.algorithm)  # unknown names fail before any work
    if args.uavs < 1:
        raise InputError(f"--uavs: must be >= 1, got {args.uavs}")
    if args.time_limit is not None and not args.time_limit > 0:
        raise InputError(f"--time-limit: must be > 0, got {args.time_limit}")
    args.time_limit = validate.time_limit(args.time_limit)
    validate.seed(args.seed)
    if args.out_dir.exists() and not args.out_dir.is_dir():
        raise InputError(f"--out-dir: {args.out_dir} exists and is not a folder")
    if args.memory_limit is None:
        return validate.default_memory_limit()
    return validate.memory_limit(args.memory_limit)


def _progress(args: argparse.Namespace) -> Any:
    """A line per step on stderr (``None`` with ``--quiet``)."""
    if getattr(args, "quiet", False):
        return None

    def say(text: str) -> None:
        print(f"grassland field: {text}", file=sys.stderr, flush=True)

    return say


def _solve_limit(share: float) -> float | None:
    """The time limit of one single-trip solve: ``share`` of what is left of the plan's deadline
    (at least a tenth of a second, so the algorithm returns its first plan), or none (the
    algorithm's own counted budget) when the plan has no time limit."""
    left = budget.time_left()
    return None if left is None else max(0.1, share * left)


def plan_command(args: argparse.Namespace) -> int:
    memory = _check_flags(args)
    # the inputs are read and checked here, before the algorithm's kernels are loaded for the
    # guarded child: a bad file is refused in a fraction of a second, not after the warm-up
    inputs = _read_inputs(args)
    try:
        files, report = guard.run(
            lambda: _compute(args, inputs), args.time_limit, memory, what="field plan",
            warm=args.algorithm, passthrough=(_NoPlan,),
        )  # fmt: skip
    except _NoPlan as exc:
        print(f"grassland field: {exc}", file=sys.stderr)
        return 1
    _write_all(args.out_dir, files)
    sys.stdout.write(report)
    print(f"wrote      {len(files)} files to {args.out_dir}")
    return 0


def _compute(args: argparse.Namespace, inputs: _Inputs) -> tuple[dict[str, bytes], str]:
    """Everything but the writing: read, plan and render (in the guarded process)."""
    start = time.perf_counter()
    say = _progress(args)
    left = budget.time_left()  # what the guard left of --time-limit after the start-up
    limit = None if left is None else PLAN_SHARE * left
    with budget.limits(time_limit=limit):
        plans, outcome = _plan(args, inputs, say, start)
    files, outcome = _render(outcome)
    if outcome.no_map and say is not None:
        say(f"time limit: the maps of {len(outcome.no_map)} trips were not drawn")
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        _report(outcome, files)
    return files, text.getvalue()


#: The share of ``--time-limit`` the packing and the trip search may use; the files (the trip
#: maps above all) are drawn in the rest.
PLAN_SHARE = 0.6
#: The share of ``--time-limit`` kept for writing the files (each synced to disk: 600 files
#: took 4 s on a loaded machine): the trip maps stop being drawn when only this much is left.
WRITE_SHARE = 0.1


#: The profile, the site as planned (no-fly zones cut out), the no-fly zones, the site as read
#: and the terrain (grassland.field.dem.Dem or None)
_Inputs = tuple[Any, Any, Any, Any, Any]


def _read_inputs(args: argparse.Namespace) -> _Inputs:
    """The profile, the site and the no-fly zones, read and checked (InputError on bad input)."""
    profile = load_profile(args.uav)
    base = parse_base(args.base)
    site = read_site(args.areas, base, profile.circle_radius_m)
    nofly = raw_site = None
    if getattr(args, "no_fly", None) is not None:
        nofly = read_no_fly(args.no_fly, site)
        raw_site, site = site, apply_no_fly(site, nofly)
    dem = None
    if getattr(args, "dem", None) is not None:
        dem = read_dem(args.dem)
        # the base and every circle to sow: a grid that misses the site, or NODATA under it,
        # is refused now; a waypoint of a route around a no-fly zone is checked when written
        pts = [np.asarray(site.base_lonlat, dtype=float).reshape(1, 2)]
        pts += [site.to_lonlat(np.asarray(a.circles)) for a in site.areas if len(a.circles)]
        lonlat = np.vstack(pts)
        dem.ground(lonlat[:, 0], lonlat[:, 1])
    return profile, site, nofly, raw_site, dem


def _plan(args: argparse.Namespace, inputs: _Inputs, say: Any,
          start: float) -> tuple[list[TripPlan], _Outcome]:  # fmt: skip
    """Pack and plan (under the planning share of the time limit)."""
    profile, site, nofly, raw_site, dem = inputs
    speed, from_deg = args.wind_parsed
    if profile.max_wind_m_s is not None and speed > profile.max_wind_m_s:
        check_limits(FieldModel(site, profile))  # the other limits first, then the wind's line
        raise InputError(
            f"--wind: {speed:g} m/s is beyond the {profile.name} wind limit of "
            f"{profile.max_wind_m_s:g} m/s (max_wind_m_s): do not fly"
        )
    model = FieldModel(site, profile, wind_m_s=speed, wind_from_deg=from_deg, router=nofly)
    check_limits(model)
    if say is not None and (args.until_done or budget.deadline() is not None):
        cap = sum(model.capacity(i) for i in model.restorable)
        say(f"site packed: {len(model.restorable)} restorable areas, {cap} unit circles "
            f"({time.perf_counter() - start:.1f} s)")  # fmt: skip
    plans, bound, built = _plan_trips(args, model, say)
    # the planning's legs are straight lines between seeding centres in calm air; if a trip as
    # flown (wind, routes around no-fly zones) does not fit the usable battery, plan again:
    # first with every leg into a headwind, then with the excess taken off the battery
    for _ in range(4):
        excess = max(pl.flown.total_j for pl in plans) - profile.usable_energy_j
        if excess <= 0:
            break
        if speed > 0 and model.wind_charge != "worst":
            model = replace(model, wind_charge="worst")
            why = "planning again with every leg into a headwind"
        else:
            model = replace(model, battery_margin_j=model.battery_margin_j + 1.05 * excess)
            why = f"planning again with {model.battery_margin_j / 1e3:.0f} kJ kept back"
        if say is not None:
            say(f"a trip does not fit the battery as flown (+{excess / 1e3:.0f} kJ): {why}")
        plans, bound, built = _plan_trips(args, model, say)
    runtime = time.perf_counter() - start
    owner, makespan = assign_lpt([p.flight_time_s for p in plans], args.uavs, profile.turnaround_s)
    plans = [_with_uav(p, u) for p, u in zip(plans, owner, strict=True)]
    outcome = _Outcome(
        model, plans, args, bound, built, makespan, runtime, nofly=nofly, raw_site=raw_site,
        dem=dem,
    )  # fmt: skip
    if say is not None and len(plans) > 1:
        say(f"writing the files of {len(plans)} trips")
    return plans, outcome


def _plan_trips(
    args: argparse.Namespace, model: FieldModel, say: Any
) -> tuple[list[TripPlan], LowerBound | None, int | None]:
    """The trips of ``model``, built into trip plans (outputs' numbers, flown energy)."""
    algorithm = args.algorithm
    bound = None
    built = None
    if args.until_done:
        solver_registry = _registry()

        def solver(inst: Instance, seed: int, tl: float | None) -> Any:
            r: Result = solver_registry.run(
                algorithm, inst, seed=seed, time_limit=_solve_limit(0.1)
            )
            return r.tour, r.sigma

        res = plan_until_done(
            model, solver, algorithm, seed=args.seed, time_limit=args.time_limit, progress=say
        )
        trips, bound, built = list(res.trips), res.bound, res.construction_trips
    else:
        check_reachable(model)  # an area out of reach is a user mistake in either mode
        trips = [_single_trip(model, algorithm, args.seed, _solve_limit(0.7))]
        bound = trip_lower_bound(model)
    return build_trip_plans(model, trips), bound, built


def _with_uav(plan: TripPlan, uav: int) -> TripPlan:
    return replace(plan, uav=uav)


# --- outputs ------------------------------------------------------------------------------------


def _restored(plans: list[TripPlan]) -> dict[int, int]:
    out: dict[int, int] = {}
    for p in plans:
        for s in p.stops:
            out[s.area] = out.get(s.area, 0) + s.sigma
    return out


@dataclass(frozen=True)
class _Outcome:
    """One planning run: what the files and the report are made of."""

    model: FieldModel
    plans: list[TripPlan]
    args: argparse.Namespace
    bound: LowerBound | None
    built: int | None  # trips before the reduction (--until-done), else None
    makespan: float
    runtime: float
    no_map: frozenset[int] = frozenset()  # trips whose map was skipped at the time limit
    nofly: Any = None  # the no-fly zones (grassland.field.nofly.NoFly) or None
    raw_site: Any = None  # the site before the no-fly zones took circles out
    dem: Any = None  # the terrain (grassland.field.dem.Dem) or None
    relative_alt_m: tuple[float, float] | None = None  # waypoint altitudes above take-off


def _summary(o: _Outcome) -> dict[str, Any]:
    model, plans, args, bound = o.model, o.plans, o.args, o.bound
    restored = _restored(plans)
    skipped = dict(model.skipped)
    p = model.profile
    total_cap = sum(model.capacity(i) for i in model.restorable)
    return {
        "format": PLAN_FORMAT,
        "site": model.site.name,
        "areas_file": str(args.areas),
        "base_lonlat": list(model.site.base_lonlat),
        "crs": model.site.crs,
        "profile": p.name,
        "units": p.units,
        "power_model": p.power_model,
        "work_power_W": model.work_power_w,
        "seed_cap_kg": model.seed_cap_kg,
        "wind": {
            "speed_m_s": model.wind_m_s,
            "from_deg": model.wind_from_deg,
            "planned": model.wind_charge,
        },
        "battery_kept_back_J": model.battery_margin_j,
        "terrain": None
        if o.dem is None
        else {
            "dem": str(o.dem.path),
            "takeoff_ground_m": float(o.dem.ground(*model.site.base_lonlat)[0]),
            "altitude_above_ground_m": p.altitude_m,
            "altitude_above_takeoff_m": list(o.relative_alt_m or ()),
        },
        "no_fly_zones": 0 if o.nofly is None else len(o.nofly.zones_lonlat),
        "mode": "until-done" if args.until_done else "single trip",
        "algorithm": args.algorithm,
        "seed": args.seed,
        "time_limit_s": args.time_limit,
        "areas": [
            {
                "id": a.id,
                "name": a.name,
                "degradation": a.degradation,
                "area_m2": round(float(a.polygon.area), 3),
                "capacity": a.capacity,
                "restored": int(restored.get(i, 0)),
                "seed_kg_per_circle": p.seed_kg(a.degradation),
                **({"skipped": skipped[a.id]} if a.id in skipped else {}),
            }
            for i, a in enumerate(model.site.areas)
        ],
        "trips": [
            {
                "trip": pl.number,
                "uav": pl.uav,
                "areas": [model.site.areas[s.area].id for s in pl.stops],
                "sigma": [s.sigma for s in pl.stops],
                "restored": pl.evaluation.restored,
                "feasible": pl.evaluation.feasible,
                "energy_J": pl.evaluation.energy_dict(),
                "flown_energy_J": pl.flown.as_dict(),
                "tolerable_wind_m_s": pl.tolerable_wind_m_s,
                "moves_routed_around_no_fly": sum(1 for v in pl.vias if v),
                "battery_J": p.usable_energy_j,
                "seed_kg": pl.seed_kg,
                "takeoff_mass_kg": p.mass_kg + pl.seed_kg,
                "flight_time_s": pl.flight_time_s,
                "path_m": pl.path_m,
                "planned_by": pl.trip.source,
                "files": {
                    "plan": f"trip-{pl.number:02d}.plan",
                    "kml": f"trip-{pl.number:02d}.kml",
                    "kmz": f"trip-{pl.number:02d}.kmz",
                    "map": f"trip-{pl.number:02d}.png" if pl.number not in o.no_map else None,
                    "instance": f"trip-{pl.number:02d}.instance.json",
                    "solution": f"trip-{pl.number:02d}.solution.json",
                },
            }
            for pl in plans
        ],
        "totals": {
            "trips": len(plans),
            "restored": sum(restored.values()),
            "capacity": total_cap,
            "energy_J": sum(pl.evaluation.total for pl in plans),
            "flight_time_s": sum(pl.flight_time_s for pl in plans),
            "flown_energy_J": sum(pl.flown.total_j for pl in plans),
        },
        "lower_bound": None
        if bound is None
        else {
            "trips": bound.trips,
            "by_energy": bound.by_energy,
            "by_seed": bound.by_seed,
            "by_cover": bound.by_cover,
        },  # fmt: skip
        "trips_before_reduction": o.built,
        "uavs": args.uavs,
        "turnaround_s": p.turnaround_s,
        "makespan_s": o.makespan,
        "runtime_s": o.runtime,
    }


def _render(o: _Outcome) -> tuple[dict[str, bytes], _Outcome]:
    """Every output file in memory. Under a time limit the trip maps come last and are skipped
    once the deadline has passed (``files.map`` of such a trip is null in plan.json)."""
    from .mapplot import figure_png, plan_figure  # deferred: matplotlib, for the maps alone

    model, plans, args = o.model, o.plans, o.args
    files: dict[str, bytes] = {}
    files["route.geojson"] = dumps(route_geojson(model, plans, _restored(plans))).encode()
    files["profile.json"] = dumps(model.profile.to_dict()).encode()
    fence = geofence(o.nofly)
    heights: list[float] = []
    for pl in plans:
        stem = f"trip-{pl.number:02d}"
        mission = qgc_plan(pl, model, fence, o.dem)
        heights += [it["params"][6] for it in mission["mission"]["items"] if it["frame"] == 3]
        files[f"{stem}.plan"] = dumps(mission).encode()
        kml = trip_kml(pl, model)
        files[f"{stem}.kml"] = kml.encode()
        files[f"{stem}.kmz"] = kmz_bytes(kml)
        files[f"{stem}.instance.json"] = dumps_instance(pl.instance).encode()
        result = Result(tour=pl.tour, sigma=pl.sigma, runtime_s=0.0)
        data, ev = build_solution(pl.instance, pl.trip.source, args.seed, result)
        assert ev is not None and ev.feasible  # every trip was re-scored feasible already
        files[f"{stem}.solution.json"] = dumps_solution(data).encode()
    files["map.png"] = figure_png(plan_figure(model, plans))
    skipped: set[int] = set()
    reserve = 0.0 if args.time_limit is None else WRITE_SHARE * args.time_limit
    for pl in plans:
        left = budget.time_left()
        if left is not None and left < reserve:  # the rest is for writing the files
            skipped.add(pl.number)
            continue
        files[f"trip-{pl.number:02d}.png"] = figure_png(plan_figure(model, plans, focus=pl.number))
    o = replace(o, no_map=frozenset(skipped), relative_alt_m=(min(heights), max(heights)))
    files["plan.json"] = dumps(_summary(o)).encode()
    return files, o


def _umask() -> int:
    """The process's umask, read without changing it where Linux says it (``/proc``)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def _stage(folder: Path, files: Mapping[str, bytes]) -> None:
    """Write every file into ``folder`` (mode 0666 less the umask, like any new file), synced."""
    for name, data in files.items():
        fd = os.open(folder / name, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def _write_all(out_dir: Path, files: Mapping[str, bytes]) -> None:
    """All files or none: staged in a hidden folder beside ``out_dir`` (same file system), then
    moved into place; a new ``out_dir`` is the staged folder renamed, an existing one receives
    the files one rename each, ``plan.json`` last. A failure while staging (a full disk) leaves
    ``out_dir`` as it was. Files get mode ``0666 & ~umask`` (0644 under umask 022), folders
    ``0777 & ~umask``."""
    out_dir = Path(out_dir)
    parent = out_dir.parent
    stage: Path | None = None
    try:
        parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".tmp", dir=parent))
        _stage(stage, files)
        if not out_dir.exists():
            os.chmod(stage, 0o777 & ~_umask())
            os.replace(stage, out_dir)  # the whole folder appears at once
            stage = None
        else:
            for name in sorted(files, key=lambda n: n == "plan.json"):
                os.replace(stage / name, out_dir / name)
            # a trip file of an earlier, longer plan must not be flown by mistake
            for old in out_dir.iterdir():
                if _TRIP_FILE.match(old.name) and old.name not in files:
                    old.unlink()
    except OSError as exc:
        raise InputError(f"--out-dir: cannot write to {out_dir} ({exc.strerror or exc})") from None
    finally:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)


class _Units:
    """How the report prints energy, seed and time: SI, or the paper's uniform units."""

    def __init__(self, si: bool) -> None:
        self.si = si

    def energy(self, joules: float) -> str:
        return f"{joules / 1e6:.3f} MJ" if self.si else f"{joules:.5g} energy units"

    def mass(self, kg: float) -> str:
        return f"{kg:.1f} kg" if self.si else f"{kg:.4g} weight units"

    def seed(self, kg: float) -> str:
        return f"{self.mass(kg)} seed"

    def time(self, seconds: float) -> str:
        return f"{seconds / 60:.1f} min" if self.si else f"{seconds:.4g} time units"


def _report(o: _Outcome, files: Mapping[str, bytes]) -> None:
    model, plans, args, bound = o.model, o.plans, o.args, o.bound
    p = model.profile
    u = _Units(p.units == "SI")
    site = model.site
    cap = sum(model.capacity(i) for i in model.restorable)
    print(
        f"site       {site.name}: {len(site.areas)} areas, {len(model.restorable)} restorable, "
        f"{cap} unit circles of radius {p.circle_radius_m:g} m ({site.crs})"
    )
    for area_id, reason in model.skipped:
        print(f"skipped    area {area_id}: {reason}")
    hopper = "no hopper limit" if p.hopper_kg is None else f"hopper {u.mass(p.hopper_kg)}"
    print(f"profile    {p.name} ({p.units}): usable battery {u.energy(model.battery)}, {hopper}")
    if model.work_power_w is not None and model.seed_cap_kg is not None:
        print(
            f"energy     sowing, photo and {p.hop_time_s(2 * p.circle_radius_m):.1f} s "
            f"stop-and-go hops planned at {model.work_power_w / 1e3:.2f} kW (take-off seed "
            f"capped at {model.seed_cap_kg:.1f} kg); flown: every phase at its actual mass"
        )
    if o.nofly is not None:
        routed = sum(1 for pl in plans for v in pl.vias if v)
        lost = sum(
            a.capacity - b.capacity
            for a, b in zip(o.raw_site.areas, site.areas, strict=True)
        ) if o.raw_site is not None else 0  # fmt: skip
        print(
            f"no-fly     {len(o.nofly.zones_lonlat)} zones (kept {MARGIN_NOTE}): {routed} moves "
            f"routed around them, {lost} circles inside them not sown; in each .plan's geofence"
        )
    if o.dem is not None and o.relative_alt_m is not None:
        lo, hi = o.relative_alt_m
        print(
            f"terrain    {o.dem.path}: take-off ground "
            f"{float(o.dem.ground(*site.base_lonlat)[0]):.1f} m; waypoints {p.altitude_m:g} m "
            f"above the ground, {lo:.1f} to {hi:.1f} m above take-off (climbs not charged)"
        )
    if model.wind_m_s > 0:
        print(
            f"wind       {model.wind_m_s:g} m/s from {model.wind_from_deg:g} deg: legs planned "
            + ("into a headwind" if model.wind_charge == "worst" else "out and back along it")
            + ", flown at their own ground speeds"
        )
    total_e = sum(pl.evaluation.total for pl in plans)
    total_t = sum(pl.flight_time_s for pl in plans)
    restored = sum(pl.evaluation.restored for pl in plans)
    if bound is not None and args.until_done:
        cover = f", cover {bound.by_cover}" if bound.by_cover else ""
        print(
            f"trips      {len(plans)} (lower bound {bound.trips}: energy {bound.by_energy}, "
            f"seed {bound.by_seed}{cover})"
        )
    for pl in plans:
        ids = " -> ".join(str(site.areas[s.area].id) for s in pl.stops)
        print(
            f"trip {pl.number:<5} areas {ids}: {pl.evaluation.restored} circles, "
            f"{u.seed(pl.seed_kg)}, {u.energy(pl.evaluation.total)}, "
            f"{u.time(pl.flight_time_s)}, uav {pl.uav} (feasible, {pl.trip.source})"
        )
        if u.si:
            print(
                f"           flown {u.energy(pl.flown.total_j)} at actual mass (transit "
                f"{u.energy(pl.flown.transit_j)}, hops {u.energy(pl.flown.hops_j)}, sowing "
                f"{u.energy(pl.flown.sowing_j)}, photo {u.energy(pl.flown.photo_j)}); "
                f"tolerates wind up to {pl.tolerable_wind_m_s:.1f} m/s from any direction"
            )
    print(
        f"total      {restored} of {cap} circles, {u.energy(total_e)}, "
        f"flight time {u.time(total_t)}"
    )
    if not args.until_done and restored < cap:
        print("           one trip cannot restore everything: --until-done plans the rest")
    if args.uavs > 1 or args.until_done:
        print(
            f"uavs       {args.uavs}: makespan {u.time(o.makespan)} "
            f"(turnaround {p.turnaround_s:g} s between trips)"
        )
    worst = max(plans, key=lambda pl: pl.flown.total_j)
    reserve = p.battery_j * p.battery_reserve
    flown = worst.flown.total_j
    if flown <= p.usable_energy_j:
        tail = "within the usable battery"
    elif flown <= p.battery_j:
        tail = f"INTO the {u.energy(reserve)} reserve"
    else:
        tail = "BEYOND the battery"
    line = (
        f"check      flown paths need at most {u.energy(flown)} (trip {worst.number}, its "
        f"waypoints at actual mass{', in the wind' if model.wind_m_s else ''}): {tail}"
    )
    print(line)
    if flown > p.usable_energy_j:  # the plan stands, but the operator must know
        print(f"grassland field: warning: {line[11:]}", file=sys.stderr)
    print(f"runtime    {o.runtime:.2f} s")
