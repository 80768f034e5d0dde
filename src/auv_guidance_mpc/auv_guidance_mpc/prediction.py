"""Incremental kinematic prediction model of the MPC (MODEL_SPEC 5.1-5.5 and 5.7).

State ``X(k) = [eta(k); v(k-1)]`` (10,), input ``dv(k) = v(k) - v(k-1)`` (5,), forward Euler
with the sampling time ``Ts`` [s] (eq. 11-12)::

    eta(k+1) = eta(k) + Ts J(eta(k)) v(k)

Decision vector ``dU = [dv(k|k); ...; dv(k+Nc-1|k)]`` of dimension ``D = 5 Nc``; the moves
after ``Nc`` are zero, i.e. the velocity is held at ``v(k+Nc-1|k)`` (spec 5.2).

Two predictions are offered:

* **frozen J** (the paper, eq. 17-19): ``J_k = J(eta(k))`` over the whole horizon, giving the
  linear condensed form ``Y = Phi X(k) + Theta dU`` and a strictly convex QP (5.3-5.6);
* **rollout** (5.7): ``J`` re-evaluated along the predicted path. Because ``theta_dot = q``
  does not depend on ``eta``, the angles of every step follow from cumulative sums and the
  whole rollout is vectorised over many candidate ``dU`` at once (no loop over steps).

Conventions: ``eta = [x, y, z, theta, psi]`` [m, m, m, rad, rad] (NED), ``v = [u, v, w, q, r]``
[m/s, m/s, m/s, rad/s, rad/s] (body FRD); stacked vectors are time-major (block ``i`` holds
the 5 DOF of step ``i``).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ['IncrementalModel', 'QuadraticCost', 'LinearConstraints', 'gain_matrix',
           'velocity_sequence_matrix', 'quadratic_cost_data_kernel', 'constraint_bounds_kernel',
           'violation_kernel']

_IDX_Q = 3  # pitch rate q in nu; theta_dot = q (row 4 of J is e_4 for every eta)


@njit(cache=True)
def _pairwise_sum(a: NDArray[np.float64]) -> float:
    """Sum of a contiguous 1-D array in numpy's order (``np.sum``: eight interleaved partial
    sums up to 128 entries, halves above), so that the result has numpy's bits."""
    n = a.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    if n <= 128:
        r = a[:8].copy()
        i = 8
        while i < n - n % 8:
            for k in range(8):
                r[k] += a[i + k]
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        while i < n:
            res += a[i]
            i += 1
        return res
    half = n // 2
    half -= half % 8
    return _pairwise_sum(a[:half]) + _pairwise_sum(a[half:])


@njit(cache=True)
def quadratic_cost_data_kernel(av: NDArray[np.float64], aga: NDArray[np.float64],
                               eta: NDArray[np.float64], eta_ref: NDArray[np.float64],
                               gx: NDArray[np.float64], gdv: NDArray[np.float64],
                               GtG: NDArray[np.float64], steps: NDArray[np.float64],
                               Hq: NDArray[np.float64], weighted: NDArray[np.float64]) -> float:
    """The elementwise part of :meth:`IncrementalModel.quadratic_cost`, in numpy's order.

    From ``av = A v(k-1)`` and ``aga = A^T Gamma_x A`` (``A = Ts J``; the two BLAS products
    stay numpy's), fill ``Hq = 2 (G^T G) (x) aga + 2 (I (x) Gamma_dv)`` and
    ``weighted = E Gamma_x`` (the free-response error ``E`` weighted, (Np, 5)), and return
    ``const = sum(E * E * gamma_x)`` summed as ``np.sum`` sums.
    """
    n_p = steps.shape[0]
    n_c = GtG.shape[0]
    sq = np.empty(n_p * 5)
    for i in range(n_p):
        for a in range(5):
            e = (eta[a] - eta_ref[i, a]) + steps[i] * av[a]
            weighted[i, a] = e * gx[a]
            sq[5 * i + a] = e * e * gx[a]
    for j in range(n_c):
        for l in range(n_c):
            g = GtG[j, l]
            for a in range(5):
                for b in range(5):
                    Hq[5 * j + a, 5 * l + b] = (g * aga[a, b]) * 2.0
    for k in range(5 * n_c):
        Hq[k, k] += 2.0 * gdv[k % 5]
    return _pairwise_sum(sq)


