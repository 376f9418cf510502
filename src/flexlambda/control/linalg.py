"""Small dense algebra for per-sample code, where LAPACK's call overhead dominates."""
from __future__ import annotations

import numpy as np


def solve2(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with A x = b for a 2 x 2 A (Cramer's rule)."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return np.array([(A[1, 1] * b[0] - A[0, 1] * b[1]) / det, (A[0, 0] * b[1] - A[1, 0] * b[0]) / det])
