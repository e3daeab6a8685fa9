"""No-fly zones (``--no-fly FILE.geojson``): circles inside them dropped, every leg routed around.

A zone is a GeoJSON ``Polygon`` / ``MultiPolygon`` (WGS 84 lon/lat, like the areas). In local
metres it is kept out of by a margin (:data:`MARGIN_M`): no unit circle is sown within it, and
every straight move of the UAV (transit legs and the hops between circles) that would cross the
buffered zone is replaced by the shortest path of a visibility graph over the vertices of the zone
buffered a little further (mitred corners, so the edges between two neighbouring vertices stay
outside). The zones themselves go into each ``.plan``'s geofence (QGroundControl ``geoFence``
polygons with ``inclusion: false``).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from pyproj import Transformer
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry

from grassland import InputError
from grassland.core.io import loads_strict, read_text

from .geo import Site, wrap_lon
from .packing import seeding_centre

#: Distance kept from a no-fly zone by every leg and every sown circle's centre (metres).
MARGIN_M = 5.0
#: The visibility graph's vertices lie this much further out (metres).
NODE_OFFSET_M = 1.0


@dataclass
class NoFly:
    """The zones in lon/lat (for the geofence) and in local metres, and the router."""

    zones_lonlat: list[BaseGeometry]
    keep_out: BaseGeometry  # local metres, buffered by MARGIN_M
    nodes: np.ndarray = field(init=False)
    _edges: dict[int, list[tuple[int, float]]] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        shapely.prepare(self.keep_out)
        ring_src = self.keep_out.buffer(NODE_OFFSET_M, join_style="mitre", mitre_limit=3.0)
        pts: list[np.ndarray] = []
        for poly in getattr(ring_src, "geoms", [ring_src]):
            for ring in [poly.exterior, *poly.interiors]:
                pts.append(np.asarray(ring.coords)[:-1])
        self.nodes = np.concatenate(pts) if pts else np.zeros((0, 2))
        n = len(self.nodes)
        adj: dict[int, list[tuple[int, float]]] = {k: [] for k in range(n)}
        if n:
            ii, jj = np.triu_indices(n, 1)
            lines = shapely.linestrings(np.stack([self.nodes[ii], self.nodes[jj]], axis=1))
            free = ~shapely.intersects(self.keep_out, lines)
            for a, b in zip(ii[free], jj[free], strict=True):
                d = float(np.hypot(*(self.nodes[a] - self.nodes[b])))
                adj[int(a)].append((int(b), d))
                adj[int(b)].append((int(a), d))
        self._edges = adj

    def clear(self, a: np.ndarray, b: np.ndarray) -> bool:
        return not bool(shapely.intersects(self.keep_out, shapely.LineString([a, b])))

    def route(self, a: np.ndarray, b: np.ndarray) -> list[np.ndarray]:
        """The points to fly through between ``a`` and ``b`` (none when the line is clear)."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if np.allclose(a, b) or self.clear(a, b):
            return []
        n = len(self.nodes)
        src, dst = n, n + 1
        pts = np.vstack([self.nodes, a, b])

        def links(p: np.ndarray) -> np.ndarray:
            lines = shapely.linestrings(np.stack([np.broadcast_to(p, self.nodes.shape),
                                                  self.nodes], axis=1))  # fmt: skip
            return np.flatnonzero(~shapely.intersects(self.keep_out, lines))

        from_a, to_b = links(a), set(links(b).tolist())
        dist = {src: 0.0}
        prev: dict[int, int] = {}
        heap = [(0.0, src)]
        while heap:
            d, u = heapq.heappop(heap)
            if u == dst:
                break
            if d > dist.get(u, math.inf):
                continue
            if u == src:
                nbrs = [(int(k), float(np.hypot(*(pts[k] - a)))) for k in from_a]
            else:
                nbrs = list(self._edges[u])
                if u in to_b:
                    nbrs.append((dst, float(np.hypot(*(pts[u] - b)))))
            for v, w in nbrs:
                nd = d + w
                if nd < dist.get(v, math.inf):
                    dist[v], prev[v] = nd, u
                    heapq.heappush(heap, (nd, v))
        if dst not in prev:
            raise InputError(
                "no-fly zones: no way around them from "
                f"({a[0]:.0f}, {a[1]:.0f}) to ({b[0]:.0f}, {b[1]:.0f}) m east/north of the base"
            )
        path: list[np.ndarray] = []
        v = prev[dst]
        while v != src:
            path.append(pts[v])
            v = prev[v]
        return path[::-1]


