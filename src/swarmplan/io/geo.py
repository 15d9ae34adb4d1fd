"""Coordinate reference systems: the automatic local plane and cached transforms.

Planning runs in metres on a local plane (x east, y north). A scenario that gives
its points in another CRS (``"crs": "EPSG:4326"``, or anything pyproj knows) is
projected onto a transverse Mercator centred on the scenario's own area.

Why transverse Mercator centred on the area: it is conformal, so headings and turn
radii keep their shape, and its scale error grows with the square of the distance
from the central meridian (about 5e-6 at 20 km, i.e. 5 mm per km), far below what
a path planner resolves. An azimuthal equidistant projection keeps distances from
the centre only and distorts angles away from it; a UTM zone may put the area near
a zone edge (scale error up to 1e-3) and gives seven-digit coordinates.
"""

from __future__ import annotations

import math
import warnings
from functools import lru_cache

import numpy as np
import pyproj
from pyproj.exceptions import CRSError

from swarmplan.errors import ScenarioError, ScenarioWarning, brief

#: The CRS of every geographic output (GeoJSON, QGC, ``path_lonlat``): WGS84 lon/lat.
WGS84 = "EPSG:4326"


def parse_crs(crs: str, field: str = "crs") -> pyproj.CRS:
    """Parse a CRS string, or raise ScenarioError naming ``field``.

    Only CRSs whose first two axes are a horizontal position are accepted: geographic
    (lon/lat) and projected (easting/northing), alone or as the horizontal part of a
    compound CRS.  Geocentric (x, y, z from the Earth's centre), vertical (heights
    only) and engineering CRSs are refused: their first two coordinates are not a
    point on a map.

    Parameters
    ----------
    crs : str
        Anything ``pyproj.CRS.from_user_input`` accepts ("EPSG:4326", a PROJ
        string, WKT).
    field : str
        Field name used in the error message.
    """
    if not isinstance(crs, str) or not crs.strip():  # before the cache: a dict or a list cannot be its key
        raise ScenarioError(f"{field}: must be a CRS string such as 'EPSG:4326', got {brief(crs)}")
    return _parsed_crs(crs, field)


@lru_cache(maxsize=64)
def _parsed_crs(crs: str, field: str) -> pyproj.CRS:
    """:func:`parse_crs` of a string (parsing a CRS takes milliseconds: cached)."""
    try:
        parsed = pyproj.CRS.from_user_input(crs)
    except CRSError:
        raise ScenarioError(f"{field}: unknown CRS {brief(crs)}") from None
    if not (parsed.is_geographic or parsed.is_projected):
        kind = parsed.type_name.lower().replace(" crs", "")
        article = "an" if kind[:1] in "aeiou" else "a"
        raise ScenarioError(f"{field}: {brief(crs)} is {article} {kind} CRS; give a geographic (lon/lat) or "
                            f"projected (metres) CRS such as 'EPSG:4326'")
    return parsed


def check_geo(geo: dict) -> None:
    """Refuse a ``geo`` block (of a resolved scenario or a plan) whose CRSs are unusable.

    Raises
    ------
    ScenarioError
        ``geo.local_crs`` missing, or ``geo.crs``/``geo.local_crs`` not a horizontal CRS.
    """
    if "local_crs" not in geo:
        raise ScenarioError("geo.local_crs: is required (the local plane's CRS)")
    for key in ("crs", "local_crs"):
        if key in geo:
            parse_crs(geo[key], f"geo.{key}")


