"""Map in: degraded areas from GeoJSON, projected to metres, each turned into unit circles.

Parsing (:func:`parse_areas`) is kept apart from file access (:func:`read_site`). Input rules:

- a GeoJSON ``FeatureCollection`` (or one ``Feature``) in WGS 84 longitude/latitude (RFC 7946;
  a legacy ``crs`` member is accepted only if it names CRS84 / EPSG:4326);
- each feature a ``Polygon`` or ``MultiPolygon``, or a ``Point`` with a ``radius_m`` property;
- each feature's ``degradation`` property a number in (0, 1); ``id`` (property or feature id) a
  positive integer, else the feature's position (1, 2, ...); ``name`` optional;
- geometry valid (no self-crossing ring), not empty, areas not overlapping.

The site is projected with pyproj to the UTM zone of the data's centre (WGS 84 / UTM, EPSG 326zz
north, 327zz south) and shifted so the base is the origin: every coordinate below is metres east
and north of the base.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
import shapely.affinity
from pyproj import Transformer
from shapely.geometry import shape
from shapely.geometry.base import BaseGeometry
from shapely.validation import explain_validity

from grassland import InputError
from grassland.core.io import loads_strict, read_text

from .packing import check_size, pack_circles, seeding_centre

#: ``crs`` names meaning WGS 84 longitude/latitude (legacy GeoJSON 2008 member).
LONLAT_CRS = {
    "urn:ogc:def:crs:OGC:1.3:CRS84",
    "urn:ogc:def:crs:OGC::CRS84",
    "OGC:CRS84",
    "CRS84",
    "EPSG:4326",
    "urn:ogc:def:crs:EPSG::4326",
    "urn:ogc:def:crs:EPSG:4326",
}

#: Areas farther than this from the base are refused as a coordinate mistake, not a long flight.
MAX_SITE_RADIUS_M = 50_000.0

_GEOMETRIES = {"Polygon", "MultiPolygon", "Point"}
_OVERLAP_TOLERANCE_M2 = 1.0


@dataclass(frozen=True)
class RawArea:
    """One feature as read: lon/lat geometry and properties, not yet projected."""

    id: int
    name: str
    degradation: float
    geometry: BaseGeometry  # lon/lat; a Point keeps its radius in ``radius_m``
    radius_m: float | None


@dataclass(frozen=True)
class FieldArea:
    """One degraded area in local metres (east, north of the base)."""

    id: int
    name: str
    degradation: float
    polygon: BaseGeometry  # local metres
    circles: np.ndarray  # unit-circle centres, serpentine flying order, shape (capacity, 2)
    centre: tuple[float, float]  # the seeding centre: the model's position of the area

    @property
    def capacity(self) -> int:
        return int(self.circles.shape[0])


@dataclass(frozen=True)
class Site:
    """The projected site: base at the origin, areas in metres, the way back to lon/lat."""

    name: str
    base_lonlat: tuple[float, float]
    crs: str  # e.g. "EPSG:32650"
    origin: tuple[float, float]  # UTM easting, northing of the base
    areas: tuple[FieldArea, ...]  # every area, in file order
    skipped: tuple[tuple[int, str], ...]  # (id, reason) of areas too small for one circle

    def to_lonlat(self, xy: np.ndarray, continuous: bool = False) -> np.ndarray:
        """Local metres ``(m, 2)`` to lon/lat degrees ``(m, 2)``, longitudes in [-180, 180]; with
        ``continuous``, within 180 degrees of the base's instead (no jump at the antimeridian:
        for geometries, then cut with :func:`split_antimeridian`)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        back = Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)
        lon, lat = back.transform(xy[:, 0] + self.origin[0], xy[:, 1] + self.origin[1])
        lon = np.asarray(lon, dtype=float)
        lon = wrap_lon(lon, self.base_lonlat[0]) if continuous else wrap_lon(lon)
        return np.column_stack((lon, np.asarray(lat, dtype=float)))


# --- parsing ----------------------------------------------------------------------------------


def _label(pos: int, area_id: Any = None) -> str:
    return f"feature {pos + 1}" + (f" (id {area_id})" if area_id is not None else "")


