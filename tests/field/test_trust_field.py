"""Trust boundaries of the field path (issue 29): the projection near the antimeridian, absurd
profile values, size, memory and time limits, atomic outputs and file modes, and the ``greedy``
algorithm's time limit."""

from __future__ import annotations

import json
import math
import os
import re
import stat
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pyproj import Transformer

from grassland import InputError, evaluate
from grassland.cli import main
from grassland.field.geo import (
    choose_crs,
    circular_mean_lon,
    parse_areas,
    project_site,
    split_antimeridian,
)
from grassland.field.profiles import PROFILES, RANGES, profile_from_dict

T40 = PROFILES["agras-t40"]
LAT = -16.8  # Taveuni, Fiji: the antimeridian crosses the island


def _square(lon0: float, lat0: float, side: float = 40.0, deg: float = 0.5) -> dict[str, Any]:
    """A ``side`` x ``side`` metre square centred on (lon0, lat0), exact on the ellipsoid (built in
    a local azimuthal equidistant frame), its longitudes wrapped into [-180, 180] as a GIS writes
    them: across the antimeridian they jump from +179.99.. to -179.99.."""
    back = Transformer.from_crs(
        f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} +datum=WGS84 +units=m", "EPSG:4326",
        always_xy=True,
    )  # fmt: skip
    h = side / 2.0
    ring = [list(back.transform(x, y)) for x, y in ((-h, -h), (h, -h), (h, h), (-h, h), (-h, -h))]
    return {
        "type": "Feature",
        "properties": {"degradation": deg},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def _fc(*features: dict[str, Any]) -> dict[str, Any]:
    return {"type": "FeatureCollection", "features": list(features)}


def _write(path: Path, data: Any) -> Path:
    path.write_text(json.dumps(data))
    return path


# --- 1. projection ------------------------------------------------------------------------------


def test_circular_mean_longitude_handles_the_antimeridian() -> None:
    assert abs(abs(circular_mean_lon([179.99, -179.99])) - 180.0) < 1e-9
    assert circular_mean_lon([10.0, 20.0]) == pytest.approx(15.0)
    assert circular_mean_lon([-179.0, 179.0, -179.5]) == pytest.approx(-179.8333, abs=1e-3)


def test_square_across_the_antimeridian_has_its_true_area_and_circles() -> None:
    across = _square(180.0, LAT)
    ring = across["geometry"]["coordinates"][0]
    assert {math.copysign(1, p[0]) for p in ring} == {-1.0, 1.0}  # really straddles 180
    site = project_site(parse_areas(_fc(across)), (179.9995, LAT), T40.circle_radius_m)
    area = site.areas[0].polygon.area
    assert area == pytest.approx(1600.0, rel=0.005)
    assert "+proj=tmerc" in site.crs  # a local transverse Mercator, not some far UTM zone
    zero = project_site(parse_areas(_fc(_square(0.0, LAT))), (0.0005, LAT), T40.circle_radius_m)
    assert zero.areas[0].polygon.area == pytest.approx(1600.0, rel=0.005)
    assert site.areas[0].capacity == zero.areas[0].capacity > 0
    # the base is 54 m west of the square, whatever the signs of the longitudes
    assert 20.0 < float(np.hypot(*site.areas[0].centre)) < 100.0


def test_rfc7946_multipolygon_cut_at_180_is_one_area() -> None:
    sq = _square(180.0, LAT)
    ring = sq["geometry"]["coordinates"][0]
    lats = sorted({p[1] for p in ring})
    east = max(p[0] for p in ring if p[0] > 0)
    west = min(p[0] for p in ring if p[0] < 0)
    east_part = [[-180.0, lats[0]], [west, lats[0]], [west, lats[-1]], [-180.0, lats[-1]],
                 [-180.0, lats[0]]]  # fmt: skip
    west_part = [[east, lats[0]], [180.0, lats[0]], [180.0, lats[-1]], [east, lats[-1]],
                 [east, lats[0]]]  # fmt: skip
    cut = {
        "type": "Feature",
        "properties": {"degradation": 0.5},
        "geometry": {"type": "MultiPolygon", "coordinates": [[west_part], [east_part]]},
    }
    site = project_site(parse_areas(_fc(cut)), (179.9995, LAT), T40.circle_radius_m)
    assert site.areas[0].polygon.geom_type == "Polygon"  # the two halves joined again
    assert site.areas[0].polygon.area == pytest.approx(1600.0, rel=0.005)


def test_patches_on_both_sides_of_180_are_metres_apart() -> None:
    a, b = _square(179.999, LAT), _square(-179.999, LAT)
    b["properties"]["id"] = 2
    site = project_site(parse_areas(_fc(a, b)), (180.0, LAT), T40.circle_radius_m)
    d = np.hypot(*np.subtract(site.areas[0].centre, site.areas[1].centre))
    assert 150.0 < d < 300.0  # 0.002 degrees of longitude at 16.8 S: 213 m
    for area in site.areas:
        assert area.polygon.area == pytest.approx(1600.0, rel=0.005)


def test_utm_zone_stays_the_rule_inside_a_zone() -> None:
    crs, ref = choose_crs([116.67, 116.68], [43.55, 43.56])
    assert crs == "EPSG:32650" and ref == pytest.approx(116.675)
    crs, _ = choose_crs([-3.70, -3.69], [40.41, 40.42])
    assert crs == "EPSG:32630"
    # near the pole UTM is undefined: a local transverse Mercator
    crs, _ = choose_crs([20.0, 20.1], [86.0, 86.01])
    assert crs.startswith("+proj=tmerc")


def test_split_antimeridian_keeps_lonlat_in_range() -> None:
    import shapely

    g = split_antimeridian(shapely.box(179.9, 0.0, 180.1, 0.1))
    assert g.geom_type == "MultiPolygon"
    minx, _, maxx, _ = g.bounds
    assert -180.0 <= minx and maxx <= 180.0
    assert g.area == pytest.approx(0.02)


def test_field_plan_across_the_antimeridian_end_to_end(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    areas = _write(tmp_path / "am.geojson", _fc(_square(180.0, LAT)))
    out = tmp_path / "out"
    rc = main(["field", "plan", str(areas), "--base=179.9995,-16.8", "--out-dir", str(out),
               "--algorithm", "greedy"])  # fmt: skip
    capsys.readouterr()
    assert rc == 0
    summary = json.loads((out / "plan.json").read_text())
    assert summary["areas"][0]["area_m2"] == pytest.approx(1600.0, rel=0.005)
    assert len(summary["trips"]) == 1
    route = json.loads((out / "route.geojson").read_text())
    for f in route["features"]:
        coords = np.array(_flatten(f["geometry"]["coordinates"])).reshape(-1, 2)
        assert (np.abs(coords[:, 0]) <= 180.0).all()
    plan = json.loads((out / "trip-01.plan").read_text())
    for item in plan["mission"]["items"]:
        if item.get("command") == 16:
            assert -180.0 <= item["params"][5] <= 180.0


def _flatten(x: Any) -> list[float]:
    if isinstance(x, list):
        return [v for y in x for v in _flatten(y)]
    return [float(x)]


# --- 3. absurd values -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"mass_kg": 1e308}, "mass_kg must be at most"),
        ({"circle_radius_m": 0.001}, "circle_radius_m must be >= 0.1"),
        ({"circle_radius_m": 1e308}, "circle_radius_m must be at most"),
        ({"battery_j": 1e308}, "battery_j must be at most"),
        ({"cruise_speed_m_s": 1e-320}, None),  # positive: allowed, but the core must say no
        ({"seed_kg_per_circle": 1e-300}, "seed_kg_per_circle must be >= 1e-06"),
        ({"gamma": 1e308}, "gamma must be at most"),
        ({"rotors": 10**30}, "rotors must be an integer in [1, 64]"),
        ({"servo_open_pwm": 10**6}, "servo_open_pwm must be an integer in"),
        ({"hopper_kg": 1e308}, "hopper_kg must be at most"),
        ({"air_density_kg_m3": float("inf")}, "must be a finite number"),
    ],
)
def test_absurd_profile_values_are_one_line_errors(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    override: dict[str, Any],
    message: str | None,
) -> None:
    data = {"format": "grassland-uav-profile/1", "base": "agras-t40", **override}
    if message is not None:
        with pytest.raises(InputError, match=message.replace("[", r"\[").replace("(", r"\(")):
            profile_from_dict(data)
    prof = _write(tmp_path / "p.json", data)
    areas = _write(tmp_path / "a.geojson", _fc(_square(116.675, 43.555)))
    out = tmp_path / "out"
    rc = main(["field", "plan", str(areas), "--base", "116.6745,43.555", "--uav", str(prof),
               "--out-dir", str(out), "-a", "greedy"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("grassland: error:")
    assert "Traceback" not in err and "OverflowError" not in err
    assert not out.exists()


def test_every_range_end_is_accepted_by_the_profile() -> None:
    for name, (low, high, closed) in RANGES.items():
        for value in ([low] if closed else []) + [high]:
            if name == "battery_reserve" and value >= 1.0:
                continue
            # the T40 derives its work energies from the hover power: test those on the paper's
            base = "paper" if name in {"seeding_energy_j_per_kg", "photo_energy_j"} else "agras-t40"
            profile_from_dict({"format": "grassland-uav-profile/1", "base": base,
                               name: value})  # fmt: skip


@pytest.mark.parametrize("radius", [1e308, 1e9, float("inf")])
def test_point_radius_beyond_the_site_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], radius: float
) -> None:
    feat = {
        "type": "Feature",
        "properties": {"degradation": 0.5, "radius_m": radius},
        "geometry": {"type": "Point", "coordinates": [116.675, 43.555]},
    }
    text = json.dumps(_fc(feat)).replace("Infinity", "1e999")
    areas = tmp_path / "a.geojson"
    areas.write_text(text)
    out = tmp_path / "out"
    rc = main(["field", "plan", str(areas), "--base", "116.6745,43.555", "--out-dir", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "radius_m" in err, err
    assert not out.exists()


def test_extreme_but_valid_profiles_fail_with_one_line_or_plan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The ends of the ranges combined: never a traceback."""
    areas = _write(tmp_path / "a.geojson", _fc(_square(116.675, 43.555)))
    combos = [
        {"mass_kg": 1e5, "rotor_area_m2": 1e-9, "gravity_m_s2": 100.0},
        {"seed_kg_per_circle": 1e-6, "cruise_speed_m_s": 200.0, "rotor_area_m2": 1e3},
        {"seed_kg_per_circle": 1e4, "gamma": 10.0, "hopper_kg": 1e5, "battery_j": 1e12},
        {"battery_j": 1e-9},
    ]
    for k, combo in enumerate(combos):
        data = {"format": "grassland-uav-profile/1", "base": "agras-t40", **combo}
        prof = _write(tmp_path / f"p{k}.json", data)
        rc = main(["field", "plan", str(areas), "--base", "116.6745,43.555", "--uav", str(prof),
                   "--out-dir", str(tmp_path / f"o{k}"), "-a", "greedy"])  # fmt: skip
        err = capsys.readouterr().err
        assert rc in (0, 1, 2), (combo, err)
        assert "Traceback" not in err and "internal error" not in err, (combo, err)
        if rc != 0:
            assert err.count("\n") == 1, (combo, err)


# --- 5. greedy: a plan first, then the growth -------------------------------------------------


def _big_instance(n: int, cap: int, battery: float = 1e18) -> Any:
    from grassland import Instance
    from grassland.core.instance import Area

    rng = np.random.default_rng(7)
    xy = rng.uniform(0.0, 1000.0, (n, 2))
    deg = rng.uniform(0.3, 0.8, n)
    areas = tuple(Area(i + 1, float(x), float(y), float(d), cap)
                  for i, ((x, y), d) in enumerate(zip(xy, deg, strict=True)))  # fmt: skip
    return Instance(name="big", base=(500.0, 500.0), battery_capacity=battery, areas=areas)


def test_greedy_nearest_neighbour_is_the_core_tour() -> None:
    from grassland.heuristics.greedy import nearest_neighbour

    from grassland import Instance
    from grassland.core.instance import Area
    from grassland.core.tours import nearest_neighbour_tour

    for s in range(20):
        rng = np.random.default_rng(s)
        n = int(rng.integers(1, 40))
        xy = rng.integers(0, 15, (n, 2)).astype(float)  # many ties on purpose
        areas = tuple(Area(i + 1, x, y, 0.5, 3) for i, (x, y) in enumerate(xy))
        inst = Instance(name="t", base=(7.0, 7.0), battery_capacity=1e9, areas=areas)
        assert nearest_neighbour(inst).tolist() == nearest_neighbour_tour(inst).tolist()


def test_greedy_stopped_by_its_time_limit_returns_a_feasible_plan() -> None:
    import time

    from grassland.app import algorithms

    inst = _big_instance(600, 1000)  # 600,000 units to grow: far beyond 0.3 s
    start = time.perf_counter()
    r = algorithms.run("greedy", inst, seed=0, time_limit=0.3)
    elapsed = time.perf_counter() - start
    assert r.tour is not None and r.sigma is not None
    ev = evaluate(inst, r.tour, r.sigma)
    assert ev.feasible and ev.restored >= inst.n  # at least sigma = 1 everywhere
    assert "stopped" in r.stats
    assert elapsed < 30.0  # generous: the point is that it returns, with a plan


def test_greedy_publishes_sigma_one_before_growing() -> None:
    """A run killed at its hard stop returns the last plan published: the first is sigma = 1."""
    from grassland.heuristics.greedy import greedy

    from grassland.core import budget

    inst = _big_instance(50, 20)
    seen: list[tuple[list[int], list[int]]] = []
    with budget.publishing(lambda t, s: seen.append((list(t), list(s)))):
        r = greedy(inst)
    assert len(seen) == 2
    assert seen[0][1] == [1] * inst.n
    assert r.sigma is not None and seen[1][1] == r.sigma.tolist()
    assert "evaluations" in r.stats  # no limit: counted as before


def test_greedy_without_a_feasible_sigma_one_has_no_plan() -> None:
    from grassland.heuristics.greedy import greedy

    r = greedy(_big_instance(20, 5, battery=1.0))
    assert r.tour is None and r.sigma is None


# --- 2. size, memory and time limits; 4. outputs --------------------------------------------------

XBASE = "116.6745,43.555"


def _site(tmp_path: Path, side: float = 40.0) -> Path:
    return _write(tmp_path / "a.geojson", _fc(_square(116.675, 43.555, side=side)))


def test_impossible_size_is_refused_before_packing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import time

    areas = _site(tmp_path, side=5000.0)  # 25 km2 at r = 0.5 m: 5.8e7 circles
    prof = _write(tmp_path / "p.json", {"format": "grassland-uav-profile/1",
                                        "base": "agras-t40", "circle_radius_m": 0.5})  # fmt: skip
    start = time.perf_counter()
    rc = main(["field", "plan", str(areas), "--base", XBASE, "--uav", str(prof),
               "--out-dir", str(tmp_path / "o")])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "at most" in err, err
    assert time.perf_counter() - start < 10.0  # no packing ran
    assert not (tmp_path / "o").exists()


def test_memory_limit_ends_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from grassland.app import runner
    from grassland.field import guard

    if not runner.isolation_available():
        pytest.skip("no fork")

    def hog() -> int:
        blocks = [bytearray(64 * 2**20) for _ in range(64)]  # 4 GB
        return len(blocks)

    with pytest.raises(runner.RunFailed) as info:
        guard.run(hog, None, 300 * 2**20)
    assert info.value.kind == "memory_limit" and "memory limit" in info.value.message

    rc = main(["field", "plan", str(_site(tmp_path)), "--base", XBASE, "--out-dir",
               str(tmp_path / "o"), "--memory-limit", "1M"])  # fmt: skip
    assert rc == 2 and "--memory-limit" in capsys.readouterr().err


def test_guard_kills_at_the_hard_stop() -> None:
    import time

    from grassland.app import runner
    from grassland.field import guard

    if not runner.isolation_available():
        pytest.skip("no fork")
    start = time.perf_counter()
    with pytest.raises(runner.RunFailed) as info:
        guard.run(lambda: time.sleep(60), 0.5, 2**30)
    assert info.value.kind == "time_limit"
    assert time.perf_counter() - start < 10.0


def test_until_done_honours_the_time_limit_with_progress(tmp_path: Path) -> None:
    """Many circles, a short limit: a complete plan or one line; progress lines on stderr (the
    packing engine plans every trip at once: one line for the plan, one for the files), none
    with -q."""
    import subprocess
    import sys
    import time

    areas = _site(tmp_path, side=150.0)  # about 400 circles: several trips
    cmd = [sys.executable, "-m", "grassland", "field", "plan", str(areas), "--base", XBASE,
           "--until-done", "--time-limit", "3", "-a", "greedy"]  # fmt: skip
    start = time.perf_counter()
    done = subprocess.run([*cmd, "--out-dir", str(tmp_path / "o")], capture_output=True,
                          text=True, timeout=120)  # fmt: skip
    elapsed = time.perf_counter() - start
    assert elapsed < 60.0
    assert done.returncode in (0, 3), done.stderr
    if done.returncode == 0:
        summary = json.loads((tmp_path / "o" / "plan.json").read_text())
        assert summary["totals"]["restored"] == summary["totals"]["capacity"]
        assert re.search(r"plan: \d+ trips \(lower bound \d+\)", done.stderr), done.stderr
    else:
        assert done.stderr.strip().splitlines()[-1].startswith("grassland: run failed:")
    quiet = subprocess.run([*cmd, "-q", "--out-dir", str(tmp_path / "q")], capture_output=True,
                           text=True, timeout=120)  # fmt: skip
    # no progress line (a "run failed: field plan: ..." line may end a run the limit stopped:
    # the limit counts the whole command, start-up included)
    assert "grassland field:" not in quiet.stderr, quiet.stderr


def test_outputs_have_the_umask_modes_and_no_staging_left(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    old = os.umask(0o022)
    try:
        out = tmp_path / "new"
        assert main(["field", "plan", str(_site(tmp_path)), "--base", XBASE, "--out-dir",
                     str(out), "-a", "greedy"]) == 0  # fmt: skip
    finally:
        os.umask(old)
    capsys.readouterr()
    assert stat.S_IMODE(out.stat().st_mode) == 0o755
    for f in out.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o644, f.name
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_failed_write_leaves_nothing_half_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A full disk while staging: the existing outputs stay as they were, nothing is added."""
    from grassland.field import plan as planning

    out = tmp_path / "o"
    args = ["field", "plan", str(_site(tmp_path)), "--base", XBASE, "--out-dir", str(out),
            "-a", "greedy"]  # fmt: skip
    assert main(args) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real = planning._stage
    calls = {"n": 0}

    def full_disk(folder: Path, files: Any) -> None:
        items = dict(files)
        first = dict(list(items.items())[:3])
        real(folder, first)  # a few files get written, then the disk is full
        calls["n"] += 1
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(planning, "_stage", full_disk)
    rc = main([*args, "--seed", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and "No space left on device" in err and err.count("\n") == 1
    assert calls["n"] == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    new = tmp_path / "fresh"
    rc = main(["field", "plan", str(_site(tmp_path)), "--base", XBASE, "--out-dir", str(new),
               "-a", "greedy"])  # fmt: skip
    capsys.readouterr()
    assert rc == 2 and not new.exists()  # a new folder appears whole or not at all
