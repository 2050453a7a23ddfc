"""Design field of the tape-spring topology optimization (spec 5.2-5.3, eqs. 5.1, 5.9).

One design variable ``xi_j`` per face of the *master half* of the design slab
(faces whose chart centroid has ``-d L/2 <= x <= 0``); the slab ``|x| <= d L/2``
is filled by mirror symmetry about ``x = 0`` and every face outside it has
density 1.  Physical densities on the slab are a density filter of the design
variables (Bruns-Tortorelli / Bourdin cone filter on the flat parameter chart,
mirror images included, so that the filtered field is symmetric)::

    rho_e = sum_j w_ej A_j xi_j / sum_j w_ej A_j,
    w_ej  = max(0, r - |c_e - c_j|) + max(0, r - |c_e - c_j'|)

with face centroids ``c`` in the chart ``(x, s)`` (mm), ``c_j'`` the mirror
image of ``c_j`` and ``A_j`` the face areas.  The filter is a fixed sparse
matrix ``H`` (slab faces x design variables), rows summing to one, so
``rho = H xi`` keeps ``rho in [rho_min, 1]`` and its chain rule is exact:
``dJ/dxi = H^T dJ/drho``.

The energy interpolation is eq. 5.1: the energy density times ``rho`` (``penal
= 1``, the default); ``penal = p`` gives the SIMP factor ``rho^p`` as an
option.  The volume constraint (eq. 5.9, applied locally to the slab) is
``g_V = sum_e A_e rho_e / A_slab - V_f <= 0`` (linear in ``xi`` without projection).

Projection (optional, ``beta > 0``): the filtered density ``rho~ = H xi`` is
pushed towards 0/1 by the smoothed Heaviside step of Wang, Lazarov and Sigmund
(2011), applied to ``s = (rho~ - rho_min) / (1 - rho_min)`` so that the bounds
stay ``[rho_min, 1]``::

    rho = rho_min + (1 - rho_min) (tanh(beta eta) + tanh(beta (s - eta)))
                                  / (tanh(beta eta) + tanh(beta (1 - eta)))

with threshold ``eta = 0.5``; ``beta -> 0`` recovers ``rho = rho~``.  The
optimizer raises ``beta`` in stages (``MMASettings.beta_schedule``).  The
chain rule gains the factor ``d rho / d rho~`` and the volume, taken on the
projected densities, becomes nonlinear in ``xi``.

Helmholtz filter (``filter="helmholtz"``, Lazarov and Sigmund 2011): instead of
the cone, the slab densities are ``rho~ = F S xi`` with ``F`` the P1 PDE filter
``(-r^2 laplace + 1) rho~ = rho`` on the slab's faces in the chart (Neumann
boundary; ``topopt.helmholtz``), ``r = radius / (2 sqrt 3)``, and ``S`` the
mirror map (slab face -> its own design variable on the master half, or the
master face nearest to its mirrored centroid on the other half).  It is
linear, so the chain rule is ``S^T F^T``, one solve with the factorization
computed once.

Radius: by default ``2 x`` the mean edge length (the filter then spans the
face's neighbours and their neighbours, enough to suppress checkerboards and
mesh-scale struts while keeping the ~3-5 mm features of spec Fig. 5.1 on the
meshes used here, h = 0.6-2 mm).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from ..mesh.shell_mesh import ShellMesh
from .helmholtz import HelmholtzFilter, helmholtz_radius

FILTERS = ("cone", "helmholtz")


class DesignField:
    """Mirror-symmetric, filtered density on the central slab ``|x| <= d L/2`` of a chart-carrying mesh.

    Parameters
    ----------
    mesh : ShellMesh with ``chart`` (x along the length, s across, mm), x in [-L/2, L/2].
    d : design-region half length as a fraction of L/2 (spec d in {0.25, 0.5, 0.75, 1}).
    radius : filter radius in chart units (mm); default ``2 * mesh.mean_edge_length()``.
    rho_min : lower bound of the design variables.
    penal : interpolation exponent p (energy factor rho^p); spec eq. 5.1 is p = 1.
    beta : projection sharpness (0: no projection); ``set_beta`` changes it.
    eta : projection threshold in (0, 1).
    filter : "cone" (default) or "helmholtz" (PDE filter of length ``radius / (2 sqrt 3)``).
    """

    def __init__(self, mesh: ShellMesh, d: float, radius: float | None = None, rho_min: float = 1e-2,
                 penal: float = 1.0, beta: float = 0.0, eta: float = 0.5, filter: str = "cone"):
        if mesh.chart is None:
            raise ValueError("the design field needs a mesh with a flat chart (mesh.chart)")
        if not 0.0 < d <= 1.0:
            raise ValueError(f"design-region fraction d must be in (0, 1]; got {d}")
        if not 0.0 < rho_min < 1.0:
            raise ValueError(f"rho_min must be in (0, 1); got {rho_min}")
        if not 0.0 < eta < 1.0:
            raise ValueError(f"projection threshold eta must be in (0, 1); got {eta}")
        if filter not in FILTERS:
            raise ValueError(f"filter must be one of {FILTERS}; got {filter!r}")
        self.mesh, self.d, self.rho_min, self.penal = mesh, float(d), float(rho_min), float(penal)
        self.eta = float(eta)
        self.set_beta(beta)
        self.radius = 2.0 * mesh.mean_edge_length() if radius is None else float(radius)
        centroids = mesh.chart[mesh.faces].mean(axis=1)
        half_length = 0.5 * (mesh.chart[:, 0].max() - mesh.chart[:, 0].min())
        x_mid = 0.5 * (mesh.chart[:, 0].max() + mesh.chart[:, 0].min())
        cx = centroids[:, 0] - x_mid
        areas = mesh.face_areas()
        tol = 1e-9 * half_length
        self.slab = np.nonzero(np.abs(cx) <= self.d * half_length + tol)[0]  # faces of the design slab
        master = self.slab[cx[self.slab] <= tol]
        self.master = master  # faces carrying the design variables
        self.face_area = areas
        self.slab_area = float(areas[self.slab].sum())
        c_slab = centroids[self.slab].copy()
        c_slab[:, 0] -= x_mid
        c_master = centroids[master].copy()
        c_master[:, 0] -= x_mid
        self.filter = filter
        if filter == "helmholtz":
            self._helmholtz(mesh, c_slab, c_master)
            return
        mirrored = c_master * np.array([-1.0, 1.0])
        tree = cKDTree(c_slab)
        blocks = []
        for images in (c_master, mirrored):
            dist = tree.sparse_distance_matrix(cKDTree(images), self.radius, output_type="coo_matrix")
            w = np.maximum(0.0, self.radius - dist.data) * areas[master][dist.col]
            blocks.append(sp.csr_matrix((w, (dist.row, dist.col)), shape=(len(self.slab), len(master))))
        W = (blocks[0] + blocks[1]).tocsr()
        rows = np.asarray(W.sum(axis=1)).ravel()
        if np.any(rows <= 0):
            raise ValueError("filter radius too small: some slab face has no design variable within it")
        self.H = sp.diags(1.0 / rows) @ W
        self.HT = self.H.T.tocsr()

    def _helmholtz(self, mesh: ShellMesh, c_slab: np.ndarray, c_master: np.ndarray) -> None:
        """Helmholtz filter on the slab faces (module docstring): the mirror map ``S`` and the PDE filter ``F``."""
        verts, local = np.unique(mesh.faces[self.slab], return_inverse=True)
        self.pde = HelmholtzFilter(mesh.chart[verts], local.reshape(-1, 3), helmholtz_radius(self.radius))
        owner = cKDTree(c_master).query(c_slab * np.array([-1.0, 1.0]))[1]  # master face of each mirrored centroid
        position = np.full(mesh.n_faces, -1)
        position[self.master] = np.arange(len(self.master))
        own = position[self.slab]
        owner = np.where(own >= 0, own, owner)
        self.S = sp.csr_matrix((np.ones(len(self.slab)), (np.arange(len(self.slab)), owner)),
                               shape=(len(self.slab), len(self.master)))

    def filtered(self, xi: np.ndarray) -> np.ndarray:
        """(S,) filtered slab densities before projection (``H xi`` or ``F S xi``)."""
        xi = np.asarray(xi, dtype=np.float64)
        return self.pde @ (self.S @ xi) if self.filter == "helmholtz" else self.H @ xi

    def filter_transpose(self, g: np.ndarray) -> np.ndarray:
        """(n,) transpose of ``filtered`` applied to slab values ``g`` (S,)."""
        return self.S.T @ self.pde.transpose(g) if self.filter == "helmholtz" else self.HT @ g

    @property
    def n(self) -> int:
        """Number of design variables."""
        return len(self.master)

    def initial(self, volume_fraction: float) -> np.ndarray:
        """Uniform design at the volume bound (feasible start)."""
        return np.full(self.n, float(np.clip(volume_fraction, self.rho_min, 1.0)))

    def set_beta(self, beta: float) -> None:
        """Projection sharpness (0 switches the projection off)."""
        if not beta >= 0.0:
            raise ValueError(f"projection beta must be >= 0; got {beta}")
        self.beta = float(beta)

    def _project(self, filtered: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Slab densities and their derivative ``d rho / d rho~`` from the filtered field (both (S,))."""
        if self.beta == 0.0:
            return filtered, np.ones_like(filtered)
        b, eta, lo = self.beta, self.eta, self.rho_min
        s = (filtered - lo) / (1.0 - lo)
        a = np.tanh(b * eta)
        scale = (1.0 - lo) / (a + np.tanh(b * (1.0 - eta)))
        t = np.tanh(b * (s - eta))
        return lo + scale * (a + t), scale * b * (1.0 - t * t) / (1.0 - lo)

    def densities(self, xi: np.ndarray) -> np.ndarray:
        """(F,) physical densities: the (projected) filter ``H xi`` on the slab, 1 elsewhere."""
        rho = np.ones(self.mesh.n_faces)
        rho[self.slab] = self._project(self.filtered(xi))[0]
        return rho

    def energy_factor(self, rho: np.ndarray) -> np.ndarray:
        """(F,) factor of the energy density, ``rho^p`` (eq. 5.1 for p = 1)."""
        return rho if self.penal == 1.0 else rho**self.penal

    def energy_factor_log_derivative(self, rho: np.ndarray) -> np.ndarray:
        """(F,) ``d ln(rho^p) / d rho = p / rho``: turns a weighted face quantity into its rho-derivative."""
        return self.penal / rho

    def pull_back(self, dJ_drho: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """Chain rule through projection and filter at design ``xi``: (F,) ``dJ/drho`` -> (n,) ``dJ/dxi``."""
        slope = self._project(self.filtered(xi))[1]
        return self.filter_transpose(np.asarray(dJ_drho)[self.slab] * slope)

    def volume(self, xi: np.ndarray) -> float:
        """Slab volume fraction ``sum_e A_e rho_e / A_slab``."""
        return float(self.face_area[self.slab] @ self.densities(xi)[self.slab]) / self.slab_area

    def volume_gradient(self, xi: np.ndarray) -> np.ndarray:
        """(n,) gradient of ``volume`` at ``xi``."""
        dV = np.zeros(self.mesh.n_faces)
        dV[self.slab] = self.face_area[self.slab] / self.slab_area
        return self.pull_back(dV, xi)

    def total_volume_fraction(self, xi: np.ndarray) -> float:
        """Material fraction of the whole strip (spec ``V_f d + (1 - d)`` at the bound)."""
        rho = self.densities(xi)
        return float(self.face_area @ rho) / float(self.face_area.sum())
