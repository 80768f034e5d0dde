"""The MPC's swarm fitness: the quadratic cost plus a quadratic penalty on the row bounds.

Spec references: MODEL_SPEC 6.1. :class:`QuadraticPenaltyFitness` is ``E(x) = 1/2 x^T H x +
f^T x + const + rho sum_i viol_i(x)^2`` written as one sum of squares, so that the fitness of
a whole swarm is one matrix product (:func:`quadratic_cost_kernel`, compiled with numba; the
product goes through BLAS as numpy's did, same bits). :class:`~auv_guidance_mpc.pso.ParticleSwarm`
recognises this fitness and runs its whole loop, fitness included, in one kernel
(:func:`auv_guidance_mpc.pso.swarm_loop_kernel`).
"""

from __future__ import annotations

from collections.abc import Callable
import math

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dpotrf, dtrtrs

from auv_msgs_py.validation import as_scalar

__all__ = ['QuadraticPenaltyFitness', 'quadratic_cost_kernel']


@njit(cache=True)
def quadratic_cost_kernel(W: NDArray[np.float64], ones: NDArray[np.float64], dim: int,
                          x_aug: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """``E(x) - shift`` of a :class:`QuadraticPenaltyFitness` for the columns of ``x_aug``."""
    buf = W @ x_aug                     # BLAS, as numpy's matmul computed it
    rows, n = buf.shape
    for r in range(dim, rows):
        for i in range(n):
            buf[r, i] = max(buf[r, i], 0.0)
    for r in range(rows):
        for i in range(n):
            buf[r, i] = buf[r, i] * buf[r, i]
    out[:] = ones @ buf



class QuadraticPenaltyFitness:
    """Fast swarm fitness ``E(x) = 1/2 x^T H x + f^T x + const + rho sum_i viol_i(x)^2``.

    ``viol_i = max(lower_i - a_i x, a_i x - upper_i, 0)`` for two-sided rows (spec 6.1: the
    velocity and theta rows of 5.5 by penalty, the box by clamping). With the Cholesky
    factor ``H = L L^T`` and ``b = L^-1 f`` both parts are sums of squares::

        E = || Y ||^2 + const - 1/2 b^T b,
        Y = [ sqrt(1/2) (L^T x + b) ;  relu(sqrt(rho) (A x - upper)) ;
              relu(sqrt(rho) (lower - A x)) ]

    (at most one of the two row terms is non-zero since ``lower <= upper``), so one matrix
    product ``W [X^T; 1]`` for the whole swarm, a relu on the row part, a square and a sum
    give every particle's fitness.

    Parameters
    ----------
    H : array_like, shape (D, D)
        Symmetric positive definite.
    f : array_like, shape (D,)
    const : float
    A : array_like, shape (m, D), optional
    lower, upper : array_like, shape (m,), optional
        Finite row bounds, ``lower <= upper``.
    penalty : float
        ``rho`` (> 0), 1e4 by default [D].
    """

    def __init__(self, H: ArrayLike, f: ArrayLike, const: float = 0.0,
                 A: ArrayLike | None = None, lower: ArrayLike | None = None,
                 upper: ArrayLike | None = None, penalty: float = 1e4) -> None:
        H = np.asarray(H, dtype=float)
        dim = H.shape[0] if H.ndim == 2 else -1
        if H.shape != (dim, dim) or dim < 1:
            raise ValueError(f'H: expected a square matrix (D, D), got shape {H.shape}')
        f = np.asarray(f, dtype=float)
        if f.shape != (dim,):
            raise ValueError(f'f: expected shape ({dim},), got shape {f.shape}')
        sym = H + H.T
        sym *= 0.5
        chol, info = dpotrf(sym, lower=1, clean=1)
        if info != 0 or not np.isfinite(chol).all():
            raise ValueError('H: expected a symmetric positive definite matrix')
        b, _ = dtrtrs(chol, f, lower=1)
        m = 0
        if A is not None:
            A = np.asarray(A, dtype=float).reshape(-1, dim)
            lower = np.asarray(lower, dtype=float)
            upper = np.asarray(upper, dtype=float)
            m = A.shape[0]
            if lower.shape != (m,) or upper.shape != (m,):
                raise ValueError(f'lower, upper: expected shape ({m},) to match A')
            if not (np.isfinite(lower).all() and np.isfinite(upper).all()
                    and (lower <= upper).all()):
                raise ValueError('lower, upper: expected finite bounds with lower <= upper')
            root = math.sqrt(as_scalar('penalty', penalty, lower=0.0, strict=True))
        # W = [sqrt(1/2) [L^T, b]; root [A, -upper]; root [-A, lower]], shape (D + 2m, D + 1)
        W = np.empty((dim + 2 * m, dim + 1))
        half = math.sqrt(0.5)
        np.multiply(chol.T, half, out=W[:dim, :dim])
        np.multiply(b, half, out=W[:dim, dim])
        if m:  # A, lower, upper are the arrays checked above (mypy keeps the argument types)
            np.multiply(A, root, out=W[dim:dim + m, :dim])  # type: ignore[arg-type]
            np.multiply(upper, -root, out=W[dim:dim + m, dim])  # type: ignore[arg-type]
            np.negative(W[dim:dim + m], out=W[dim + m:])
            W[dim + m:, dim] = root * lower  # type: ignore[operator]
        self.dim = dim
        self.n_rows = m
        self._W = W
        self._shift = float(const) - 0.5 * float(b @ b)
        self._ones = np.ones(W.shape[0])

    def __call__(self, X: ArrayLike) -> NDArray[np.float64]:
        """Fitness of each row of ``X`` (N, D) -> (N,); a 1-D ``x`` (D,) gives shape (1,)."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f'X: expected shape (N, {self.dim}), got shape {X.shape}')
        W, dim = self._W, self.dim
        buf = W[:, :dim] @ X.T
        buf += W[:, dim:]
        if self.n_rows:
            np.maximum(buf[dim:], 0.0, out=buf[dim:])
        np.square(buf, out=buf)
        out = self._ones @ buf
        out += self._shift
        return out

    def swarm_kernel(self, n: int) -> tuple[Callable[[NDArray[np.float64],
                                                      NDArray[np.float64]], None], float]:
        """Evaluator of a dimension-major swarm of ``n`` particles, used by
        :class:`ParticleSwarm`.

        Parameters
        ----------
        n : int
            Swarm size.

        Returns
        -------
        evaluate : callable
            ``evaluate(x_aug, out)``: ``x_aug`` of shape (D + 1, n) holds the positions in
            its first ``D`` rows and ones in the last; writes ``E(x) - shift`` into ``out``
            (n,). No checks, no allocation.
        shift : float
            The constant left out of ``evaluate`` (it changes no comparison).
        """
        W, dim, ones = self._W, self.dim, self._ones

        def evaluate(x_aug: NDArray[np.float64], out: NDArray[np.float64]) -> None:
            quadratic_cost_kernel(W, ones, dim, x_aug, out)
        return evaluate, self._shift
