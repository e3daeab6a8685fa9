"""Terrain-relative altitude from an ESRI ASCII grid (``--dem``, issue 27): a plane tilted 1 m
per 100 m east, its altitudes checked against the formula; bad grids refused with one line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from grassland import InputError
from grassland.cli import main
from grassland.field.dem import read_dem

ROOT = Path(__file__).resolve().parents[2]
XILINGOL = ROOT / "examples" / "field" / "xilingol.geojson"
BASE = (116.6690, 43.5530)
LON0, LAT0, CELL = 116.660, 43.548, 0.0005
COLS, ROWS = 60, 40  # 116.660-116.690 E, 43.548-43.568 N: the whole example site
#: metres per degree of longitude at the grid's latitude (a spherical 6371 km earth: only the
#: test's plane uses it, the formula is checked with the same function)
EAST_M = math.radians(1.0) * 6_371_000.0 * math.cos(math.radians(43.558))


def plane(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """1000 m at 116.660 E, rising 1 m per 100 m eastward, flat north-south."""
    return 1000.0 + (np.asarray(lon) - LON0) * EAST_M / 100.0 + 0.0 * np.asarray(lat)


def _grid(tmp_path: Path, corner: bool = True, nodata_at: tuple[int, int] | None = None,
          lon0: float = LON0, header_extra: str = "") -> Path:  # fmt: skip
    """The plane as an ASCII grid (rows north to south) on cell centres LON0 + j CELL, ..."""
    lons = lon0 + CELL * np.arange(COLS)
    lats = LAT0 + CELL * np.arange(ROWS)[::-1]  # the northern row first
    h = plane(lons[None, :], lats[:, None]) * np.ones((ROWS, COLS))
    if nodata_at is not None:
        h[nodata_at] = -9999
    x, y = (lon0 - CELL / 2, LAT0 - CELL / 2) if corner else (lon0, LAT0)
    kind = "corner" if corner else "center"
    head = (f"ncols {COLS}\nnrows {ROWS}\nxll{kind} {x!r}\nyll{kind} {y!r}\ncellsize {CELL!r}\n"
            f"NODATA_value -9999\n{header_extra}")  # fmt: skip
    body = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in h)
    path = tmp_path / f"dem-{kind}.asc"
    path.write_text(head + body + "\n")
    return path


@pytest.mark.parametrize("corner", [True, False])
def test_bilinear_ground_is_exact_on_a_plane(tmp_path: Path, corner: bool) -> None:
    dem = read_dem(_grid(tmp_path, corner))
    rng = np.random.default_rng(0)
    lon = rng.uniform(LON0 - CELL / 2, LON0 + (COLS - 0.5) * CELL, 200)
    lat = rng.uniform(LAT0 - CELL / 2, LAT0 + (ROWS - 0.5) * CELL, 200)
    inside = (lon >= LON0) & (lon <= LON0 + (COLS - 1) * CELL)  # the edge half cells: clamped
    got = dem.ground(lon, lat)
    assert np.allclose(got[inside], plane(lon, lat)[inside], atol=1e-6)
    assert np.all(np.abs(got - plane(lon, lat)) <= EAST_M * CELL / 2 / 100 + 1e-6)


def test_plan_waypoints_follow_the_terrain(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dem = _grid(tmp_path)
    out = tmp_path / "m"
    rc = main(["field", "plan", str(XILINGOL), "--base", f"{BASE[0]},{BASE[1]}", "--out-dir",
               str(out), "--dem", str(dem), "-q"])  # fmt: skip
    stdout, err = capsys.readouterr()
    assert rc == 0, err
    assert "terrain " in stdout and "climbs not charged" in stdout
    summary = json.loads((out / "plan.json").read_text())
    alt = summary["terrain"]["altitude_above_ground_m"]
    base_ground = float(plane(BASE[0], BASE[1]))
    assert summary["terrain"]["takeoff_ground_m"] == pytest.approx(base_ground, abs=1e-6)
    seen = []
    for plan_file in sorted(out.glob("trip-*.plan")):
        items = json.loads(plan_file.read_text())["mission"]["items"]
        for it in items:
            if it["frame"] != 3:  # MAV_FRAME_GLOBAL_RELATIVE_ALT: above the take-off point
                continue
            lat, lon, z = it["params"][4:7]
            want = alt + float(plane(lon, lat)) - base_ground
            assert z == pytest.approx(want, abs=1e-3), (lon, lat, z, want)
            seen.append(z)
    # the example's patches lie 100-900 m east of the base: the waypoints climb with the plane
    assert max(seen) - min(seen) > 3.0
    assert summary["terrain"]["altitude_above_takeoff_m"] == [min(seen), max(seen)]


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("no-ncols", "header 'ncols' missing"),
        ("short", "heights after the header, expected nrows x ncols"),
        ("elsewhere", "does not cover the point"),
        ("nodata", "NODATA"),
        ("metres", "must be in WGS 84 degrees"),
    ],
)
def test_a_bad_grid_is_one_line_and_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str, message: str
) -> None:
    if kind == "elsewhere":
        dem = _grid(tmp_path, lon0=LON0 + 0.02)  # misses the western patches and the base
    elif kind == "nodata":
        # the cell nearest the base's east: part of the base's interpolation
        j = int((BASE[0] - LON0) / CELL)
        i = ROWS - 1 - int((BASE[1] - LAT0) / CELL)
        dem = _grid(tmp_path, nodata_at=(i, j))
    else:
        dem = _grid(tmp_path)
        text = dem.read_text()
        if kind == "no-ncols":
            text = text.replace(f"ncols {COLS}\n", "")
        elif kind == "short":
            text = text.rsplit("\n", 2)[0] + "\n"
        else:
            text = text.replace(f"xllcorner {LON0 - CELL / 2!r}", "xllcorner 512345.0")
            text = text.replace(f"cellsize {CELL!r}", "cellsize 30")
        dem.write_text(text)
    out = tmp_path / "m"
    rc = main(["field", "plan", str(XILINGOL), "--base", f"{BASE[0]},{BASE[1]}", "--out-dir",
               str(out), "--dem", str(dem), "-q"])  # fmt: skip
    stdout, err = capsys.readouterr()
    assert rc == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert not out.exists()


def test_read_dem_refuses_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read it"):
        read_dem(tmp_path / "none.asc")
