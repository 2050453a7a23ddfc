"""`ShellMesh`: reference positions, oriented faces and the topology the energy needs.

Conventions
-----------
* ``X``: (N, 3) float64 reference positions (user units, e.g. mm).
* ``faces``: (F, 3) int64 vertex indices, consistently oriented (every interior
  edge is traversed in opposite directions by its two faces).  The face normal
  is ``(X[b] - X[a]) x (X[c] - X[a])`` normalized.
* Local edge ``i`` of a face is the edge opposite its local vertex ``i``.
* ``opposite_vertex[f, i]``: the vertex of the neighbouring face across edge
  ``i`` that is not on that edge, or -1 on a boundary edge.
* ``adjacent_face[f, i]``: the face across edge ``i``, or -1.
* ``chart``: optional (N, 2) flat parameter coordinates of the generator (used
  later for mass and filter operators); ``None`` when the mesh has none.
* ``tags``: named node / edge / face sets (`ddg_shell.mesh.tags.Tag`): gmsh
  physical groups read by ``read_mesh``, a generator's boundary groups; a tag
  passes as a node set (``Clamp(mesh, mesh.tags["root"])``).

The edge topology comes from scikit-fem's ``MeshTri`` (``t2f``, ``f2t``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import MeshError
from .tags import as_tag


class MeshQualityWarning(UserWarning):
    """The mesh is usable but something in it costs accuracy or connectivity."""


#: smallest interior angle (degrees) below which a face is reported as a sliver
SLIVER_ANGLE_DEG = 5.0
# Faces with a relative area 2A / l_max^2 below this are refused: the metric's determinant loses
# eps / relative^2 of its digits.  Measured on one needle face (E = 1, nu = 0.3): a rigid rotation's
# round-off stretching energy is 4e-11 / 7e-8 / 1.5e-3 / 18 times the energy of a 1 % stretch at
# relative areas 5e-5 / 5e-6 / 5e-7 / 5e-8.
MIN_RELATIVE_AREA = 5e-6

# skfem's t2f rows are the edges (t0,t1), (t1,t2), (t0,t2); the edge opposite
# local vertex i is therefore t2f row _T2F_ROW_OPPOSITE[i].
_T2F_ROW_OPPOSITE = np.array([1, 2, 0])


def locality_order(n_vertices: int, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A memory-friendly numbering: (vertex permutation, face order).

    Vertices in reverse Cuthill-McKee order of the edge graph, faces sorted by
    their smallest new vertex index, so that consecutive faces touch nearby
    rows of the Hessian (measured: the Hessian assembly is ~30 % faster than
    in gmsh's numbering at 200k faces).  ``X_new = X[perm]``,
    ``faces_new = inverse[faces][order]`` with ``inverse[perm] = arange(N)``.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    f = np.asarray(faces)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    graph = sp.csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_vertices, n_vertices))
    perm = reverse_cuthill_mckee((graph + graph.T).tocsr(), symmetric_mode=True).astype(np.int64)
    inverse = np.empty(n_vertices, dtype=np.int64)
    inverse[perm] = np.arange(n_vertices)
    order = np.argsort(inverse[f].min(axis=1), kind="stable")
    return perm, order


@dataclass(eq=False)
class ShellMesh:
    """Triangle mesh of a shell midsurface with the topology of the bending stencil.

    Parameters
    ----------
    X : (N, 3) array_like
        Reference vertex positions. 2D input (N, 2) is lifted to z = 0.
    faces : (F, 3) array_like of int
        Triangles, consistently oriented.
    chart : (N, 2) array_like, optional
        Flat parameter coordinates of each vertex.
    check : bool
        Validate the mesh (finite positions, indices in range, no degenerate
        face, manifold and consistently oriented edges). Default True.
    tags : dict of str -> Tag or node set, optional
        Named parts (see `ddg_shell.mesh.tags`); node sets (indices or an (N,)
        mask) become tags without edges or faces.
    """

    X: np.ndarray
    faces: np.ndarray
    chart: np.ndarray | None = None
    check: bool = True
    tags: dict = field(default_factory=dict)
    opposite_vertex: np.ndarray = field(init=False, repr=False)
    adjacent_face: np.ndarray = field(init=False, repr=False)
    edges: np.ndarray = field(init=False, repr=False)
    face_edges: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        try:
            X = np.asarray(self.X, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise MeshError(f"X must be an (N, 3) array of numbers: {err}") from None
        if X.ndim != 2 or X.shape[1] not in (2, 3):
            raise MeshError(f"X must have shape (N, 3) (or (N, 2)); got {X.shape}")
        if X.shape[1] == 2:
            X = np.column_stack([X, np.zeros(len(X))])
        faces = np.asarray(self.faces)
        if faces.size == 0:
            raise MeshError(f"the mesh has no faces (faces of shape {faces.shape}): a shell needs triangles")
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise MeshError(f"faces must have shape (F, 3); got {faces.shape}")
        if not np.issubdtype(faces.dtype, np.integer):
            if not np.issubdtype(faces.dtype, np.floating) or not np.all(np.mod(faces, 1) == 0):
                raise MeshError("faces must hold integer vertex indices")
        faces = faces.astype(np.int64)
        self.X = np.ascontiguousarray(X)
        self.faces = np.ascontiguousarray(faces)
        if self.chart is not None:
            chart = np.asarray(self.chart, dtype=np.float64)
            if chart.shape != (len(X), 2):
                raise MeshError(f"chart must have shape ({len(X)}, 2); got {chart.shape}")
            self.chart = chart
        if self.check:
            self._validate_geometry()
        if not isinstance(self.tags, dict):
            raise MeshError(f"tags must be a dict of name -> node set; got {type(self.tags).__name__}")
        self.tags = {name: as_tag(value, faces, len(X), name) for name, value in self.tags.items()}
        self._build_topology()
        if self.check:
            self._warn_quality()

    # ------------------------------------------------------------------ sizes
    @property
    def n_vertices(self) -> int:
        return len(self.X)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def n_dofs(self) -> int:
        return 3 * len(self.X)

    # --------------------------------------------------------------- geometry
    def face_normals(self, x: np.ndarray | None = None, unit: bool = True) -> np.ndarray:
        """(F, 3) face normals of positions ``x`` (default: the reference)."""
        x = self.X if x is None else x
        a, b, c = (x[self.faces[:, k]] for k in range(3))
        n = np.cross(b - a, c - a)
        if unit:
            n /= np.linalg.norm(n, axis=1, keepdims=True)
        return n

    def face_areas(self, x: np.ndarray | None = None) -> np.ndarray:
        """(F,) triangle areas of positions ``x`` (default: the reference)."""
        return 0.5 * np.linalg.norm(self.face_normals(x, unit=False), axis=1)

    def edge_lengths(self) -> np.ndarray:
        """(E,) reference lengths of the unique edges."""
        return np.linalg.norm(self.X[self.edges[:, 1]] - self.X[self.edges[:, 0]], axis=1)

    def mean_edge_length(self) -> float:
        return float(self.edge_lengths().mean())

    @property
    def boundary_edges(self) -> np.ndarray:
        """(B, 2) vertex pairs of edges with a single adjacent face."""
        f, i = np.nonzero(self.adjacent_face < 0)
        j, k = (i + 1) % 3, (i + 2) % 3
        return np.column_stack([self.faces[f, j], self.faces[f, k]])

    @property
    def boundary_vertices(self) -> np.ndarray:
        """Sorted indices of vertices on the boundary."""
        return np.unique(self.boundary_edges)

    # ------------------------------------------------------------- validation
    def _validate_geometry(self):
        X, faces = self.X, self.faces
        bad = np.nonzero(~np.isfinite(X).all(axis=1))[0]
        if bad.size:
            raise MeshError(f"vertex positions are not finite at vertices {bad[:10].tolist()}")
        if faces.size and (faces.min() < 0 or faces.max() >= len(X)):
            f = np.nonzero((faces < 0).any(1) | (faces >= len(X)).any(1))[0]
            raise MeshError(f"faces {f[:10].tolist()} index vertices outside 0..{len(X) - 1}")
        repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 0] == faces[:, 2])
        if repeated.any():
            raise MeshError(f"faces {np.nonzero(repeated)[0][:10].tolist()} repeat a vertex")
        area = self.face_areas()
        longest = np.max([np.linalg.norm(X[faces[:, (i + 1) % 3]] - X[faces[:, i]], axis=1) for i in range(3)], axis=0)
        relative = 2.0 * area / np.maximum(longest, np.finfo(float).tiny) ** 2
        degenerate = ~(relative >= MIN_RELATIVE_AREA)
        if degenerate.any():
            bad = np.nonzero(degenerate)[0]
            raise MeshError(f"faces {bad[:10].tolist()} have zero area or nearly (relative area 2A/l_max^2 down to "
                            f"{relative[bad].min():.1e} < {MIN_RELATIVE_AREA:g}): below what the stretching energy "
                            "resolves in double precision; remove or repair them")

    def min_angles(self) -> np.ndarray:
        """(F,) smallest interior angle of each reference face, in degrees."""
        X, f = self.X, self.faces
        angles = []
        for i in range(3):
            u = X[f[:, (i + 1) % 3]] - X[f[:, i]]
            v = X[f[:, (i + 2) % 3]] - X[f[:, i]]
            cos = np.einsum("ij,ij->i", u, v) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
            angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
        return np.min(angles, axis=0)

    def unreferenced_vertices(self) -> np.ndarray:
        """Indices of vertices used by no face (they carry no stiffness)."""
        used = np.zeros(self.n_vertices, dtype=bool)
        used[self.faces.ravel()] = True
        return np.nonzero(~used)[0]

    def duplicate_vertices(self, tol: float = 1e-10) -> np.ndarray:
        """(k, 2) pairs of distinct vertices closer than ``tol`` times the mesh size (a crack in the mesh)."""
        from scipy.spatial import cKDTree

        size = float(np.max(np.ptp(self.X, axis=0))) if self.n_vertices else 1.0
        pairs = cKDTree(self.X).query_pairs(tol * size, output_type="ndarray")
        return pairs.reshape(-1, 2)

    def _warn_quality(self):
        unused = self.unreferenced_vertices()
        if unused.size:
            warnings.warn(f"vertices {unused[:10].tolist()} ({unused.size} in all) belong to no face and carry no "
                          "stiffness; remove them with mesh.without_unreferenced()", MeshQualityWarning, stacklevel=3)
        duplicates = self.duplicate_vertices()
        if duplicates.size:
            warnings.warn(f"vertex pairs {duplicates[:5].tolist()} ({len(duplicates)} in all) coincide: the mesh is "
                          "cut there; merge them with mesh.merge_duplicate_vertices()", MeshQualityWarning,
                          stacklevel=3)
        angle = self.min_angles()
        slivers = np.nonzero(angle < SLIVER_ANGLE_DEG)[0]
        if slivers.size:
            warnings.warn(f"faces {slivers[:10].tolist()} ({slivers.size} in all) are slivers (smallest angle "
                          f"{angle.min():.2g} deg < {SLIVER_ANGLE_DEG} deg): curvature there is inaccurate",
                          MeshQualityWarning, stacklevel=3)

    # ---------------------------------------------------------------- repairs
    def without_unreferenced(self, check: bool | None = None) -> "ShellMesh":
        """A copy without vertices that belong to no face (indices compacted)."""
        keep = np.zeros(self.n_vertices, dtype=bool)
        keep[self.faces.ravel()] = True
        new_index = np.where(keep, np.cumsum(keep) - 1, -1)
        chart = None if self.chart is None else self.chart[keep]
        return ShellMesh(self.X[keep], new_index[self.faces], chart=chart, check=self.check if check is None else check,
                         tags=self._renumbered_tags(new_index))

    def merge_duplicate_vertices(self, tol: float = 1e-10) -> "ShellMesh":
        """A copy with coincident vertices (closer than ``tol`` x size) merged; collapsed faces are dropped."""
        target = np.arange(self.n_vertices)
        for a, b in np.sort(self.duplicate_vertices(tol), axis=1):
            target[target == target[b]] = target[a]
        faces = target[self.faces]
        ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
        face_map = np.where(ok, np.cumsum(ok) - 1, -1)
        loose = ShellMesh(self.X, faces[ok], chart=self.chart, check=False,
                          tags=self._renumbered_tags(target, face_map))
        return loose.without_unreferenced(check=self.check)

    def _renumbered_tags(self, vertex_map: np.ndarray, face_map: np.ndarray | None = None) -> dict:
        """The tags under ``vertex_map[old] = new`` (and ``face_map``); tags left empty are dropped."""
        renumbered = {name: tag.renumbered(vertex_map, face_map) for name, tag in self.tags.items()}
        return {name: tag for name, tag in renumbered.items() if tag is not None}

    def _build_topology(self):
        from skfem import MeshTri

        faces = self.faces
        F = len(faces)
        # Directed half-edges opposite each local vertex: (j, k) = (i+1, i+2).
        tail = faces[:, [1, 2, 0]]
        head = faces[:, [2, 0, 1]]
        if self.check:
            key = np.sort(np.stack([tail, head], -1).reshape(-1, 2), axis=1)
            uniq, inv, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
            if (count > 2).any():
                e = uniq[count > 2][:5]
                raise MeshError(f"non-manifold edges (shared by more than two faces): {e.tolist()}")
            half_edges = np.stack([tail, head], -1).reshape(-1, 2)
            directed, dinv, dcount = np.unique(half_edges, axis=0, return_inverse=True, return_counts=True)
            if (dcount > 1).any():
                e = directed[dcount > 1][:5]
                culprits = np.unique(np.nonzero(dcount[dinv.ravel()] > 1)[0] // 3)[:10]
                raise MeshError(
                    "inconsistently oriented faces: edges traversed twice in the same direction "
                    f"{e.tolist()} by faces {culprits.tolist()} (flip faces so neighbours traverse shared edges "
                    "oppositely)"
                )
        m = MeshTri(np.zeros((2, self.n_vertices)), faces.T.copy(), sort_t=False, validate=False)
        t2f = m.t2f[_T2F_ROW_OPPOSITE].T  # (F, 3): facet opposite local vertex i
        f2t = m.f2t  # (2, nfacets)
        own = np.arange(F)[:, None]
        across = np.where(f2t[0][t2f] == own, f2t[1][t2f], f2t[0][t2f])
        self.adjacent_face = np.ascontiguousarray(across.astype(np.int64))
        self.face_edges = np.ascontiguousarray(t2f.astype(np.int64))
        self.edges = np.ascontiguousarray(m.facets.T.astype(np.int64))
        opp = np.full((F, 3), -1, dtype=np.int64)
        f_in, i_in = np.nonzero(across >= 0)
        g = across[f_in, i_in]
        # The neighbour's vertex not on the shared edge.
        edge_a = faces[f_in, (i_in + 1) % 3]
        edge_b = faces[f_in, (i_in + 2) % 3]
        nb = faces[g]
        not_on_edge = (nb != edge_a[:, None]) & (nb != edge_b[:, None])
        opp[f_in, i_in] = nb[not_on_edge]
        self.opposite_vertex = opp

    # ----------------------------------------------------------------- output
    def with_positions(self, X: np.ndarray) -> "ShellMesh":
        """A mesh with the same faces, chart and tags and new reference positions."""
        return ShellMesh(X, self.faces, chart=self.chart, check=self.check, tags=self.tags)

    def to_meshio(self, x: np.ndarray | None = None, point_data: dict | None = None,
                  cell_data: dict | None = None):
        """A ``meshio.Mesh`` of the configuration ``x`` (N, 3) (default ``X``): one triangle block.

        Point field ``displacement`` = x - X; ``point_data`` / ``cell_data`` are extra per-vertex / per-face
        fields (name -> (N, ...) / (F, ...) array; trailing dimensions flattened).
        """
        import meshio

        from .io import _fields

        x = self.X if x is None else np.asarray(x, dtype=np.float64)
        if x.shape != self.X.shape:
            raise ValueError(f"x must have shape {self.X.shape} (the mesh's vertices); got {x.shape}")
        points = {"displacement": x - self.X}
        for name, value in _fields(point_data, self.n_vertices, "point", "vertex").items():
            if name in points:
                raise ValueError(f"point field name {name!r} is reserved (it is added automatically)")
            points[name] = value
        cells = {name: [v] for name, v in _fields(cell_data, self.n_faces, "cell", "face").items()}
        return meshio.Mesh(x, [("triangle", self.faces)], point_data=points, cell_data=cells)

    def to_pyvista(self, x: np.ndarray | None = None, point_data: dict | None = None,
                   cell_data: dict | None = None):
        """A ``pyvista.UnstructuredGrid`` of ``to_meshio(x, point_data, cell_data)`` (extra ``[viz]``)."""
        from ..errors import optional_import

        pyvista = optional_import("pyvista", "viz", "ShellMesh.to_pyvista")
        return pyvista.from_meshio(self.to_meshio(x, point_data, cell_data))

    def __repr__(self):
        chart = "" if self.chart is None else ", with chart"
        tags = f", tags {sorted(self.tags)}" if self.tags else ""
        return f"ShellMesh({self.n_vertices} vertices, {self.n_faces} faces{chart}{tags})"
