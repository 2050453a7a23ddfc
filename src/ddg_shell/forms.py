"""Energy forms: the shell energy, nodal loads and springs.  Forms add with ``+``.

Every form works on positions ``x`` of shape (N, 3) and provides

* ``energy(x)`` (float), ``gradient(x)`` ((N, 3)), ``hessian(x)`` (scipy CSR, 3N x 3N,
  vertex-major DOFs ``3 i + c``, symmetric; ``None`` for a form that is linear in x);
* ``evaluate(x, order)`` returning ``(energy, gradient or None, hessian or None)`` in one pass,
  which the solvers use.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .constraints import node_indices, node_vectors, vector3
from .errors import MaterialError
from .materials import Material, finite_number
from .mesh.shell_mesh import ShellMesh
from .shell.densities import Density, neo_hookean
from .sparsity import HessianPattern

_EMPTY2 = np.empty((0, 2))
_EMPTY3 = np.empty((0, 3))
_EMPTY18 = np.empty((0, 18))
_EMPTY00 = np.empty((0, 0))


def _check_positions(x, n_vertices: int) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (n_vertices, 3):
        if x.size == 3 * n_vertices:
            x = x.reshape(n_vertices, 3)
        else:
            raise ValueError(f"positions must have shape ({n_vertices}, 3); got {x.shape}")
    if not np.all(np.isfinite(x)):
        bad = np.nonzero(~np.isfinite(x).all(axis=1))[0]
        raise ValueError(f"positions are not finite at vertices {bad[:10].tolist()}")
    return np.ascontiguousarray(x)


class Form:
    """Base class of energy forms; subclasses implement ``evaluate``."""

    n_vertices: int

    def evaluate(self, x: np.ndarray, order: int = 2):
        """Return ``(energy, gradient, hessian)``; entries beyond ``order`` are ``None``."""
        raise NotImplementedError

    def energy(self, x) -> float:
        return self.evaluate(x, 0)[0]

    def gradient(self, x) -> np.ndarray:
        return self.evaluate(x, 1)[1]

    def hessian(self, x) -> sp.csr_matrix | None:
        return self.evaluate(x, 2)[2]

    def external_force(self) -> np.ndarray:
        """(N, 3) dead load part of the form (zero unless it is a load)."""
        return np.zeros((self.n_vertices, 3))

    def __add__(self, other: "Form") -> "FormSum":
        return FormSum([self, other])

    def __radd__(self, other):
        if other == 0:  # allows sum([...])
            return self
        return NotImplemented


class FormSum(Form):
    """Sum of forms on the same vertex set."""

    def __init__(self, forms):
        flat = []
        for form in forms:
            flat.extend(form.forms if isinstance(form, FormSum) else [form])
        sizes = {f.n_vertices for f in flat}
        if len(sizes) != 1:
            raise ValueError(f"forms act on different vertex counts: {sorted(sizes)}")
        self.forms = flat
        self.n_vertices = sizes.pop()

    def evaluate(self, x, order=2):
        x = _check_positions(x, self.n_vertices)
        energy, grad, hess = 0.0, None, None
        for form in self.forms:
            e, g, h = form.evaluate(x, order)
            energy += e
            if order >= 1:
                grad = g if grad is None else grad + g
            if order >= 2 and h is not None:
                hess = h if hess is None else hess + h
        if order >= 2 and hess is None:
            hess = sp.csr_matrix((3 * self.n_vertices, 3 * self.n_vertices))
        return energy, grad, hess

    def external_force(self):
        return sum(f.external_force() for f in self.forms)

    def find(self, kind):
        """The first member form that is an instance of ``kind``."""
        for form in self.forms:
            if isinstance(form, kind):
                return form
        raise LookupError(f"no {kind.__name__} in this sum of forms")


class ShellEnergy(Form):
    """Discrete Koiter shell energy (spec eqs. 2.4-2.11, A.1-A.4).

    ``E = sum_e A_e rho_e (t_e W_s(g_e) + t_e^3/12 W_b(h~_e))`` with
    ``g = A^-1 a`` and ``h~ = A^-1 (b - b*)``; ``b`` is built from unit-bisector
    mid-edge normals (boundary edge: the face's own normal).

    Parameters
    ----------
    mesh : ShellMesh
        Reference configuration (rest state ``mesh.X``).
    material : Material
        E, nu and the default thickness.
    thickness : (F,) array, optional
        Per-face thickness overriding ``material.thickness``.
    density : (F,) array, optional
        Per-face energy factor rho_e (topology optimization), default 1.
    bstar : (F, 3) or (F, 2, 2) array, optional
        Spontaneous second fundamental form in each face's covariant basis
        (E1, E2); default the reference ``b_bar`` (a passive shell).
    law : ddg_shell.shell.Density, optional
        Energy density per face (``ds.shell``: built-ins or your own from a
        sympy expression); default the Neo-Hookean of spec eqs. 2.5-2.6.

    Sign convention: ``b = -e_a . dn/dxi_b`` with the face normal
    ``(e1 x e2)/|e1 x e2|``; a sphere with outward normals has principal
    curvatures ``-1/R``: curvature is positive where the surface bends toward
    its normal.
    """

    def __init__(self, mesh: ShellMesh, material: Material, thickness=None, density=None, bstar=None,
                 law: Density | None = None):
        if not isinstance(mesh, ShellMesh):
            raise TypeError("mesh must be a ShellMesh")
        if not isinstance(material, Material):
            raise TypeError("material must be a Material")
        self.mesh = mesh
        self.material = material
        self.law = neo_hookean() if law is None else law
        if not isinstance(self.law, Density):
            raise TypeError(f"law must be a ddg_shell.shell.Density; got {type(self.law).__name__}")
        if self.law.n_q != 6:
            raise ValueError(f"density {self.law.name!r} depends on the face normal; ShellEnergy takes (a, b) densities")
        self._law_params = self.law.parameters(material)
        self.n_vertices = mesh.n_vertices
        F = mesh.n_faces
        X = mesh.X
        E1 = X[mesh.faces[:, 1]] - X[mesh.faces[:, 0]]
        E2 = X[mesh.faces[:, 2]] - X[mesh.faces[:, 0]]
        A11 = np.einsum("ij,ij->i", E1, E1)
        A12 = np.einsum("ij,ij->i", E1, E2)
        A22 = np.einsum("ij,ij->i", E2, E2)
        det_A = A11 * A22 - A12**2
        self.reference_metric = np.ascontiguousarray(np.column_stack([A11, A12, A22]))
        self.ainv = np.ascontiguousarray(np.column_stack([A22, -A12, A11]) / det_A[:, None])
        self._ref_edges = np.ascontiguousarray(np.hstack([E1, E2]))
        self.face_area = 0.5 * np.sqrt(det_A)
        self.thickness = self._face_array(thickness, material.thickness, "thickness")
        self.density = self._face_array(density, 1.0, "density", allow_zero=True)
        self._stencils = np.column_stack([mesh.faces, mesh.opposite_vertex])
        self._pattern: HessianPattern | None = None
        self.update_weights()
        self.reference_b = self.second_fundamental_form(X)
        self.bstar = self.reference_b if bstar is None else self._as_b3(bstar, F)

    # ------------------------------------------------------------ parameters
    def _face_array(self, values, default, name, allow_zero=False):
        """(F,) float copy of a scalar or per-face ``values`` (``default`` when None), checked by ``_check_face``."""
        values = np.asarray(default if values is None else values, dtype=np.float64)
        values = np.full(self.mesh.n_faces, values) if values.ndim == 0 else values.copy()
        return self._check_face(values, name, allow_zero)

    def _check_face(self, values, name, allow_zero):
        """``values`` if it holds one finite, positive (or, ``allow_zero``, non-negative) value per face."""
        F = self.mesh.n_faces
        if np.shape(values) != (F,):
            raise MaterialError(f"{name} must be a scalar or one value per face, shape ({F},); got shape "
                                f"{np.shape(values)}")
        bad = ~np.isfinite(values) | ((values < 0) if allow_zero else (values <= 0))
        if bad.any():
            raise MaterialError(f"{name} must be {'non-negative' if allow_zero else 'positive'} and finite; "
                                f"bad at faces {np.nonzero(bad)[0][:10].tolist()}")
        return values

    @staticmethod
    def _as_b3(b, F):
        b = np.asarray(b, dtype=np.float64)
        if b.shape == (F, 2, 2):
            b = np.column_stack([b[:, 0, 0], 0.5 * (b[:, 0, 1] + b[:, 1, 0]), b[:, 1, 1]])
        if b.shape != (F, 3):
            raise ValueError(f"bstar must have shape ({F}, 3) or ({F}, 2, 2); got {b.shape}")
        if not np.all(np.isfinite(b)):
            raise ValueError("bstar is not finite")
        return np.ascontiguousarray(b)

    def update_weights(self):
        """Recompute the face weights after changing ``thickness`` or ``density`` in place (checked again)."""
        self._check_face(self.thickness, "thickness", allow_zero=False)
        self._check_face(self.density, "density", allow_zero=True)
        t = self.thickness
        self._k_stretch = self.face_area * t * self.density
        self._k_bend = self.face_area * t**3 / 12.0 * self.density

    def set_bstar(self, bstar):
        """Set the spontaneous second fundamental form, (F, 3) or (F, 2, 2)."""
        self.bstar = self._as_b3(bstar, self.mesh.n_faces)

    @property
    def pattern(self) -> HessianPattern:
        """Hessian sparsity pattern and scatter map (built on first use, then reused)."""
        if self._pattern is None:
            self._pattern = HessianPattern.from_stencils(self._stencils, self.n_vertices)
        return self._pattern

    # -------------------------------------------------------------- kernels
    def _run(self, x, mode, face_energy=_EMPTY2, b_out=_EMPTY3, bstar=None, face_grad=_EMPTY18, law=None,
             face_data=_EMPTY00, params=None):
        """One pass of the face loop of ``law`` (default ``self.law``, with ``params`` its parameter vector) at
        ``bstar`` (default ``self.bstar``); returns (stretching, bending, gradient, Hessian)."""
        x = _check_positions(x, self.n_vertices)
        grad = np.zeros((self.n_vertices, 3)) if mode >= 1 else _EMPTY3
        if mode >= 2:
            pattern = self.pattern
            data = np.zeros(pattern.nnz)
            block_pos, row_stride = pattern.block_pos, pattern.row_stride
        else:
            data = np.empty(0)
            block_pos = np.empty((0, 6, 6), dtype=np.int64)
            row_stride = np.empty(0, dtype=np.int64)
        es, eb = (self.law if law is None else law).kernel(
            x, self.mesh.faces, self.mesh.opposite_vertex, self.mesh.adjacent_face, self._ref_edges,
            self.reference_metric, self.ainv, self.bstar if bstar is None else bstar, self._k_stretch, self._k_bend,
            face_data, self._law_params if params is None else params, mode, grad, data, block_pos, row_stride,
            face_energy, b_out, face_grad,
        )
        hess = self.pattern.matrix(data) if mode >= 2 else None
        return es, eb, (grad if mode >= 1 else None), hess

    def evaluate(self, x, order=2):
        es, eb, grad, hess = self._run(x, order)
        return es + eb, grad, hess

    def evaluate_density(self, law: Density, x, order: int = 2, *, bstar=None, face_data=None):
        """(stretching, bending, gradient, Hessian) of another density on this shell's mesh, rest state and weights.

        For densities with their own face data or of the face normal (``n_q = 9``, e.g.
        ``shell.photoactive``): ``law`` a ``Density`` (parameters from this shell's material and
        ``law.values``), ``bstar`` (F, 3) its spontaneous curvature (default this shell's), ``face_data``
        (F, P) its per-face data; gradient (N, 3) and Hessian (this shell's pattern) by ``order`` (else None).
        """
        if not isinstance(law, Density):
            raise TypeError(f"law must be a ddg_shell.shell.Density; got {type(law).__name__}")
        F = self.mesh.n_faces
        bstar = None if bstar is None else self._as_b3(bstar, F)
        face_data = _EMPTY00 if face_data is None else np.ascontiguousarray(face_data, dtype=np.float64)
        if face_data.ndim != 2 or (face_data.size and face_data.shape[0] != F):
            raise ValueError(f"face_data must have shape ({F}, P); got {face_data.shape}")
        return self._run(x, order, bstar=bstar, law=law, face_data=face_data, params=law.parameters(self.material))

    # -------------------------------------------------------- read-outs
    def energy_parts(self, x) -> tuple[float, float]:
        """(stretching, bending) energies at x."""
        es, eb, _, _ = self._run(x, 0)
        return es, eb

    def stretching_energy(self, x) -> float:
        return self.energy_parts(x)[0]

    def bending_energy(self, x) -> float:
        return self.energy_parts(x)[1]

    def face_energies(self, x) -> np.ndarray:
        """(F, 2) per-face (stretching, bending) energies."""
        out = np.zeros((self.mesh.n_faces, 2))
        self._run(x, 0, face_energy=out)
        return out

    def face_directional_derivatives(self, x, v) -> np.ndarray:
        """(F,) ``v . grad U_e(x)``: each face's energy derivative along the displacement field v (N, 3).

        ``U_e`` is face e's weighted energy (density and thickness included);
        the faces' values add up to ``v . gradient(x)``.  Topology optimization
        uses it for ``d(lambda . grad E)/d rho_e`` without a gradient per face.
        """
        v = _check_positions(v, self.n_vertices)
        local = np.zeros((self.mesh.n_faces, 18))
        self._run(x, 1, face_grad=local)
        stencil = self._stencils
        vs = v[np.where(stencil >= 0, stencil, 0)] * (stencil >= 0)[:, :, None]  # (F, 6, 3)
        return np.einsum("ft,ft->f", local, vs.reshape(-1, 18))

    def second_fundamental_form(self, x) -> np.ndarray:
        """(F, 3) discrete second fundamental form (b11, b12, b22) in each face's basis."""
        out = np.zeros((self.mesh.n_faces, 3))
        zeros = np.zeros((self.mesh.n_faces, 3))
        self._run(x, 0, b_out=out, bstar=zeros)
        return out

    def metric(self, x) -> np.ndarray:
        """(F, 3) current first fundamental form (a11, a12, a22)."""
        x = _check_positions(x, self.n_vertices)
        f = self.mesh.faces
        e1, e2 = x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]]
        return np.column_stack([np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e1, e2),
                                np.einsum("ij,ij->i", e2, e2)])

    def _mixed(self, m3):
        """A^-1 m as (F, 2, 2) mixed tensors for 3-entry symmetric m."""
        return _sym(self.ainv) @ _sym(m3)

    def stretch_tensors(self, x) -> np.ndarray:
        """(F, 2, 2) discrete stretch ``g = A^-1 a`` (identity at rest)."""
        return self._mixed(self.metric(x))

    def curvature_tensors(self, x, relative: bool = False) -> np.ndarray:
        """(F, 2, 2) curvature ``h = A^-1 b`` (or ``h~ = A^-1 (b - b*)`` when ``relative``)."""
        b = self.second_fundamental_form(x)
        return self._mixed(b - self.bstar if relative else b)

    def folded_edges(self, x, max_angle_deg: float = 90.0) -> np.ndarray:
        """(k, 2) face pairs across interior edges whose normals differ by more than ``max_angle_deg``.

        A fold past 90 degrees between neighbours means the mesh is too coarse
        for the deformation (or the shell has folded onto itself); at 180
        degrees the mid-edge normal is undefined and the energy becomes inf.
        """
        x = _check_positions(x, self.n_vertices)
        n = self.mesh.face_normals(x)
        f, i = np.nonzero(self.mesh.adjacent_face >= 0)
        g = self.mesh.adjacent_face[f, i]
        keep = f < g
        f, g = f[keep], g[keep]
        folded = np.einsum("ij,ij->i", n[f], n[g]) < np.cos(np.radians(max_angle_deg))
        return np.column_stack([f[folded], g[folded]])

    def principal_curvatures(self, x) -> np.ndarray:
        """(F, 2) principal curvatures of the current surface, eigenvalues of ``a^-1 b``, ascending."""
        a_inv = np.linalg.inv(_sym(self.metric(x)))
        return np.sort(np.linalg.eigvals(a_inv @ _sym(self.second_fundamental_form(x))).real, axis=1)


