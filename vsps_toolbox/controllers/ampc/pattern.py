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
        self._constants: dict[str, np.ndarray] = {}
        self._frozen = False

    def add(self, name: str, rows, cols, value=None) -> None:
        """Declare block ``name``: entries at ``(rows, cols)`` (broadcast to one shape); with
        ``value``, a constant block whose values are set once here."""
        if self._frozen:
            raise RuntimeError("the pattern is frozen")
        r, c = np.broadcast_arrays(np.asarray(rows, np.int64), np.asarray(cols, np.int64))
        if r.size and (r.min() < 0 or r.max() >= self.shape[0] or c.min() < 0
                       or c.max() >= self.shape[1]):
            raise IndexError(f"block {name!r} reaches outside {self.shape}")
        self._blocks[name] = (r.copy(), c.copy())
        if value is not None:
            self._constants[name] = np.broadcast_to(np.asarray(value, float), r.shape).copy()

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
        sizes = [r.size for r, _ in self._blocks.values()]
        ends = np.cumsum(sizes)
        where = {n: slice(e - k, e) for n, k, e in zip(self._blocks, sizes, ends, strict=True)}
        const = np.zeros(int(ends[-1]) if len(ends) else 0)
        for n, v in self._constants.items():
            const[where[n]] = v.ravel()
        self._const_data = np.bincount(self._inv, weights=const, minlength=self.nnz)
        self._order = [n for n in self._blocks if n not in self._constants]
        self._inv_var = np.concatenate([self._inv[where[n]] for n in self._order]) \
            if self._order else np.zeros(0, np.int64)
        self._frozen = True

    def matrix(self, values: dict[str, np.ndarray]) -> sp.csc_matrix:
        """The CSC matrix for the variable blocks' values (each in its declared shape; the
        constant blocks keep the values they were declared with)."""
        if self._order:
            flat = np.concatenate([np.broadcast_to(values[n], self._blocks[n][0].shape).ravel()
                                   for n in self._order])
            data = self._const_data + np.bincount(self._inv_var, weights=flat,
                                                  minlength=self.nnz)
        else:
            data = self._const_data.copy()
        m = sp.csc_matrix((self.shape[0], self.shape[1]))
        m.data, m.indices, m.indptr = data, self.indices, self.indptr
        return m
