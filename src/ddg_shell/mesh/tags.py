"""Named parts of a mesh (`Tag`): the node, edge and face sets kept in ``ShellMesh.tags``.

A tag is what a gmsh physical group (or a generator's boundary group) names:
a set of vertices, the mesh edges among them that the group holds (a boundary
curve), and the faces it holds (a surface group).  It passes as a node set
wherever one is expected (``np.asarray(tag)`` is its sorted vertex indices),
so ``ds.Clamp(mesh, mesh.tags["root"])`` and ``ds.band_nodes(mesh,
mesh.tags["root"])`` work as they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import MeshError

__all__ = ["Tag", "as_tag"]

@dataclass(frozen=True, eq=False)
class Tag:
    """A named set of mesh vertices with the edges and faces it holds.

    Attributes
    ----------
    nodes : (k,) int64 array
        Sorted vertex indices: the given nodes and every vertex of the edges and faces.
    edges : (m, 2) int64 array
        Vertex pairs of mesh edges (a curve; empty for a point or surface group).
    faces : (f,) int64 array
        Face indices (a surface group; empty otherwise).
    """

    nodes: np.ndarray
    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    faces: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def __array__(self, dtype=None, copy=None):
        return self.nodes if dtype is None else self.nodes.astype(dtype)

    def __len__(self) -> int:
        return len(self.nodes)

    def __repr__(self) -> str:
        return f"Tag({len(self.nodes)} nodes, {len(self.edges)} edges, {len(self.faces)} faces)"

    def renumbered(self, vertex_map: np.ndarray, face_map: np.ndarray | None = None) -> "Tag | None":
        """The tag after a renumbering: ``vertex_map[old] = new`` (-1: dropped), same for faces.

        Edges with a dropped end and dropped faces are removed; the tag is None when nothing is left.
        (The nodes of the edges and faces are added back when a `ShellMesh` takes the tag.)
        """
        nodes = vertex_map[self.nodes]
        edges = vertex_map[self.edges].reshape(-1, 2)
        faces = self.faces if face_map is None else face_map[self.faces]
        edges, faces = edges[(edges >= 0).all(axis=1)], faces[faces >= 0]
        nodes = nodes[nodes >= 0]
        return Tag(np.unique(nodes), edges, np.unique(faces)) if nodes.size + edges.size + faces.size else None


def as_tag(value, faces: np.ndarray, n_vertices: int, name: str) -> Tag:
    """A validated `Tag` from a `Tag` or a node set (indices or an (N,) boolean mask).

    ``faces`` (F, 3) are the mesh's triangles: a tag's faces add their vertices to its nodes.
    """
    if not isinstance(name, str) or not name:
        raise MeshError(f"tag names must be non-empty strings; got {name!r}")
    if not isinstance(value, Tag):
        arr = np.asarray(value)
        if arr.dtype == bool:
            if arr.shape != (n_vertices,):
                raise MeshError(f"tag {name!r}: a boolean mask needs shape ({n_vertices},); got {arr.shape}")
            arr = np.nonzero(arr)[0]
        value = Tag(arr)
    nodes, edges, tag_faces = (np.asarray(a) for a in (value.nodes, value.edges, value.faces))
    for what, arr in (("nodes", nodes), ("edges", edges), ("faces", tag_faces)):
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            raise MeshError(f"tag {name!r}: {what} must be integer indices; got dtype {arr.dtype}")
    nodes, edges, tag_faces = nodes.astype(np.int64).ravel(), edges.astype(np.int64), tag_faces.astype(np.int64).ravel()
    if edges.size and (edges.ndim != 2 or edges.shape[1] != 2):
        raise MeshError(f"tag {name!r}: edges must have shape (m, 2); got {edges.shape}")
    if tag_faces.size and (tag_faces.min() < 0 or tag_faces.max() >= len(faces)):
        raise MeshError(f"tag {name!r}: face indices outside 0..{len(faces) - 1}")
    nodes = np.unique(np.concatenate([nodes, edges.reshape(-1), faces[tag_faces].reshape(-1)]))
    if nodes.size and (nodes[0] < 0 or nodes[-1] >= n_vertices):
        raise MeshError(f"tag {name!r}: vertex indices outside 0..{n_vertices - 1}")
    return Tag(nodes, edges.reshape(-1, 2), np.unique(tag_faces))
