"""P1 finite-element operators on the reference surface, assembled with scikit-fem.

scikit-fem's ``MeshTri`` holds planar triangles only, so a shell's reference
faces, which sit in 3-D, are laid out one by one isometrically in the plane
(:func:`reference_layout`: a disjoint 2-D mesh of ``3 F`` vertices, three per
face, each face with its own side lengths and orientation).  Any P1 form is
assembled there with skfem's basis and quadrature and gathered into the
shell's vertex numbering (:func:`gather`).  Everything is per reference face,
so the operators are exact for the piecewise flat reference surface.

Units: lengths are the mesh's; ``areal_density`` is mass per reference area
(rho * t), so a mass matrix has units of mass.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .errors import MeshError
from .mesh import ShellMesh


class ReferenceLayout(NamedTuple):
    """The reference faces laid out isometrically in the plane.

    ``mesh``: skfem ``MeshTri`` with ``3 F`` vertices; its face ``f`` is the
    shell's face ``f`` (vertices ``3 f, 3 f + 1, 3 f + 2``, positively oriented).
    ``vertex``: (3 F,) int64, the shell vertex of each layout vertex (the
    gather map: ``faces.ravel()``).
    """

    mesh: object
    vertex: np.ndarray


def reference_layout(mesh: ShellMesh) -> ReferenceLayout:
    """Lay every reference face of ``mesh`` out in 2-D with its own edge lengths.

    Face (a, b, c) goes to a = (0, 0), b = (|ab|, 0), c = (ab.ac / |ab|,
    |ab x ac| / |ab|): a rigid motion of the 3-D triangle into the plane, so
    areas, lengths and the P1 basis are those of the reference face.
    """
    from skfem import MeshTri

    X, f = mesh.X, mesh.faces
    e1 = X[f[:, 1]] - X[f[:, 0]]
    e2 = X[f[:, 2]] - X[f[:, 0]]
    l1 = np.linalg.norm(e1, axis=1)
    corners = np.zeros((len(f), 3, 2))
    corners[:, 1, 0] = l1
    corners[:, 2, 0] = np.einsum("ij,ij->i", e1, e2) / l1
    corners[:, 2, 1] = np.linalg.norm(np.cross(e1, e2), axis=1) / l1
    points = np.ascontiguousarray(corners.reshape(-1, 2).T)
    t = np.ascontiguousarray(np.arange(3 * len(f), dtype=np.int64).reshape(-1, 3).T)
    return ReferenceLayout(MeshTri(points, t, validate=False), f.ravel().astype(np.int64))


def gather(layout: ReferenceLayout, matrix, n_vertices: int) -> sp.csr_matrix:
    """Sum a (3F, 3F) matrix assembled on the layout into the (N, N) shell numbering."""
    coo = sp.coo_matrix(matrix)
    v = layout.vertex
    return sp.csr_matrix((coo.data, (v[coo.row], v[coo.col])), shape=(n_vertices, n_vertices))


def _face_field(mesh: ShellMesh, areal_density) -> np.ndarray:
    """``areal_density`` as an (F,) array of finite non-negative numbers."""
    rho = np.asarray(areal_density, dtype=np.float64)
    if rho.ndim == 0:
        rho = np.full(mesh.n_faces, float(rho))
    if rho.shape != (mesh.n_faces,):
        raise MeshError(f"areal_density must be a number or one value per face ({mesh.n_faces},); got shape "
                        f"{rho.shape}")
    if not np.all(np.isfinite(rho)) or np.any(rho < 0):
        raise MeshError("areal_density must be finite and non-negative (mass per reference area)")
    return rho


def scalar_mass_matrix(mesh: ShellMesh, areal_density=1.0, lumped: bool = False) -> sp.csr_matrix:
    """(N, N) P1 mass matrix ``M_ij = int rho phi_i phi_j dA`` on the reference surface.

    ``areal_density``: a number or an (F,) array (mass per area, rho * t, per
    face). ``lumped=True`` returns the row sums on the diagonal (for P1 on a
    triangle: rho * area / 3 to each of its vertices).  Assembled with
    scikit-fem's ``ElementTriP1`` and its degree-2 quadrature, exact for P1.
    """
    from skfem import Basis, BilinearForm, ElementTriP1

    rho = _face_field(mesh, areal_density)
    layout = reference_layout(mesh)
    basis = Basis(layout.mesh, ElementTriP1(), intorder=2)

    @BilinearForm
    def mass(u, v, w):
        return w.rho * u * v

    local = mass.assemble(basis, rho=np.repeat(rho[:, None], basis.X.shape[-1], axis=1))
    M = gather(layout, local, mesh.n_vertices)
    if lumped:
        M = sp.diags(np.asarray(M.sum(axis=1)).ravel(), format="csr")
    return M


def mass_matrix(mesh: ShellMesh, areal_density=1.0, lumped: bool = False) -> sp.csr_matrix:
    """(3N, 3N) mass matrix of the positions, ``M (x) I3`` in vertex-major DOFs ``3 i + c``.

    The kinetic energy of velocities ``v`` (N, 3) is ``0.5 v.ravel() @ M @ v.ravel()``.
    Arguments as :func:`scalar_mass_matrix`.
    """
    return sp.kron(scalar_mass_matrix(mesh, areal_density, lumped), sp.identity(3), format="csr")
