"""The nudged elastic band force on a chain of images (spec eqs. 6.1-6.3).

A band is an array ``images`` of shape ``(K + 1, n)``: image 0 and image K
are the fixed end states, images 1..K-1 move.  With energies ``V_k`` and
gradients ``g_k``, the force on interior image k is

    sigma_k = -g_k + (g_k . tau_k) tau_k                            (eq. 6.1, perpendicular true force)
              + k_s (|r_{k+1} - r_k| - |r_k - r_{k-1}|) tau_k        (eq. 6.2, tangential spring force)

with the unit tangent ``tau_k`` of ``improved_tangents`` (Henkelman &
Jonsson, JCP 113, 9978, 2000).  The climbing image (Henkelman, Uberuaga &
Jonsson, JCP 113, 9901, 2000) has no spring force and its tangential
gradient force inverted: ``sigma_c = -g_c + 2 (g_c . tau_c) tau_c``.
Distances are Euclidean in the unknowns (length units); forces have the
gradient's units (force).
"""

from __future__ import annotations

import numpy as np


def improved_tangents(images: np.ndarray, energies: np.ndarray) -> np.ndarray:
    """Unit tangents (K - 1, n) at the interior images.

    Uphill neighbour's difference where the energy is monotone through image
    k; where image k is an extremum, both differences weighted by the energy
    steps ``max / min(|V_k+1 - V_k|, |V_k-1 - V_k|)`` toward the higher
    neighbour, so the tangent turns smoothly at the top of the band.
    """
    images = np.asarray(images, dtype=np.float64)
    energies = np.asarray(energies, dtype=np.float64)
    t_plus = images[2:] - images[1:-1]
    t_minus = images[1:-1] - images[:-2]
    v_prev, v_here, v_next = energies[:-2], energies[1:-1], energies[2:]
    d_next, d_prev = np.abs(v_next - v_here), np.abs(v_prev - v_here)
    d_max, d_min = np.maximum(d_next, d_prev)[:, None], np.minimum(d_next, d_prev)[:, None]
    mixed = np.where((v_next > v_prev)[:, None], t_plus * d_max + t_minus * d_min,
                     t_plus * d_min + t_minus * d_max)
    rising = ((v_next > v_here) & (v_here > v_prev))[:, None]
    falling = ((v_next < v_here) & (v_here < v_prev))[:, None]
    tau = np.where(rising, t_plus, np.where(falling, t_minus, mixed))
    norms = np.linalg.norm(tau, axis=1, keepdims=True)
    return tau / np.maximum(norms, 1e-300)


def neb_forces(images: np.ndarray, energies: np.ndarray, gradients: np.ndarray, k_spring: float,
               climbing: int | None = None) -> np.ndarray:
    """NEB forces (K - 1, n) on the interior images.

    Parameters
    ----------
    images : (K + 1, n) band, end states included.
    energies : (K + 1,) image energies.
    gradients : (K - 1, n) energy gradients at the interior images.
    k_spring : spring stiffness (force / length).
    climbing : index (1..K-1, into ``images``) of the climbing image, or None.
    """
    tau = improved_tangents(images, energies)
    g = np.asarray(gradients, dtype=np.float64)
    g_par = np.einsum("kn,kn->k", g, tau)[:, None] * tau
    lengths = np.linalg.norm(np.diff(images, axis=0), axis=1)
    spring = k_spring * (lengths[1:] - lengths[:-1])[:, None] * tau
    force = -g + g_par + spring
    if climbing is not None:
        c = int(climbing) - 1
        if not 0 <= c < len(force):
            raise ValueError(f"climbing image {climbing} is not an interior image (1..{len(force)})")
        force[c] = -g[c] + 2.0 * g_par[c]
    return force


def arc_length(images: np.ndarray) -> np.ndarray:
    """(K + 1,) cumulative Euclidean distance along the band, 0 at image 0 (length units)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(images, axis=0), axis=1))])
