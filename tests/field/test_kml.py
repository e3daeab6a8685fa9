"""KML across the antimeridian (issue 27): areas and paths are cut at 180 degrees, every
longitude read back lies in [-180, 180], and the pieces put together are the area and the path."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import shapely

from grassland.cli import main

KML = "{http://www.opengis.net/kml/2.2}"


def _coords(node: ET.Element) -> np.ndarray:
    """The lon, lat pairs of the first ``coordinates`` element in ``node`` (or ``node``)."""
    text = str(next(node.iter(f"{KML}coordinates")).text).split()
    return np.array([[float(v) for v in t.split(",")[:2]] for t in text])


def test_kml_across_the_antimeridian(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a round patch of 40 m centred on 180 E, 10 S (Fiji's longitude), and one 300 m west of
    # it; the base 150 m east of the line, so the path crosses it both ways
    fc = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "properties": {"id": 1, "degradation": 0.5, "radius_m": 40.0},
             "geometry": {"type": "Point", "coordinates": [180.0, -10.0]}},
            {"type": "Feature", "properties": {"id": 2, "degradation": 0.6, "radius_m": 25.0},
             "geometry": {"type": "Point", "coordinates": [179.99726, -10.0]}},
        ],
    }  # fmt: skip
    areas = tmp_path / "fiji.geojson"
    areas.write_text(json.dumps(fc))
    out = tmp_path / "m"
    rc = main(["field", "plan", str(areas), "--base=-179.99863,-10.0005", "--out-dir", str(out),
               "--until-done", "-q"])  # fmt: skip
    _, err = capsys.readouterr()
    assert rc == 0, err
    summary = json.loads((out / "plan.json").read_text())
    for trip in summary["trips"]:
        stem = out / f"trip-{trip['trip']:02d}"
        root = ET.fromstring((stem.with_suffix(".kml")).read_bytes())
        every = np.vstack([_coords(c) for c in root.iter(f"{KML}coordinates")])
        assert (np.abs(every[:, 0]) <= 180.0).all() and (np.abs(every[:, 1]) <= 90.0).all()
        # area 1 straddles 180: its polygon comes back in two pieces, one per side, and the
        # pieces unwrapped to one side make the round patch again (a 40 m disc, ~5027 m2)
        polys = [p for p in root.iter(f"{KML}Placemark")
                 if str(p.findtext(f"{KML}name")).startswith("area 1:")]  # fmt: skip
        if 1 in trip["areas"]:
            rings = [_coords(r) for pm in polys for r in pm.iter(f"{KML}outerBoundaryIs")]
            assert len(rings) == 2
            assert {bool((r[:, 0] > 0).all()) for r in rings} == {True, False}  # both sides
            unwrapped = [np.column_stack((np.where(r[:, 0] < 0, r[:, 0] + 360.0, r[:, 0]),
                                          r[:, 1])) for r in rings]  # fmt: skip
            joined = shapely.union_all([shapely.Polygon(r) for r in unwrapped])
            assert joined.geom_type == "Polygon"
            assert abs(joined.centroid.x - 180.0) < 2e-5
        # the path crosses the line: a MultiGeometry of lines whose ends meet at 180
        lines = list(root.iter(f"{KML}LineString"))
        assert len(lines) >= 2
        assert all(ln.findtext(f"{KML}altitudeMode") == "relativeToGround" for ln in lines)
        ends = [c for ln in lines for c in (_coords(ln)[0], _coords(ln)[-1])]
        assert sum(abs(abs(e[0]) - 180.0) < 1e-9 for e in ends) >= 2
        # the sowing points are the .plan's waypoints, longitudes as written there
        items = json.loads(stem.with_suffix(".plan").read_text())["mission"]["items"]
        wps = [(it["params"][5], it["params"][4]) for it in items if it["command"] == 16]
        points = [_coords(pt)[0] for pt in root.iter(f"{KML}Point")]
        assert len(points) == trip["restored"]
        assert np.allclose(points, wps[: len(points)], atol=1e-7)