@njit(cache=True)
def constraint_bounds_kernel(eta: NDArray[np.float64], v_prev: NDArray[np.float64],
                             dv_max: NDArray[np.float64], v_max: NDArray[np.float64],
                             theta_max: float, Ts: float, steps: NDArray[np.float64],
                             theta_reach: NDArray[np.float64], upper: NDArray[np.float64],
                             lower: NDArray[np.float64]) -> None:
    """Fill the stacked bounds ``[ub; upper rows]`` and ``[lb; lower rows]`` of
    :meth:`IncrementalModel.constraints` (``D`` box entries, ``D`` velocity rows, ``Np``
    theta rows)."""
    n_p = steps.shape[0]
    dim = (upper.shape[0] - n_p) // 2
    for k in range(dim):
        a = k % 5
        upper[k] = dv_max[a]
        lower[k] = -dv_max[a]
        reach = (k // 5 + 1.0) * dv_max[a]
        lo = -v_max[a] - v_prev[a]
        hi = v_max[a] - v_prev[a]
        lower[dim + k] = min(max(lo, -reach), reach)
        upper[dim + k] = min(max(hi, -reach), reach)
    for i in range(n_p):
        base = eta[_IDX_Q] + Ts * steps[i] * v_prev[_IDX_Q]
        reach = theta_reach[i] * dv_max[_IDX_Q]
        lower[2 * dim + i] = min(max(-theta_max - base, -reach), reach)
        upper[2 * dim + i] = min(max(theta_max - base, -reach), reach)


@njit(cache=True)
def violation_kernel(x: NDArray[np.float64], lb: NDArray[np.float64], ub: NDArray[np.float64],
                     s: NDArray[np.float64], lower: NDArray[np.float64],
                     upper: NDArray[np.float64]) -> float:
    """``max(lb - x, x - ub, lower - s, upper - s, 0)`` over every entry, NaN if any entry is
    NaN (what ``np.max`` of those gives; the differences are the same single roundings)."""
    worst = 0.0
    for i in range(x.shape[0]):
        a, b = lb[i] - x[i], x[i] - ub[i]
        if a != a or b != b:
            return np.nan
        worst = max(worst, a, b)
    for i in range(s.shape[0]):
        a, b = lower[i] - s[i], s[i] - upper[i]
        if a != a or b != b:
            return np.nan
        worst = max(worst, a, b)
    return worst


def gain_matrix(Np: int, Nc: int) -> NDArray[np.float64]:
    """``G_ij = max(i - j, 0)``, i = 1..Np, j = 0..Nc-1 (spec 5.3), shape (Np, Nc)."""
    i = np.arange(1, Np + 1)[:, None]
    j = np.arange(Nc)[None, :]
    return np.maximum(i - j, 0).astype(float)


def velocity_sequence_matrix(Nc: int, Np: int | None = None) -> NDArray[np.float64]:
    """Velocity sequence matrix ``S`` with ``V = 1 (x) v(k-1) + S dU`` (spec 5.3).

    Parameters
    ----------
    Nc : int
        Control horizon.
    Np : int, optional
        If given, rows for ``v(k+j|k)``, j = 0..Np-1 (moves held after Nc); else only
        j = 0..Nc-1, i.e. ``L_Nc (x) I_5`` with ``L_Nc`` lower-triangular ones.

    Returns
    -------
    ndarray, shape (5 Nc, 5 Nc) or (5 Np, 5 Nc)
    """
    rows = Nc if Np is None else Np
    low = (np.arange(rows)[:, None] >= np.arange(Nc)[None, :]).astype(float)
    return np.kron(low, np.eye(5))


@dataclass(frozen=True)
class QuadraticCost:
    """``H(dU) = 1/2 dU^T Hq dU + f^T dU + const`` (spec 5.4); ``const = H(0)``.

    Attributes
    ----------
    Hq : ndarray, shape (D, D)
        Hessian ``2 (Theta^T Qbar Theta + Rbar)``, symmetric positive definite.
    f : ndarray, shape (D,)
        ``2 Theta^T Qbar (Phi X(k) - Y_d)``.
    const : float
        ``(Phi X - Y_d)^T Qbar (Phi X - Y_d)``, the cost of doing nothing.
    """

    Hq: NDArray[np.float64]
    f: NDArray[np.float64]
    const: float

    def __call__(self, dU: ArrayLike) -> NDArray[np.float64] | float:
        """Cost of ``dU`` of shape (D,) (returns float) or (N, D) (returns (N,))."""
        x = np.asarray(dU, dtype=float)
        val = 0.5 * np.sum((x @ self.Hq) * x, axis=-1) + x @ self.f + self.const
        return float(val) if x.ndim == 1 else val


@dataclass(frozen=True)
class LinearConstraints:
    """Box ``lb <= dU <= ub`` plus two-sided rows ``lower <= A dU <= upper`` (spec 5.5).

    Attributes
    ----------
    lb, ub : ndarray, shape (D,)
        Increment box ``1 (x) dv_min``, ``1 (x) dv_max``.
    A : ndarray, shape (m, D)
        Velocity rows (first ``5 Nc``) then theta rows (``Np``).
    lower, upper : ndarray, shape (m,)
        Row bounds (finite, ``lower <= upper``).
    """

    lb: NDArray[np.float64]
    ub: NDArray[np.float64]
    A: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    def stacked(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``([ub; upper], [lb; lower])``, the bounds in DAQP's order (box, then rows)."""
        return (np.concatenate([self.ub, self.upper]), np.concatenate([self.lb, self.lower]))

    def violation(self, dU: ArrayLike) -> float:
        """Largest violation of the box and the rows by ``dU`` (D,), >= 0, in row units."""
        x = np.ascontiguousarray(dU, dtype=float)
        if x.shape != self.lb.shape:
            raise ValueError(f'dU: expected shape {self.lb.shape}, got {x.shape}')
        return violation_kernel(x, self.lb, self.ub, self.A @ x, self.lower, self.upper)

    def without_redundant_rows(self, margin: float = 1e-9) -> LinearConstraints:
        """Drop rows that no point of the box can violate (their penalty is zero there).

        Over the box, ``A_i dU`` ranges over ``A_i c +- |A_i| h`` (centre ``c``, half-width
        ``h``); a row whose range lies inside ``[lower_i, upper_i]`` is redundant. Used to
        shorten the swarm's penalty evaluation without changing its value on the box.
        """
        c = 0.5 * (self.lb + self.ub)
        h = 0.5 * (self.ub - self.lb)
        mid = self.A @ c
        rad = np.abs(self.A) @ h
        keep = (mid - rad < self.lower - margin) | (mid + rad > self.upper + margin)
        return LinearConstraints(self.lb, self.ub, self.A[keep], self.lower[keep],
                                 self.upper[keep])


class IncrementalModel:
    """Condensed incremental model, QP data and rollout for fixed ``Ts``, ``Np``, ``Nc``.

    Parameters
    ----------
    Ts : float
        Sampling time [s], > 0.
    Np : int
        Prediction horizon [samples], >= 1.
    Nc : int
        Control horizon [samples], 1 <= Nc <= Np.
    """

    def __init__(self, Ts: float, Np: int, Nc: int) -> None:
        if not (isinstance(Ts, (int, float)) and math.isfinite(Ts) and Ts > 0.0):
            raise ValueError(f'Ts: expected a finite sampling time > 0 s, got {Ts!r}')
        if not isinstance(Np, (int, np.integer)) or Np < 1:
            raise ValueError(f'Np: expected an integer >= 1, got {Np!r}')
        if not isinstance(Nc, (int, np.integer)) or not 1 <= Nc <= Np:
            raise ValueError(f'Nc: expected an integer in [1, Np={Np}], got {Nc!r}')
        self.Ts, self.Np, self.Nc = float(Ts), int(Np), int(Nc)
        self.dim = 5 * self.Nc
        self.G = gain_matrix(self.Np, self.Nc)
        self.GtG = self.G.T @ self.G
        self.steps = np.arange(1, self.Np + 1, dtype=float)
        self.S_vel = velocity_sequence_matrix(self.Nc)
        self._S_hold_T = velocity_sequence_matrix(self.Nc, self.Np).T.copy()
        e_q = np.zeros((1, 5))
        e_q[0, _IDX_Q] = 1.0
        self.A_theta = self.Ts * np.kron(self.G, e_q)
        self.A_rows = np.vstack([self.S_vel, self.A_theta])
        self._theta_reach = self.Ts * self.G.sum(axis=1)

    # --- frozen-J condensed model (5.3) -------------------------------------------------
    def matrices(self, J: ArrayLike
                 ) -> tuple[NDArray[np.floating[Any]], NDArray[np.floating[Any]]]:
        """Explicit ``Phi`` (5 Np, 10) and ``Theta`` (5 Np, 5 Nc) of ``Y = Phi X + Theta dU``.

        ``Phi = [1_Np (x) I_5, g (x) A_k]``, ``Theta = G (x) A_k`` with ``A_k = Ts J_k`` and
        ``g = [1, ..., Np]``. Meant for inspection and tests; the solvers use the Kronecker
        structure directly.
        """
        A = self.Ts * np.asarray(J, dtype=float)
        phi = np.hstack([np.kron(np.ones((self.Np, 1)), np.eye(5)),
                         np.kron(self.steps[:, None], A)])
        return phi, np.kron(self.G, A)

    def predict(self, J: ArrayLike, eta: ArrayLike, v_prev: ArrayLike,
                dU: ArrayLike) -> NDArray[np.float64]:
        """Frozen-J prediction ``Y(k+i|k)``, i = 1..Np (eq. 17-19 / spec 5.3).

        Parameters
        ----------
        J : array_like, shape (5, 5)
            ``J(eta(k))``.
        eta, v_prev : array_like, shape (5,)
            ``eta(k)`` [m, rad] and ``v(k-1)`` [m/s, rad/s].
        dU : array_like, shape (D,) or (N, D)

        Returns
        -------
        ndarray, shape (Np, 5) or (N, Np, 5)
        """
        A = self.Ts * np.asarray(J, dtype=float)
        x = np.asarray(dU, dtype=float)
        dv = x.reshape(x.shape[:-1] + (self.Nc, 5))
        free = np.asarray(eta, dtype=float) + self.steps[:, None] * np.matmul(A, v_prev)
        return free + np.matmul(self.G, dv) @ A.T

    def quadratic_cost(self, J: ArrayLike, eta: ArrayLike, v_prev: ArrayLike,
                       eta_ref: ArrayLike, gamma_x: ArrayLike,
                       gamma_dv: ArrayLike) -> QuadraticCost:
        """QP data of spec 5.4 from the Kronecker structure (no 50 x 20 matrices formed).

        ``Theta^T Qbar Theta = (G^T G) (x) (A^T Gamma_x A)`` and
        ``Theta^T Qbar e = vec(G^T (E Gamma_x) A)`` with ``E`` the free-response error.
        The BLAS products are numpy calls, the elementwise rest one compiled kernel
        (:func:`quadratic_cost_data_kernel`): the numbers are the numpy formula's, bit for bit.

        Parameters
        ----------
        J : array_like, shape (5, 5)
        eta, v_prev : array_like, shape (5,)
        eta_ref : array_like, shape (Np, 5)
            Reference preview ``eta_d(t_k + i Ts)``, i = 1..Np.
        gamma_x, gamma_dv : array_like, shape (5,)
            Diagonals of ``Gamma_x`` (per step) and ``Gamma_dv`` (per move).

        Returns
        -------
        QuadraticCost
        """
        A = self.Ts * np.asarray(J, dtype=float)
        gx = np.ascontiguousarray(gamma_x, dtype=float)
        Hq = np.empty((self.dim, self.dim))
        weighted = np.empty((self.Np, 5))
        const = quadratic_cost_data_kernel(
            np.matmul(A, v_prev), A.T @ (gx[:, None] * A), np.ascontiguousarray(eta, dtype=float),
            np.ascontiguousarray(eta_ref, dtype=float), gx,
            np.ascontiguousarray(gamma_dv, dtype=float), self.GtG, self.steps, Hq, weighted)
        f = 2.0 * (self.G.T @ weighted @ A).ravel()
        return QuadraticCost(Hq, f, const)

    def constraints(self, eta: ArrayLike, v_prev: ArrayLike, dv_max: ArrayLike,
                    v_max: ArrayLike, theta_max: float) -> LinearConstraints:
        """Constraint set of spec 5.5: dv box, velocity rows, theta rows.

        Velocity rows ``|v(k-1) + sum_{l<=j} dv_l| <= v_max`` (j = 0..Nc-1) and theta rows
        ``|theta(k) + i Ts q(k-1) + Ts sum_j G_ij dq_j| <= theta_max`` (i = 1..Np) are both
        linear in ``dU`` for frozen J and for the rollout alike (``theta_dot = q``).
        Each row bound is clipped into the range the row can reach inside the dv box. When
        ``v(k-1)`` (or theta) is inside its bounds this changes nothing; when it is outside
        (measured anchor) it relaxes the rows to dv-feasibility and keeps the nearest bound
        (the relaxation of spec 5.5, applied to every row), so the set is never empty
        because of the anchor.

        Parameters
        ----------
        eta, v_prev : array_like, shape (5,)
        dv_max, v_max : array_like, shape (5,)
            Symmetric bounds [m/s, rad/s], > 0.
        theta_max : float
            Pitch bound [rad], in (0, pi/2).

        Returns
        -------
        LinearConstraints
        """
        dim = self.dim
        upper = np.empty(2 * dim + self.Np)
        lower = np.empty(2 * dim + self.Np)
        constraint_bounds_kernel(np.ascontiguousarray(eta, dtype=float),
                                 np.ascontiguousarray(v_prev, dtype=float),
                                 np.ascontiguousarray(dv_max, dtype=float),
                                 np.ascontiguousarray(v_max, dtype=float), float(theta_max),
                                 self.Ts, self.steps, self._theta_reach, upper, lower)
        return LinearConstraints(lower[:dim], upper[:dim], self.A_rows, lower[dim:],
                                 upper[dim:])

    # --- nonlinear rollout (5.7) --------------------------------------------------------
    def velocities(self, v_prev: ArrayLike, dU: ArrayLike) -> NDArray[np.float64]:
        """Velocity plan ``v(k+j|k)``, j = 0..Np-1 (held after Nc), shape (N, Np, 5)."""
        x = np.atleast_2d(np.asarray(dU, dtype=float))
        vel = x @ self._S_hold_T
        vel = vel.reshape(x.shape[0], self.Np, 5)
        vel += np.asarray(v_prev, dtype=float)
        return vel

    def rollout(self, eta: ArrayLike, v_prev: ArrayLike, dU: ArrayLike) -> NDArray[np.float64]:
        """Nonlinear prediction with ``J`` re-evaluated at every step (spec 5.7).

        ``eta(k+j+1) = eta(k+j) + Ts J(eta(k+j)) v(k+j)``, ``eta(k)`` = measured. The pitch
        sequence is a cumulative sum of ``q``, yaw a cumulative sum of ``r / cos(theta)``
        and the positions cumulative sums of ``R(theta, psi) [u, v, w]``, all vectorised
        over the candidates.

        Parameters
        ----------
        eta, v_prev : array_like, shape (5,)
        dU : array_like, shape (D,) or (N, D)
            Candidate increment sequences [m/s, rad/s].

        Returns
        -------
        ndarray, shape (N, Np, 5)
            ``eta(k+i|k)``, i = 1..Np (N = 1 for a 1-D ``dU``).
        """
        eta = np.asarray(eta, dtype=float)
        vel = self.velocities(v_prev, dU)
        n, ts = vel.shape[0], self.Ts
        u, v, w, q, r = (vel[:, :, i] for i in range(5))
        out = np.empty((n, self.Np, 5))
        theta_next = out[:, :, 3]
        np.cumsum(q, axis=1, out=theta_next)
        theta_next *= ts
        theta_next += eta[3]
        theta = np.empty((n, self.Np))
        theta[:, 0] = eta[3]
        theta[:, 1:] = theta_next[:, :-1]
        cth, sth = np.cos(theta), np.sin(theta)
        psi_next = out[:, :, 4]
        np.cumsum(r / cth, axis=1, out=psi_next)
        psi_next *= ts
        psi_next += eta[4]
        psi = np.empty((n, self.Np))
        psi[:, 0] = eta[4]
        psi[:, 1:] = psi_next[:, :-1]
        cps, sps = np.cos(psi), np.sin(psi)
        horiz = cth * u + sth * w  # forward speed projected on the horizontal plane
        for k, rate in enumerate((cps * horiz - sps * v, sps * horiz + cps * v,
                                  cth * w - sth * u)):
            np.cumsum(rate, axis=1, out=out[:, :, k])
            out[:, :, k] *= ts
            out[:, :, k] += eta[k]
        return out

    def rollout_cost(self, eta: ArrayLike, v_prev: ArrayLike, dU: ArrayLike,
                     eta_ref: ArrayLike, gamma_x: ArrayLike,
                     gamma_dv: ArrayLike) -> NDArray[np.float64]:
        """Cost ``H`` of spec 5.4 on the rollout prediction, shape (N,) for dU (N, D)."""
        x = np.atleast_2d(np.asarray(dU, dtype=float))
        err = np.subtract(self.rollout(eta, v_prev, x), eta_ref)
        err *= err
        return (err.reshape(x.shape[0], -1) @ np.tile(gamma_x, self.Np)
                + (x * x) @ np.tile(gamma_dv, self.Nc))
