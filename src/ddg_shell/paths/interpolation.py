"""Initial bands: linear interpolation (spec eq. 6.4) and the vertex-dependent biased one (eq. 6.5).

Both work on arrays of any shape (reduced unknowns ``(n,)`` or positions
``(N, 3)``) and return the stacked band ``(K + 1, *shape)`` with the two end
states unchanged.
"""

from __future__ import annotations

import numpy as np


def interpolate(a: np.ndarray, b: np.ndarray, n_images: int, offset=0.0) -> np.ndarray:
    """Band of ``n_images = K + 1`` states from ``a`` to ``b``.

    Image k is ``(1 - s) a + s b`` with ``s = clip(k / K + offset, 0, 1)``
    for the interior images (k = 1..K-1) and ``s = k / K`` at the ends.
    ``offset`` (scalar or broadcastable to ``a``, e.g. (N, 1) per vertex) is
    the bias of eq. 6.5; 0 gives the linear band of eq. 6.4.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"end states differ in shape: {a.shape} vs {b.shape}")
    if n_images < 3:
        raise ValueError("a band needs at least three images (one movable)")
    K = n_images - 1
    band = np.empty((n_images,) + a.shape)
    band[0], band[K] = a, b
    offset = np.broadcast_to(np.asarray(offset, dtype=np.float64), np.broadcast_shapes(np.shape(offset), a.shape))
    for k in range(1, K):
        s = np.clip(k / K + offset, 0.0, 1.0)
        band[k] = (1.0 - s) * a + s * b
    return band


def radial_bias(points: np.ndarray, center, eps: float) -> np.ndarray:
    """Per-point offset ``eps (1 - r / r_max)`` of eq. 6.5, shape (N, 1).

    ``points`` (N, d) are reference coordinates (the cap uses (x, y));
    ``r = |points - center|`` and ``r_max = max r``.  Points near ``center``
    travel further along the band than points far from it.
    """
    points = np.asarray(points, dtype=np.float64)
    r = np.linalg.norm(points - np.asarray(center, dtype=np.float64), axis=1)
    return (eps * (1.0 - r / r.max()))[:, None]
