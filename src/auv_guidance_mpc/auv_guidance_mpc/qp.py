"""Exact solution of the frozen-J MPC quadratic program with DAQP (MODEL_SPEC 5.4-5.6).

The problem::

    minimise    1/2 x^T H x + f^T x + const
    subject to  lb <= x <= ub,   lower <= A x <= upper

is strictly convex (``H = 2 (Theta^T Qbar Theta + Rbar) > 0``, spec 5.6), so DAQP's dual
active-set method returns its unique global minimiser to solver tolerance. The paper's
claim that "QP cannot obtain the global optimum" does not hold for its own formulation.

Multipliers follow DAQP's convention: ``H x + f + [I; A]^T lam = 0`` with ``lam > 0`` on an
active upper bound and ``lam < 0`` on an active lower bound (first ``D`` entries: the box,
then the rows).
"""

from __future__ import annotations

from dataclasses import dataclass
import time
from typing import Any

import daqp
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ['QpResult', 'solve_qp', 'solve_stacked', 'DAQP_STATUS', 'SENSE_SOFT']

#: DAQP exit flags and their meaning.
DAQP_STATUS = {
    1: 'optimal',
    2: 'optimal with soft constraints relaxed',
    -1: 'infeasible',
    -2: 'cycling detected',
    -3: 'unbounded',
    -4: 'iteration limit reached',
    -5: 'nonconvex problem',
    -6: 'initial working set overdetermined',
}
#: DAQP's sense flag of a soft row (may be violated when the hard problem is infeasible).
SENSE_SOFT = 8


@dataclass(frozen=True)
class QpResult:
    """Outcome of a QP solve.

    Attributes
    ----------
    x : ndarray, shape (D,)
        Minimiser (NaN-free only when ``success``).
    cost : float
        ``1/2 x^T H x + f^T x + const`` at ``x``.
    iterations : int
        Active-set iterations.
    success : bool
        DAQP exit flag 1 (optimal) or 2 (optimal with soft rows relaxed).
    status : str
        Human-readable exit status (:data:`DAQP_STATUS`).
    exitflag : int
        Raw DAQP exit flag.
    multipliers : ndarray, shape (D + m,)
        Lagrange multipliers of ``[box; rows]`` (module docstring for the sign).
    solve_time_s : float
        Wall time of the DAQP call [s].
    """

    x: NDArray[np.float64]
    cost: float
    iterations: int
    success: bool
    status: str
    exitflag: int
    multipliers: NDArray[np.float64]
    solve_time_s: float


def solve_qp(H: ArrayLike, f: ArrayLike, A: ArrayLike | None = None,
             lower: ArrayLike | None = None, upper: ArrayLike | None = None,
             lb: ArrayLike | None = None, ub: ArrayLike | None = None, const: float = 0.0,
             soft_rows: ArrayLike | None = None, **settings: Any) -> QpResult:
    """Solve a dense convex QP with DAQP.

    Parameters
    ----------
    H : array_like, shape (D, D)
        Symmetric positive definite Hessian.
    f : array_like, shape (D,)
        Linear term.
    A : array_like, shape (m, D), optional
        Constraint rows (``m = 0`` if omitted).
    lower, upper : array_like, shape (m,), optional
        Row bounds (``-inf``/``+inf`` when omitted).
    lb, ub : array_like, shape (D,), optional
        Simple bounds (``-inf``/``+inf`` when omitted).
    const : float
        Constant added to the reported cost.
    soft_rows : array_like of bool, shape (m,), optional
        Rows DAQP may violate if the hard problem is infeasible (exit flag 2).
    **settings
        Passed to ``daqp.solve`` (e.g. ``primal_tol``, ``iter_limit``).

    Returns
    -------
    QpResult
    """
    H = np.ascontiguousarray(H, dtype=float)
    dim = H.shape[0] if H.ndim == 2 else -1
    if H.shape != (dim, dim) or dim < 1:
        raise ValueError(f'H: expected a square matrix (D, D), got shape {H.shape}')
    f = np.ascontiguousarray(f, dtype=float)
    if f.shape != (dim,):
        raise ValueError(f'f: expected shape ({dim},), got shape {f.shape}')
    if A is None:
        A = np.zeros((0, dim))
    A = np.ascontiguousarray(A, dtype=float)
    if A.ndim != 2 or A.shape[1] != dim:
        raise ValueError(f'A: expected shape (m, {dim}), got shape {A.shape}')
    m = A.shape[0]

    def _bound(name, value, size, fill):
        if value is None:
            return np.full(size, fill)
        arr = np.asarray(value, dtype=float)
        if arr.shape != (size,) or np.isnan(arr).any():
            raise ValueError(f'{name}: expected shape ({size},) without NaN, got {arr.shape}')
        return arr

    b_upper = np.concatenate([_bound('ub', ub, dim, np.inf), _bound('upper', upper, m, np.inf)])
    b_lower = np.concatenate([_bound('lb', lb, dim, -np.inf),
                              _bound('lower', lower, m, -np.inf)])
    if (b_lower > b_upper).any():
        raise ValueError('lb, ub, lower, upper: every lower bound must be <= its upper bound')
    sense = np.zeros(dim + m, dtype=np.int32)
    if soft_rows is not None:
        soft = np.asarray(soft_rows, dtype=bool)
        if soft.shape != (m,):
            raise ValueError(f'soft_rows: expected shape ({m},), got shape {soft.shape}')
        sense[dim:][soft] = SENSE_SOFT
    return solve_stacked(H, f, A, b_upper, b_lower, sense, const, **settings)


def solve_stacked(H: NDArray[np.float64], f: NDArray[np.float64], A: NDArray[np.float64],
                  b_upper: NDArray[np.float64], b_lower: NDArray[np.float64],
                  sense: NDArray[np.int32], const: float = 0.0, **settings: Any) -> QpResult:
    """:func:`solve_qp` on data already in DAQP's form, not checked again.

    For callers that built the data themselves (:class:`~auv_guidance_mpc.mpc.MpcGuidance`,
    from :class:`~auv_guidance_mpc.prediction.LinearConstraints`): ``H`` (D, D) and ``A``
    (m, D) C-contiguous float64, ``b_upper`` / ``b_lower`` (D + m,) the box then the rows,
    ``sense`` (D + m,) int32 (0 hard, 8 soft; DAQP writes its working set into it, so pass
    an array that is not reused).
    """
    t0 = time.perf_counter()
    x, _, flag, info = daqp.solve(H, f, A, b_upper, b_lower, sense, **settings)
    elapsed = time.perf_counter() - t0
    x = np.asarray(x, dtype=float)
    cost = float(0.5 * x @ H @ x + f @ x + const)
    return QpResult(x=x, cost=cost, iterations=int(info['iterations']),
                    success=flag in (1, 2), status=DAQP_STATUS.get(flag, f'exit flag {flag}'),
                    exitflag=int(flag), multipliers=np.asarray(info['lam'], dtype=float),
                    solve_time_s=elapsed)
