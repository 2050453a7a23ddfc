"""Covariant 2x2 tensors of the faces as (F, 3) entries, and their mixed form (numpy).

The photoactive model keeps its per-face tensors (``b*``, ``K0``) as the three
entries ``(m11, m12, m22)`` in each face's reference basis ``(E1, E2)``, as
``ShellEnergy`` does; ``mixed`` gives the mixed tensor ``A^-1 m``.  The
derivatives of the coupled energy live in the form layer (``ddg_shell.shell``).
"""

from __future__ import annotations

import numpy as np


def sym2(m3: np.ndarray) -> np.ndarray:
    """(F, 2, 2) symmetric matrices from their (F, 3) entries ``(m11, m12, m22)``."""
    m3 = np.asarray(m3)
    return np.stack([m3[:, [0, 1]], m3[:, [1, 2]]], axis=1)


def mixed(ainv: np.ndarray, m3: np.ndarray) -> np.ndarray:
    """(F, 2, 2) mixed tensor ``A^-1 m`` of covariant components ``m3`` (F, 3); ``ainv`` is A^-1 as (F, 3)."""
    return sym2(ainv) @ sym2(m3)
