"""Sparse matrices whose sparsity pattern is fixed once and whose values change every step.

PIQP's ``update()`` with a pattern different from ``setup()``'s is accepted and silently wrong,
so every matrix the AMPC hands PIQP is built here: the blocks (families of entries) are
declared once, at set-up, by their row and column indices; each step supplies their values in
the same shapes, and the CSC data array is refilled (explicit zeros kept) in one ``bincount``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["FixedPattern"]


class FixedPattern:
    """A sparse matrix of fixed pattern, filled block by block.

    Parameters
    ----------
    shape : tuple of int
        ``(rows, cols)``.
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = (int(shape[0]), int(shape[1]))
        self._blocks: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._frozen = False

    def add(self, name: str, rows, cols) -> None:
        """Declare block ``name``: entries at ``(rows, cols)`` (broadcast to one shape)."""
        if self._frozen:
            raise RuntimeError("the pattern is frozen")
        r, c = np.broadcast_arrays(np.asarray(rows, np.int64), np.asarray(cols, np.int64))
        if r.size and (r.min() < 0 or r.max() >= self.shape[0] or c.min() < 0
                       or c.max() >= self.shape[1]):
            raise IndexError(f"block {name!r} reaches outside {self.shape}")
        self._blocks[name] = (r.copy(), c.copy())

    def block_shape(self, name: str) -> tuple[int, ...]:
        """The shape of the values block ``name`` takes."""
        return self._blocks[name][0].shape

    def freeze(self) -> None:
        """Fix the pattern: the union of every block's entries (duplicates add up)."""
        rows = np.concatenate([r.ravel() for r, _ in self._blocks.values()])
        cols = np.concatenate([c.ravel() for _, c in self._blocks.values()])
        key = cols * self.shape[0] + rows
        uniq, self._inv = np.unique(key, return_inverse=True)
        self.indices = (uniq % self.shape[0]).astype(np.int32)
        counts = np.bincount(uniq // self.shape[0], minlength=self.shape[1])
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        self.nnz = len(uniq)
        self._order = list(self._blocks)
        self._frozen = True

    def matrix(self, values: dict[str, np.ndarray]) -> sp.csc_matrix:
        """The CSC matrix for the blocks' values (every block, in its declared shape)."""
        flat = np.concatenate([np.broadcast_to(values[n], self._blocks[n][0].shape).ravel()
                               for n in self._order])
        data = np.bincount(self._inv, weights=flat, minlength=self.nnz)
        return sp.csc_matrix((data, self.indices, self.indptr), shape=self.shape)
