"""Benchmark of ``--until-done``: trips against the lower bound on generated sites.

``python -m benchmarks.field --out-dir results/field`` plans every site of three families of
generated GeoJSON sites (never the shipped example) with the default profile and writes
``field_trips.csv`` (one row per site) and ``field_trips.md`` (the distribution of trips minus the
lower bound, per family). Every trip is re-scored by the core evaluator before it is counted.

Families (:func:`grassland.field.synthetic.random_site`):

- ``compact``: 5-10 patches 80-900 m from the base, radius 12-45 m;
- ``wide``: 8-12 patches 100-1500 m away, radius 10-60 m;
- ``large``: 15-30 patches 100-1200 m away, radius 15-50 m;
- ``huge``: 50-200 patches 100-1500 m away, radius 8-20 m (issue 27; not run by default);
- ``p50``, ``p100``, ``p200``: as ``huge`` with exactly 50, 100, 200 patches (``make bench``
  runs them into ``large/``).

The search is :mod:`grassland.heuristics.multitrip` (core only); ``--plain`` runs it on the core
instance of each site (``InstanceSites``, no GIS), the default through the field model.
"""

from __future__ import annotations

import csv
import io
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from grassland import Instance, evaluate
from grassland.field.geo import parse_areas, project_site
from grassland.field.model import FieldModel
from grassland.field.profiles import PROFILES
from grassland.field.synthetic import random_site
from grassland.field.trips import plan_until_done

# family: (seed offset, patch count range or None for the generator's 5-10, spread, radius)
Family = tuple[int, tuple[int, int] | None, tuple[float, float], tuple[float, float]]
FAMILIES: dict[str, Family] = {
    "compact": (10_000, None, (80.0, 900.0), (12.0, 45.0)),
    "wide": (20_000, (8, 13), (100.0, 1500.0), (10.0, 60.0)),
    "large": (30_000, (15, 31), (100.0, 1200.0), (15.0, 50.0)),
    # issue 27: large sites, 50-200 small patches (8-20 m) up to 1.5 km out
    "huge": (40_000, (50, 201), (100.0, 1500.0), (8.0, 20.0)),
    # the same kind of site at exactly 50, 100 and 200 patches (the timing and gap table)
    "p50": (50_000, (50, 51), (100.0, 1500.0), (8.0, 20.0)),
    "p100": (51_000, (100, 101), (100.0, 1500.0), (8.0, 20.0)),
    "p200": (52_000, (200, 201), (100.0, 1500.0), (8.0, 20.0)),
}
#: Families run by default (``--families`` to choose); ``huge`` takes minutes per site.
DEFAULT_FAMILIES = ("compact", "wide", "large")


def site(family: str, k: int) -> tuple[dict[str, Any], tuple[float, float]]:
    """Site ``k`` of ``family``: the same GeoJSON and base on every run."""
    offset, count, spread, radius = FAMILIES[family]
    seed = offset + k
    n = None if count is None else int(np.random.default_rng(seed).integers(*count))
    return random_site(seed, n=n, spread_m=spread, radius_m=radius)


def run_one(family: str, k: int, algorithm: str, plain: bool = False) -> dict[str, Any]:
    from grassland.heuristics.multitrip import InstanceSites

    from grassland.app import algorithms

    fc, base = site(family, k)
    profile = PROFILES["agras-t40"]
    model = FieldModel(project_site(parse_areas(fc), base, profile.circle_radius_m), profile)
    if plain:  # the same site as a plain core instance: the heuristic without the GIS layer
        full = model.instance(
            list(model.restorable), [model.capacity(i) for i in model.restorable], "plain"
        )
        sites = InstanceSites(full)
        start = time.perf_counter()
        res_plain = plan_until_done(sites, lambda i, s, t: _solve(algorithms, algorithm, i, s, t),
                                    algorithm)  # fmt: skip
        seconds = time.perf_counter() - start
        assert sum(t.restored for t in res_plain.trips) == sum(
            sites.capacity(i) for i in sites.restorable
        )
        return {
            "family": family, "site": k, "areas": sites.size,
            "circles": sum(sites.capacity(i) for i in sites.restorable),
            "lower_bound": res_plain.bound.trips, "bound_energy": res_plain.bound.by_energy,
            "bound_seed": res_plain.bound.by_seed, "bound_cover": res_plain.bound.by_cover,
            "first_construction": res_plain.construction_trips, "trips": len(res_plain.trips),
            "gap": len(res_plain.trips) - res_plain.bound.trips, "energy_MJ": None,
            "runtime_s": round(seconds, 3),
        }  # fmt: skip

    def solver(inst: Instance, seed: int, tl: float | None) -> Any:
        r = algorithms.run(algorithm, inst, seed=seed, time_limit=tl)
        return r.tour, r.sigma

    start, cpu = time.perf_counter(), time.process_time()
    res = plan_until_done(model, solver, algorithm)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    energy = flight = radial = 0.0
    for trip in res.trips:
        members = sorted(trip.members)
        inst = model.instance(members, [model.capacity(i) for i in members], "bench")
        tour = np.array([members.index(i) for i in trip.members], dtype=np.int64)
        ev = evaluate(inst, tour, np.array(trip.sigma, dtype=np.int64))
        assert ev.feasible, ev.violations
        energy += ev.total
        flight += ev.flight
        # what the energy bound charges a trip for its flight: straight out to its farthest
        # area and back at the empty mass
        radial += inst.k * 2.0 * float(inst.dist[0, 1:].max()) * inst.mass**1.5
    circles = sum(model.capacity(i) for i in model.restorable)
    assert sum(t.restored for t in res.trips) == circles
    return {
        "family": family,
        "site": k,
        "areas": len(model.restorable),
        "circles": circles,
        "lower_bound": res.bound.trips,
        "bound_energy": res.bound.by_energy,
        "bound_seed": res.bound.by_seed,
        "bound_cover": res.bound.by_cover,  # 0: not computed (the packing met the others)
        "first_construction": res.construction_trips,
        "trips": len(res.trips),
        "gap": len(res.trips) - res.bound.trips,
        "energy_MJ": round(energy / 1e6, 6),
        # mean share of the usable battery the trips use, and their flight energy over the
        # bound's radial charge (how much lateral flight and carried seed the bound cannot see)
        "battery_used": round(energy / (len(res.trips) * model.battery), 4),
        "flight_over_radial": round(flight / radial, 4),
        "runtime_s": round(seconds, 3),
        "cpu_s": round(cpu, 3),
    }