def _check_position(
    pos: Sequence[Any], where: str, order: str = "GeoJSON order is [lon, lat]"
) -> None:
    if not isinstance(pos, list | tuple) or len(pos) < 2:
        raise InputError(f"{where}: a position must be [longitude, latitude], got {pos!r}")
    for v in pos[:2]:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"{where}: coordinates must be finite numbers, got {pos!r}")
    lon, lat = float(pos[0]), float(pos[1])
    if not -90.0 <= lat <= 90.0:
        hint = (
            f"; are longitude and latitude swapped? {order}"
            if -90.0 <= lon <= 90.0 and -180.0 <= lat <= 180.0
            else "; the file must be in WGS 84 degrees (is it in a projected CRS?)"
        )
        raise InputError(
            f"{where}: position [{lon:g}, {lat:g}] has latitude {lat:g} outside [-90, 90]{hint}"
        )
    if not -180.0 <= lon <= 180.0:
        raise InputError(
            f"{where}: position [{lon:g}, {lat:g}] has longitude {lon:g} outside [-180, 180]; "
            "the file must be in WGS 84 degrees (is it in a projected CRS?)"
        )


def _positions(coords: Any, depth: int, where: str) -> None:
    """Check every position of a GeoJSON coordinates array nested ``depth`` levels deep."""
    if depth == 0:
        _check_position(coords, where)
        return
    if not isinstance(coords, list):
        raise InputError(f"{where}: coordinates must be nested arrays")
    if not coords:
        raise InputError(f"{where}: geometry is empty")
    for c in coords:
        _positions(c, depth - 1, where)


def _check_crs(data: Mapping[str, Any], source: str) -> None:
    crs = data.get("crs")
    if crs is None:
        return
    name = crs.get("properties", {}).get("name") if isinstance(crs, Mapping) else None
    if name not in LONLAT_CRS:
        raise InputError(
            f"{source}: crs {name!r} is not WGS 84 longitude/latitude; GeoJSON must be in "
            "EPSG:4326 degrees (RFC 7946): reproject it, e.g. ogr2ogr -t_srs EPSG:4326"
        )


def parse_areas(data: Any, source: str = "<geojson>") -> list[RawArea]:
    """Validate a GeoJSON object and return its areas (lon/lat, not projected)."""
    if not isinstance(data, Mapping) or "type" not in data:
        raise InputError(f"{source}: expected a GeoJSON object with a 'type'")
    _check_crs(data, source)
    if data["type"] == "FeatureCollection":
        features = data.get("features")
        if not isinstance(features, list):
            raise InputError(f"{source}: FeatureCollection without a 'features' list")
    elif data["type"] == "Feature":
        features = [data]
    else:
        raise InputError(
            f"{source}: expected a FeatureCollection or a Feature, got {data['type']!r}"
        )
    if not features:
        raise InputError(f"{source}: no features: there is nothing to restore")
    out: list[RawArea] = []
    seen: set[int] = set()
    for pos, feat in enumerate(features):
        where = f"{source}: {_label(pos)}"
        if not isinstance(feat, Mapping) or feat.get("type") != "Feature":
            raise InputError(f"{where}: expected a GeoJSON Feature")
        props = feat.get("properties") or {}
        if not isinstance(props, Mapping):
            raise InputError(f"{where}: properties must be an object")
        area_id = props.get("id", feat.get("id", pos + 1))
        if isinstance(area_id, bool) or not isinstance(area_id, int) or area_id < 1:
            raise InputError(f"{where}: id must be a positive integer, got {area_id!r}")
        where = f"{source}: {_label(pos, area_id)}"
        if area_id in seen:
            raise InputError(f"{where}: duplicate id {area_id}")
        seen.add(area_id)
        if "degradation" not in props:
            raise InputError(f"{where}: degradation: missing property (a number in (0, 1))")
        deg = props["degradation"]
        if isinstance(deg, bool) or not isinstance(deg, int | float) or not math.isfinite(deg):
            raise InputError(f"{where}: degradation: expected a number in (0, 1), got {deg!r}")
        if not 0.0 < deg < 1.0:
            raise InputError(f"{where}: degradation: must lie in (0, 1), got {deg}")
        name = props.get("name", f"area {area_id}")
        if not isinstance(name, str):
            name = str(name)
        geom = feat.get("geometry")
        if not isinstance(geom, Mapping):
            raise InputError(f"{where}: geometry is missing (null)")
        gtype = geom.get("type")
        if gtype not in _GEOMETRIES:
            raise InputError(
                f"{where}: geometry type {gtype!r} not supported; use Polygon, MultiPolygon, "
                "or Point with a radius_m property"
            )
        depth = {"Point": 0, "Polygon": 2, "MultiPolygon": 3}[gtype]
        if "coordinates" not in geom:
            raise InputError(f"{where}: geometry has no coordinates")
        _positions(geom["coordinates"], depth, where)
        radius = None
        if gtype == "Point":
            radius = props.get("radius_m")
            if (
                isinstance(radius, bool)
                or not isinstance(radius, int | float)
                or not math.isfinite(radius)
                or radius <= 0
            ):
                raise InputError(
                    f"{where}: a Point area needs a radius_m property > 0 (metres), got {radius!r}"
                )
            if radius > MAX_POINT_RADIUS_M:
                raise InputError(
                    f"{where}: radius_m must be at most {MAX_POINT_RADIUS_M:g} m (the site's "
                    f"radius), got {radius:g}"
                )
            radius = float(radius)
        try:
            g = shape(geom)
        except (ValueError, TypeError, AttributeError) as exc:
            raise InputError(f"{where}: malformed geometry ({exc})") from None
        if g.is_empty:
            raise InputError(f"{where}: geometry is empty")
        if gtype != "Point":
            _check_rings(g, where)
            if not g.is_valid:
                reason = explain_validity(g)
                raise InputError(f"{where}: invalid polygon ({reason}); fix the geometry")
            if g.area <= 0:
                raise InputError(f"{where}: polygon has no area")
        out.append(RawArea(area_id, name, float(deg), g, radius))
    return out


