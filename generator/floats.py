"""Small float products that give the same bits on every machine.

numpy's ``@`` on float vectors and 3 x 3 matrices calls BLAS, whose kernels (chosen
per CPU: SSE3, AVX2 with FMA, AVX-512) sum in different orders and round differently
in the last bit. Generated C prints constants to 17 digits, and the base-parameter
regrouping costs choices on exact zeros and equalities, so a last bit of difference
in a link's inertia gave another machine other (equivalent) C. These use
``math.fsum``: correctly rounded sums, the same everywhere.
"""

from __future__ import annotations

import math

import numpy as np


def dot(u: np.ndarray, v: np.ndarray) -> float:
    """u . v, correctly rounded."""
    return math.fsum(float(a) * float(b) for a, b in zip(np.ravel(u), np.ravel(v), strict=True))


def matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B for small matrices (or A v), each entry a correctly rounded sum."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    if B.ndim == 1:
        return np.array([dot(row, B) for row in A])
    return np.array([[dot(row, col) for col in B.T] for row in A])