def _solve(algorithms: Any, algorithm: str, inst: Instance, seed: int, tl: float | None) -> Any:
    r = algorithms.run(algorithm, inst, seed=seed, time_limit=tl)
    return r.tour, r.sigma


def summary(rows: list[dict[str, Any]]) -> str:
    out = io.StringIO()
    out.write(
        "| family | sites | trips = bound | bound + 1 | bound + 2 or more | trips - bound "
        "(sites) | median s | max s |\n"
    )
    out.write("|---|---|---|---|---|---|---|---|\n")
    for family in FAMILIES:
        fam = [r for r in rows if r["family"] == family]
        if not fam:
            continue
        gaps = Counter(min(r["gap"], 2) for r in fam)
        dist = Counter(r["gap"] for r in fam)
        spread = ", ".join(f"{g}: {dist[g]}" for g in sorted(dist))
        secs = [r["runtime_s"] for r in fam]
        out.write(
            f"| {family} | {len(fam)} | {gaps[0]} | {gaps[1]} | {gaps[2]} | {spread} | "
            f"{np.median(secs):.1f} | {max(secs):.1f} |\n"
        )
    return out.getvalue()


def run(out_dir: Path, quick: bool = False) -> None:
    """The ``make bench`` part ``field``: the default families (4 sites each with ``--quick``),
    both through the field model (``out_dir/field_trips.csv/.md``) and on the plain instances
    (the multi-trip search alone, ``out_dir/field_plain/``), then 5 sites (2 with ``--quick``)
    of 50, 100 and 200 patches (``out_dir/field_large/``)."""
    sites = "4" if quick else "20"
    main(["--out-dir", str(out_dir), "--sites", sites])
    main(["--out-dir", str(out_dir / "field_plain"), "--sites", sites, "--plain"])
    # issue 27: sites of exactly 50, 100 and 200 patches
    main(["--out-dir", str(out_dir / "field_large"), "--sites", "2" if quick else "5",
          "--families", "p50,p100,p200"])  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    from benchmarks import _cli

    p = _cli.Parser(prog="python -m benchmarks.field", description=__doc__.splitlines()[0])
    p.add_argument("--out-dir", type=Path, default=Path("results/field"))
    p.add_argument("--sites", type=int, default=40, help="sites per family (large: half)")
    p.add_argument("--algorithm", default="coop-dp")
    p.add_argument("--families", default=",".join(DEFAULT_FAMILIES),
                   help=f"comma-separated, of {', '.join(FAMILIES)}")  # fmt: skip
    p.add_argument("--plain", action="store_true", help="run on plain core instances (no GIS)")
    args = p.parse_args(argv)
    families = [f for f in args.families.split(",") if f]
    if not families or any(f not in FAMILIES for f in families):
        p.error(f"--families: choose from {', '.join(FAMILIES)}, got {args.families!r}")
    if args.sites < 1:
        p.error(f"--sites: expected a positive count, got {args.sites}")
    _cli.out_dir(args.out_dir, p.prog)
    from grassland.core.io import atomic_write_text

    rows = []
    for family in families:
        count = args.sites // 2 if family == "large" else args.sites
        for k in range(count):
            rows.append(run_one(family, k, args.algorithm, args.plain))
            print(rows[-1], flush=True)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(args.out_dir / "field_trips.csv", buf.getvalue())
    atomic_write_text(args.out_dir / "field_trips.md", summary(rows))
    print(summary(rows))
    return 0


if __name__ == "__main__":
    from benchmarks import _cli

    _cli.entry("python -m benchmarks.field", main)