def _check_rings(g: BaseGeometry, where: str) -> None:
    """Refuse a ring that crosses itself, saying so in plain words."""
    polys = list(g.geoms) if g.geom_type == "MultiPolygon" else [g]
    for poly in polys:
        for ring in (poly.exterior, *poly.interiors):
            if len(ring.coords) < 4:
                raise InputError(f"{where}: a polygon ring needs at least 4 positions")
            if not ring.is_simple:
                raise InputError(
                    f"{where}: polygon boundary crosses itself (self-intersecting ring); "
                    "fix the geometry (e.g. QGIS 'Fix geometries')"
                )


def parse_base(text: str) -> tuple[float, float]:
    """``"LON,LAT"`` in degrees; a latitude out of range suggests the two are swapped."""
    parts = text.replace(" ", "").split(",")
    if len(parts) != 2:
        raise InputError(f"--base: expected LON,LAT in degrees, got {text!r}")
    try:
        lon, lat = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"--base: expected LON,LAT in degrees, got {text!r}") from None
    _check_position([lon, lat], "--base", order="--base takes LON,LAT")
    return lon, lat


# --- projection -------------------------------------------------------------------------------

#: UTM is used between these latitudes (its definition: 80 S to 84 N); beyond them, and for a site
#: across the antimeridian or wider than a zone, a transverse Mercator centred on the site.
UTM_LATITUDES = (-80.0, 84.0)
#: A site extending more than this beyond its zone's central meridian (degrees of longitude; a
#: zone reaches 3) is projected with the local transverse Mercator instead.
UTM_MAX_OFFSET_DEG = 3.5
#: The largest area a unit circle's radius may describe (``radius_m`` of a Point area), metres:
#: the site radius itself; larger values are typing mistakes.
MAX_POINT_RADIUS_M = MAX_SITE_RADIUS_M


def utm_crs(lon: float, lat: float) -> str:
    """The WGS 84 / UTM zone of ``(lon, lat)`` as ``"EPSG:326zz"`` (north) or ``327zz`` (south).

    Standard 6-degree zones; the Norway and Svalbard exceptions are not applied (the distortion of
    a neighbouring zone over a few kilometres is far below a unit circle). A ``lon`` outside
    [-180, 180] is first wrapped into [-180, 180).
    """
    if not -180.0 <= lon <= 180.0:
        lon = float(wrap_lon(lon))
    zone = min(60, max(1, int(math.floor((lon + 180.0) / 6.0)) + 1))
    return f"EPSG:{(32600 if lat >= 0 else 32700) + zone}"


def wrap_lon(lon: Any, ref: float = 0.0) -> Any:
    """``lon`` (degrees, scalar or array) moved by whole turns into ``[ref - 180, ref + 180)``."""
    return ref + np.mod(np.asarray(lon, dtype=float) - ref + 180.0, 360.0) - 180.0


