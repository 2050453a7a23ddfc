"""Photoactive shell: spontaneous curvature driven by light on the current normal (spec eq. 3.2 at fixed time).

Model
-----
Per face, with ``n`` the face's *current* unit normal ``(e1 x e2)/|e1 x e2|``::

    h*(x) = h_bar - I (m . n(x)) kappa0          (mixed tensors, units 1/length)
    b*(x) = b_bar - I (m . n(x)) K0              (covariant, K0 = A kappa0, see ``kappa0``)

``m`` is the light's propagation direction (``light.light_direction``), ``I``
the non-dimensional intensity (a curvature in units of the inverse film
radius), ``kappa0`` the unit spontaneous curvature (isotropic ``Id`` or nematic
``d d - 1/2 d_perp d_perp``).

Sign: the light comes from ``-m``; the lit face is the one whose outward
normal ``n_lit`` satisfies ``m . n_lit < 0``; it contracts, so the film curls
toward the light.  With the core's convention (``b = -e_a . dn/dxi_b``:
curvature is positive where the surface bends toward ``n``), a flat sheet with
normal ``+z`` lit from above (``m = -z``, ``m . n = -1``) gets ``h* = +I Id``:
its edges rise toward the light.  The formula is linear in ``n`` and ``b``
flips sign with ``n``, so flipping the mesh orientation changes nothing: ``m . n``
is taken on the mesh's own normal, and the face that is actually lit (either
one, ``-sign(m . n) n``) gets the effective intensity ``I |m . n|``.  A face
turned edge-on to the light (``m . n = 0``) is not actuated.  Both faces are
photoactive and there is no self-shadowing.

Coupling: why the energy is minimized with ``b*(x)`` inside (``coupling="variational"``)
----------------------------------------------------------------------------------------
Because ``n`` is the current normal, ``b*`` moves with the deformation.  The
default treats the spontaneous curvature as a function of the state and
finds stationary points (minima) of

    Pi(x) = E_shell(x; b*(x))

with the exact gradient and Hessian of that composition: the form layer's
photoactive density (``ddg_shell.shell.photoactive``) takes the face normal
from the geometry layer, so its derivatives through ``d(m . n)/dx`` come out
of the shared assembler with the rest.  Reasons:

* it is the thesis's problem: eq. 3.7 calls ``E + springs`` "the energy to
  minimize", and the analytic cylinder model (eqs. 3.4-3.6) minimizes over
  the radius with ``h* = I cos(y / rho)`` depending on it;
* the sunflower (section 3.3) needs it: the elastic energy at *frozen* ``b*``
  is invariant under rigid rotations, so a frozen-``b*`` fixed point gives a
  hinge no net moment (no rotation toward the light, whatever the spring) and
  a pinned sheet no preferred orientation, while ``Pi`` prefers orientations
  with less light-induced curvature: a pinned sheet turns edge-on to the
  light (``m . n = 0``, zero bending), a spring hinge trades bending for
  spring energy;
* ``Pi``'s Hessian is symmetric and exact, so Newton converges quadratically
  and stability (bifurcations) is read from its eigenvalues and inertia;
  there is no outer tolerance for the state to depend on.

Caveat: physically the photo-induced curvature is a history variable (eq.
3.2 with its relaxation time); putting its fixed-time value inside the
energy is the thesis's model, not a consequence of a potential.  The other
reading, mechanical equilibrium at a ``b*`` that is merely consistent with
the final normals, is ``coupling="frozen"``: the shell is evaluated with ``b*``
held at a stored state (``freeze``), and ``staggered.solve_staggered``
iterates it to a fixed point (kept for comparison; at I = 0.5 the two
readings differ by a few percent in curvature, see the chapter-3 report).
"""

from __future__ import annotations

import numpy as np

from ..forms import Form, ShellEnergy
from ..shell.photoactive import photoactive
from . import geometry, kappa0 as k0
from .light import light_direction