def check_degrees(lonlat, crs: str, field: str) -> None:
    """Refuse longitudes outside [-180, 180] or latitudes outside [-90, 90].

    Parameters
    ----------
    lonlat : array_like, shape (n, 2)
        Points in ``crs`` (x, y order: lon, lat).
    crs : str
        Their CRS; nothing is checked unless it is geographic in degrees.
    field : str
        Field name used in the error message.
    """
    parsed = parse_crs(crs)
    if not parsed.is_geographic or parsed.axis_info[0].unit_name != "degree":
        return
    pts = np.asarray(lonlat, dtype=float).reshape(-1, 2)
    for k, (limit, what) in enumerate(((180.0, "longitude"), (90.0, "latitude"))):
        bad = np.flatnonzero(~(np.abs(pts[:, k]) <= limit))
        if bad.size:
            where = f"{field}[{bad[0]}]" if pts.shape[0] > 1 else field
            swapped = k == 1 and abs(pts[bad[0], 0]) <= 90.0  # [lat, lon] given: the usual slip
            hint = "; longitude and latitude look swapped" if swapped else ""
            raise ScenarioError(f"{where}: {what} {pts[bad[0], k]:g} is outside [-{limit:g}, {limit:g}] "
                                f"(the points are in {brief(crs)}, lon first{hint})")


@lru_cache(maxsize=64)
def transformer(src: str, dst: str) -> pyproj.Transformer:
    """Cached pyproj transformer with x/y = lon/lat (or east/north) order.

    ``always_xy`` makes EPSG:4326 take (lon, lat), whatever the CRS's axis order.
    """
    return pyproj.Transformer.from_crs(parse_crs(src), parse_crs(dst), always_xy=True)


def transform_xy(xy, src: str, dst: str) -> np.ndarray:
    """Transform points between two CRSs.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Points in ``src`` (x, y order; lon, lat for geographic CRSs).
    src, dst : str
        CRS strings.

    Returns
    -------
    ndarray, shape (n, 2)
        Points in ``dst``.
    """
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    if src == dst or pts.size == 0:
        return pts.copy()
    x, y = transformer(src, dst).transform(pts[:, 0], pts[:, 1])
    out = np.column_stack([x, y])
    if not np.all(np.isfinite(out)):
        raise ScenarioError(f"crs: points fall outside the area of use of {brief(src)} -> {brief(dst)}")
    return out


#: How far a side drawn straight in lon/lat may stray from its chord on the local plane
#: (metres) before points are put in between (:func:`follow_edges`).  Autopilots enforce
#: a polygon fence and fly a leg as straight in lon/lat (ArduPilot on its north-east offsets,
#: PX4's fence on the degrees), and GeoJSON draws a line so: on the plane such a side bows
#: from its chord by about ``L**2 tan(lat) / 8R`` (4.6 m for an 18 km side at 35 degrees,
#: 340 m for 100 km at 60).  Half of the export's round-trip allowance (1 cm).
EDGE_TOLERANCE_M = 0.005


