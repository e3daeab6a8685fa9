"""Terrain from a digital elevation model (``--dem FILE.asc``): waypoint altitudes above the ground.

The file is an ESRI ASCII grid in WGS 84 degrees: a header of ``ncols``, ``nrows``,
``xllcorner`` / ``yllcorner`` (or ``xllcenter`` / ``yllcenter``), ``cellsize`` and an optional
``NODATA_value`` (keys in any case, one per line), then ``nrows`` rows of ``ncols`` heights in
metres, the northern row first. The ground under a point is the bilinear interpolation of the
four cell centres around it; within the outer half cell of the grid the edge row or column is
used. A point off the grid, or one whose interpolation touches a ``NODATA`` cell, is refused.

A mission's waypoints keep the profile's ``altitude_m`` above the ground: the ``.plan`` stays in
``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (altitude above the take-off point), each waypoint at
``altitude_m + ground(point) - ground(base)`` (docs/field.md, "Terrain").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grassland import InputError

_KEYS = ("ncols", "nrows", "cellsize")


@dataclass(frozen=True)
class Dem:
    """A grid of heights (metres) on cell centres ``lon0 + j cell``, ``lat0 + i cell`` (row 0
    the southern row here, flipped from the file's order)."""

    path: str
    lon0: float
    lat0: float
    cell: float
    heights: np.ndarray  # (nrows, ncols), south to north; NaN where the file says NODATA

    def ground(self, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
        """The ground height (m) under each point (degrees); InputError off the grid or where a
        NODATA cell is part of the interpolation."""
        lon = np.atleast_1d(np.asarray(lon, dtype=float))
        lat = np.atleast_1d(np.asarray(lat, dtype=float))
        rows, cols = self.heights.shape
        # fractional cell-centre coordinates; the outer half cell reads the edge
        fx = (_wrap(lon, self.lon0 + 0.5 * (cols - 1) * self.cell) - self.lon0) / self.cell
        fy = (lat - self.lat0) / self.cell
        tol = 1e-9
        off = (fx < -0.5 - tol) | (fx > cols - 0.5 + tol) | (fy < -0.5 - tol)
        off |= fy > rows - 0.5 + tol
        if off.any():
            k = int(np.flatnonzero(off)[0])
            raise InputError(
                f"--dem: {self.path} does not cover the point {lon[k]:.6f}, {lat[k]:.6f} "
                f"(lon, lat); the grid spans {self.lon0 - 0.5 * self.cell:.6f} to "
                f"{self.lon0 + (cols - 0.5) * self.cell:.6f} E, "
                f"{self.lat0 - 0.5 * self.cell:.6f} to {self.lat0 + (rows - 0.5) * self.cell:.6f} N"
            )
        fx = np.clip(fx, 0.0, cols - 1.0)
        fy = np.clip(fy, 0.0, rows - 1.0)
        j0 = np.minimum(np.floor(fx).astype(np.int64), max(cols - 2, 0))
        i0 = np.minimum(np.floor(fy).astype(np.int64), max(rows - 2, 0))
        tx, ty = fx - j0, fy - i0
        j1, i1 = np.minimum(j0 + 1, cols - 1), np.minimum(i0 + 1, rows - 1)
        h = self.heights
        corners = (
            (h[i0, j0], (1 - tx) * (1 - ty)),
            (h[i0, j1], tx * (1 - ty)),
            (h[i1, j0], (1 - tx) * ty),
            (h[i1, j1], tx * ty),
        )
        out = np.zeros(lon.shape)
        bad = np.zeros(lon.shape, dtype=bool)
        for value, weight in corners:
            used = weight > 0.0
            bad |= used & np.isnan(value)
            out += np.where(used, np.nan_to_num(value) * weight, 0.0)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"--dem: {self.path} has no height (NODATA) under the point {lon[k]:.6f}, "
                f"{lat[k]:.6f} (lon, lat)"
            )
        return out


def _wrap(lon: np.ndarray, ref: float) -> np.ndarray:
    """``lon`` moved by whole turns to within 180 degrees of ``ref`` (a grid across 180)."""
    return ref + np.mod(lon - ref + 180.0, 360.0) - 180.0


def read_dem(path: Path | str) -> Dem:
    """Read and check an ESRI ASCII grid (module docstring); one-line InputError otherwise."""
    where = f"--dem: {path}"
    try:
        text = Path(path).read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        why = getattr(exc, "strerror", None) or exc
        raise InputError(f"{where}: cannot read it ({why})") from None
    tokens = text.split()
    header: dict[str, float] = {}
    pos = 0
    while pos + 1 < len(tokens) and tokens[pos][:1].isalpha():
        key = tokens[pos].lower()
        if key in header:
            raise InputError(f"{where}: header key {tokens[pos]!r} given twice")
        try:
            header[key] = float(tokens[pos + 1])
        except ValueError:
            raise InputError(f"{where}: header {tokens[pos]!r} is not a number") from None
        pos += 2
    known = {"ncols", "nrows", "xllcorner", "yllcorner", "xllcenter", "yllcenter", "cellsize",
             "nodata_value"}  # fmt: skip
    extra = sorted(set(header) - known)
    if extra:
        raise InputError(f"{where}: unknown header key {extra[0]!r} (an ESRI ASCII grid?)")
    for key in _KEYS:
        if key not in header:
            raise InputError(f"{where}: header {key!r} missing (an ESRI ASCII grid?)")
    corner = "xllcorner" in header or "yllcorner" in header
    centre = "xllcenter" in header or "yllcenter" in header
    if corner == centre or not (
        {"xllcorner", "yllcorner"} <= set(header) or {"xllcenter", "yllcenter"} <= set(header)
    ):
        raise InputError(f"{where}: give xllcorner and yllcorner, or xllcenter and yllcenter")
    cols, rows, cell = header["ncols"], header["nrows"], header["cellsize"]
    if cols != int(cols) or rows != int(rows) or cols < 1 or rows < 1 or cols * rows > 5e7:
        raise InputError(f"{where}: ncols and nrows must be positive integers (at most 5e7 cells)")
    if not (math.isfinite(cell) and 0.0 < cell <= 1.0):
        raise InputError(
            f"{where}: cellsize {cell:g} is not a size in degrees in (0, 1]; the grid must be in "
            "WGS 84 degrees (is it in a projected CRS?)"
        )
    x = header.get("xllcorner", header.get("xllcenter", 0.0))
    y = header.get("yllcorner", header.get("yllcenter", 0.0))
    if not (-360.0 <= x <= 360.0 and -90.0 <= y <= 90.0):
        raise InputError(
            f"{where}: lower-left corner {x:g}, {y:g} is not in degrees; the grid must be in "
            "WGS 84 degrees (is it in a projected CRS?)"
        )
    cols_i, rows_i = int(cols), int(rows)
    body = tokens[pos:]
    if len(body) != cols_i * rows_i:
        raise InputError(
            f"{where}: {len(body)} heights after the header, expected nrows x ncols = "
            f"{rows_i} x {cols_i} = {rows_i * cols_i}"
        )
    try:
        values = np.array(body, dtype=float).reshape(rows_i, cols_i)
    except ValueError:
        raise InputError(f"{where}: a height is not a number") from None
    if "nodata_value" in header:
        values[values == header["nodata_value"]] = np.nan
    if not np.isfinite(values[~np.isnan(values)]).all():
        raise InputError(f"{where}: a height is not finite")
    half = 0.0 if centre else 0.5 * cell
    return Dem(str(path), x + half, y + half, cell, values[::-1].copy())
