"""Mesh generators for the standard shell geometries, returning `ShellMesh`.

Every generator meshes a *flat chart* (a rectangle or a disc in parameter
coordinates) and maps it to 3D.  The chart coordinates are kept as
``ShellMesh.chart``.  Lengths (``L``, ``b``, ``R``, ``h``) are in the user's
physical units; angles are in radians.

Meshing
-------
* ``structured=False``: gmsh Frontal-Delaunay triangulation of the chart with
  target edge length ``h``.
* ``structured=True``, rectangular charts (strip, tape spring, cylinder,
  cylindrical patch): gmsh transfinite grid, every cell cut by the same
  diagonal (gmsh arrangement ``"Right"``; every interior vertex has valence 6).
  ``structured="alternate"`` alternates the diagonal from cell to cell
  (``"Alternate"``: valence 4 or 8, mirror-symmetric with an even cell
  count).  Warning, measured: the discrete bending of alternating (and
  "crossed", four triangles per cell) grids does not converge to Kirchhoff
  under twist — a clamped square plate under a centre load stays 25-27 %
  too stiff from 16 x 16 to 64 x 64 cells, while single-diagonal grids and
  gmsh meshes converge (-4.5 / -3.0 / -1.7 %, tests/test_mesh_convergence.py);
  the averaged mid-edge normals lock the twisting mode on that pattern.  Use
  "alternate" only where exact mirror symmetry matters more than twist.
  The grid spacing is ``extent / n`` with
  ``n = ceil(extent / h)``, raised where needed so that required vertices (load
  points) fall on grid nodes.
* ``structured=True``, disc charts (disc, spherical cap): a concentric ring
  triangulation built directly (no gmsh): ring ``k`` sits at radius
  ``k * dr`` and holds ``6 k`` equally spaced vertices (for the cap, ``6 k``
  scaled by the circumferential shrinking of the map to the sphere), and
  neighbouring rings are stitched by merging their vertices by angle.

Named boundary groups
---------------------
Every generator returns its boundary curves and special points as
``mesh.tags`` (`ddg_shell.mesh.tags.Tag`: nodes, and the boundary edges of a
curve), named in its docstring, e.g. ``strip(...).tags["root"]`` is the edge
``x = 0``; ``ds.Clamp(mesh, ds.band_nodes(mesh, mesh.tags["root"]))`` clamps
it with the default two-row band.

Orientation
-----------
All chart triangulations are counter-clockwise in the chart; the map to 3D
then fixes the direction of the face normal ``(X[b]-X[a]) x (X[c]-X[a])``,
stated in each generator's docstring.

gmsh is imported lazily and used under a module lock (it is a process-wide
singleton and not thread safe).  If gmsh is not yet initialised it is
initialised quietly and finalized afterwards; if the caller already has a gmsh
session, a temporary model is added and removed, and the session is left open.
"""

from __future__ import annotations

import math
import threading
from contextlib import contextmanager

import numpy as np

from ..errors import MeshError
from .shell_mesh import ShellMesh, locality_order
from .tags import Tag

__all__ = [
    "strip",
    "disc",
    "annulus",
    "graded_cylinder",
    "tape_spring",
    "spherical_cap",
    "cylinder",
    "cylindrical_patch",
    "sector",
    "vertices_near",
]

_GMSH_LOCK = threading.Lock()
_OPTIONS = {"General.Terminal": 0, "Mesh.Algorithm": 6, "Mesh.MeshSizeFromCurvature": 0}  # 6: Frontal-Delaunay
_ARRANGEMENT = {True: "Right", "alternate": "Alternate"}  # gmsh transfinite arrangements
_REL_TOL = 1e-9  # relative tolerance for "point lies on a side / is a vertex"


# ------------------------------------------------------------------ gmsh session
@contextmanager
def _gmsh_session():
    """Yield the ``gmsh`` module with a fresh, quiet model; always clean up."""
    import gmsh

    with _GMSH_LOCK:
        owner = not gmsh.isInitialized()
        if owner:
            try:
                gmsh.initialize(readConfigFiles=False, interruptible=False)
            except TypeError:  # gmsh < 4.11 has no `interruptible`
                gmsh.initialize(readConfigFiles=False)
        saved = {name: gmsh.option.getNumber(name) for name in _OPTIONS}
        current = None if owner else gmsh.model.getCurrent()
        try:
            for name, value in _OPTIONS.items():
                gmsh.option.setNumber(name, value)
            gmsh.model.add("ddg_shell_generator")
            yield gmsh
        finally:
            if owner:
                gmsh.finalize()
            else:  # leave the caller's gmsh session as it was
                gmsh.model.mesh.removeSizeCallback()
                gmsh.model.remove()
                gmsh.model.setCurrent(current)
                for name, value in saved.items():
                    gmsh.option.setNumber(name, value)


def _triangles_from_gmsh(gmsh) -> tuple[np.ndarray, np.ndarray]:
    """Generate the 2D mesh and return compacted chart nodes and triangles.

    Returns ``uv`` (N, 2) and ``tris`` (F, 3) with node ids renumbered to
    0..N-1 (only nodes referenced by a triangle), oriented counter-clockwise.
    """
    gmsh.model.mesh.generate(2)
    tags, coords, _ = gmsh.model.mesh.getNodes()
    coords = coords.reshape(-1, 3)
    _, tri_tags = gmsh.model.mesh.getElementsByType(2)
    if len(tri_tags) == 0:
        raise MeshError("gmsh produced no triangles (is h too large for the domain?)")
    used, tris = np.unique(np.asarray(tri_tags, dtype=np.int64), return_inverse=True)
    order = np.argsort(tags)
    uv = coords[order[np.searchsorted(tags[order], used)], :2]
    return _orient_ccw(uv, tris.reshape(-1, 3))


