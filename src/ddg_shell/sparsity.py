"""Sparsity pattern of the shell Hessian, built once per mesh.

Each face couples the six vertices of its bending stencil (its own three and
the three opposite vertices).  The pattern is stored as a scipy CSR matrix
with vertex-major DOFs (``3 i + c``): the row of DOF ``3u + c`` holds the
columns ``3v + c'`` of every stencil neighbour ``v`` of ``u`` (sorted), so the
3 x 3 block ``(u, v)`` starts at ``indptr[3u] + 3 k(u, v)`` and its row ``c``
is offset by ``c * 3 deg(u)``.  ``block_pos[f, a, b]`` stores that start for
the local slots ``a, b`` of face ``f``; the kernel writes straight into the
CSR data array, so a new Hessian only fills values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class HessianPattern:
    """CSR structure and scatter map of the face-stencil Hessian.

    Attributes
    ----------
    indptr, indices : CSR arrays of the (3N, 3N) pattern.
    block_pos : (F, 6, 6) int64 start of block (slot a, slot b) in the data array (-1 if absent).
    row_stride : (N,) int64 length of the rows of vertex u (3 x number of neighbours).
    """

    n_vertices: int
    indptr: np.ndarray
    indices: np.ndarray
    block_pos: np.ndarray
    row_stride: np.ndarray

    @property
    def nnz(self) -> int:
        return len(self.indices)

    @classmethod
    def from_stencils(cls, stencils: np.ndarray, n_vertices: int) -> "HessianPattern":
        """Pattern of the (F, 6) vertex stencils (``-1`` marks an absent slot)."""
        F = len(stencils)
        u = np.repeat(stencils, 6, axis=1).reshape(F, 6, 6)
        v = np.tile(stencils, (1, 6)).reshape(F, 6, 6)
        valid = (u >= 0) & (v >= 0)
        keys = u.astype(np.int64) * n_vertices + v
        unique_keys = np.unique(keys[valid])
        rows = unique_keys // n_vertices
        cols = unique_keys % n_vertices
        degree = np.bincount(rows, minlength=n_vertices).astype(np.int64)
        first = np.concatenate([[0], np.cumsum(degree)[:-1]])  # first pair index of each row vertex
        block_base = 9 * first  # data offset of vertex row u
        # CSR arrays at DOF level
        row_stride = 3 * degree
        indptr = np.zeros(3 * n_vertices + 1, dtype=np.int64)
        indptr[1:] = np.cumsum(np.repeat(row_stride, 3))
        pair_k = np.arange(len(unique_keys)) - first[rows]  # rank of v among u's neighbours
        indices = np.empty(indptr[-1], dtype=np.int64)
        for c in range(3):
            for cc in range(3):
                pos = block_base[rows] + c * row_stride[rows] + 3 * pair_k + cc
                indices[pos] = 3 * cols + cc
        block_pos = np.full((F, 6, 6), -1, dtype=np.int64)
        idx = np.searchsorted(unique_keys, keys[valid])
        block_pos[valid] = block_base[rows[idx]] + 3 * pair_k[idx]
        index_dtype = np.int32 if indptr[-1] < 2**31 - 1 else np.int64
        return cls(n_vertices, indptr.astype(index_dtype), indices.astype(index_dtype), block_pos, row_stride)

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        """CSR matrix with this pattern and the given data (no copy)."""
        n = 3 * self.n_vertices
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(n, n))
