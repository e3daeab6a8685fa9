"""`grassland field plan` end to end: the shipped worked example, an unseen generated site, and
refusals (one line, exit 2, nothing written)."""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from shapely.geometry import Point, shape

from grassland import evaluate, read_instance
from grassland.cli import main
from grassland.core.solution import read_plan
from grassland.field.mission import (
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_TAKEOFF,
    read_qgc_plan,
)
from grassland.field.profiles import profile_from_dict
from grassland.field.synthetic import random_site

from .mavlink_reader import fly

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples" / "field").glob("*.geojson"))
XILINGOL = ROOT / "examples" / "field" / "xilingol.geojson"
XILINGOL_BASE = "116.6690,43.5530"
PNG = b"\x89PNG\r\n\x1a\n"
KML = "http://www.opengis.net/kml/2.2"


def _plan(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main(["field", "plan", *args])
    out, err = capsys.readouterr()
    return rc, out, err


def _check_outputs(out: Path, until_done: bool, profile_name: str = "agras-t40") -> dict[str, Any]:
    """Everything a field run writes, checked against the plan and re-scored."""
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no temp files left
    summary = json.loads((out / "plan.json").read_text())
    assert summary["format"] == "grassland-field-plan/1"
    profile = profile_from_dict(json.loads((out / "profile.json").read_text()))
    assert profile.name == profile_name
    route = json.loads((out / "route.geojson").read_text())
    assert route["type"] == "FeatureCollection"
    polygons = {
        f["properties"]["id"]: shape(f["geometry"])
        for f in route["features"]
        if f["properties"]["kind"] == "area"
    }
    restored: dict[int, int] = {}
    for trip in summary["trips"]:
        stem = out / f"trip-{trip['trip']:02d}"
        # re-scored from its own files by the core evaluator, and by `grassland verify`
        inst = read_instance(f"{stem}.instance.json")
        tour, sigma = read_plan(inst, f"{stem}.solution.json")
        ev = evaluate(inst, tour, sigma)
        assert ev.feasible and trip["feasible"] is True
        assert ev.total == pytest.approx(trip["energy_J"]["total"], rel=1e-12)
        assert inst.tour_to_ids(tour) == trip["areas"] and list(sigma) == trip["sigma"]
        assert main(["verify", f"{stem}.instance.json", f"{stem}.solution.json"]) == 0
        for area_id, s in zip(trip["areas"], trip["sigma"], strict=True):
            restored[area_id] = restored.get(area_id, 0) + s
        # the QGroundControl plan reads back as the documented format
        plan = json.loads(Path(f"{stem}.plan").read_text())
        items = read_qgc_plan(plan)
        assert plan["fileType"] == "Plan" and plan["version"] == 1
        assert plan["mission"]["version"] == 2
        commands = [it["command"] for it in items]
        assert commands[0] == MAV_CMD_NAV_TAKEOFF and commands[-1] == MAV_CMD_NAV_LAND
        # what an ArduPilot copter does with it, read back by an independent reader
        flight = fly(items, profile.servo_channel, profile.servo_open_pwm)
        assert flight.open_while_moving == 0 and flight.lost_holds == 0
        assert flight.speed_m_s == profile.cruise_speed_m_s
        assert flight.photos == trip["restored"]
        assert len(flight.open_s_at) == trip["restored"]  # one sowing per unit circle
        alts = {it["params"][6] for it in items if it["frame"] == 3}
        assert alts == {profile.altitude_m}
        # the seed sown in each area, from the .plan items alone, is the plan's sigma x q
        trip_polys = {a: polygons[a].buffer(1e-7) for a in trip["areas"]}
        sown = dict.fromkeys(trip["areas"], 0.0)
        for lat, lon, seconds in flight.open_s_at:
            inside = [a for a, poly in trip_polys.items() if poly.contains(Point(lon, lat))]
            assert len(inside) == 1  # every sowing stop lies inside an area of the trip
            sown[inside[0]] += (
                seconds / profile.seeding_time_s_per_kg if (profile.seeding_time_s_per_kg) else 1.0
            )
        q = {a["id"]: a["seed_kg_per_circle"] for a in summary["areas"]}
        for area_id, s in zip(trip["areas"], trip["sigma"], strict=True):
            want = s * q[area_id] if profile.seeding_time_s_per_kg else s
            one = q[area_id] if profile.seeding_time_s_per_kg else 1.0
            assert abs(sown[area_id] - want) <= one, (area_id, sown[area_id], want)
        assert Path(f"{stem}.png").read_bytes().startswith(PNG)
        # the KML (and the same KML in the KMZ) parses as XML with the trip's content
        kml_text = Path(f"{stem}.kml").read_bytes()
        with zipfile.ZipFile(f"{stem}.kmz") as z:
            assert z.namelist() == ["doc.kml"] and z.read("doc.kml") == kml_text
        root = ET.fromstring(kml_text)
        assert root.tag == f"{{{KML}}}kml"
        points = root.findall(f".//{{{KML}}}Point/{{{KML}}}coordinates")
        assert len(points) == trip["restored"]
        sowing = [
            (float(a), float(b)) for a, b, *_ in (str(t.text).strip().split(",") for t in points)
        ]
        wps = [(it["params"][5], it["params"][4]) for it in items if it["command"] == 16]
        assert np.allclose(sowing, wps[:-1], atol=1e-7)  # the circles, then the base
        assert len(root.findall(f".//{{{KML}}}LineString")) == 1
        assert len(root.findall(f".//{{{KML}}}Polygon")) >= len(trip["areas"])
    assert (out / "map.png").read_bytes().startswith(PNG)
    for f in route["features"]:  # RFC 7946 3.1.6: exterior rings counter-clockwise, holes not
        g = shape(f["geometry"])
        for poly in getattr(g, "geoms", [g]) if g.geom_type in ("Polygon", "MultiPolygon") else []:
            assert poly.exterior.is_ccw and not any(r.is_ccw for r in poly.interiors)
    stops = [f for f in route["features"] if f["properties"]["kind"] == "stop"]
    lines = [f for f in route["features"] if f["properties"]["kind"] == "trip"]
    assert len(lines) == len(summary["trips"]) and all(
        f["geometry"]["type"] == "LineString" for f in lines
    )
    assert sum(f["properties"]["sigma"] for f in stops) == summary["totals"]["restored"]
    assert all({"sigma", "load_kg", "work_energy_J"} <= set(f["properties"]) for f in stops)
    for area in summary["areas"]:
        got = restored.get(area["id"], 0)
        assert got == area["restored"]
        if until_done:  # restored totals add up to the capacities
            assert got == (0 if "skipped" in area else area["capacity"])
    if until_done:
        assert summary["totals"]["restored"] == summary["totals"]["capacity"]
        assert summary["totals"]["trips"] <= summary["lower_bound"]["trips"] + 1
    return summary


@pytest.mark.parametrize("geojson", EXAMPLES, ids=lambda p: p.name)
def test_worked_example_end_to_end(
    geojson: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mission"
    rc, stdout, _ = _plan(
        [
            str(geojson),
            "--base",
            XILINGOL_BASE,
            "--out-dir",
            str(out),
            "--until-done",
            "--uavs",
            "2",
        ],
        capsys,
    )
    assert rc == 0, stdout
    summary = _check_outputs(out, until_done=True)
    assert "lower bound" in stdout and "makespan" in stdout
    times = [t["flight_time_s"] for t in summary["trips"]]
    assert max(times) <= summary["makespan_s"] <= sum(times) + len(times) * 180.0
    assert {t["uav"] for t in summary["trips"]} <= {1, 2}


def test_single_trip_then_stale_trip_files_go(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "m"
    assert (
        _plan(
            [str(XILINGOL), "--base", XILINGOL_BASE, "--out-dir", str(out), "--until-done"], capsys
        )[0]
        == 0
    )
    assert (out / "trip-02.plan").exists()
    rc, stdout, _ = _plan(
        [str(XILINGOL), "--base", XILINGOL_BASE, "--out-dir", str(out), "-a", "greedy"], capsys
    )
    assert rc == 0 and "--until-done plans the rest" in stdout
    summary = _check_outputs(out, until_done=False)
    assert len(summary["trips"]) == 1 and sorted(summary["trips"][0]["areas"]) == [
        1,
        2,
        3,
        4,
        6,
        7,
        9,
    ]
    assert not (out / "trip-02.plan").exists()


def test_profile_file_from_the_examples(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "m"
    profile = ROOT / "examples" / "field" / "agras-t40-1000m.json"
    rc, stdout, _ = _plan(
        [
            str(XILINGOL),
            "--base",
            XILINGOL_BASE,
            "--uav",
            str(profile),
            "--out-dir",
            str(out),
            "--until-done",
            "-a",
            "greedy",
        ],
        capsys,
    )
    assert rc == 0 and "agras-t40-1000m" in stdout
    summary = _check_outputs(out, until_done=True, profile_name="agras-t40-1000m")
    assert json.loads((out / "profile.json").read_text())["air_density_kg_m3"] == 1.112
    assert summary["profile"] == "agras-t40-1000m"


def test_unseen_generated_site(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A GeoJSON the suite has never seen (generated here), planned to the end."""
    fc, (lon, lat) = random_site(20260101, n=8)
    path = tmp_path / "unseen.geojson"
    path.write_text(json.dumps(fc))
    out = tmp_path / "m"
    rc, stdout, _ = _plan(
        [str(path), f"--base={lon},{lat}", "--out-dir", str(out), "--until-done"], capsys
    )
    assert rc == 0, stdout
    _check_outputs(out, until_done=True)


def _swapped(tmp_path: Path) -> Path:
    fc = json.loads(XILINGOL.read_text())
    for f in fc["features"]:
        f["geometry"]["coordinates"] = [
            [[b, a] for a, b in ring] for ring in f["geometry"]["coordinates"]
        ]
    path = tmp_path / "swapped.geojson"
    path.write_text(json.dumps(fc))
    return path


def _bowtie(tmp_path: Path) -> Path:
    fc = json.loads(XILINGOL.read_text())
    ring = fc["features"][2]["geometry"]["coordinates"][0]
    ring[1], ring[5] = ring[5], ring[1]
    path = tmp_path / "bowtie.geojson"
    path.write_text(json.dumps(fc))
    return path


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (_swapped, "are longitude and latitude swapped"),
        (_bowtie, "polygon boundary crosses itself"),
    ],
)
def test_refusals_one_line_exit_2_no_traceback(tmp_path: Path, make: Any, message: str) -> None:
    out = tmp_path / "m"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "grassland",
            "field",
            "plan",
            str(make(tmp_path)),
            "--base",
            XILINGOL_BASE,
            "--out-dir",
            str(out),
            "--until-done",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and lines[0].startswith("grassland: error:")
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert not out.exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--base", "43.5530,116.6690"], "swapped"),
        (["--base", XILINGOL_BASE, "--uavs", "0"], "--uavs: must be >= 1"),
        (["--base", XILINGOL_BASE, "--time-limit", "0"], "--time-limit: must be > 0"),
        (["--base", XILINGOL_BASE, "-a", "nope"], "unknown algorithm 'nope'"),
        (["--base", XILINGOL_BASE, "--uav", "nope"], "unknown profile 'nope'"),
        (["--base", "126.669,43.553"], "km from the base"),
    ],
)
def test_bad_flags_leave_an_existing_output_untouched(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    out = tmp_path / "m"
    assert (
        _plan(
            [str(XILINGOL), "--base", XILINGOL_BASE, "--out-dir", str(out), "-a", "greedy"], capsys
        )[0]
        == 0
    )
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    rc, stdout, stderr = _plan([str(XILINGOL), "--out-dir", str(out), *extra], capsys)
    assert rc == 2 and message in stderr and len(stderr.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_an_area_out_of_reach_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fc = {
        "type": "Feature",
        "properties": {"degradation": 0.5, "radius_m": 30.0},
        "geometry": {"type": "Point", "coordinates": [116.669 + 0.05, 43.553]},
    }  # 4 km east
    path = tmp_path / "far.geojson"
    path.write_text(json.dumps(fc))
    args = [str(path), "--base", XILINGOL_BASE, "--out-dir", str(tmp_path / "m"), "--until-done"]
    rc, _, stderr = _plan(args, capsys)  # the T40's 2000 m flight radius says no first
    assert rc == 2 and "flight radius of 2000 m" in stderr
    unlimited = tmp_path / "unlimited.json"
    unlimited.write_text(json.dumps({"format": "grassland-uav-profile/1", "base": "agras-t40",
                                     "max_radius_m": None}))  # fmt: skip
    rc, _, stderr = _plan([*args, "--uav", str(unlimited)], capsys)
    assert rc == 2 and "out of reach" in stderr
    assert not (tmp_path / "m").exists()


def test_same_seed_same_mission(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    runs = []
    for k in range(2):
        out = tmp_path / f"m{k}"
        _plan(
            [
                str(XILINGOL),
                "--base",
                XILINGOL_BASE,
                "--out-dir",
                str(out),
                "--until-done",
                "--seed",
                "3",
            ],
            capsys,
        )
        runs.append({p.name: p.read_bytes() for p in out.iterdir() if p.name != "plan.json"})
    assert runs[0] == runs[1]
    assert np.all([v.startswith(PNG) for k, v in runs[0].items() if k.endswith(".png")])
