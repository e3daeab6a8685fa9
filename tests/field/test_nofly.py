"""No-fly zones: every move of every .plan stays out, circles inside are not sown, geofence."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, shape

from grassland.cli import main
from grassland.field.geo import read_site
from grassland.field.nofly import NoFly, apply_no_fly, read_no_fly

from .mavlink_reader import fly

ROOT = Path(__file__).resolve().parents[2]
XILINGOL = ROOT / "examples" / "field" / "xilingol.geojson"
ZONES = ROOT / "examples" / "field" / "no-fly" / "xilingol-no-fly.geojson"
BASE = "116.6690,43.5530"


def _zone_file(tmp_path: Path, rings: list[list[list[float]]]) -> Path:
    fc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": {"type": "Polygon", "coordinates": [r]}}
        for r in rings
    ]}  # fmt: skip
    path = tmp_path / "zones.geojson"
    path.write_text(json.dumps(fc))
    return path


def test_router_goes_around_a_square() -> None:
    nf = NoFly([], shapely.box(-10, -10, 10, 10).buffer(5.0, quad_segs=4))
    a, b = np.array([-50.0, 0.0]), np.array([50.0, 0.0])
    via = nf.route(a, b)
    assert via
    pts = [a, *via, b]
    line = LineString(pts)
    assert not line.intersects(nf.keep_out)
    assert line.distance(shapely.box(-10, -10, 10, 10)) >= 5.0 - 1e-6  # the margin is kept
    assert line.length < 100 + 2 * 16  # a short way round, not a long one
    assert nf.route(np.array([-50.0, 30.0]), np.array([50.0, 30.0])) == []


def test_plan_with_no_fly_zones(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the example zone lies between the base and the eastern patches; a second one covers part of
    # area 3, whose circles there must not be sown
    site = read_site(XILINGOL, (116.6690, 43.5530), 4.0)
    a3 = next(a for a in site.areas if a.id == 3)
    lon, lat = site.to_lonlat(np.array([a3.centre]))[0]
    extra = [[lon - 3e-4, lat - 2e-4], [lon + 3e-4, lat - 2e-4], [lon + 3e-4, lat + 2e-4],
             [lon - 3e-4, lat + 2e-4], [lon - 3e-4, lat - 2e-4]]  # fmt: skip
    first = json.loads(ZONES.read_text())["features"][0]["geometry"]["coordinates"][0]
    zones_path = _zone_file(tmp_path, [first, extra])
    nf = read_no_fly(zones_path, site)
    cut = apply_no_fly(site, nf)
    lost = sum(a.capacity - b.capacity for a, b in zip(site.areas, cut.areas, strict=True))
    assert lost > 0
    out = tmp_path / "m"
    rc = main(["field", "plan", str(XILINGOL), "--base", BASE, "--out-dir", str(out),
               "--until-done", "-a", "greedy", "--no-fly", str(zones_path)])  # fmt: skip
    stdout = capsys.readouterr().out
    assert rc == 0, stdout
    assert "no-fly     2 zones" in stdout and "moves routed around them" in stdout
    zones = [shape(f["geometry"]) for f in json.loads(zones_path.read_text())["features"]]
    summary = json.loads((out / "plan.json").read_text())
    assert summary["totals"]["restored"] == summary["totals"]["capacity"]
    assert summary["totals"]["capacity"] == sum(
        cut.areas[i].capacity for i, a in enumerate(cut.areas) if 0.3 <= a.degradation <= 0.8
    )
    routed = 0
    for trip in summary["trips"]:
        plan = json.loads((out / f"trip-{trip['trip']:02d}.plan").read_text())
        fence = plan["geoFence"]["polygons"]
        assert len(fence) == 2 and all(p["inclusion"] is False for p in fence)
        items = plan["mission"]["items"]
        pos = [(it["params"][5], it["params"][4]) for it in items if it["frame"] == 3]
        for a, b in zip(pos[:-1], pos[1:], strict=True):  # every move, straight as flown
            seg = LineString([a, b]) if a != b else Point(a)
            assert not any(seg.intersects(z) for z in zones), (trip["trip"], a, b)
        flight = fly(items, 9, 1900)
        for lat, lon, _ in flight.open_s_at:  # nothing sown inside a zone
            assert not any(z.contains(Point(lon, lat)) for z in zones)
        routed += trip["moves_routed_around_no_fly"]
    assert routed > 0
    route = json.loads((out / "route.geojson").read_text())
    for f in route["features"]:
        if f["properties"]["kind"] == "trip":
            assert not any(shape(f["geometry"]).intersects(z) for z in zones)


def test_base_inside_a_zone_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ring = [[116.6685, 43.5525], [116.6695, 43.5525], [116.6695, 43.5535], [116.6685, 43.5535],
            [116.6685, 43.5525]]  # fmt: skip
    out = tmp_path / "m"
    rc = main(["field", "plan", str(XILINGOL), "--base", BASE, "--out-dir", str(out),
               "--no-fly", str(_zone_file(tmp_path, [ring]))])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "base lies within 5 m of a no-fly zone" in err
    assert not out.exists()
