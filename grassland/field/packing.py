"""Unit circles in a polygon: how many fit (an area's capacity) and where they are.

Circle centres lie on a hexagonal lattice (centre spacing ``2 r``, rows ``sqrt(3) r`` apart,
every other row shifted by ``r``: the densest packing of equal circles in the plane). A circle
fits when its centre lies in the polygon eroded by ``r`` (shapely's negative buffer), i.e. the
whole disc is inside. The lattice is tried at several orientations (the polygon's own long axis
and steps of 10 degrees over the lattice's 60-degree symmetry) and offsets, and the placement
holding the most circles wins (ties: the first tried), so the count is deterministic. It is a good
packing, not a proven maximum. The centres come back in serpentine (boustrophedon) order, row by
row, which is the order the UAV flies them.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from grassland import InputError
from grassland.core import budget

_ANGLES_DEG = tuple(range(0, 60, 10))
_OFFSETS = 4  # offsets per lattice axis


def _lattice(
    bounds: tuple[float, float, float, float], r: float, angle: float, ox: float, oy: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hex lattice points covering ``bounds`` rotated by ``angle``: (xy, row, position in row)."""
    minx, miny, maxx, maxy = bounds
    cx, cy = (minx + maxx) / 2.0, (miny + maxy) / 2.0
    half = math.hypot(maxx - minx, maxy - miny) / 2.0 + 2.0 * r
    dx, dy = 2.0 * r, math.sqrt(3.0) * r
    rows = np.arange(-math.ceil(half / dy) - 1, math.ceil(half / dy) + 2)
    cols = np.arange(-math.ceil(half / dx) - 1, math.ceil(half / dx) + 2)
    jj, ii = np.meshgrid(rows, cols, indexing="ij")
    u = ii * dx + (jj % 2) * r + ox
    v = jj * dy + oy
    c, s = math.cos(angle), math.sin(angle)
    x = cx + c * u - s * v
    y = cy + s * u + c * v
    return np.column_stack((x.ravel(), y.ravel())), jj.ravel(), ii.ravel()


def _long_axis(poly: BaseGeometry) -> float:
    """Angle (radians) of the long side of the polygon's minimum rotated rectangle."""
    rect = poly.minimum_rotated_rectangle
    if rect.geom_type != "Polygon":
        return 0.0
    xy = np.asarray(rect.exterior.coords)[:3]
    e1, e2 = xy[1] - xy[0], xy[2] - xy[1]
    edge = e1 if np.hypot(*e1) >= np.hypot(*e2) else e2
    return math.atan2(edge[1], edge[0])


def pack_circles(poly: BaseGeometry, r: float) -> np.ndarray:
    """Centres of unit circles of radius ``r`` that fit in ``poly``, shape ``(c, 2)``.

    Parameters
    ----------
    poly
        A valid (Multi)Polygon in metric coordinates.
    r
        The unit-circle radius, metres.

    Returns
    -------
    numpy.ndarray
        Centres in serpentine flying order; ``c`` is the area's capacity (0 if none fits).
    """
    # 1 mm of slack keeps exactly fitting circles (a tangent fit erodes to a line, dropped by GEOS)
    inner = poly.buffer(-(r - 1e-3), quad_segs=16)
    if inner.is_empty:
        return np.zeros((0, 2))
    shapely.prepare(inner)
    angles = [_long_axis(poly)] + [math.radians(a) for a in _ANGLES_DEG]
    best: tuple[int, np.ndarray, np.ndarray, np.ndarray] | None = None
    for angle in angles:
        if best is not None and budget.expired():  # the plan's time limit: keep the best so far
            break
        for a in range(_OFFSETS):
            for b in range(_OFFSETS):
                ox, oy = 2.0 * r * a / _OFFSETS, 2.0 * math.sqrt(3.0) * r * b / _OFFSETS
                xy, row, col = _lattice(poly.bounds, r, angle, ox, oy)
                inside = shapely.intersects_xy(inner, xy[:, 0], xy[:, 1])
                count = int(inside.sum())
                if best is None or count > best[0]:
                    best = (count, xy[inside], row[inside], col[inside])
    assert best is not None
    count, xy, row, col = best
    if count == 0:
        return np.zeros((0, 2))
    # serpentine: rows in order, every other non-empty row reversed
    rank = np.unique(row, return_inverse=True)[1]
    order = np.lexsort((np.where(rank % 2 == 0, col, -col), rank))
    return np.asarray(xy[order], dtype=float)


def seeding_centre(circles: np.ndarray) -> np.ndarray:
    """The packed centre nearest the mean of all centres: inside the area even if it is concave."""
    mean = circles.mean(axis=0)
    return np.asarray(circles[int(np.argmin(((circles - mean) ** 2).sum(axis=1)))], dtype=float)


#: The most unit circles a site may hold (estimated before packing, see :func:`estimate_circles`):
#: beyond it the packing and the plans' files outgrow a laptop (docs/field.md, "Limits").
MAX_CIRCLES = 200_000
#: The most lattice points one placement of one area may test (its bounding box, rotated).
MAX_LATTICE_POINTS = 2_000_000


def estimate_circles(poly: BaseGeometry, r: float) -> float:
    """Circles the hexagonal lattice puts in ``poly``: its area over one lattice cell,
    ``2 sqrt(3) r^2`` (an upper estimate: the erosion by ``r`` only removes circles)."""
    return float(poly.area) / (2.0 * math.sqrt(3.0) * r * r)


def lattice_points(poly: BaseGeometry, r: float) -> float:
    """Points of one lattice placement over ``poly``'s bounding box (see :func:`_lattice`)."""
    minx, miny, maxx, maxy = poly.bounds
    half = math.hypot(maxx - minx, maxy - miny) / 2.0 + 2.0 * r
    return (2.0 * half / (math.sqrt(3.0) * r) + 4.0) * (2.0 * half / (2.0 * r) + 4.0)


def check_size(polys: list[tuple[int, BaseGeometry]], r: float) -> None:
    """Refuse, with one line, a site whose packing would not fit the limits above."""
    total = 0.0
    for area_id, poly in polys:
        pts = lattice_points(poly, r)
        if pts > MAX_LATTICE_POINTS:
            raise InputError(
                f"area {area_id}: too large for unit circles of radius {r:g} m (its packing "
                f"would test {pts:.3g} lattice points, at most {MAX_LATTICE_POINTS:,}); split "
                "it into smaller features or use a larger circle_radius_m"
            )
        total += estimate_circles(poly, r)
    if total > MAX_CIRCLES:
        raise InputError(
            f"the site would hold about {total:.3g} unit circles of radius {r:g} m, at most "
            f"{MAX_CIRCLES:,}: plan it in parts or use a larger circle_radius_m"
        )
