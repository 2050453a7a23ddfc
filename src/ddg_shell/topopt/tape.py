"""The tape-spring boom of spec 5.3: one mesh and shell, two sets of boundary conditions.

Geometry and material (Canales): ``L = 300 mm``, ``R = 10 mm``, ``alpha = 110 deg``,
``t = 0.1 mm``, ``E = 131 GPa`` (N/mm^2), ``nu = 0.3``; mesh from
``ds.mesh.tape_spring`` (trough bottom at ``z = -R (1 - cos(alpha/2))``, rims at
``z = 0``, chart ``(x, s)`` with ``x in [-L/2, L/2]``).

* State 1, deployed: the left end (``x = -L/2``) clamped over a two-row band,
  a total line load ``F`` in ``-z`` spread evenly over the right-edge nodes.
* State 2, folded: both end bands are rigid blocks rotated by ``theta`` per end
  about ``y`` through their centroids in the opposite sense of chapter 4 (the
  ``+x`` end by ``+theta``, the ``-x`` end by ``-theta``); in the blocks y and z
  follow the rotation, x is fixed at the left block and the right block
  slides rigidly along x (one shared unknown, spec 5.3).  No traction.  The
  reaction moment ``M`` (N mm) is taken at the left (clamped) block about its
  centroid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..constraints import Clamp, PrescribedRotation, band_nodes
from ..forms import NodalLoad, ShellEnergy
from ..materials import Material
from ..mesh.generators import tape_spring


@dataclass(frozen=True)
class TapeGeometry:
    """Tape-spring set-up (mm, N, N/mm^2; angles in degrees)."""

    L: float = 300.0
    R: float = 10.0
    alpha_deg: float = 110.0
    t: float = 0.1
    E: float = 131000.0
    nu: float = 0.3
    F_tip: float = 0.13
    fold_deg: float = 90.0

    @property
    def chord(self) -> float:
        """Chord width ``w = 2 R sin(alpha/2)``."""
        return 2.0 * self.R * math.sin(math.radians(self.alpha_deg) / 2)


class TapeBoom:
    """Mesh, shell energy (with per-face density) and the constraints of both states.

    Parameters
    ----------
    geometry : TapeGeometry
    h : target edge length (mm).
    structured : structured chart grid instead of Frontal-Delaunay.
    """

    def __init__(self, geometry: TapeGeometry, h: float, structured: bool = False):
        g = geometry
        self.geometry, self.h = g, float(h)
        self.mesh = tape_spring(g.L, g.R, math.radians(g.alpha_deg), h, structured=structured)
        self.shell = ShellEnergy(self.mesh, Material(g.E, g.nu, g.t))
        X, L = self.mesh.X, g.L
        self.left = band_nodes(self.mesh, lambda P: np.isclose(P[:, 0], -L / 2))
        self.right = band_nodes(self.mesh, lambda P: np.isclose(P[:, 0], L / 2))
        self.tip = np.nonzero(np.isclose(X[:, 0], L / 2))[0]
        self.load = NodalLoad.total(self.mesh, self.tip, (0.0, 0.0, -g.F_tip))
        self.deployed_constraints = [Clamp(self.mesh, self.left)]
        self.left_center = X[self.left].mean(axis=0)
        self.rot_left = PrescribedRotation(self.mesh, self.left, axis=(0, 1, 0), center=self.left_center)
        self.rot_right = PrescribedRotation(self.mesh, self.right, axis=(0, 1, 0), center=X[self.right].mean(0),
                                            slide=(1, 0, 0))
        self.folded_constraints = [self.rot_left, self.rot_right]

    @property
    def deployed_forms(self):
        return self.shell + self.load

    def set_fold_angle(self, theta: float) -> None:
        """Rotate the folded-state end blocks by ``theta`` radians per end (opposite sense)."""
        self.rot_right.angle = theta
        self.rot_left.angle = -theta

    def set_energy_factor(self, factor: np.ndarray) -> None:
        """Per-face energy factor (``rho^p``) of the shell."""
        self.shell.density[:] = factor
        self.shell.update_weights()

    def compliance(self, x: np.ndarray) -> float:
        """``C = f . (r - R)`` (mJ) of a deployed state."""
        return float(np.sum(self.load.forces * (x - self.mesh.X)))

    def tip_deflection(self, x: np.ndarray) -> float:
        """Mean -z displacement of the tip nodes (mm)."""
        return float(-(x[self.tip, 2] - self.mesh.X[self.tip, 2]).mean())

    def fold_moment(self, x: np.ndarray, gradient: np.ndarray) -> np.ndarray:
        """(3,) reaction moment (N mm) at the left block about its centroid (fixed by the rotation)."""
        arm = x[self.left] - self.left_center
        return np.cross(arm, gradient[self.left]).sum(axis=0)

    def moment_adjoint_source(self, x: np.ndarray, M: np.ndarray) -> np.ndarray:
        """(N, 3) vector ``a`` with ``d(|M|^2/2) = a . d(grad U)``: ``a_i = M x (x_i - c)`` on the left block."""
        a = np.zeros_like(x)
        a[self.left] = np.cross(M, x[self.left] - self.left_center)
        return a
