"""Small dense linear algebra the exact discretisations share (no SciPy in the dependencies)."""

import numpy as np


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponentials of a stack (..., n, n), or of one matrix: scaling to a norm of at most
    0.25 and squaring, with a 12-term Taylor series (truncation below 3e-18 of the result)."""
    norm = np.max(np.sum(np.abs(a), axis=-1))
    s = max(0, int(np.ceil(np.log2(norm / 0.25))) if norm > 0 else 0)
    x = a / 2.0**s
    eye = np.broadcast_to(np.eye(a.shape[-1]), a.shape)
    out, term = eye.copy(), eye.copy()
    for k in range(1, 13):
        term = term @ x / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out
