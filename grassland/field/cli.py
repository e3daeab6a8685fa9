"""``grassland field plan``: from a GeoJSON map of degraded areas to flight missions.

Everything is read, checked, planned and rendered in memory first; only then are the files
written, each through a temporary file in the output folder and a rename. A user mistake (bad
file, bad flag, an area out of reach) ends in one line on stderr, exit status 2, and nothing
written. Exit 1: no feasible single trip was found (without ``--until-done``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grassland.core.errors import InputError

from .profiles import DEFAULT_PROFILE, PROFILES

#: The single-trip algorithm of ``field plan`` when ``--algorithm`` is not given.
DEFAULT_ALGORITHM = "coop-dp"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="field_command", metavar="plan", required=True)
    plan = sub.add_parser(
        "plan",
        help="plan restoration flights from a GeoJSON map of degraded areas",
        description="Plan seeding flights for the degraded areas of a GeoJSON file (WGS 84 "
        "lon/lat polygons, or points with radius_m, each with a degradation in (0, 1)). Writes "
        "plan.json, route.geojson, map.png and per trip a QGroundControl .plan, a map .png and "
        "the trip's instance and solution files (re-checkable with grassland verify).",
    )
    plan.add_argument("areas", type=Path, help="GeoJSON file of degraded areas")
    plan.add_argument(
        "--base", required=True, metavar="LON,LAT",
        help="take-off point in degrees, longitude first (a negative longitude: --base=-3.2,40.1)",
    )  # fmt: skip
    plan.add_argument(
        "--uav", default=None, metavar="PROFILE",
        help=f"UAV profile: {', '.join(PROFILES)} or a profile JSON file "
        f"(default {DEFAULT_PROFILE})",
    )  # fmt: skip
    plan.add_argument("--out-dir", type=Path, required=True, help="folder for the mission files")
    plan.add_argument(
        "--algorithm", "-a", default=DEFAULT_ALGORITHM,
        help=f"single-trip algorithm of the registry (default {DEFAULT_ALGORITHM})",
    )  # fmt: skip
    plan.add_argument(
        "--until-done", action="store_true",
        help="plan successive trips, one battery each, until every area is fully restored",
    )  # fmt: skip
    plan.add_argument(
        "--uavs", type=int, default=1, metavar="K",
        help="UAVs flying the trips at once (longest trip first); reports the makespan",
    )  # fmt: skip
    plan.add_argument(
        "--wind", default=None, metavar="SPEED,FROM_DEG",
        help="wind speed (m/s) and the direction it blows from (degrees clockwise from north): "
        "the planning charges every leg at the worst ground speed, the report costs each leg "
        "at its own (default: calm)",
    )  # fmt: skip
    plan.add_argument(
        "--no-fly", type=Path, default=None, metavar="FILE.geojson",
        help="GeoJSON polygons the UAV must not enter: circles inside are not sown, every leg "
        "is routed around them, and they are written into each .plan's geofence",
    )  # fmt: skip
    plan.add_argument(
        "--dem", type=Path, default=None, metavar="FILE.asc",
        help="terrain: an ESRI ASCII grid in WGS 84 degrees (heights in metres); every waypoint "
        "then flies the profile's altitude above the ground (default: above the take-off point)",
    )  # fmt: skip
    plan.add_argument("--seed", type=int, default=0, help="seed of the algorithm (default 0)")
    plan.add_argument(
        "--time-limit", type=float, default=None, metavar="T",
        help="seconds for the whole plan: packing, trip search and files (default: none; each "
        "single-trip solve then runs the algorithm's own budget)",
    )  # fmt: skip
    plan.add_argument(
        "--memory-limit", default=None, metavar="SIZE",
        help="memory the planning may claim, e.g. 4G or 512M (default: 75 %% of physical "
        "memory); 'none' for no limit",
    )  # fmt: skip
    plan.add_argument(
        "--quiet", "-q", action="store_true", default=argparse.SUPPRESS,
        help="no progress lines on stderr",
    )  # fmt: skip


def command(args: argparse.Namespace) -> int:
    if args.field_command != "plan":  # argparse allows only "plan"; kept for the type checker
        raise InputError(f"unknown field command {args.field_command!r}")
    # the planning (GIS, numba kernels, plotting) loads only when a plan is asked for, so
    # ``grassland field plan --help`` starts at once
    from .plan import plan_command

    return plan_command(args)