def circular_mean_lon(lons: Any) -> float:
    """The mean longitude on the circle, ``atan2(mean sin, mean cos)``, in [-180, 180).

    Unlike the plain mean, 179.99 E and 179.99 W average to 180, not to 0.
    """
    rad = np.radians(np.asarray(lons, dtype=float))
    s, c = float(np.sin(rad).mean()), float(np.cos(rad).mean())
    if math.hypot(s, c) < 1e-12:  # spread evenly around the globe: no mean; take the first
        return float(wrap_lon(float(np.asarray(lons, dtype=float).ravel()[0])))
    return float(wrap_lon(math.degrees(math.atan2(s, c))))


def local_tm_crs(lon0: float, lat0: float) -> str:
    """A transverse Mercator on WGS 84 centred on ``(lon0, lat0)``, scale 1 (a PROJ string)."""
    return (
        f"+proj=tmerc +lat_0={lat0:.7f} +lon_0={lon0:.7f} +k=1 +x_0=0 +y_0=0 "
        "+datum=WGS84 +units=m +no_defs"
    )


def choose_crs(lons: Any, lats: Any) -> tuple[str, float]:
    """The projection of a site with vertices at ``lons``, ``lats`` (degrees, base included).

    Returns ``(crs, ref)``: every longitude is to be unwrapped into ``[ref - 180, ref + 180)``
    before projecting (so a polygon across the antimeridian stays the small polygon it is). The
    rule (docs/field.md): the circular mean longitude ``lon0`` and the mean latitude ``lat0``;
    the UTM zone of ``lon0`` when the site lies between 80 S and 84 N, does not cross the
    antimeridian and stays within 3.5 degrees of that zone's central meridian, else a transverse
    Mercator centred on ``(lon0, lat0)``.
    """
    lon0 = circular_mean_lon(lons)
    un = wrap_lon(lons, lon0)
    lat = np.asarray(lats, dtype=float)
    lat0 = float(lat.mean())
    lo, hi = float(un.min()), float(un.max())
    crosses = lo < -180.0 or hi >= 180.0
    crs = utm_crs(lon0, lat0)
    zone = int(crs[-2:])
    centre = -183.0 + 6.0 * zone
    offset = max(abs(lo - centre), abs(hi - centre))
    in_utm = UTM_LATITUDES[0] <= float(lat.min()) and float(lat.max()) <= UTM_LATITUDES[1]
    if crosses or not in_utm or offset > UTM_MAX_OFFSET_DEG:
        crs = local_tm_crs(lon0, lat0)
    return crs, lon0


def unwrap_geometry(geom: BaseGeometry, ref: float) -> BaseGeometry:
    """``geom`` with every longitude moved by whole turns into ``[ref - 180, ref + 180)``."""

    def move(xy: np.ndarray) -> np.ndarray:
        out = np.array(xy, dtype=float)
        out[:, 0] = wrap_lon(out[:, 0], ref)
        return out

    return shapely.transform(geom, move)


def split_antimeridian(geom: BaseGeometry) -> BaseGeometry:
    """A lon/lat geometry whose longitudes may run past 180 (unwrapped) cut at the antimeridian
    and each piece moved back into [-180, 180], as RFC 7946 (section 3.1.9) asks."""
    minx, _, maxx, _ = geom.bounds
    if -180.0 <= minx and maxx <= 180.0:
        return geom
    pieces = []
    for west, east in ((-540.0, -180.0), (-180.0, 180.0), (180.0, 540.0)):
        part = geom.intersection(shapely.box(west, -90.0, east, 90.0))
        if part.is_empty:
            continue
        shift = -360.0 if west >= 180.0 else (360.0 if east <= -180.0 else 0.0)
        pieces.append(shapely.affinity.translate(part, xoff=shift) if shift else part)
    if len(pieces) == 1:
        return pieces[0]
    parts: list[BaseGeometry] = []
    for g in pieces:
        parts.extend(getattr(g, "geoms", [g]))
    kinds = {g.geom_type for g in parts}
    if kinds <= {"Polygon"}:
        return shapely.MultiPolygon(parts)
    if kinds <= {"LineString"}:
        return shapely.MultiLineString(parts)
    return shapely.GeometryCollection(parts)