def _orient_ccw(uv: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flip chart triangles with negative signed area so all are counter-clockwise."""
    a, b, c = (uv[tris[:, k]] for k in range(3))
    signed = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    tris = tris.copy()
    tris[signed < 0] = tris[signed < 0][:, [0, 2, 1]]
    return uv, tris


# ------------------------------------------------------------ rectangle charts
def _grid_count(length: float, h: float, fractions) -> int:
    """Smallest cell count ``n >= ceil(length / h)`` putting every fraction on a node."""
    n0 = max(1, math.ceil(length / h - 1e-9))
    for n in range(n0, 4 * n0 + 8):
        if all(abs(n * f - round(n * f)) < 1e-6 for f in fractions):
            return n
    raise ValueError(
        f"structured grid: cannot place required vertices at fractions {list(fractions)} "
        f"of a side of length {length} with spacing about {h}"
    )


def _rectangle_polygon(box, points, tol):
    """Boundary polygon of the chart rectangle, split at required points on its sides.

    Returns ``(vertices, side, interior)``: the polygon vertices (counter-clockwise,
    starting at the corner (u0, v0)), the side index (0 bottom, 1 right, 2 top,
    3 left) of each polygon edge ``vertices[i] -> vertices[i+1]``, and the
    required points strictly inside the rectangle.
    """
    u0, u1, v0, v1 = box
    corners = np.array([(u0, v0), (u1, v0), (u1, v1), (u0, v1)])
    vertices, side, on_side = [], [], np.zeros(len(points), bool)
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        d = (b - a) / np.linalg.norm(b - a)
        t = (points - a) @ d
        off = np.abs((points - a) @ np.array([-d[1], d[0]]))
        hit = (off < tol) & (t > -tol) & (t < np.linalg.norm(b - a) + tol)
        on_side |= hit
        inner = (t > tol) & (t < np.linalg.norm(b - a) - tol)
        ts = np.sort(t[hit & inner])
        ts = ts[np.diff(ts, prepend=-np.inf) > tol]  # drop repeated points
        new = [a] + [a + ti * d for ti in ts]
        vertices += new
        side += [k] * len(new)
    return np.array(vertices), np.array(side), points[~on_side]


def _mesh_rectangle_chart(box, h, structured, points=None, periodic_u=False, refine=None):
    """Triangulate the chart rectangle ``[u0, u1] x [v0, v1]`` with gmsh.

    Parameters
    ----------
    box : (u0, u1, v0, v1)
        Chart rectangle (physical length units).
    h : float
        Target edge length in the chart.
    structured : bool or "alternate"
        Transfinite grid (single diagonal; alternating with "alternate") instead of Frontal-Delaunay.
    points : (k, 2) array_like, optional
        Chart points that must be mesh vertices (embedded, or split into the
        boundary where they lie on a side; grid nodes when structured).
    periodic_u : bool
        Identify the sides ``u = u0`` and ``u = u1``: their nodes are made to
        coincide in ``v`` and the ``u = u1`` copies are merged into the
        ``u = u0`` ones.
    refine : (h_point, radius), optional
        Local refinement at the required ``points`` (unstructured only): the
        target edge length grows linearly from ``h_point`` at a point to ``h``
        at chart distance ``radius`` from it (both length units).

    Returns
    -------
    uv : (N, 2) chart coordinates, tris : (F, 3) counter-clockwise triangles.
    """
    u0, u1, v0, v1 = box
    tol = _REL_TOL * max(u1 - u0, v1 - v0)
    points = np.zeros((0, 2)) if points is None else np.atleast_2d(np.asarray(points, float))
    outside = (points[:, 0] < u0 - tol) | (points[:, 0] > u1 + tol) | (points[:, 1] < v0 - tol) | (points[:, 1] > v1 + tol)
    if outside.any():
        raise ValueError(f"required vertices {points[outside].tolist()} lie outside the chart {box}")
    if periodic_u:  # mirror seam points so both sides split identically
        left, right = np.abs(points[:, 0] - u0) < tol, np.abs(points[:, 0] - u1) < tol
        points = np.vstack([points, np.column_stack([np.full(right.sum(), u0), points[right, 1]]),
                            np.column_stack([np.full(left.sum(), u1), points[left, 1]])])
    if structured not in (False, True, "alternate"):
        raise ValueError(f"structured must be False, True or 'alternate'; got {structured!r}")
    size = _refined_size(h, points, refine, structured)
    _check_face_count((u1 - u0) * (v1 - v0), h)
    du = dv = h
    if structured:
        nu = _grid_count(u1 - u0, h, (points[:, 0] - u0) / (u1 - u0))
        nv = _grid_count(v1 - v0, h, (points[:, 1] - v0) / (v1 - v0))
        du, dv = (u1 - u0) / nu, (v1 - v0) / nv
    vertices, side, interior = _rectangle_polygon(box, points, tol)
    with _gmsh_session() as gmsh:
        geo = gmsh.model.geo
        ptags = [geo.addPoint(u, v, 0.0, h) for u, v in vertices]
        ltags = [geo.addLine(ptags[i], ptags[(i + 1) % len(ptags)]) for i in range(len(ptags))]
        surf = geo.addPlaneSurface([geo.addCurveLoop(ltags)])
        itags = [geo.addPoint(u, v, 0.0, h) for u, v in interior]
        geo.synchronize()
        for i, (tag, k) in enumerate(zip(ltags, side)):
            seg = np.linalg.norm(vertices[(i + 1) % len(vertices)] - vertices[i])
            if structured:
                gmsh.model.mesh.setTransfiniteCurve(tag, int(round(seg / (du if k % 2 == 0 else dv))) + 1)
            elif periodic_u and k % 2 == 1 and size is None:
                gmsh.model.mesh.setTransfiniteCurve(tag, max(1, math.ceil(seg / h - 1e-9)) + 1)
        if size is not None:
            gmsh.model.mesh.setSizeCallback(lambda dim, tag, x, y, z, lc: size(x, y))
            if periodic_u:  # the u = u1 side's segments copy the u = u0 side's (listed in reverse order)
                left, right = np.asarray(ltags)[side == 3], np.asarray(ltags)[side == 1]
                shift = [1, 0, 0, u1 - u0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
                gmsh.model.mesh.setPeriodic(1, right.tolist(), left[::-1].tolist(), shift)
        if structured:
            corners = [ptags[i] for i in np.nonzero(np.diff(side, prepend=-1))[0]]
            gmsh.model.mesh.setTransfiniteSurface(surf, _ARRANGEMENT[structured], corners)
        elif itags:
            gmsh.model.mesh.embed(0, itags, 2, surf)
        uv, tris = _triangles_from_gmsh(gmsh)
    uv = _snap(uv, box, (du, dv) if structured else None, tol)
    _require_vertices(uv, points, tol)
    if periodic_u:
        uv, tris = _merge_periodic_u(uv, tris, u0, u1, tol)
    return uv, tris


def _refined_size(h, points, refine, structured):
    """Size function ``(u, v) -> edge length`` of ``refine = (h_point, radius)`` at ``points``, or None."""
    if refine is None:
        return None
    h_point, radius = refine
    _check_positive(h_point=h_point, radius=radius)
    if structured:
        raise ValueError("refine is for unstructured meshes (structured=False); a structured grid is uniform")
    if h_point > h or len(points) == 0:
        raise ValueError(f"refine needs required points and h_point <= h; got h_point = {h_point}, h = {h}, "
                         f"{len(points)} points")
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    return lambda u, v: float(min(h, h_point + (h - h_point) * tree.query((u, v))[0] / radius))


def _snap(uv, box, spacing, tol):
    """Remove gmsh round-off: put grid nodes (``spacing = (du, dv)``) and side nodes exactly in place."""
    uv = uv.copy()
    for col, (lo, hi) in enumerate((box[:2], box[2:])):
        c = uv[:, col]
        if spacing is not None:
            c[:] = lo + np.round((c - lo) / spacing[col]) * spacing[col]
        c[np.abs(c - lo) < tol] = lo
        c[np.abs(c - hi) < tol] = hi
    return uv


def _merge_periodic_u(uv, tris, u0, u1, tol):
    """Merge the nodes on ``u = u1`` into the nodes on ``u = u0`` with equal ``v``."""
    left = np.nonzero(np.abs(uv[:, 0] - u0) < tol)[0]
    right = np.nonzero(np.abs(uv[:, 0] - u1) < tol)[0]
    left, right = left[np.argsort(uv[left, 1])], right[np.argsort(uv[right, 1])]
    if len(left) != len(right) or np.abs(uv[left, 1] - uv[right, 1]).max() > tol:
        raise MeshError("periodic seam: the nodes on the two seam sides do not match")
    target = np.arange(len(uv))
    target[right] = left
    keep = np.ones(len(uv), bool)
    keep[right] = False
    renumber = np.cumsum(keep) - 1
    return uv[keep], renumber[target[tris]]


def _require_vertices(uv, points, tol):
    """Raise MeshError unless every required chart point is a mesh vertex."""
    for p in points:
        if np.min(np.linalg.norm(uv - p, axis=1)) > tol:
            raise MeshError(f"required vertex {p.tolist()} is missing from the generated mesh")


# ----------------------------------------------------------------- disc charts
def _mesh_disc_chart(radius, h, structured, shrink=None):
    """Triangulate the chart disc of ``radius`` centred at the origin (a vertex).

    ``shrink(rho)``, optional, is the circumferential length factor of the map
    applied afterwards (radial lengths preserved); the chart size is then
    ``h / sqrt(shrink)`` (unstructured) or ring counts scale with ``shrink``
    (structured) so that mapped edges are about ``h``.

    Returns uv (N, 2) and counter-clockwise tris (F, 3); vertex 0 is the centre
    when structured.
    """
    _check_face_count(math.pi * radius**2, h)
    if structured:
        n = max(1, math.ceil(radius / h - 1e-9))
        k = np.arange(1, n + 1)
        factor = np.ones(n) if shrink is None else shrink(k * radius / n)
        return _concentric_disc(radius, 6 * np.maximum(1, np.round(k * factor)).astype(int))
    with _gmsh_session() as gmsh:
        geo = gmsh.model.geo
        centre = geo.addPoint(0.0, 0.0, 0.0, h)
        rim_size = h if shrink is None else h / math.sqrt(shrink(np.array([radius]))[0])
        rim = [geo.addPoint(radius * math.cos(a), radius * math.sin(a), 0.0, rim_size)
               for a in np.arange(4) * math.pi / 2]
        arcs = [geo.addCircleArc(rim[i], centre, rim[(i + 1) % 4]) for i in range(4)]
        surf = geo.addPlaneSurface([geo.addCurveLoop(arcs)])
        geo.synchronize()
        gmsh.model.mesh.embed(0, [centre], 2, surf)
        if shrink is not None:
            gmsh.model.mesh.setSizeCallback(
                lambda dim, tag, x, y, z, lc: float(h / math.sqrt(shrink(np.array([math.hypot(x, y)]))[0]))
            )
        uv, tris = _triangles_from_gmsh(gmsh)
    _require_vertices(uv, np.zeros((1, 2)), _REL_TOL * radius)
    return uv, tris


def _mesh_annulus_chart(r_in, r_out, h, shrink=None, gap=None):
    """Triangulate the chart annulus ``r_in <= rho <= r_out`` (gmsh), optionally minus a sector.

    ``gap`` (radians, optional): the sector ``|phi| < gap / 2`` is left out (a slit ring, its two lips
    the rays ``phi = +-gap / 2``).  ``shrink`` as in `_mesh_disc_chart`.  Returns uv (N, 2) and
    counter-clockwise tris (F, 3).
    """
    _check_face_count(math.pi * (r_out**2 - r_in**2), h)
    size = (lambda rho: h) if shrink is None else (lambda rho: h / math.sqrt(shrink(np.array([rho]))[0]))
    start, span = (0.0, 2 * math.pi) if gap is None else (gap / 2, 2 * math.pi - gap)
    pieces = max(3, math.ceil(span / (math.pi / 2)))  # gmsh circle arcs must be shorter than pi
    angles = start + span * np.arange(pieces + 1) / pieces
    with _gmsh_session() as gmsh:
        geo = gmsh.model.geo
        centre = geo.addPoint(0.0, 0.0, 0.0, h)

        def circle(radius):
            count = pieces if gap is None else pieces + 1
            pts = [geo.addPoint(radius * math.cos(a), radius * math.sin(a), 0.0, size(radius)) for a in angles[:count]]
            ends = pts + pts[:1] if gap is None else pts
            return pts, [geo.addCircleArc(ends[i], centre, ends[i + 1]) for i in range(pieces)]

        outer, outer_arcs = circle(r_out)
        inner, inner_arcs = circle(r_in)
        if gap is None:
            loops = [geo.addCurveLoop(outer_arcs), geo.addCurveLoop(inner_arcs)]
        else:  # inner arcs backwards, then the lip at phi = start back out
            lips = [geo.addLine(outer[-1], inner[-1]), geo.addLine(inner[0], outer[0])]
            loops = [geo.addCurveLoop(outer_arcs + [lips[0]] + [-a for a in inner_arcs[::-1]] + [lips[1]])]
        geo.addPlaneSurface(loops)
        geo.synchronize()
        if shrink is not None:
            gmsh.model.mesh.setSizeCallback(lambda dim, tag, x, y, z, lc: float(size(math.hypot(x, y))))
        uv, tris = _triangles_from_gmsh(gmsh)
    return uv, tris


def _concentric_disc(radius, counts):
    """Concentric ring triangulation: centre plus rings ``k = 1..n`` of ``counts[k-1]`` vertices.

    Ring ``k`` lies at radius ``k * radius / n``; its vertices start at angle 0.
    Consecutive rings are stitched by merging their vertex angles.
    """
    n = len(counts)
    offsets = np.concatenate([[1], 1 + np.cumsum(counts)])
    uv = [np.zeros((1, 2))]
    for k, m in enumerate(counts, start=1):
        a = 2 * np.pi * np.arange(m) / m
        uv.append(k * radius / n * np.column_stack([np.cos(a), np.sin(a)]))
    m1 = counts[0]
    tris = [np.column_stack([np.zeros(m1, int), 1 + np.arange(m1), 1 + (np.arange(m1) + 1) % m1])]
    for k in range(1, n):
        tris.append(_stitch_rings(offsets[k - 1], counts[k - 1], offsets[k], counts[k]))
    return np.vstack(uv), np.vstack(tris)


def _stitch_rings(ia, ma, ib, mb):
    """Counter-clockwise triangles between an inner ring (ids ia.., ma vertices) and an outer ring.

    Each step advances along the ring whose next vertex has the smaller angle.
    """
    next_angle = np.concatenate([np.arange(1, ma + 1) / ma, np.arange(1, mb + 1) / mb])
    is_outer = np.concatenate([np.zeros(ma, bool), np.ones(mb, bool)])
    order = np.argsort(next_angle, kind="stable")
    is_outer = is_outer[order]
    i = np.cumsum(~is_outer) - ~is_outer  # inner steps taken before this one
    j = np.cumsum(is_outer) - is_outer
    a, a1 = ia + i % ma, ia + (i + 1) % ma
    b, b1 = ib + j % mb, ib + (j + 1) % mb
    return np.where(is_outer[:, None], np.column_stack([a, b, b1]), np.column_stack([a, b, a1]))


# ----------------------------------------------------------------- validation
def _check_positive(**values):
    for name, v in values.items():
        if not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive finite number; got {v!r}")


def _check_h(h, limit, what):
    _check_positive(h=h)
    if h > limit * (1 + 1e-12):
        raise ValueError(f"h = {h} is larger than the {what} ({limit:g}); choose h <= {limit:g}")


#: most triangles a generator makes (1M-face meshes use ~3 GiB for the Hessian; see README Performance)
MAX_FACES = 2_000_000


def _check_face_count(area, h):
    """Refuse, before meshing, a chart of ``area`` whose equilateral faces of edge ``h`` would exceed MAX_FACES."""
    estimate = area / (math.sqrt(3.0) / 4.0 * h * h)
    if estimate > MAX_FACES:
        raise MeshError(f"h = {h:g} would make about {estimate:.2g} triangles (more than MAX_FACES = "
                        f"{MAX_FACES:.0e}); choose h >= {math.sqrt(area / (math.sqrt(3.0) / 4.0 * MAX_FACES)):.3g}")


def _check_angle(name, value, upper, upper_text):
    _check_positive(**{name: value})
    if value >= upper:
        raise ValueError(f"{name} must lie in (0, {upper_text}) radians; got {value}")


def _shell(X, tris, chart, tags=None):
    """The ShellMesh in a memory-friendly numbering (see ``locality_order``), with its named groups.

    ``tags``: ``{name: (mask, straight)}`` with ``mask`` an (N,) boolean array over the vertices of
    ``tris``; the tag gets those nodes and the boundary edges with both ends in the mask (and, when
    ``straight``, the edge's midpoint too: a side of a rectangle chart, where an edge joining two of
    its corners across another side must not count).
    """
    perm, order = locality_order(len(X), tris)
    inverse = np.empty(len(X), dtype=np.int64)
    inverse[perm] = np.arange(len(X))
    tris = np.asarray(tris)
    boundary = _boundary_edges(tris)
    named = {}
    for name, (mask, straight) in (tags or {}).items():
        edges = boundary[mask[boundary].all(axis=1)]
        if straight and len(edges):
            edges = edges[straight(edges)]
        named[name] = Tag(inverse[np.nonzero(mask)[0]], inverse[edges].reshape(-1, 2))
    chart = None if chart is None else np.asarray(chart)[perm]
    return ShellMesh(np.asarray(X)[perm], inverse[tris][order], chart=chart, check=True, tags=named)


def _mean_edge_length(uv: np.ndarray, tris: np.ndarray) -> float:
    """Mean length of the unique edges of ``tris`` (as ``ShellMesh.mean_edge_length``)."""
    edges = np.unique(np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1), axis=0)
    return float(np.linalg.norm(uv[edges[:, 1]] - uv[edges[:, 0]], axis=1).mean())


def _boundary_edges(tris: np.ndarray) -> np.ndarray:
    """(B, 2) vertex pairs of the edges of ``tris`` that belong to one triangle only."""
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    return unique[count == 1]


def _side_tags(uv, sides: dict, tol: float) -> dict:
    """Tags of chart-rectangle sides: ``{name: [(column, value), ...]}`` (vertices with ``uv[:, column] == value``)."""
    tags = {}
    for name, lines in sides.items():
        on = [np.abs(uv[:, col] - value) < tol for col, value in lines]
        mask = np.any(on, axis=0)

        def straight(edges, on=on):  # both ends on one and the same side
            return np.any([line[edges].all(axis=1) for line in on], axis=0)

        tags[name] = (mask, straight)
    return tags


def _point_tags(uv, points: dict, tol: float) -> dict:
    """Tags of single chart points: ``{name: (k, 2) points}``."""
    return {name: (np.any([np.linalg.norm(uv - p, axis=1) < tol for p in np.atleast_2d(pts)], axis=0), None)
            for name, pts in points.items()}


def _ray_tags(uv, rays: dict, tol: float) -> dict:
    """Tags of chart rays from the origin: ``{name: angle}`` (vertices at distance < tol from the ray)."""
    tags = {}
    for name, angle in rays.items():
        d = np.array([math.cos(angle), math.sin(angle)])
        tags[name] = ((np.abs(uv @ np.array([-d[1], d[0]])) < tol) & (uv @ d > 0), None)
    return tags


def _circle_tags(uv, circles: dict, tol: float) -> dict:
    """Tags of chart circles about the origin: ``{name: radius}``."""
    rho = np.hypot(uv[:, 0], uv[:, 1])
    return {name: (np.abs(rho - radius) < tol, None) for name, radius in circles.items()}


# ----------------------------------------------------------------- generators
#: distance of a two-row band clamp's effective clamp line from the edge it clamps, in row spacings
#: (measured by benchmarks/clamp_line.py; see ddg_shell.band_nodes)
CLAMP_LINE_ROWS = 1.5


def strip(L: float, b: float, h: float, structured: bool | str = False, clamp_band: str | None = None) -> ShellMesh:
    """Flat rectangular strip ``x in [0, L]``, ``y in [-b/2, b/2]``, ``z = 0``.

    Parameters: ``L`` length, ``b`` width, ``h`` target edge length (length
    units).  Normals point to +z; ``chart = (x, y)``.  Tags: ``"root"``
    (``x = 0``), ``"tip"`` (``x = L``), ``"sides"`` (``y = +-b/2``).

    ``clamp_band="root"`` (or ``"both"``: root and tip) adds a clamp band
    *outside* the strip, so that the physical edge is the clamp line: the mesh
    then reaches ``x = -d`` (and ``L + d``) with ``d = 1.5`` row spacings, the
    measured position of a two-row band's clamp line (``ds.band_nodes``,
    ``CLAMP_LINE_ROWS``), and tag ``"root_band"`` (``"tip_band"``) holds the
    band's nodes: the three outermost grid rows (structured), or the vertices
    within two mean edge lengths of the outer edge (gmsh; ``band_nodes``'s
    default); ``ds.Clamp(mesh, mesh.tags["root_band"])`` then clamps the strip
    at ``x = 0``.  The row spacing is the grid step (structured, spaced
    so that ``x = L`` is a grid line) or ``sqrt(3)/2 h`` (gmsh: the height of
    an equilateral triangle of edge ``h``).  Tag ``"root"`` is then absent (``x = 0``
    is not a mesh line on a structured grid).
    """
    _check_positive(L=L, b=b)
    _check_h(h, min(L, b), "strip's smaller side")
    if clamp_band not in (None, "root", "both"):
        raise ValueError(f"clamp_band must be None, 'root' or 'both'; got {clamp_band!r}")
    ends = {None: 0, "root": 1, "both": 2}[clamp_band]
    row = math.sqrt(3.0) / 2.0 * h
    if structured and ends:  # n cells of spacing s over L + ends * 1.5 s
        n = max(1, math.ceil(L / h - 1e-9)) + math.ceil(ends * CLAMP_LINE_ROWS)
        row = L / (n - ends * CLAMP_LINE_ROWS)
        h = row
    d = CLAMP_LINE_ROWS * row
    box = (-d if ends else 0.0, L + d if ends == 2 else L, -b / 2, b / 2)
    uv, tris = _mesh_rectangle_chart(box, h, structured)
    tol = _REL_TOL * max(L, b)
    tags = _side_tags(uv, {"sides": [(1, -b / 2), (1, b / 2)]} | ({} if ends else {"root": [(0, 0.0)]})
                      | ({} if ends == 2 else {"tip": [(0, L)]}), tol)
    width = 2.0 * (row if structured else _mean_edge_length(uv, tris)) + tol  # three grid rows; band_nodes' default
    for name, edge, sign in (("root_band", box[0], 1), ("tip_band", box[1], -1))[:ends]:
        tags[name] = (sign * (uv[:, 0] - edge) <= width, None)
    return _shell(np.column_stack([uv, np.zeros(len(uv))]), tris, uv, tags)


def disc(R: float, h: float, structured: bool = False) -> ShellMesh:
    """Flat disc of radius ``R`` centred at the origin in the plane ``z = 0``.

    The centre (0, 0, 0) is a mesh vertex.  ``structured=True`` gives the
    concentric ring triangulation (module docstring).  Normals point to +z;
    ``chart = (x, y)``.
    """
    _check_positive(R=R)
    _check_h(h, R, "disc radius")
    uv, tris = _mesh_disc_chart(R, h, structured)
    tags = _circle_tags(uv, {"rim": R}, 1e-7 * R) | _point_tags(uv, {"centre": (0.0, 0.0)}, 1e-7 * R)
    return _shell(np.column_stack([uv, np.zeros(len(uv))]), tris, uv, tags)


def sector(R: float, angle: float, h: float) -> ShellMesh:
    """Flat circular sector ``0 <= phi <= angle``, ``r <= R``, in ``z = 0`` (gmsh): a quarter disc for ``angle = pi/2``.

    The centre (0, 0, 0) is a vertex; ``0 < angle < 2 pi`` (radians).  The two
    straight sides are the rays ``phi = 0`` (tag ``"start"``, exactly on
    ``y = 0``) and ``phi = angle`` (tag ``"end"``; exactly on ``x = 0`` for
    ``angle = pi/2``), the arc is ``"rim"``, the centre ``"centre"``: the
    quarter model of a disc with symmetry planes on its sides.  Normals point
    to +z; ``chart = (x, y)``.
    """
    _check_positive(R=R)
    _check_angle("angle", angle, 2 * math.pi, "2 pi")
    _check_h(h, R, "sector radius")
    _check_face_count(angle / 2 * R**2, h)
    pieces = max(1, math.ceil(angle / (math.pi / 2) - 1e-12))  # gmsh circle arcs must be shorter than pi
    directions = [(math.cos(a), math.sin(a)) for a in angle * np.arange(pieces + 1) / pieces]
    directions = [tuple(0.0 if abs(c) < 1e-15 else c for c in d) for d in directions]  # cos(pi/2) = 0 exactly
    with _gmsh_session() as gmsh:
        geo = gmsh.model.geo
        centre = geo.addPoint(0.0, 0.0, 0.0, h)
        rim = [geo.addPoint(R * c, R * s, 0.0, h) for c, s in directions]
        arcs = [geo.addCircleArc(rim[i], centre, rim[i + 1]) for i in range(pieces)]
        sides = [geo.addLine(centre, rim[0])] + arcs + [geo.addLine(rim[-1], centre)]
        geo.addPlaneSurface([geo.addCurveLoop(sides)])
        geo.synchronize()
        uv, tris = _triangles_from_gmsh(gmsh)
    tol = 1e-7 * R
    tags = (_circle_tags(uv, {"rim": R}, tol) | _ray_tags(uv, {"start": 0.0, "end": angle}, tol)
            | _point_tags(uv, {"centre": (0.0, 0.0)}, tol))
    return _shell(np.column_stack([uv, np.zeros(len(uv))]), tris, uv, tags)


def annulus(R_in: float, R_out: float, h: float, slit: float | None = None) -> ShellMesh:
    """Flat annulus ``R_in <= r <= R_out`` about the origin in ``z = 0`` (gmsh), optionally slit.

    ``slit`` (radians, ``0 < slit < 2 pi``, optional) leaves out the sector
    ``|phi| < slit / 2``: a ring cut open, whose two lips are the rays
    ``phi = slit / 2`` (tag ``"slit_start"``) and ``phi = -slit / 2``
    (``"slit_end"``); a narrow slit (e.g. ``h / R_out``) makes a split ring
    without coincident vertices.  Tags: ``"inner"`` (``r = R_in``),
    ``"outer"`` (``r = R_out``), plus the lips.  Normals point to +z;
    ``chart = (x, y)``.
    """
    _check_positive(R_in=R_in, R_out=R_out)
    if R_in >= R_out:
        raise ValueError(f"R_in must be smaller than R_out; got R_in = {R_in}, R_out = {R_out}")
    _check_h(h, R_out - R_in, "annulus's width R_out - R_in")
    if slit is not None:
        _check_angle("slit", slit, 2 * math.pi, "2 pi")
    uv, tris = _mesh_annulus_chart(R_in, R_out, h, gap=slit)
    tol = 1e-7 * R_out
    tags = _circle_tags(uv, {"inner": R_in, "outer": R_out}, tol)
    if slit is not None:
        tags |= _ray_tags(uv, {"slit_start": slit / 2, "slit_end": -slit / 2}, tol)
    return _shell(np.column_stack([uv, np.zeros(len(uv))]), tris, uv, tags)


def tape_spring(L: float, R: float, alpha: float, h: float, structured: bool | str = False) -> ShellMesh:
    """Open tape spring: a circular-arc cross-section swept along x.

    ``x in [-L/2, L/2]``; the cross-section is an arc of radius ``R`` subtending
    ``alpha`` (radians, ``0 < alpha < 2 pi``).  The flat chart ``(x, s)`` with arc
    length ``s in [-R alpha/2, R alpha/2]`` is meshed and mapped isometrically to
    ``y = R sin(s/R)``, ``z = R cos(alpha/2) - R cos(s/R)``: the rims lie at
    ``z = 0`` and the trough bottom (s = 0) at ``z = -R (1 - cos(alpha/2))``.

    Normals are ``(0, -sin(s/R), cos(s/R))``: +z at the trough bottom, i.e. on
    the concave side, towards the arc's centre of curvature.  ``chart = (x, s)``.
    Tags: ``"end_minus"`` (``x = -L/2``), ``"end_plus"`` (``x = L/2``),
    ``"rims"`` (``s = +-R alpha / 2``).
    """
    _check_positive(L=L, R=R)
    _check_angle("alpha", alpha, 2 * math.pi, "2 pi")
    _check_h(h, min(L, R * alpha), "tape's length or arc width")
    uv, tris = _mesh_rectangle_chart((-L / 2, L / 2, -R * alpha / 2, R * alpha / 2), h, structured)
    s = uv[:, 1] / R
    X = np.column_stack([uv[:, 0], R * np.sin(s), R * math.cos(alpha / 2) - R * np.cos(s)])
    tags = _side_tags(uv, {"end_minus": [(0, -L / 2)], "end_plus": [(0, L / 2)],
                           "rims": [(1, -R * alpha / 2), (1, R * alpha / 2)]}, _REL_TOL * max(L, R * alpha))
    return _shell(X, tris, uv, tags)


def spherical_cap(R: float, theta: float, h: float, structured: bool = False,
                  hole: float | None = None) -> ShellMesh:
    """Spherical cap of radius ``R`` and polar half-angle ``theta`` (``0 < theta < pi``).

    The sphere's centre is at ``(0, 0, -R cos(theta))``: the rim circle lies in
    ``z = 0`` and the apex, a mesh vertex, at ``(0, 0, R (1 - cos theta))``.
    A disc of radius ``R theta`` in geodesic polar coordinates,
    ``chart = (rho cos phi, rho sin phi)`` with ``rho = R * polar angle``, is
    meshed (chart sizes corrected for the map's circumferential shrinking so
    edges on the sphere are about ``h``) and mapped onto the sphere.  Normals
    point outward, away from the sphere's centre.  Tags: ``"rim"`` and
    ``"apex"``.

    ``hole`` (radians, ``0 < hole < theta``, optional): a polar hole, the cap
    without the polar angles below ``hole`` (gmsh only); its edge is tag
    ``"hole"`` (no ``"apex"``).
    """
    _check_positive(R=R)
    _check_angle("theta", theta, math.pi, "pi")
    _check_h(h, R * theta, "cap's geodesic radius R*theta")
    shrink = lambda rho: np.sinc(rho / R / np.pi)  # noqa: E731  circumferential length factor of the map
    tol = 1e-7 * R * theta
    if hole is None:
        uv, tris = _mesh_disc_chart(R * theta, h, structured, shrink=shrink)
        tags = _point_tags(uv, {"apex": (0.0, 0.0)}, tol)
    else:
        _check_angle("hole", hole, theta, "theta")
        _check_h(h, R * (theta - hole), "cap's geodesic width R (theta - hole)")
        if structured:
            raise ValueError("spherical_cap: a hole needs structured=False (gmsh)")
        uv, tris = _mesh_annulus_chart(R * hole, R * theta, h, shrink=shrink)
        tags = _circle_tags(uv, {"hole": R * hole}, tol)
    rho = np.hypot(uv[:, 0], uv[:, 1])
    t, phi = rho / R, np.arctan2(uv[:, 1], uv[:, 0])
    X = R * np.column_stack([np.sin(t) * np.cos(phi), np.sin(t) * np.sin(phi), np.cos(t) - math.cos(theta)])
    return _shell(X, tris, uv, tags | _circle_tags(uv, {"rim": R * theta}, tol))


_AXIS_SHIFT = {"y": 0, "z": 1, "x": 2}


def cylinder(R: float, L: float, h: float, axis: str = "y", structured: bool | str = False,
             refine: tuple[float, float] | None = None) -> ShellMesh:
    """Closed cylinder (periodic around, open at both ends) of radius ``R`` and length ``L``.

    For ``axis="y"``: ``y in [0, L]``, ``x = R sin(phi)``, ``z = R cos(phi)``.
    ``axis="z"`` / ``"x"`` cyclically permute the coordinates (a rotation, so
    orientation is kept): ``"z"`` gives ``(x, y, z) = (R cos phi, R sin phi, s)``,
    ``"x"`` gives ``(s, R cos phi, R sin phi)`` with ``s in [0, L]`` the axial
    coordinate.  The chart rectangle ``(R phi, s)`` is meshed with its
    ``phi = 0`` and ``phi = 2 pi`` sides identified and merged, so there are no
    duplicate vertices; ``chart = (R phi, s)`` with ``phi in [0, 2 pi)`` is
    therefore cut at the seam ``phi = 0`` (faces across the seam have chart
    coordinates that jump by ``2 pi R``).  The load points at ``phi = 0`` and
    ``phi = pi``, mid-length (``(0, L/2, +R)`` and ``(0, L/2, -R)`` for axis
    y), are mesh vertices.  Normals point outward.  Needs ``h <= min(L, 2 pi R / 3)``.
    ``refine = (h_point, radius)`` (unstructured only) refines around the two
    load points: target edge ``h_point`` there, growing linearly to ``h`` at
    distance ``radius`` (length units, measured in the chart).  Tags:
    ``"end_0"`` (``s = 0``), ``"end_L"`` (``s = L``), ``"loads"`` (the two load points).
    """
    return _closed_cylinder(R, L, h, axis, structured, {"loads": [(0.0, L / 2), (math.pi * R, L / 2)]}, refine)


def graded_cylinder(R: float, L: float, h: float, h_point: float, radius: float, point=None,
                    axis: str = "y") -> ShellMesh:
    """Closed cylinder as `cylinder`, graded toward one point (gmsh).

    The target edge length is ``h_point`` at ``point`` (chart coordinates
    ``(R phi, s)``, ``0 <= R phi < 2 pi R``, ``0 <= s <= L``; default
    ``(0, L / 2)``, mid-length on the ``phi = 0`` line), growing linearly to ``h``
    at chart distance ``radius`` from it (length units), e.g. for a point
    load; the point is a mesh vertex.  Tags: ``"end_0"``, ``"end_L"``,
    ``"point"``.  Normals point outward.
    """
    point = (0.0, L / 2) if point is None else tuple(float(c) for c in point)
    return _closed_cylinder(R, L, h, axis, False, {"point": [point]}, (h_point, radius))


def _closed_cylinder(R, L, h, axis, structured, points: dict, refine) -> ShellMesh:
    """The periodic cylinder of `cylinder` with the named chart ``points`` as vertices (and ``refine`` there)."""
    _check_positive(R=R, L=L)
    if axis not in _AXIS_SHIFT:
        raise ValueError(f"axis must be 'x', 'y' or 'z'; got {axis!r}")
    _check_h(h, min(L, 2 * math.pi * R / 3), "cylinder's length or a third of its circumference")
    required = np.vstack([np.atleast_2d(p) for p in points.values()])
    uv, tris = _mesh_rectangle_chart((0.0, 2 * math.pi * R, 0.0, L), h, structured, required, periodic_u=True,
                                     refine=refine)
    tol = _REL_TOL * max(L, 2 * math.pi * R)
    tags = _side_tags(uv, {"end_0": [(1, 0.0)], "end_L": [(1, L)]}, tol) | _point_tags(uv, points, tol)
    X = _cylinder_map(uv, R)
    return _shell(np.roll(X, _AXIS_SHIFT[axis], axis=1), tris, uv, tags)


def cylindrical_patch(R: float, angle: float, L: float, h: float, structured: bool | str = False,
                      points=None, refine: tuple[float, float] | None = None) -> ShellMesh:
    """Open cylindrical panel: axis y, ``phi in [-angle/2, angle/2]``, ``y in [0, L]``.

    ``x = R sin(phi)``, ``z = R cos(phi)`` (the panel's crown is at +z),
    ``0 < angle < 2 pi``.  ``chart = (R phi, y)``.  Normals point outward.
    ``points`` (k, 2), optional: chart points ``(R phi, y)`` that must be
    vertices; ``refine = (h_point, radius)`` (unstructured only) refines
    around them as in ``cylinder``.  Tags: ``"end_0"`` (``y = 0``),
    ``"end_L"`` (``y = L``), ``"sides"`` (``phi = +-angle / 2``).
    """
    _check_positive(R=R, L=L)
    _check_angle("angle", angle, 2 * math.pi, "2 pi")
    _check_h(h, min(L, R * angle), "panel's length or arc width")
    uv, tris = _mesh_rectangle_chart((-R * angle / 2, R * angle / 2, 0.0, L), h, structured, points, refine=refine)
    tags = _side_tags(uv, {"end_0": [(1, 0.0)], "end_L": [(1, L)],
                           "sides": [(0, -R * angle / 2), (0, R * angle / 2)]}, _REL_TOL * max(L, R * angle))
    return _shell(_cylinder_map(uv, R), tris, uv, tags)


def _cylinder_map(uv, R):
    """Chart (R phi, y) -> (R sin phi, y, R cos phi); counter-clockwise charts get outward normals."""
    phi = uv[:, 0] / R
    return np.column_stack([R * np.sin(phi), uv[:, 1], R * np.cos(phi)])


# -------------------------------------------------------------------- helpers
def vertices_near(mesh: ShellMesh, points, tol: float | None = None):
    """Index of the reference vertex nearest to each point.

    Parameters
    ----------
    mesh : ShellMesh
    points : (3,) or (k, 3) array_like
        Query positions (length units).
    tol : float, optional
        If given, raise MeshError when a nearest vertex is farther than ``tol``.

    Returns
    -------
    int for a single (3,) point, else (k,) int64 array.
    """
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64)
    single = p.ndim == 1
    p = np.atleast_2d(p)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (3,) or (k, 3); got {np.shape(points)}")
    dist, idx = cKDTree(mesh.X).query(p)
    if tol is not None:
        far = dist > tol
        if far.any():
            detail = ", ".join(f"{q.tolist()} (nearest vertex at distance {d:.3g})" for q, d in zip(p[far], dist[far]))
            raise MeshError(f"no mesh vertex within tol={tol:g} of: {detail}")
    idx = idx.astype(np.int64)
    return int(idx[0]) if single else idx