def follow_edges(xy, other, local_crs: str, other_crs: str, *, straight: str, closed: bool,
                 tol: float = EDGE_TOLERANCE_M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Put points in a polyline's sides so that they are straight in both CRSs within ``tol``.

    Each side from one vertex to the next is straight in one of the two CRSs
    (``straight``); it is split into pieces until, in the other, the straight piece
    between its ends strays from it by at most ``tol`` metres (measured on the local
    plane, at the piece's middle, where the bow between two such lines is largest).

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        The vertices on the local plane, metres.
    other : array_like, shape (n, 2)
        The same vertices in ``other_crs`` (lon/lat, or another projected CRS).
    local_crs, other_crs : str
    straight : {"local", "other"}
        Where the sides are straight: ``"other"`` for a fence given in lon/lat (the
        plane's polygon must follow its sides), ``"local"`` for a checked route or fence
        written out in lon/lat (the lon/lat polyline must follow its chords).
    closed : bool
        A ring: the side from the last vertex back to the first is split too.
    tol : float
        Metres.

    Returns
    -------
    xy, other : ndarray, shape (m, 2)
        The vertices with the points put in, in both CRSs (the given vertices among them).
    at : ndarray, shape (m,)
        Where each lies on the given polyline: vertex ``i`` is ``i``, a point a fraction
        ``u`` along the side from vertex ``i`` is ``i + u`` (to interpolate times).
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    other = np.asarray(other, dtype=float).reshape(-1, 2)
    at = np.arange(len(xy), dtype=float)
    if len(xy) < 2 or local_crs == other_crs:
        return xy.copy(), other.copy(), at
    if closed:
        xy, other, at = np.vstack([xy, xy[:1]]), np.vstack([other, other[:1]]), np.append(at, len(xy))
    lonlat = parse_crs(other_crs).is_geographic  # longitudes: a side across the antimeridian is short

    def toward(k):  # (m, 2) each side's step in the other CRS, from vertex k to k + 1
        d = other[k + 1] - other[k]
        if lonlat:
            d[:, 0] = (d[:, 0] + 180.0) % 360.0 - 180.0
        return d

    def wrapped(pts):
        if lonlat:
            pts[:, 0] = (pts[:, 0] + 180.0) % 360.0 - 180.0
        return pts

    for _ in range(8):  # a bow falls as the square of the piece: one split nearly always does
        k = np.arange(len(xy) - 1)
        mid = transform_xy(wrapped(other[:-1] + 0.5 * toward(k)), other_crs, local_crs)
        # how far the other CRS's straight side strays across the plane's chord at its middle
        chord = xy[1:] - xy[:-1]
        span = np.hypot(*chord.T)
        rel = mid - xy[:-1]
        across = np.abs(chord[:, 0] * rel[:, 1] - chord[:, 1] * rel[:, 0]) / np.where(span > 0, span, 1.0)
        bow = np.where(span > 0, across, np.hypot(*rel.T))
        pieces = np.where(bow > tol, np.ceil(np.sqrt(bow / tol)), 1.0).astype(int)
        if (pieces == 1).all():
            break
        u = np.concatenate([np.arange(n) / n for n in pieces])  # each side's own 0, 1/n, ...
        side = np.repeat(np.arange(len(pieces)), pieces)
        new_at = at[side] + u * (at[side + 1] - at[side])
        if straight == "other":
            new_other = wrapped(other[side] + u[:, None] * toward(side))
            inner = u > 0
            new_xy = xy[side].copy()
            new_xy[inner] = transform_xy(new_other[inner], other_crs, local_crs)
        else:
            new_xy = xy[side] + u[:, None] * (xy[side + 1] - xy[side])
            inner = u > 0
            new_other = other[side].copy()
            new_other[inner] = transform_xy(new_xy[inner], local_crs, other_crs)
        xy, other, at = (np.vstack([new_xy, xy[-1:]]), np.vstack([new_other, other[-1:]]),
                         np.append(new_at, at[-1]))
    if closed:
        xy, other, at = xy[:-1], other[:-1], at[:-1]
    return xy, other, at


def lonlat_step_deg(max_abs_lat: float, tol: float = EDGE_TOLERANCE_M) -> float:
    """The longest lon/lat side (degrees) whose bow on a local plane stays within ``tol``
    metres up to latitude ``max_abs_lat``: ``sqrt(8 R tol / tan(lat))`` over a degree of
    latitude (a degree of longitude is shorter: the step is safe along either), at most
    0.01 degree (the plane's own curvature of a side far from its centre: 1 mm at 300 km).
    For densifying many rings at once (a chart's), where :func:`follow_edges` per side is slow."""
    t = math.tan(math.radians(min(abs(float(max_abs_lat)), 89.0)))
    metres = math.sqrt(8.0 * 6_371_000.0 * tol / max(t, 1e-3))
    return min(metres / 111_320.0, 0.01)


#: Degrees within which a vertex on the lon/lat line of its neighbours is left out of a
#: written ring (:func:`lonlat_ring`): the points :func:`follow_edges` put into a lon/lat
#: fence's sides (1e-9 degree: 0.1 mm).
COLLINEAR_DEG = 1e-9


def lonlat_ring(xy, geo: dict, *, follow: bool = True, merge: bool = True,
                tol: float = EDGE_TOLERANCE_M) -> np.ndarray:
    """A ring on the local plane written in lon/lat, where each side is read straight.

    Vertices that lie on the lon/lat line of their neighbours (within
    :data:`COLLINEAR_DEG`: the points put into the sides of a fence given in lon/lat)
    are left out, so a fence drawn in lon/lat is written with the vertices it was given.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        The ring, local metres, not closed.
    geo : dict
        The ``geo`` block (``local_crs``).
    follow : bool
        Put points in where a side's lon/lat line would stray from its chord on the
        plane by more than ``tol`` metres (:func:`follow_edges`), so the ring is read as
        the plane's; without, its vertices only (an autopilot's fence storage is small:
        :func:`read_ring` says where it then lies).
    merge : bool
        Leave out the vertices on their neighbours' lon/lat line (False: a drawing for a
        viewer that may not draw sides straight in lon/lat, such as KML's).

    Returns
    -------
    ndarray, shape (m, 2)
        Lon/lat, not closed.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    local = _geo_local_crs(geo)
    lonlat = transform_xy(xy, local, WGS84)
    if follow:
        _, lonlat, _ = follow_edges(xy, lonlat, local, WGS84, straight="local", closed=True, tol=tol)
    while merge and len(lonlat) > 3:  # drop the vertices on their neighbours' line
        prev, nxt = np.roll(lonlat, 1, axis=0), np.roll(lonlat, -1, axis=0)
        d, e = nxt - prev, lonlat - prev
        span = np.hypot(*d.T)
        off = np.abs(d[:, 0] * e[:, 1] - d[:, 1] * e[:, 0]) / np.where(span > 0, span, 1.0)
        inside = ((e * d).sum(axis=1) > 0) & ((e * d).sum(axis=1) < span ** 2)  # between them, not past
        line = (off <= COLLINEAR_DEG) & inside & (span > 0)
        # never two neighbours at once (each is judged with both neighbours kept): every
        # other one of a run of them, so a side's points go in a few passes
        idx = np.arange(len(line))
        run = idx - np.maximum.accumulate(np.where(line, -1, idx)) - 1
        drop = line & (run % 2 == 0)
        if drop[0] and drop[-1]:
            drop[-1] = False
        if not drop.any():
            break
        lonlat = lonlat[~drop]
    return lonlat


def read_ring(lonlat, geo: dict, *, closed: bool = True, tol: float = EDGE_TOLERANCE_M) -> np.ndarray:
    """Where a lon/lat ring (an exported fence) or polyline (``closed=False``: a mission's
    legs) lies on the local plane as an autopilot enforces or flies it, each side straight
    in lon/lat: (m, 2) metres, the sides' bows followed within ``tol`` (:func:`follow_edges`)."""
    lonlat = np.asarray(lonlat, dtype=float).reshape(-1, 2)
    local = _geo_local_crs(geo)
    return follow_edges(transform_xy(lonlat, WGS84, local), lonlat, local, WGS84, straight="other", closed=closed,
                        tol=tol)[0]


def local_plane(lon0: float, lat0: float) -> str:
    """PROJ string of the transverse Mercator plane centred on (lon0, lat0), metres.

    The centre is rounded to 1e-6 degree so the string is short and stable.
    """
    return (
        f"+proj=tmerc +lat_0={lat0:.6f} +lon_0={lon0:.6f} +k=1 +x_0=0 +y_0=0 "
        "+datum=WGS84 +units=m +no_defs +type=crs"
    )


def choose_local_plane(points, crs: str) -> str:
    """Pick the local plane for points given in ``crs``: centred on their bounding box.

    Parameters
    ----------
    points : array_like, shape (n, 2)
        Representative points of the scenario (fence vertices, starts, finishes).
    crs : str
        CRS of ``points``.

    Returns
    -------
    str
        PROJ string (see :func:`local_plane`).
    """
    lonlat = transform_xy(points, crs, WGS84)
    if lonlat.size == 0:
        raise ScenarioError("crs: the scenario has no points to centre the local plane on")
    lon_lo, lat_lo = lonlat.min(axis=0)
    lon_hi, lat_hi = lonlat.max(axis=0)
    if lon_hi - lon_lo > 180.0:
        raise ScenarioError("crs: scenarios that cross the antimeridian are not supported")
    plane = local_plane(0.5 * (lon_lo + lon_hi), 0.5 * (lat_lo + lat_hi))
    _check_scale(plane, lonlat)
    return plane


#: The local plane's largest scale error over a scenario's points that is accepted silently,
#: and the largest accepted at all: distances on the plane are up to this fraction longer
#: than on the ground at the scenario's edges (a transverse Mercator grows as x^2 / 2R^2:
#: 0.1 % at 285 km from the centre, 1 % at 900 km).
SCALE_WARN = 1e-3
SCALE_MAX = 1e-2


def _check_scale(plane: str, lonlat: np.ndarray) -> None:
    """Warn, or refuse, a scenario so wide that its plane's distances are off on the ground."""
    k = np.asarray(pyproj.Proj(plane).get_factors(lonlat[:, 0], lonlat[:, 1]).meridional_scale, dtype=float)
    error = float(np.nanmax(np.abs(k - 1.0))) if k.size else 0.0
    if error > SCALE_MAX:
        raise ScenarioError(f"crs: the scenario spreads so far that its local plane's distances are up to "
                            f"{100 * error:.1f} % off the ground's at its edges (at most {100 * SCALE_MAX:g} %): "
                            "separations and ranges would be checked wrongly; split it, or give it a projected crs")
    if error > SCALE_WARN:
        warnings.warn(f"crs: the scenario spreads so far that its local plane's distances are up to "
                      f"{100 * error:.2f} % longer than the ground's at its edges; separations and link ranges "
                      "are checked on the plane", ScenarioWarning, stacklevel=3)


def _geo_local_crs(geo: dict) -> str:
    try:
        return geo["local_crs"]
    except (TypeError, KeyError):
        raise ScenarioError("geo.local_crs: missing (the scenario has no geographic reference)") from None


def to_geographic(xy, geo: dict) -> np.ndarray:
    """Local-plane metres to WGS84 lon/lat.

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Local coordinates, metres (x east, y north).
    geo : dict
        The ``"geo"`` block of a resolved scenario or plan (needs ``local_crs``).

    Returns
    -------
    ndarray, shape (n, 2)
        Longitude, latitude in degrees (EPSG:4326, lon first).
    """
    return transform_xy(xy, _geo_local_crs(geo), WGS84)


def from_geographic(lonlat, geo: dict) -> np.ndarray:
    """WGS84 lon/lat to local-plane metres; the inverse of :func:`to_geographic`.

    Parameters
    ----------
    lonlat : array_like, shape (n, 2)
        Longitude, latitude in degrees.
    geo : dict
        The ``"geo"`` block (needs ``local_crs``).

    Returns
    -------
    ndarray, shape (n, 2)
        Local coordinates, metres.
    """
    return transform_xy(lonlat, WGS84, _geo_local_crs(geo))


def add_lonlat(plan, geo: dict) -> None:
    """Add the WGS84 paths to a plan made from a geographic scenario (in place).

    Sets ``path_lonlat`` and ``flown_path_lonlat`` (lists of [lon, lat], degrees)
    on every entry of ``plan.platforms``, after its other keys so the plan file
    keeps its field order.  Lives here, not in :mod:`swarmplan.plan`, so that
    planning a local-metre scenario never imports pyproj.

    Parameters
    ----------
    plan : swarmplan.Plan
        Its platforms need ``path`` and ``flown_path`` (local metres, shape (n, 2)).
    geo : dict
        The scenario's ``geo`` block (needs ``local_crs``).
    """
    for entry in plan.platforms:
        entry["path_lonlat"] = to_geographic(np.asarray(entry["path"]), geo).tolist()
        entry["flown_path_lonlat"] = to_geographic(np.asarray(entry["flown_path"]), geo).tolist()


def point_formatter(geo: dict):
    """``(x, y) local metres -> str`` in the scenario's own CRS, for messages.

    A geographic CRS gives ``lon 174.12345, lat -35.12345`` (5 decimals: about a metre);
    a projected one its own easting/northing to 0.1 m.
    """
    crs = geo["crs"]
    geographic = parse_crs(crs).is_geographic

    def fmt(xy) -> str:
        try:
            x, y = transform_xy([xy], geo["local_crs"], crs)[0]
        except ScenarioError:
            return f"({xy[0]:g}, {xy[1]:g}) m in the local plane"
        return f"(lon {x:.5f}, lat {y:.5f})" if geographic else f"({x:.1f}, {y:.1f} in {crs})"

    return fmt