def read_no_fly(path: str | Path, site: Site) -> NoFly:
    """Read the zones of ``path`` and project them onto ``site``'s local metres."""
    data = loads_strict(read_text(Path(path)), str(path))
    feats = data.get("features") if isinstance(data, dict) else None
    if isinstance(data, dict) and data.get("type") == "Feature":
        feats = [data]
    if not isinstance(feats, list) or not feats:
        raise InputError(f"--no-fly {path}: expected a GeoJSON FeatureCollection of polygons")
    fwd = Transformer.from_crs("EPSG:4326", site.crs, always_xy=True)
    lonlat: list[BaseGeometry] = []
    local: list[BaseGeometry] = []
    for k, f in enumerate(feats, start=1):
        try:
            g = shape(f["geometry"])
        except Exception:  # noqa: BLE001 - any malformed geometry is one line
            raise InputError(f"--no-fly {path}: feature {k}: not a GeoJSON geometry") from None
        if g.geom_type not in ("Polygon", "MultiPolygon") or g.is_empty or not g.is_valid:
            raise InputError(f"--no-fly {path}: feature {k}: expected a valid Polygon")
        xy = shapely.get_coordinates(g)
        if not ((np.abs(xy[:, 1]) <= 90).all() and (np.abs(xy[:, 0]) <= 360).all()):
            raise InputError(f"--no-fly {path}: feature {k}: coordinates are not lon/lat degrees")
        lonlat.append(g)

        def to_local(c: np.ndarray) -> np.ndarray:
            e, n = fwd.transform(wrap_lon(c[:, 0], site.base_lonlat[0]), c[:, 1])
            return np.column_stack((np.asarray(e) - site.origin[0], np.asarray(n) - site.origin[1]))

        local.append(shapely.transform(g, to_local))
    keep_out = shapely.union_all(local).buffer(MARGIN_M, quad_segs=4)
    if keep_out.distance(shapely.Point(0.0, 0.0)) <= 0.0:
        raise InputError(f"--no-fly {path}: the base lies within {MARGIN_M:g} m of a no-fly zone")
    return NoFly(lonlat, keep_out)


def apply_no_fly(site: Site, nofly: NoFly) -> Site:
    """The site without the circles whose centre lies in a (buffered) no-fly zone."""
    areas = []
    skipped = list(site.skipped)
    for a in site.areas:
        if a.capacity == 0:
            areas.append(a)
            continue
        inside = shapely.contains_xy(nofly.keep_out, a.circles[:, 0], a.circles[:, 1])
        if not inside.any():
            areas.append(a)
            continue
        kept = a.circles[~inside]
        if kept.shape[0] == 0:
            skipped.append((a.id, f"inside a no-fly zone (or within {MARGIN_M:g} m of one)"))
            areas.append(replace(a, circles=kept))
            continue
        c = seeding_centre(kept)
        areas.append(replace(a, circles=kept, centre=(float(c[0]), float(c[1]))))
    return replace(site, areas=tuple(areas), skipped=tuple(skipped))


def geofence(nofly: NoFly | None) -> dict[str, Any]:
    """QGroundControl ``geoFence``: each zone's rings as exclusion polygons ([lat, lon])."""
    polys: list[dict[str, Any]] = []
    for g in [] if nofly is None else nofly.zones_lonlat:
        for poly in getattr(g, "geoms", [g]):
            ring = np.asarray(poly.exterior.coords)[:-1]
            polys.append({
                "inclusion": False,
                "polygon": [[round(float(y), 8), round(float(x), 8)] for x, y in ring],
                "version": 1,
            })  # fmt: skip
    return {"circles": [], "polygons": polys, "version": 2}