def load_scale(value, what: str = "load scale") -> float:
    """``value`` as a finite float (a load's ``scale`` or magnitude); ``ValueError`` naming ``what`` otherwise."""
    return finite_number(value, what)


def _sym(m3):
    out = np.empty((len(m3), 2, 2))
    out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = m3[:, 0], m3[:, 1], m3[:, 1], m3[:, 2]
    return out


class NodalLoad(Form):
    """Dead nodal forces: energy ``-scale sum_i f_i . (x_i - X_i)`` (the work of the loads from the reference).

    Parameters
    ----------
    mesh : ShellMesh
    nodes : array of int or boolean mask
        Loaded vertices (``constraints.node_indices``; a node listed twice is loaded twice).
    force : (3,) or (k, 3)
        Force per node (same for all, or one row per given node).

    ``forces`` (N, 3) holds the forces at ``scale = 1``; load continuation sets
    ``load.scale = value`` (a finite number, default 1, checked when the load is evaluated)
    instead of changing ``forces``.
    """

    def __init__(self, mesh: ShellMesh, nodes, force):
        self.n_vertices = mesh.n_vertices
        nodes = node_indices(nodes, self.n_vertices, "NodalLoad nodes", unique=False)
        force = node_vectors(force, len(nodes), "NodalLoad force")
        self.forces = np.zeros((self.n_vertices, 3))
        np.add.at(self.forces, nodes, force)
        self._origin = mesh.X  # the potential is measured from the reference (keeps round-off small)
        self.scale = 1.0  # load factor multiplying ``forces``

    @classmethod
    def total(cls, mesh: ShellMesh, nodes, total_force, weights: str = "uniform") -> "NodalLoad":
        """Spread ``total_force`` (3,) over ``nodes`` (indices or mask, each node once): evenly, or by lumped vertex area (``"area"``)."""
        nodes = node_indices(nodes, mesh.n_vertices, "NodalLoad.total nodes")
        total_force = vector3(total_force, "NodalLoad.total total_force")
        if weights == "uniform":
            w = np.ones(len(nodes))
        elif weights == "area":
            lumped = np.zeros(mesh.n_vertices)
            np.add.at(lumped, mesh.faces.ravel(), np.repeat(mesh.face_areas() / 3.0, 3))
            w = lumped[nodes]
        else:
            raise ValueError(f"weights must be 'uniform' or 'area'; got {weights!r}")
        w = w / w.sum()
        return cls(mesh, nodes, w[:, None] * total_force[None, :])

    @classmethod
    def couple(cls, mesh: ShellMesh, row_a, row_b, moment) -> "NodalLoad":
        """Pure moment ``moment`` (3,) as a force couple on two rows of nodes.

        Each node of ``row_a`` carries ``+f / len(row_a)`` and each node of
        ``row_b`` carries ``-f / len(row_b)``, with ``f = (M x d) / |d|^2`` and
        ``d`` the vector between the row centroids (reference positions).  The
        net force is zero; the moment is exactly ``M`` when ``M`` is
        perpendicular to ``d``.
        """
        row_a = node_indices(row_a, mesh.n_vertices, "NodalLoad.couple row_a")
        row_b = node_indices(row_b, mesh.n_vertices, "NodalLoad.couple row_b")
        M = vector3(moment, "NodalLoad.couple moment")
        d = mesh.X[row_a].mean(axis=0) - mesh.X[row_b].mean(axis=0)
        dd = d @ d
        if dd == 0:
            raise ValueError("the two rows of a couple must not share a centroid")
        if abs(M @ d) > 1e-9 * np.linalg.norm(M) * np.sqrt(dd):
            raise ValueError("the moment of a couple must be perpendicular to the arm between the rows")
        f = np.cross(M, d) / dd
        nodes = np.concatenate([row_a, row_b])
        forces = np.vstack([np.tile(f / len(row_a), (len(row_a), 1)), np.tile(-f / len(row_b), (len(row_b), 1))])
        return cls(mesh, nodes, forces)

    def evaluate(self, x, order=2):
        x = _check_positions(x, self.n_vertices)
        scale = load_scale(self.scale, f"{type(self).__name__}.scale")
        energy = -scale * float(np.einsum("ij,ij->", self.forces, x - self._origin))
        return energy, (-scale * self.forces if order >= 1 else None), None

    def external_force(self):
        return load_scale(self.scale, f"{type(self).__name__}.scale") * self.forces


