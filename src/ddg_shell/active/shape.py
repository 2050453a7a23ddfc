"""Shape read-outs: bowl or cylinder, bending direction, tilt of the sheet.

The shape measure pulls each face's current curvature back to the reference
configuration (the *material* curvature tensor ``E A^-1 b A^-1 E^T``, a 3 x 3
tensor in the reference ambient frame, ``E = [E1 E2]``), averages it over the
faces weighted by reference area and reads the x-y block's eigenvalues
``k_major``, ``k_minor`` (``|k_major| >= |k_minor|``):

* ``aspect = |k_minor| / |k_major|``: 1 for a bowl (any axisymmetric shape, the
  average is isotropic), 0 for a cylinder or a cone (one curvature direction
  everywhere); NaN for a flat configuration;
* ``bending_angle``: direction (degrees in [0, 180) from x) along which the
  sheet curves (the major-curvature direction; the cylinder's axis is
  perpendicular to it, ``axis_angle``).

Rigid motions of the current configuration do not change these numbers.
Curvatures are in 1/length (the core's sign: positive toward the normal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constraints import node_indices
from ..forms import ShellEnergy
from .geometry import sym2


@dataclass(frozen=True)
class ShapeMeasure:
    """Area-averaged material curvature of a configuration (see module docstring)."""

    k_major: float
    k_minor: float
    aspect: float
    bending_angle: float
    k_mean_abs: float  # area-averaged mean of |principal curvatures|

    @property
    def axis_angle(self) -> float:
        """Generator (cylinder axis) direction, degrees in [0, 180)."""
        return (self.bending_angle + 90.0) % 180.0

    @property
    def kind(self) -> str:
        """'flat' (no curvature), 'bowl' (aspect > 0.7), 'cylinder' (aspect < 0.3) or 'intermediate'."""
        if np.isnan(self.aspect):
            return "flat"
        return "bowl" if self.aspect > 0.7 else ("cylinder" if self.aspect < 0.3 else "intermediate")


def material_curvature(shell: ShellEnergy, x) -> np.ndarray:
    """(F, 3, 3) current curvature pulled back to the reference frame: ``E A^-1 b A^-1 E^T`` (1/length)."""
    mesh = shell.mesh
    X, f = mesh.X, mesh.faces
    E = np.stack([X[f[:, 1]] - X[f[:, 0]], X[f[:, 2]] - X[f[:, 0]]], axis=2)  # (F, 3, 2)
    Ainv = sym2(shell.ainv)
    h = Ainv @ sym2(shell.second_fundamental_form(x)) @ Ainv
    return E @ h @ E.transpose(0, 2, 1)


def shape_measure(shell: ShellEnergy, x, faces=None) -> ShapeMeasure:
    """Bowl / cylinder measure of configuration x (optionally over a subset of ``faces``)."""
    H = material_curvature(shell, x)
    w = shell.face_area
    k_abs = np.abs(shell.principal_curvatures(x)).mean(axis=1)
    if faces is not None:
        H, w, k_abs = H[faces], w[faces], k_abs[faces]
    mean = np.einsum("f,fij->ij", w, H)[:2, :2] / w.sum()
    vals, vecs = np.linalg.eigh(mean)
    order = np.argsort(-np.abs(vals))
    k_major, k_minor = vals[order]
    v = vecs[:, order[0]]
    angle = float(np.degrees(np.arctan2(v[1], v[0])) % 180.0)
    scale = np.sqrt(w.sum())  # a length: curvatures below 1e-9 / scale count as flat
    aspect = float(abs(k_minor) / abs(k_major)) if abs(k_major) * scale > 1e-9 else float("nan")
    return ShapeMeasure(float(k_major), float(k_minor), aspect, angle, float(w @ k_abs / w.sum()))


def mean_normal(mesh, x) -> np.ndarray:
    """Unit area-weighted mean of the current face normals."""
    n = mesh.face_normals(np.asarray(x), unit=False).sum(axis=0)
    return n / np.linalg.norm(n)


def plane_normal(x, nodes) -> np.ndarray:
    """Unit normal of the least-squares plane through ``x[nodes]`` (indices or mask; sign: positive z component)."""
    x = np.asarray(x).reshape(-1, 3)
    p = x[node_indices(nodes, len(x), "plane_normal nodes")]
    _, _, vt = np.linalg.svd(p - p.mean(axis=0))
    n = vt[-1]
    return n if n[2] >= 0 else -n


def tilt_angle(normal, reference=(0.0, 0.0, 1.0)) -> float:
    """Angle (degrees) between a unit normal and the reference normal."""
    c = float(np.clip(np.dot(normal, reference) / np.linalg.norm(reference), -1.0, 1.0))
    return float(np.degrees(np.arccos(c)))
