"""GeoJSON in: validation with one clear message, UTM projection, unit circles in polygons."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pyproj import Geod
from shapely.geometry import Point, Polygon, box

from grassland import InputError
from grassland.field.geo import parse_areas, parse_base, project_site, read_site, utm_crs
from grassland.field.packing import pack_circles, seeding_centre

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "field" / "xilingol.geojson"
BASE = (116.6690, 43.5530)


def _example() -> dict[str, Any]:
    return json.loads(EXAMPLE.read_text())


# --- unit circles ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("width", "height", "count"),
    [
        (8.0, 8.0, 1),  # exactly one disc of radius 4
        (7.9, 8.0, 0),  # just too narrow
        (16.0, 8.0, 2),  # two side by side
        (16.0, 8.0 + 4 * math.sqrt(3), 3),  # a second row fits one, shifted by r
        (24.0, 8.0 + 4 * math.sqrt(3), 5),  # 3 + 2
    ],
)
def test_circle_counts_in_rectangles(width: float, height: float, count: int) -> None:
    assert pack_circles(box(0, 0, width, height), 4.0).shape == (count, 2)


def test_circles_lie_inside_and_do_not_overlap() -> None:
    poly = Polygon([(0, 0), (60, 5), (70, 40), (30, 55), (-5, 30)])
    c = pack_circles(poly, 4.0)
    assert c.shape[0] > 10
    inner = poly.buffer(-4.0 + 2e-3)
    assert all(inner.contains(Point(x, y)) for x, y in c)
    d = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1))
    assert d[~np.eye(len(c), dtype=bool)].min() >= 8.0 - 1e-6
    # hexagonal packing reaches at most pi / (2 sqrt 3) of the plane
    assert c.shape[0] * math.pi * 16 <= poly.area * math.pi / (2 * math.sqrt(3)) + 1e-9


def test_serpentine_order_hops_between_neighbours() -> None:
    c = pack_circles(box(0, 0, 100, 60), 4.0)
    hops = np.hypot(*np.diff(c, axis=0).T)
    assert np.median(hops) == pytest.approx(8.0)
    assert hops.max() < 8.0 * 2.1  # row changes stay short in a convex area


def test_seeding_centre_is_a_circle_inside_a_concave_area() -> None:
    u_shape = Polygon([(0, 0), (60, 0), (60, 60), (45, 60), (45, 15), (15, 15), (15, 60), (0, 60)])
    c = pack_circles(u_shape, 4.0)
    centre = seeding_centre(c)
    assert u_shape.contains(Point(*centre))
    assert any(np.allclose(centre, x) for x in c)


# --- projection -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("lon", "lat", "crs"),
    [
        (116.669, 43.553, "EPSG:32650"),  # Xilinhot, Inner Mongolia
        (151.2, -33.9, "EPSG:32756"),  # Sydney
        (-3.7, 40.4, "EPSG:32630"),  # Madrid
        (-180.0, 10.0, "EPSG:32601"),
        (180.0, 10.0, "EPSG:32660"),
    ],
)
def test_utm_zone_from_longitude_and_hemisphere(lon: float, lat: float, crs: str) -> None:
    assert utm_crs(lon, lat) == crs


def test_projection_keeps_distances_in_metres() -> None:
    raw = parse_areas(_example())
    site = project_site(raw, BASE, 4.0)
    assert site.crs == "EPSG:32650" and len(site.areas) == 9
    geod = Geod(ellps="WGS84")
    for a in site.areas:
        lon, lat = site.to_lonlat(np.array([a.centre]))[0]
        _, _, metres = geod.inv(BASE[0], BASE[1], lon, lat)
        # UTM scale error near the zone's central meridian is below 0.1 %
        assert float(np.hypot(*a.centre)) == pytest.approx(metres, rel=1e-3)
    back = site.to_lonlat(np.zeros((1, 2)))[0]
    assert back == pytest.approx(BASE, abs=1e-9)


def test_example_capacities_and_points_with_radius() -> None:
    site = read_site(EXAMPLE, BASE, 4.0)
    assert [a.capacity for a in site.areas] == [45, 52, 98, 58, 81, 47, 37, 91, 9]
    point = {
        "type": "FeatureCollection",
        "features": [
            {
                "type": "Feature",
                "properties": {"degradation": 0.5, "radius_m": 20.0},
                "geometry": {"type": "Point", "coordinates": [116.675, 43.556]},
            }
        ],
    }
    site = project_site(parse_areas(point), BASE, 4.0)
    assert site.areas[0].polygon.area == pytest.approx(math.pi * 400, rel=0.01)
    assert 15 <= site.areas[0].capacity <= 19  # 400 pi / (8^2 sqrt(3)/2) = 22.7 minus the rim


def test_an_area_too_small_for_one_circle_is_skipped_with_its_reason() -> None:
    data = _example()
    ring = data["features"][8]["geometry"]["coordinates"][0]
    lon, lat = ring[0]
    data["features"][8]["geometry"]["coordinates"] = [
        [[lon, lat], [lon + 4e-5, lat], [lon + 4e-5, lat + 4e-5], [lon, lat]]
    ]
    site = project_site(parse_areas(data), BASE, 4.0)
    assert site.areas[8].capacity == 0
    assert site.skipped == ((9, "smaller than one unit circle of radius 4 m"),)


# --- refusals -------------------------------------------------------------------------------


def _swap(data: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(data)
    for f in out["features"]:
        f["geometry"]["coordinates"] = [
            [[b, a] for a, b in ring] for ring in f["geometry"]["coordinates"]
        ]
    return out


def _bowtie(data: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(data)
    ring = out["features"][2]["geometry"]["coordinates"][0]
    ring[1], ring[5] = ring[5], ring[1]
    return out


def _edit(path: str, value: Any) -> Any:
    def edit(data: dict[str, Any]) -> dict[str, Any]:
        out = copy.deepcopy(data)
        target: Any = out
        keys = path.split(".")
        for k in keys[:-1]:
            target = target[int(k)] if k.isdigit() else target[k]
        if value is _DELETE:
            del target[keys[-1]]
        else:
            target[keys[-1]] = value
        return out

    return edit


_DELETE = object()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (_swap, "latitude 116.672 outside [-90, 90]; are longitude and latitude swapped"),
        (_bowtie, "feature 3 (id 3): polygon boundary crosses itself"),
        (_edit("features.3.properties.degradation", _DELETE), "degradation: missing property"),
        (_edit("features.3.properties.degradation", 1.0), "must lie in (0, 1), got 1.0"),
        (_edit("features.3.properties.degradation", "high"), "expected a number in (0, 1)"),
        (_edit("features.3.geometry", None), "geometry is missing"),
        (_edit("features.3.geometry.coordinates", []), "geometry is empty"),
        (_edit("features.3.geometry.type", "LineString"), "geometry type 'LineString' not"),
        (_edit("features.3.properties.id", 1), "duplicate id 1"),
        (_edit("features", []), "no features"),
        (_edit("type", "GeometryCollection"), "expected a FeatureCollection or a Feature"),
        (
            _edit("crs", {"type": "name", "properties": {"name": "EPSG:3857"}}),
            "crs 'EPSG:3857' is not WGS 84 longitude/latitude",
        ),
    ],
)
def test_bad_geojson_gets_one_clear_message(edit: Any, message: str) -> None:
    with pytest.raises(InputError) as err:
        raw = parse_areas(edit(_example()), "a.geojson")
        project_site(raw, BASE, 4.0)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_projected_coordinates_are_refused() -> None:
    data = _edit(
        "features.0.geometry.coordinates",
        [
            [
                [473000.0, 4822000.0],
                [473100.0, 4822000.0],
                [473100.0, 4822100.0],
                [473000.0, 4822000.0],
            ]
        ],
    )(_example())
    with pytest.raises(InputError, match="must be in WGS 84 degrees"):
        parse_areas(data)


def test_point_without_radius_and_overlapping_areas_are_refused() -> None:
    point = {
        "type": "Feature",
        "properties": {"degradation": 0.5},
        "geometry": {"type": "Point", "coordinates": [116.675, 43.556]},
    }
    with pytest.raises(InputError, match="needs a radius_m property"):
        parse_areas(point)
    data = _example()
    data["features"].append(copy.deepcopy(data["features"][0]))
    data["features"][-1]["properties"]["id"] = 99
    with pytest.raises(InputError, match="areas 1 and 99 overlap"):
        project_site(parse_areas(data), BASE, 4.0)


def test_swapped_in_range_coordinates_are_caught_by_distance() -> None:
    """Where lon and lat are both below 90 a swap stays in range: the distance gives it away."""
    square = [[[10.0, 50.0], [10.001, 50.0], [10.001, 50.001], [10.0, 50.0]]]
    swapped = [[[b, a] for a, b in square[0]]]
    data = {
        "type": "Feature",
        "properties": {"degradation": 0.5},
        "geometry": {"type": "Polygon", "coordinates": swapped},
    }
    with pytest.raises(InputError, match="are longitude and latitude swapped"):
        project_site(parse_areas(data), (9.999, 49.999), 4.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("116.669", "expected LON,LAT"),
        ("a,b", "expected LON,LAT"),
        ("43.553,116.669", r"swapped\? --base takes LON,LAT"),
        ("200,10", "longitude 200"),
    ],
)
def test_bad_base(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        parse_base(text)
    assert parse_base(" 116.669, 43.553") == (116.669, 43.553)


@pytest.mark.parametrize(("file_name", "expected"), [
    ("my site (2).geojson", "my-site-2"),
    ("Xilingol.geojson", "Xilingol"),
    ("..geojson", "site"),
    ("草原.geojson", "site"),
])  # fmt: skip
def test_any_file_name_gives_a_valid_site_name(tmp_path: Path, file_name: str,
                                               expected: str) -> None:
    path = tmp_path / file_name
    path.write_bytes(EXAMPLE.read_bytes())
    site = read_site(path, BASE, 4.0)
    assert site.name == expected