def project_site(
    raw: Sequence[RawArea],
    base: tuple[float, float],
    circle_radius_m: float,
    name: str = "site",
) -> Site:
    """Project ``raw`` areas and the base, pack unit circles, and check distances and overlaps."""
    verts = [np.asarray([base], dtype=float)] + [shapely.get_coordinates(a.geometry) for a in raw]
    allv = np.concatenate(verts)
    crs, ref = choose_crs(allv[:, 0], allv[:, 1])
    fwd = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    ox, oy = fwd.transform(float(wrap_lon(base[0], ref)), base[1])

    def to_local(xy: np.ndarray) -> np.ndarray:
        e, n = fwd.transform(wrap_lon(xy[:, 0], ref), xy[:, 1])
        return np.column_stack((np.asarray(e) - ox, np.asarray(n) - oy))

    areas: list[FieldArea] = []
    skipped: list[tuple[int, str]] = []
    polys: list[tuple[int, BaseGeometry]] = []
    local_polys: list[BaseGeometry] = []
    for a in raw:
        local = shapely.transform(a.geometry, to_local)
        if not np.isfinite(shapely.get_coordinates(local)).all():
            raise InputError(f"area {a.id}: cannot be projected ({crs})")
        if a.radius_m is not None:
            local = local.buffer(a.radius_m, quad_segs=32)
        else:
            if local.geom_type == "MultiPolygon":  # parts cut at the antimeridian: one shape again
                local = shapely.union_all(list(local.geoms))
            if not local.is_valid:  # the lon/lat rings were valid; their projection must be too
                raise InputError(
                    f"area {a.id}: invalid polygon after projection ({explain_validity(local)}); "
                    "a polygon across the antimeridian must be one ring with continuous "
                    "longitudes or a MultiPolygon cut at 180"
                )
        dist = float(shapely.distance(local, shapely.Point(0.0, 0.0)))
        if dist > MAX_SITE_RADIUS_M:
            raise InputError(
                f"area {a.id}: lies {dist / 1000:.0f} km from the base; check --base and the file "
                "(are longitude and latitude swapped? both are lon,lat)"
            )
        polys.append((a.id, local))
        local_polys.append(local)
    # refuse impossible sizes before any packing (one line; the cap is documented)
    check_size([(a.id, p) for a, p in zip(raw, local_polys, strict=True)], circle_radius_m)
    _check_overlaps(polys)
    for a, local in zip(raw, local_polys, strict=True):
        circles = pack_circles(local, circle_radius_m)
        if circles.shape[0] == 0:
            skipped.append((a.id, f"smaller than one unit circle of radius {circle_radius_m:g} m"))
            rp = local.representative_point()
            c = np.array([rp.x, rp.y])
        else:
            c = seeding_centre(circles)
        areas.append(
            FieldArea(a.id, a.name, a.degradation, local, circles, (float(c[0]), float(c[1])))
        )
    if all(a.capacity == 0 for a in areas):
        raise InputError("no area can hold one unit circle: there is nothing to restore")
    return Site(name, (float(base[0]), float(base[1])), crs, (float(ox), float(oy)),
                tuple(areas), tuple(skipped))  # fmt: skip


def _check_overlaps(polys: Sequence[tuple[int, BaseGeometry]]) -> None:
    tree = shapely.STRtree([p for _, p in polys])
    for i, (id_i, p) in enumerate(polys):
        for j in tree.query(p):
            j = int(j)
            if j <= i:
                continue
            overlap = p.intersection(polys[j][1]).area
            if overlap > _OVERLAP_TOLERANCE_M2:
                raise InputError(
                    f"areas {id_i} and {polys[j][0]} overlap ({overlap:.0f} m2): their common "
                    "part would be sown twice; merge or split them"
                )


def site_name(path: Path) -> str:
    """The site's name from its file name, made a valid instance name (letters, digits, ``.``,
    ``_``, ``-``): ``my site (2).geojson`` -> ``my-site-2``; ``site`` when nothing is left."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "-", path.stem).strip(".-_")[:200]
    return name or "site"


def read_site(path: str | Path, base: tuple[float, float], circle_radius_m: float) -> Site:
    """Read, validate and project a GeoJSON file of degraded areas."""
    p = Path(path)
    text = read_text(p)
    data = loads_strict(text, str(p))
    raw = parse_areas(data, str(p))
    try:
        return project_site(raw, base, circle_radius_m, name=site_name(p))
    except InputError as exc:
        raise InputError(f"{p}: {exc}") from None
