"""Minimal supports of a closed sphere that leave uniform inflation free (six DOFs, no reaction under a
self-balanced load)."""

from __future__ import annotations

import numpy as np

from ..constraints import Clamp
from ..errors import ConstraintError
from ..mesh.shell_mesh import ShellMesh


def sphere_supports(mesh: ShellMesh, tol: float = 1e-9) -> list:
    """Six fixed DOFs on a sphere centred at the origin (``mesh.sphere``), none against a radial motion.

    The poles ``(0, 0, +-R)`` are fixed in x and y (translations x, y; rotations about x and y), a vertex
    in the half plane ``y = 0, x > 0`` in y (rotation about z) and a vertex on the equator ``z = 0`` in z
    (translation z).  Each fixed component is normal to the radius there, so a uniformly inflated
    sphere meets every support at its reference value and a closed surface under pressure has zero
    reactions.  ``ConstraintError`` when the mesh lacks such vertices (``tol`` relative to the radius;
    ``mesh.sphere`` has them when ``k`` is even).
    """
    X = mesh.X
    R = float(np.linalg.norm(X, axis=1).max())
    near = tol * R

    def one(mask, what):
        found = np.nonzero(mask)[0]
        if found.size == 0:
            raise ConstraintError(f"sphere_supports: no vertex {what} (within {tol:g} R)")
        return found[:1]

    north = one((np.abs(X[:, 0]) < near) & (np.abs(X[:, 1]) < near) & (X[:, 2] > 0), "at the north pole")
    south = one((np.abs(X[:, 0]) < near) & (np.abs(X[:, 1]) < near) & (X[:, 2] < 0), "at the south pole")
    meridian = one((np.abs(X[:, 1]) < near) & (X[:, 0] > near) & (np.abs(X[:, 2]) < R - near),
                   "in the half plane y = 0, x > 0 off the poles")
    equator = one((np.abs(X[:, 2]) < near) & ~np.isin(np.arange(len(X)), meridian), "on the equator z = 0")
    return [Clamp(mesh, np.concatenate([north, south]), components=(0, 1)),
            Clamp(mesh, meridian, components=(1,)), Clamp(mesh, equator, components=(2,))]
