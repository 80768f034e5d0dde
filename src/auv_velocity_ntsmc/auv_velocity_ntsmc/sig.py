"""The sign-preserving power ``sig(x)^a = |x|^a sign(x)`` of spec section 0.

:func:`sig` (arrays) and its compiled scalar kernel :func:`sig_kernel` (numba), which the
controllers' step kernels call.
"""

from __future__ import annotations

from numba import njit
import numpy as np
from numpy.typing import NDArray

__all__ = ['sig', 'sig_kernel', 'sig_array_kernel']


def sig(x: NDArray[np.float64], a: float) -> NDArray[np.float64]:
    """Sign-preserving power ``sig(x)^a = |x|^a sign(x)`` (spec section 0), elementwise.

    Real for every real ``x`` and ``a > 0``; ``sig(0)^a = 0``.
    """
    arr = np.ascontiguousarray(x, dtype=float)
    return sig_array_kernel(arr.ravel(), float(a)).reshape(arr.shape)


@njit(cache=True)
def sig_kernel(x: float, a: float) -> float:
    """Compiled scalar ``|x|^a sign(x)`` (:func:`sig`)."""
    sign = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    return abs(x) ** a * sign


@njit(cache=True)
def sig_array_kernel(x: NDArray[np.float64], a: float) -> NDArray[np.float64]:
    """:func:`sig_kernel` over a 1-D array."""
    out = np.empty(x.size)
    for i in range(x.size):
        out[i] = sig_kernel(x[i], a)
    return out
