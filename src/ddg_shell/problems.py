"""Canonical set-ups of the thesis (spec section 2.4), shared by the demo, tests, validation and benchmarks.

Each builder returns a ``Problem``: the mesh, the total energy, the
constraints, and what to measure against which reference.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import mesh as meshes
from .constraints import Clamp, band_nodes, rotation_matrix
from .forms import Form, NodalLoad, ShellEnergy
from .materials import Material
from .mesh.shell_mesh import ShellMesh
from .solvers.newton import SolveResult, solve


@dataclass
class Problem:
    """A mesh, its forms and constraints, and the reference value of the measured quantity."""

    name: str
    mesh: ShellMesh
    shell: ShellEnergy
    forms: Form
    constraints: list
    reference: float
    measure_nodes: np.ndarray
    info: dict = field(default_factory=dict)

    def solve(self, **options) -> SolveResult:
        return solve(self.forms, self.constraints, **options)


def _beam_inertia(b: float, t: float) -> float:
    """Second moment of area ``I = b t^3 / 12`` of a rectangular section (length^4)."""
    return b * t**3 / 12.0


def _strip_with_root_band(h, L, b, band_width, structured):
    """Strip mesh, its band width, and the clamped root-band nodes (``x <= w_band``)."""
    mesh = meshes.strip(L, b, h, structured=structured)
    w_band = 2.0 * mesh.mean_edge_length() if band_width is None else float(band_width)
    root = band_nodes(mesh, lambda X: np.isclose(X[:, 0], 0.0), width=w_band)
    return mesh, w_band, root


def cantilever(h: float = 0.25, *, L: float = 10.0, b: float = 1.0, t: float = 0.1, E: float = 1.2e6,
               nu: float = 0.0, P: float = 0.1, band_width: float | None = None,
               structured: bool = False) -> Problem:
    """Cantilever strip under a distributed tip force (spec 2.4, Table 2.2).

    The root band (nodes within ``band_width`` of x = 0, default two mean edge
    lengths) is clamped; the total force ``P`` in -z is spread evenly over the
    tip nodes (x = L).  Reference: ``w = P L_eff^3 / (3 E I)`` with
    ``L_eff = L - band_width`` and ``I = b t^3 / 12``.
    """
    mesh, w_band, root = _strip_with_root_band(h, L, b, band_width, structured)
    tip = np.nonzero(np.isclose(mesh.X[:, 0], L))[0]
    material = Material(E, nu, t)
    shell = ShellEnergy(mesh, material)
    L_eff = L - w_band
    reference = P * L_eff**3 / (3.0 * E * _beam_inertia(b, t))
    forms = shell + NodalLoad.total(mesh, tip, (0.0, 0.0, -P))
    return Problem("cantilever", mesh, shell, forms, [Clamp(mesh, root)], reference, tip,
                   info=dict(L=L, b=b, t=t, E=E, nu=nu, P=P, w_band=w_band, L_eff=L_eff, root=root))


def beam_patch_positions(X: np.ndarray, *, L_eff: float, w_band: float, P: float, EI: float) -> np.ndarray:
    """Nodal positions of the small-deflection tip-loaded cantilever (spec eq. 2.12).

    With ``x_rel = x - w_band`` (clamp line at ``x = w_band``)::

        w(x_rel) = -P x_rel^2 (3 L_eff - x_rel) / (6 EI)
        u(x_rel) = -1/2 int_0^x_rel (dw/dx')^2 dx'        (von Karman axial shortening)

    Nodes with ``x_rel < 0`` (the clamped band) stay at their reference position.

    Parameters
    ----------
    X : (N, 3) reference positions of a flat strip along x (length units).
    L_eff : free length ``L - w_band``; w_band : band width; P : tip force; EI : bending stiffness.

    Returns
    -------
    (N, 3) positions ``X + (u, 0, w)``.
    """
    s = np.clip(X[:, 0] - w_band, 0.0, None)
    c = P / (2.0 * EI)  # dw/dx = -c s (2 L_eff - s)
    w = -P * s**2 * (3.0 * L_eff - s) / (6.0 * EI)
    # int_0^s c^2 x^2 (2 L - x)^2 dx = c^2 (4 L^2 s^3 / 3 - L s^4 + s^5 / 5)
    u = -0.5 * c**2 * (4.0 * L_eff**2 * s**3 / 3.0 - L_eff * s**4 + s**5 / 5.0)
    x = X.copy()
    x[:, 0] += u
    x[:, 2] += w
    return x


def patch_test(h: float = 0.25, *, L: float = 10.0, b: float = 1.0, t: float = 0.1, E: float = 1.2e6,
               nu: float = 0.0, P: float = 0.1, band_width: float | None = None,
               structured: bool = False) -> Problem:
    """Patch test on the cantilever strip (spec 2.4, Table 2.1): energy of imposed beam positions.

    Same strip, material and root band as ``cantilever``.  ``info["positions"]``
    holds the positions of ``beam_patch_positions``; the measured quantity is
    the shell energy there, the reference the beam's strain energy
    ``W_ana = P^2 L_eff^3 / (6 E I)`` (energy units).  ``forms`` is the shell
    energy alone (no load), ``measure_nodes`` the tip nodes.
    """
    mesh, w_band, root = _strip_with_root_band(h, L, b, band_width, structured)
    tip = np.nonzero(np.isclose(mesh.X[:, 0], L))[0]
    shell = ShellEnergy(mesh, Material(E, nu, t))
    L_eff = L - w_band
    EI = E * _beam_inertia(b, t)
    x = beam_patch_positions(mesh.X, L_eff=L_eff, w_band=w_band, P=P, EI=EI)
    reference = P**2 * L_eff**3 / (6.0 * EI)
    return Problem("patch_test", mesh, shell, shell, [Clamp(mesh, root)], reference, tip,
                   info=dict(L=L, b=b, t=t, E=E, nu=nu, P=P, w_band=w_band, L_eff=L_eff, root=root, positions=x))


def pinched_cylinder(h: float = 30.0, *, R: float = 300.0, L: float = 600.0, t: float = 3.0, E: float = 3e6,
                     nu: float = 0.3, P: float = 1.0, w_ref: float = 1.82488e-5, model: str = "full",
                     structured: bool = False, refine: tuple[float, float] | None = None) -> Problem:
    """Pinched cylinder (spec 2.4, Table 2.3): full model or its 1/8 symmetry model.

    Axis y, ``y in [0, L]``; radial point loads ``P`` pinch the diameter at
    ``(0, L/2, +R)`` (force -z) and ``(0, L/2, -R)`` (force +z).  Rigid
    diaphragms: ``u_x = u_z = 0`` on the single end rows ``y = 0`` and ``y = L``,
    axial displacement free.  ``reference`` is ``w_ref`` (length units), the
    radial deflection magnitude under the load (Cirak et al.); ``measure_nodes``
    are the load nodes (``radial_deflection`` reads them).

    model
        ``"full"``: the periodic gmsh cylinder mesh (``mesh.cylinder``).  The
        rigid axial translation left by the diaphragms is removed by
        ``u_y = 0`` at the two load nodes: they lie on the symmetry plane
        ``y = L/2``, where the exact solution has ``u_y = 0``, so this adds no
        restraint.
        ``"mirrored"``: the same full model on a mirror-symmetric mesh, an
        octant mesh reflected in the planes x = 0, z = 0 and y = L/2.
        ``"octant"``: the 1/8 model on that mesh's octant ``x, z >= 0,
        y <= L/2`` (see ``_octant_model``); load ``P / 4`` at ``(0, L/2, R)``.
        It gives the ``"mirrored"`` answer with about 1/8 of the unknowns.

    refine
        ``(h_point, radius)``: unstructured meshes refined at the load points
        (edge ``h_point`` at a load, growing linearly to ``h`` at distance
        ``radius``, length units; ``mesh.cylinder``).  On the mirrored and
        octant meshes the octant is refined at its load corner before mirroring.
    """
    material = Material(E, nu, t)
    info = dict(R=R, L=L, t=t, E=E, nu=nu, P=P, model=model)
    if model == "octant":
        mesh, density, constraints, load, full = _octant_model(R, L, h, structured, refine)
        shell = ShellEnergy(mesh, material, density=density)
        forms = shell + NodalLoad(mesh, load, (0.0, 0.0, -P / 4.0))
        info.update(n_vertices_full=full.n_vertices, n_real_faces=int(density.sum()), full_mesh=full)
        return Problem("pinched_cylinder", mesh, shell, forms, constraints, w_ref, load, info=info)
    if model == "full":
        mesh = meshes.cylinder(R, L, h, axis="y", structured=structured, refine=refine)
    elif model == "mirrored":
        mesh = _mirrored_cylinder_mesh(R, L, h, structured, refine)
    else:
        raise ValueError(f"model must be 'full', 'mirrored' or 'octant'; got {model!r}")
    load = meshes.vertices_near(mesh, [(0.0, L / 2, R), (0.0, L / 2, -R)], tol=1e-6 * R)
    y = mesh.X[:, 1]
    ends = np.nonzero(np.isclose(y, 0.0, atol=1e-9 * L) | np.isclose(y, L, atol=1e-9 * L))[0]
    shell = ShellEnergy(mesh, material)
    forms = shell + NodalLoad(mesh, load, [(0.0, 0.0, -P), (0.0, 0.0, P)])
    constraints = [Clamp(mesh, ends, components=(0, 2)), Clamp(mesh, load, components=(1,))]
    info.update(n_vertices_full=mesh.n_vertices, ends=ends)
    return Problem("pinched_cylinder", mesh, shell, forms, constraints, w_ref, load, info=info)


# ------------------------------------------------------------- symmetry helpers of the pinched cylinder
def _octant_mesh(R: float, L: float, h: float, structured: bool, refine=None) -> tuple[np.ndarray, np.ndarray]:
    """Octant ``phi in [0, pi/2]`` (x, z >= 0), ``y in [0, L/2]`` of the cylinder with axis y.

    A ``cylindrical_patch`` (``phi in [-pi/4, pi/4]``) rotated by pi/4 about y;
    coordinates on the planes x = 0 and z = 0 are snapped to exactly zero.
    Returns positions (N, 3) and outward-oriented faces (F, 3).
    """
    load = (-R * np.pi / 4, L / 2)  # chart point of the load (0, L/2, R), a corner of the patch
    patch = meshes.cylindrical_patch(R, np.pi / 2, L / 2, h, structured=structured, points=[load], refine=refine)
    X = patch.X @ rotation_matrix((0.0, 1.0, 0.0), np.pi / 4).T
    tol = 1e-9 * R
    X[np.abs(X[:, 0]) < tol, 0] = 0.0
    X[np.abs(X[:, 2]) < tol, 2] = 0.0
    return X, patch.faces


def _mirror(X: np.ndarray, faces: np.ndarray, axis: int, centre: float, tol: float):
    """The mesh plus its mirror image in the plane ``X[:, axis] = centre`` (vertices on the plane shared).

    The mirrored faces are reversed so that both halves keep outward normals.
    """
    on_plane = np.abs(X[:, axis] - centre) <= tol
    off = np.nonzero(~on_plane)[0]
    X_mirror = X[off].copy()
    X_mirror[:, axis] = 2.0 * centre - X_mirror[:, axis]
    index = np.arange(len(X))
    index[off] = len(X) + np.arange(len(off))
    return np.vstack([X, X_mirror]), np.vstack([faces, index[faces][:, [0, 2, 1]]])


def _mirrored_cylinder_mesh(R: float, L: float, h: float, structured: bool, refine=None) -> ShellMesh:
    """Closed cylinder mesh with the three mirror symmetries of the pinched-cylinder problem."""
    X, faces = _octant_mesh(R, L, h, structured, refine)
    tol = 1e-9 * R
    for axis, centre in ((0, 0.0), (2, 0.0), (1, L / 2)):
        X, faces = _mirror(X, faces, axis, centre, tol)
    return ShellMesh(X, faces)


class MirrorImages:
    """Constraint: ghost vertices that move as mirror images of one real vertex.

    ``x_g = X_g + S_g (x_p - X_p)`` with ``S_g = diag(signs[g])`` (entries +-1),
    for the real vertex ``node`` (p) and its ``ghosts`` (g).  Components of p in
    ``fixed`` stay at the reference, for p and its images; every other
    component is one shared unknown.  Implements the constraint protocol of
    ``ConstraintMap`` (``claimed_dofs``, ``prescribed``, ``columns``).
    """

    def __init__(self, mesh: ShellMesh, node: int, ghosts, signs, fixed=()):
        self.mesh = mesh
        self.nodes = np.concatenate([[int(node)], np.asarray(ghosts, dtype=np.int64)])
        self.signs = np.vstack([np.ones((1, 3)), np.asarray(signs, dtype=np.float64).reshape(-1, 3)])
        self.free = [c for c in range(3) if c not in set(fixed)]

    def claimed_dofs(self) -> np.ndarray:
        return (3 * self.nodes[:, None] + np.arange(3)[None, :]).ravel()

    def prescribed(self) -> np.ndarray:
        return self.mesh.X[self.nodes].ravel()

    def columns(self) -> list[np.ndarray]:
        cols = []
        for c in self.free:
            col = np.zeros((len(self.nodes), 3))
            col[:, c] = self.signs[:, c]
            cols.append(col.ravel())
        return cols


def _octant_model(R: float, L: float, h: float, structured: bool, refine=None):
    """1/8 pinched-cylinder model on the octant of the mirrored mesh, with one ghost layer.

    Real faces are those of the octant ``x, z > 0, y < L/2``.  Ghost faces, the
    neighbours of real faces across the symmetry planes, carry zero energy
    (density 0) and exist only to supply the mid-edge normals of the real
    faces on those planes (a plane edge without them would act as a hinge):
    their vertices are mirror images of real vertices (``MirrorImages``).
    Symmetry: ``u_x = 0`` on x = 0, ``u_z = 0`` on z = 0, ``u_y = 0`` on
    y = L/2; diaphragm ``u_x = u_z = 0`` on y = 0.

    Returns ``(mesh, density (F,), constraints, load node (1,), the full mirrored mesh)``.
    """
    full = _mirrored_cylinder_mesh(R, L, h, structured, refine)
    mesh, density = _octant_with_ghost_layer(full, L)
    constraints = _octant_constraints(mesh, L, R)
    load = np.array([meshes.vertices_near(mesh, [0.0, L / 2, R], tol=1e-6 * R)])
    return mesh, density, constraints, load, full


def _octant_with_ghost_layer(full: ShellMesh, L: float) -> tuple[ShellMesh, np.ndarray]:
    """Sub-mesh of the octant's faces plus their edge neighbours outside it; density 1 (real) or 0 (ghost)."""
    centroid = full.X[full.faces].mean(axis=1)
    real = (centroid[:, 0] > 0) & (centroid[:, 2] > 0) & (centroid[:, 1] < L / 2)
    ghost = np.zeros(full.n_faces, bool)
    neighbours = full.adjacent_face[real]
    ghost[neighbours[neighbours >= 0]] = True
    keep = np.nonzero(real | ghost)[0]
    used, faces = np.unique(full.faces[keep], return_inverse=True)
    return ShellMesh(full.X[used], faces.reshape(-1, 3)), real[keep].astype(float)


def _octant_constraints(mesh: ShellMesh, L: float, R: float) -> list:
    """Mirror-image constraints for the ghost vertices and clamps for the symmetry planes and the diaphragm."""
    from scipy.spatial import cKDTree

    tol = 1e-9 * R
    X = mesh.X
    images, signs = _octant_images(X, L, tol)
    is_ghost = (signs < 0).any(axis=1)
    real_nodes = np.nonzero(~is_ghost)[0]
    ghost_nodes = np.nonzero(is_ghost)[0]
    dist, k = cKDTree(X[real_nodes]).query(images[ghost_nodes])
    if dist.max() > 1e-6 * R:
        raise RuntimeError("octant model: a ghost vertex has no mirror partner (mesh not mirror symmetric)")
    fixed = _octant_fixed_components(X, L, tol)
    ghosts_of = {}
    for g, p in zip(ghost_nodes, real_nodes[k]):
        ghosts_of.setdefault(int(p), []).append(g)
    constraints = [MirrorImages(mesh, p, gs, signs[gs], np.nonzero(fixed[p])[0]) for p, gs in ghosts_of.items()]
    plain = ~is_ghost
    plain[list(ghosts_of)] = False
    for pattern in {tuple(np.nonzero(row)[0]) for row in fixed[plain] if row.any()}:
        nodes = np.nonzero(plain & (fixed == np.isin(np.arange(3), pattern)).all(axis=1))[0]
        constraints.append(Clamp(mesh, nodes, components=pattern))
    return constraints


def _octant_images(X: np.ndarray, L: float, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Mirror images in the octant ``x, z >= 0, y <= L/2`` of positions X (N, 3), and the signs (N, 3) used."""
    signs = np.column_stack([np.where(X[:, 0] < -tol, -1.0, 1.0), np.where(X[:, 1] > L / 2 + tol, -1.0, 1.0),
                             np.where(X[:, 2] < -tol, -1.0, 1.0)])
    images = np.column_stack([np.abs(X[:, 0]), L / 2 - np.abs(X[:, 1] - L / 2), np.abs(X[:, 2])])
    return images, signs


def octant_to_full(problem: Problem, x: np.ndarray) -> tuple[ShellMesh, np.ndarray]:
    """Unfold an octant-model state onto the full mirrored mesh.

    Returns the full mesh and its (N_full, 3) positions ``X + S u_partner``,
    each vertex displaced as the mirror image of its octant partner.
    """
    from scipy.spatial import cKDTree

    full, L, R = problem.info["full_mesh"], problem.info["L"], problem.info["R"]
    images, signs = _octant_images(full.X, L, 1e-9 * R)
    mesh = problem.mesh
    real = np.nonzero(problem.shell.density > 0)[0]
    real_nodes = np.unique(mesh.faces[real])
    _, k = cKDTree(mesh.X[real_nodes]).query(images)
    u = x[real_nodes[k]] - mesh.X[real_nodes[k]]
    return full, full.X + signs * u


def _octant_fixed_components(X: np.ndarray, L: float, tol: float) -> np.ndarray:
    """(N, 3) bool: components fixed by the symmetry planes and the y = 0 diaphragm."""
    fixed = np.zeros((len(X), 3), bool)
    fixed[np.abs(X[:, 0]) <= tol, 0] = True
    fixed[np.abs(X[:, 2]) <= tol, 2] = True
    fixed[np.abs(X[:, 1] - L / 2) <= tol, 1] = True
    fixed[np.abs(X[:, 1]) <= tol] |= np.array([True, False, True])
    return fixed


def radial_deflections(problem: Problem, x: np.ndarray) -> np.ndarray:
    """(k,) inward radial displacement of each measured node of a cylinder with axis y (length units)."""
    nodes = problem.measure_nodes
    X = problem.mesh.X[nodes]
    radial = X[:, [0, 2]] / np.linalg.norm(X[:, [0, 2]], axis=1, keepdims=True)
    u = (x[nodes] - X)[:, [0, 2]]
    return -np.einsum("ij,ij->i", u, radial)


def radial_deflection(problem: Problem, x: np.ndarray) -> float:
    """Mean inward radial displacement of the measured nodes of a cylinder with axis y (length units)."""
    return float(radial_deflections(problem, x).mean())


def clamped_plate(h: float = 0.1, *, R: float = 1.0, t: float = 0.01, E: float = 1e7, nu: float = 0.3,
                  P: float = 1e-4, band_width: float | None = None, structured: bool = False) -> Problem:
    """Clamped circular plate under a centre point load (spec 2.4, Table 2.4).

    The rim band (nodes within ``band_width`` of the circumference, default two
    mean edge lengths) is clamped; force ``P`` in -z acts on the centre vertex.
    Reference (Kirchhoff plate): ``w = P R_eff^2 / (16 pi D)`` with
    ``R_eff = R - band_width / 2`` and ``D = E t^3 / (12 (1 - nu^2))``.
    """
    mesh = meshes.disc(R, h, structured=structured)
    w_band = 2.0 * mesh.mean_edge_length() if band_width is None else float(band_width)
    rim = band_nodes(mesh, np.ones(mesh.n_vertices, bool), width=w_band)
    centre = np.array([meshes.vertices_near(mesh, [0.0, 0.0, 0.0], tol=1e-9 * R)])
    material = Material(E, nu, t)
    shell = ShellEnergy(mesh, material)
    R_eff = R - 0.5 * w_band
    reference = P * R_eff**2 / (16.0 * np.pi * material.bending_stiffness)
    forms = shell + NodalLoad(mesh, centre, (0.0, 0.0, -P))
    return Problem("clamped_plate", mesh, shell, forms, [Clamp(mesh, rim)], reference, centre,
                   info=dict(R=R, t=t, E=E, nu=nu, P=P, w_band=w_band, R_eff=R_eff, rim=rim))


def tip_deflection(problem: Problem, x: np.ndarray) -> float:
    """Mean downward (-z) displacement of the measured nodes (cantilever tip, plate centre)."""
    nodes = problem.measure_nodes
    return float(-(x[nodes, 2] - problem.mesh.X[nodes, 2]).mean())


def cantilever_demo(h: float = 0.25, verbose: bool = True) -> dict:
    """Solve the spec's cantilever on a small mesh; print and return deflection, reference, error, time."""
    t0 = time.perf_counter()
    problem = cantilever(h)
    t_setup = time.perf_counter() - t0
    result = problem.solve()
    w = tip_deflection(problem, result.x)
    out = dict(n_vertices=problem.mesh.n_vertices, n_dofs=problem.mesh.n_dofs, w_tip=w,
               w_ref=problem.reference, ratio=w / problem.reference, rel_error=abs(w / problem.reference - 1),
               iterations=result.iterations, converged=result.converged, setup_time=t_setup,
               solve_time=result.time)
    if verbose:
        i = problem.info
        print(f"Cantilever (spec 2.4): L = {i['L']}, b = {i['b']}, t = {i['t']}, E = {i['E']:g}, "
              f"nu = {i['nu']}, P = {i['P']}")
        print(f"  mesh: {out['n_vertices']} vertices, {out['n_dofs']} DOFs, band clamp w_band = {i['w_band']:.3f}")
        print(f"  Newton: {result.reason}, {result.iterations} iterations, {result.time:.2f} s "
              f"(mesh + setup {t_setup:.2f} s)")
        print(f"  tip deflection  w_num = {w:.6e}")
        print(f"  Euler-Bernoulli w_ref = P L_eff^3 / (3 E I) = {problem.reference:.6e} (L_eff = {i['L_eff']:.3f})")
        print(f"  ratio w_num / w_ref = {out['ratio']:.4f}, relative error {100 * out['rel_error']:.2f} %")
    return out