class Springs(Form):
    """Zero-length springs ``1/2 k |x_i - X_i|^2`` tying ``nodes`` to anchors (spec eq. 3.7).

    ``nodes`` are indices or a mask (``constraints.node_indices``); ``k`` is a
    stiffness (force per length), scalar or one per given node; ``anchors``,
    (3,) or one row per given node, default to the reference positions.
    """

    def __init__(self, mesh: ShellMesh, nodes, k, anchors=None):
        self.n_vertices = mesh.n_vertices
        given = node_indices(nodes, self.n_vertices, "Springs nodes", unique=False)
        self.nodes, first = np.unique(given, return_index=True)
        k = np.asarray(k, dtype=np.float64)
        if k.shape not in ((), (len(given),)):
            raise ValueError(f"spring stiffness k must be a scalar or one per node, shape ({len(given)},); "
                             f"got shape {k.shape}")
        self.k = np.broadcast_to(k, (len(given),))[first].copy()
        if np.any(self.k < 0) or not np.all(np.isfinite(self.k)):
            raise ValueError("spring stiffness must be non-negative and finite")
        self.anchors = (mesh.X[self.nodes].copy() if anchors is None
                        else node_vectors(anchors, len(given), "Springs anchors")[first])
        dofs = (3 * self.nodes[:, None] + np.arange(3)).ravel()
        diag = np.zeros(3 * self.n_vertices)
        diag[dofs] = np.repeat(self.k, 3)
        self._hess = sp.diags(diag, format="csr")

    def evaluate(self, x, order=2):
        x = _check_positions(x, self.n_vertices)
        u = x[self.nodes] - self.anchors
        energy = 0.5 * float(np.sum(self.k[:, None] * u * u))
        grad = None
        if order >= 1:
            grad = np.zeros((self.n_vertices, 3))
            grad[self.nodes] = self.k[:, None] * u
        return energy, grad, (self._hess if order >= 2 else None)