class PhotoactiveShell(Form):
    """A ``ShellEnergy`` whose spontaneous curvature follows the light on the current normal.

    Parameters
    ----------
    shell : ShellEnergy
        The passive shell with the Neo-Hookean law (its ``reference_b`` is ``b_bar``); its
        mesh, rest state and weights are used, its ``bstar`` is left alone.
    kappa0 : (F, 3) array, optional
        Covariant unit spontaneous curvature ``K0`` (``kappa0.isotropic`` or
        ``kappa0.nematic``); default isotropic.
    intensity : float
        Non-dimensional intensity ``I`` (1 / length in the mesh's units).
    psi, theta : float
        Light direction angles (radians), spec eq. 3.3; or pass ``direction``.
    direction : (3,) array, optional
        Propagation direction ``m`` (normalized), overrides psi/theta.
    coupling : "variational" (default) or "frozen" (module docstring).
    """

    def __init__(self, shell: ShellEnergy, kappa0=None, intensity: float = 0.0, psi: float = 0.0,
                 theta: float = 0.0, direction=None, coupling: str = "variational"):
        if not isinstance(shell, ShellEnergy):
            raise TypeError("shell must be a ShellEnergy")
        if shell.law.name != "neo_hookean":
            raise ValueError(f"the photoactive density is Neo-Hookean; the shell's law is {shell.law.name!r}")
        if coupling not in ("variational", "frozen"):
            raise ValueError(f"coupling must be 'variational' or 'frozen'; got {coupling!r}")
        self.shell = shell
        self.mesh = shell.mesh
        self.n_vertices = shell.n_vertices
        F = self.mesh.n_faces
        K0 = k0.isotropic(self.mesh) if kappa0 is None else np.asarray(kappa0, dtype=np.float64)
        if K0.shape != (F, 3):
            raise ValueError(f"kappa0 must have shape ({F}, 3); got {K0.shape}")
        self.kappa0 = np.ascontiguousarray(K0)
        self.coupling = coupling
        self.intensity = float(intensity)
        self.direction = light_direction(psi, theta)
        if direction is not None:
            self.set_light(direction=direction)
        self._frozen_c = None

    # ------------------------------------------------------------ parameters
    def set_light(self, intensity=None, psi=None, theta=None, direction=None):
        """Change the intensity and/or the direction (angles in radians, or a vector ``direction``)."""
        if intensity is not None:
            self.intensity = float(intensity)
        if direction is not None:
            m = np.asarray(direction, dtype=np.float64)
            if m.shape != (3,) or not np.linalg.norm(m) > 0:
                raise ValueError("direction must be a non-zero 3-vector")
            self.direction = m / np.linalg.norm(m)
        elif psi is not None or theta is not None:
            old_psi = np.arccos(np.clip(-self.direction[2], -1, 1))
            old_theta = np.arctan2(self.direction[1], self.direction[0])
            self.direction = light_direction(old_psi if psi is None else psi, old_theta if theta is None else theta)

    def illumination(self, x) -> np.ndarray:
        """(F,) ``m . n`` on the current face normals (-1: face normal points at the light)."""
        return self.mesh.face_normals(np.asarray(x, dtype=np.float64).reshape(-1, 3)) @ self.direction

    def bstar_of(self, c) -> np.ndarray:
        """(F, 3) spontaneous second fundamental form for per-face illumination ``c = m . n``."""
        return self.shell.reference_b - self.intensity * np.asarray(c)[:, None] * self.kappa0

    def bstar(self, x) -> np.ndarray:
        """(F, 3) ``b*(x) = b_bar - I (m . n(x)) K0`` at positions x."""
        return self.bstar_of(self.illumination(x))

    def spontaneous_curvature(self, x) -> np.ndarray:
        """(F, 2, 2) mixed spontaneous curvature ``h* = A^-1 b*(x)`` (1/length)."""
        return geometry.mixed(self.shell.ainv, self.bstar(x))

    def freeze(self, x=None, c=None):
        """Hold ``b*`` at the illumination of state x (or the given ``c``) for ``coupling="frozen"``."""
        self._frozen_c = self.illumination(x) if c is None else np.asarray(c, dtype=np.float64).copy()

    # ------------------------------------------------------------ evaluation
    def _run(self, x, order: int):
        """(stretching, bending, gradient, Hessian): the photoactive density (``shell.photoactive``: b*(n)
        inside, exact derivatives from the geometry layer) or, frozen, the shell at the frozen ``b*``."""
        if self.coupling == "frozen":
            if self._frozen_c is None:
                raise RuntimeError("coupling='frozen' needs freeze(x) before evaluation")
            return self.shell.evaluate_density(self.shell.law, x, order, bstar=self.bstar_of(self._frozen_c))
        return self.shell.evaluate_density(photoactive(self.intensity, self.direction), x, order,
                                           bstar=self.shell.reference_b, face_data=self.kappa0)

    def evaluate(self, x, order: int = 2):
        es, eb, grad, hess = self._run(x, order)
        return es + eb, grad, hess

    # ------------------------------------------------------------ read-outs
    def energy_parts(self, x) -> tuple[float, float]:
        """(stretching, bending) energies at x with ``b*`` consistent with x (or frozen)."""
        es, eb, _, _ = self._run(x, 0)
        return es, eb

    def principal_curvatures(self, x) -> np.ndarray:
        """(F, 2) principal curvatures of the current surface (ascending), as ``ShellEnergy``."""
        return self.shell.principal_curvatures(x)
