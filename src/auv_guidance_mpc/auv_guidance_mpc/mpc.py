"""MPC guidance law: position reference -> body velocity command (MODEL_SPEC section 5).

Every ``Ts`` the controller predicts ``eta`` over ``Np`` samples from the incremental model
of :mod:`auv_guidance_mpc.prediction`, minimises the tracking cost of eq. 22-28 (spec 5.4)
over the increments ``dU`` (``Nc`` moves) under the constraints of 5.5, and returns
``v_d(k) = v(k-1) + dv*(k|k)`` (eq. 32 with the index slip fixed, 5.9), clipped to the
velocity box. Solvers: APSO (paper), standard PSO (MPC-PSO-SMC baseline) or the exact QP
(DAQP); prediction with frozen J (paper) or the nonlinear rollout (5.7).

Yaw: the measured ``psi`` may be wrapped to [-pi, pi) (it comes from a quaternion) while the
references wind past +-pi. The preview is re-anchored at the measurement,
``psi_ref(i) = psi + ssa(psi_d(t + Ts) - psi) + (psi_d(t + i Ts) - psi_d(t + Ts))`` with
the preview unwrapped, so the QP never sees a 2 pi jump.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
import time
from typing import Any

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.kinematics import jacobian, ssa
from auv_msgs_py.validation import as_vector

from .penalty_fitness import QuadraticPenaltyFitness
from .prediction import IncrementalModel, LinearConstraints, QuadraticCost
from .pso import ParticleSwarm, PsoConfig, PsoResult
from .qp import QpResult, SENSE_SOFT, solve_stacked
from .trajectories import Trajectory

__all__ = ['MpcConfig', 'PsoConfig', 'GuidanceResult', 'MpcGuidance', 'profile_config',
           'PROFILES', 'PREDICTIONS', 'SOLVERS', 'ANCHORS']

PREDICTIONS = ('frozen', 'rollout')
SOLVERS = ('apso', 'pso', 'qp')
ANCHORS = ('measured', 'command')
_TINY = 1e-12


@njit(cache=True)
def preview_yaw_kernel(both: NDArray[np.float64], psi: float) -> bool:
    """Re-anchor the preview's yaw (rows 1.. of ``both``) at the measured ``psi`` in place:
    ``psi + ssa(seq[0] - psi) + (seq - seq[0])`` as numpy computes it. False (nothing
    changed) when an entry is not finite or the yaw jumps by ``pi`` or more between two
    previews (then the caller unwraps it with numpy)."""
    n = both.shape[0]
    for i in range(n):
        for k in range(5):
            if not math.isfinite(both[i, k]):
                return False
    for i in range(2, n):
        if not abs(both[i, 4] - both[i - 1, 4]) < math.pi:
            return False
    first = both[1, 4]
    anchor = psi + (((first - psi) + math.pi) % (2.0 * math.pi) - math.pi)
    for i in range(1, n):
        both[i, 4] = anchor + (both[i, 4] - first)
    return True


@dataclass(frozen=True)
class MpcConfig:
    """MPC settings (paper Table 2 where given, [D] = spec default).

    Attributes
    ----------
    Ts : float
        Sampling time [s] (1.0, spec 5.8).
    Np, Nc : int
        Prediction and control horizons [samples] (10, 4).
    gamma_x : tuple of 5 float
        Diagonal of ``Gamma_x`` (position weight per step) [1/m^2, 1/rad^2], >= 0.
    gamma_dv : tuple of 5 float
        Diagonal of ``Gamma_dv`` (increment weight) [s^2/m^2, s^2/rad^2], > 0.
    dv_max : tuple of 5 float
        Increment bound, ``dv_min = -dv_max`` [m/s, rad/s], > 0.
    v_max : tuple of 5 float
        Velocity bound, ``v_min = -v_max`` [m/s, rad/s], > 0.
    theta_max : float
        Pitch bound on the prediction [rad], in (0, pi/2) (80 deg, spec 1.2).
    prediction : str
        ``'frozen'`` (paper) or ``'rollout'`` (5.7).
    solver : str
        ``'apso'``, ``'pso'`` (standard PSO) or ``'qp'`` (DAQP; with the rollout a
        Gauss-Newton SQP warm-started from the frozen-J QP).
    anchor : str
        ``v(k-1)``: ``'measured'`` ground velocity ``nu`` or the previous ``'command'``.
    penalty : float
        ``rho_pen`` of the swarm fitness on the velocity and theta rows (1e4), > 0.
    warm_start : bool
        Seed particle 0 with the previous solution shifted one move (swarms only).
    compute_gap : bool
        Also solve the exact reference problem each step and report the relative gap.
    rollout_qp_iterations : int
        Gauss-Newton iterations of ``solver='qp'`` with ``prediction='rollout'`` (>= 1).
    feasibility_tol : float
        Constraint violation still reported as success [m/s, rad/s, rad] (1e-3). The swarm
        enforces the rows by penalty, which leaves violations of order
        ``|grad H| / (2 rho)`` (~1e-4 when a velocity row binds); DAQP meets them to 1e-6.
    """

    Ts: float = 1.0
    Np: int = 10
    Nc: int = 4
    gamma_x: tuple[float, ...] = (0.05,) * 5
    gamma_dv: tuple[float, ...] = (1.0,) * 5
    dv_max: tuple[float, ...] = (0.15, 0.1, 0.1, 0.05, 0.05)
    v_max: tuple[float, ...] = (2.0, 2.0, 2.0, 0.5, 0.5)
    theta_max: float = 1.396
    prediction: str = 'frozen'
    solver: str = 'apso'
    anchor: str = 'measured'
    penalty: float = 1e4
    warm_start: bool = False
    compute_gap: bool = False
    rollout_qp_iterations: int = 5
    feasibility_tol: float = 1e-3

    def __post_init__(self) -> None:
        if not (isinstance(self.Ts, (int, float)) and math.isfinite(self.Ts) and self.Ts > 0):
            raise ValueError(f'Ts: expected a finite sampling time > 0 s, got {self.Ts!r}')
        for name, low in (('Np', 1), ('Nc', 1), ('rollout_qp_iterations', 1)):
            val = getattr(self, name)
            if not isinstance(val, (int, np.integer)) or isinstance(val, bool) or val < low:
                raise ValueError(f'{name}: expected an integer >= {low}, got {val!r}')
        if self.Nc > self.Np:
            raise ValueError(f'Nc: expected Nc <= Np = {self.Np}, got {self.Nc}')
        for name, strict, what in (
                ('gamma_x', False, 'weights must be >= 0'),
                ('gamma_dv', True, 'weights must be > 0 (Rbar > 0 keeps the QP strictly '
                                   'convex)'),
                ('dv_max', True, 'bounds must be > 0 (dv_min = -dv_max; a bound <= 0 leaves '
                                 'an empty or degenerate feasible set)'),
                ('v_max', True, 'bounds must be > 0 (v_min = -v_max; a bound <= 0 leaves an '
                                'empty or degenerate feasible set)')):
            vec = as_vector(name, getattr(self, name), 5)
            if np.any(vec < 0.0) or (strict and np.any(vec == 0.0)):
                raise ValueError(f'{name}: {what}, got {vec.tolist()}')
            object.__setattr__(self, name, tuple(float(v) for v in vec))
        th = self.theta_max
        if not (isinstance(th, (int, float)) and 0.0 < th < 0.5 * math.pi):
            raise ValueError(f'theta_max: expected a pitch bound in (0, pi/2) rad (J is '
                             f'singular at pi/2), got {th!r}')
        for name, allowed in (('prediction', PREDICTIONS), ('solver', SOLVERS),
                              ('anchor', ANCHORS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f'{name}: expected one of {allowed}, got '
                                 f'{getattr(self, name)!r}')
        for name in ('penalty', 'feasibility_tol'):
            val = getattr(self, name)
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f'{name}: expected a finite number > 0, got {val!r}')
        for name in ('warm_start', 'compute_gap'):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f'{name}: expected a bool, got {getattr(self, name)!r}')


#: Named configurations. ``'paper'``: APSO of eq. 29-31 (corrected) on the frozen-J model,
#: random initialisation every step, no velocity clamp, absorbing position walls.
#: ``'improved'`` changes only the swarm: the previous solution shifted one move seeds
#: particle 0, and the velocity clamp ``0.5 (ub - lb)`` of spec 6.4 is on (c1 + c2 = 4.1 is
#: outside the stability region of inertia-weight PSO). ``prediction='rollout'`` can be
#: added to any profile as an override. ``'pso'``: the MPC-PSO-SMC baseline, standard PSO
#: with constant inertia (w = 0.7298, c1 = c2 = 1.49618). ``'qp'``: exact DAQP solution.
PROFILES: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    'paper': ({'solver': 'apso', 'warm_start': False}, {'variant': 'apso',
                                                         'v_clamp_frac': None}),
    'improved': ({'solver': 'apso', 'warm_start': True}, {'variant': 'apso',
                                                           'v_clamp_frac': 0.5}),
    'pso': ({'solver': 'pso', 'warm_start': False}, {'variant': 'constant',
                                                      'v_clamp_frac': None}),
    'qp': ({'solver': 'qp'}, {}),
}


def profile_config(name: str, **overrides: Any) -> tuple[MpcConfig, PsoConfig]:
    """Configurations of a named profile (:data:`PROFILES`), with field overrides.

    Parameters
    ----------
    name : str
        ``'paper'``, ``'improved'``, ``'pso'`` or ``'qp'``.
    **overrides
        Any :class:`MpcConfig` or :class:`PsoConfig` field, e.g. ``prediction='rollout'``.

    Returns
    -------
    (MpcConfig, PsoConfig)
    """
    if name not in PROFILES:
        raise ValueError(f'name: expected one of {tuple(PROFILES)}, got {name!r}')
    mpc_kw, pso_kw = (dict(d) for d in PROFILES[name])
    mpc_fields = {f.name for f in fields(MpcConfig)}
    pso_fields = {f.name for f in fields(PsoConfig)}
    for key, val in overrides.items():
        if key in mpc_fields:
            mpc_kw[key] = val
        elif key in pso_fields:
            pso_kw[key] = val
        else:
            raise ValueError(f'{key}: not a field of MpcConfig or PsoConfig')
    return MpcConfig(**mpc_kw), PsoConfig(**pso_kw)


@dataclass(frozen=True)
class GuidanceResult:
    """Output of one MPC step.

    Attributes
    ----------
    v_cmd : ndarray, shape (5,)
        ``clip(v(k-1) + dv*(k|k), -v_max, v_max)`` [m/s, rad/s].
    dv_sequence : ndarray, shape (Nc, 5)
        Optimal increments, inside the dv box.
    eta_ref : ndarray, shape (5,)
        Reference ``eta_d(t)`` as the trajectory gives it.
    eta_preview : ndarray, shape (Np, 5)
        Reference preview used by the cost (yaw re-anchored at the measurement).
    eta_pred : ndarray, shape (Np, 5)
        Predicted ``eta(k+i|k)`` for the solution (same prediction as the cost).
    cost : float
        Tracking cost ``H`` of the solution (no penalty term).
    iterations : int
        Swarm iterations or QP active-set iterations.
    n_evaluations : int
        Fitness / rollout evaluations (0 for the frozen QP).
    solve_time_s : float
        Wall time of building the problem and solving it [s] (gap solve excluded).
    constraint_violation : float
        Largest violation of box, velocity and theta rows by ``dv_sequence``, >= 0.
    success : bool
        Solver success and ``constraint_violation <= feasibility_tol``.
    qp_cost, gap : float
        With ``compute_gap``: the exact reference cost and
        ``(cost - qp_cost) / max(H(0) - qp_cost, 1e-12)`` (spec 12.4); NaN otherwise. With
        the rollout the reference is the Gauss-Newton SQP local optimum (gap may be < 0).
    status : str
        Solver message.
    """

    v_cmd: NDArray[np.float64]
    dv_sequence: NDArray[np.float64]
    eta_ref: NDArray[np.float64]
    eta_preview: NDArray[np.float64]
    eta_pred: NDArray[np.float64]
    cost: float
    iterations: int
    n_evaluations: int
    solve_time_s: float
    constraint_violation: float
    success: bool
    qp_cost: float
    gap: float
    status: str


@dataclass(frozen=True)
class _Problem:
    """Data of one MPC step shared by the solvers."""

    eta: NDArray[np.float64]
    v_prev: NDArray[np.float64]
    preview: NDArray[np.float64]
    jac: NDArray[np.float64]
    quad: QuadraticCost
    cons: LinearConstraints


class MpcGuidance:
    """APSO/PSO/QP MPC guidance loop with one runtime verb, :meth:`step`.

    Parameters
    ----------
    config : MpcConfig
    pso_config : PsoConfig, optional
        Swarm settings; default ``PsoConfig()`` for ``'apso'`` and
        ``PsoConfig(variant='constant')`` for ``'pso'``. Its variant must match the solver.
    rng : numpy.random.Generator, optional
        Seeded generator, required for the swarm solvers. The swarm draws each solve's
        uniforms ahead, on a worker thread between solves (one slab per solve, in order):
        do not use ``rng`` elsewhere while the guidance lives.
    """

    def __init__(self, config: MpcConfig, pso_config: PsoConfig | None = None,
                 rng: np.random.Generator | None = None) -> None:
        if not isinstance(config, MpcConfig):
            raise ValueError(f'config: expected an MpcConfig, got {type(config).__name__}')
        self.config = config
        self.model = IncrementalModel(config.Ts, config.Np, config.Nc)
        self._gx = np.asarray(config.gamma_x)
        self._gdv = np.asarray(config.gamma_dv)
        self._vmax = np.asarray(config.v_max)
        self._swarm: ParticleSwarm | None = None
        if config.solver != 'qp':
            if pso_config is None:
                pso_config = PsoConfig(variant='apso' if config.solver == 'apso' else 'constant')
            if not isinstance(pso_config, PsoConfig):
                raise ValueError(f'pso_config: expected a PsoConfig, got '
                                 f'{type(pso_config).__name__}')
            wanted = ('apso',) if config.solver == 'apso' else ('constant', 'constriction')
            if pso_config.variant not in wanted:
                raise ValueError(f'pso_config: variant {pso_config.variant!r} does not match '
                                 f'solver {config.solver!r} (expected one of {wanted})')
            if not isinstance(rng, np.random.Generator):
                raise ValueError(f'rng: a seeded numpy.random.Generator is required for '
                                 f'solver {config.solver!r}, got {rng!r}')
            self._swarm = ParticleSwarm(pso_config, rng, draw_ahead=self.model.dim)
        self.pso_config = pso_config
        self.reset()

    def reset(self) -> None:
        """Forget the previous solution (warm start) and the previous command (anchor)."""
        self._prev_dU: NDArray[np.float64] | None = None
        self._prev_cmd: NDArray[np.float64] | None = None

    def draw_next(self) -> None:
        """Start drawing the swarm's uniforms for the next solve, between solves
        (:meth:`~auv_guidance_mpc.pso.ParticleSwarm.draw_next`); call it once the step's
        results are out. Without it the next solve draws them itself (the same numbers).
        No-op for the QP."""
        if self._swarm is not None:
            self._swarm.draw_next()

    def wait_for_draw(self) -> None:
        """Block until the swarm's uniforms for the next solve are drawn (they are drawn
        ahead, between solves: :class:`~auv_guidance_mpc.pso.ParticleSwarm` ``draw_ahead``);
        no-op for the QP."""
        if self._swarm is not None:
            self._swarm.wait_for_draw()

    # --- public step --------------------------------------------------------------------
    def step(self, t: float, eta: ArrayLike, nu: ArrayLike,
             reference: Trajectory) -> GuidanceResult:
        """One MPC sample.

        Parameters
        ----------
        t : float
            Sampling instant ``t_k`` [s].
        eta : array_like, shape (5,)
            Measured ``[x, y, z, theta, psi]`` [m, m, m, rad, rad]; psi may be wrapped.
        nu : array_like, shape (5,)
            Measured ground velocity ``[u, v, w, q, r]`` [m/s, rad/s] (body).
        reference : Trajectory
            Reference with ``eta(t)`` (scalar and array time).

        Returns
        -------
        GuidanceResult
        """
        cfg = self.config
        if not (isinstance(t, (int, float, np.integer, np.floating)) and math.isfinite(t)):
            raise ValueError(f't: expected a finite time [s], got {t!r}')
        eta = as_vector('eta', eta, 5)
        nu = as_vector('nu', nu, 5)
        if abs(eta[3]) >= 0.5 * math.pi:
            raise ValueError(f'eta: pitch must satisfy |theta| < pi/2 (J is singular), '
                             f'got {eta[3]}')
        if not callable(getattr(reference, 'eta', None)):
            raise ValueError('reference: expected a Trajectory with an eta(t) method')
        t0 = time.perf_counter()
        anchor_cmd = cfg.anchor == 'command' and self._prev_cmd is not None
        v_prev = self._prev_cmd.copy() if anchor_cmd else nu  # type: ignore[union-attr]
        preview, eta_ref = self._preview(reference, float(t), eta[4])
        jac = jacobian(eta)
        prob = _Problem(eta, v_prev, preview, jac,
                        self.model.quadratic_cost(jac, eta, v_prev, preview, self._gx, self._gdv),
                        self.model.constraints(eta, v_prev, cfg.dv_max, cfg.v_max,
                                               cfg.theta_max))
        if cfg.solver == 'qp':
            sol = self._solve_exact(prob)
        else:
            sol = self._solve_swarm(prob)
        dU, iterations, n_eval, ok, status = sol
        dU = np.minimum(np.maximum(dU, prob.cons.lb), prob.cons.ub)     # np.clip's bits
        cost = self._objective(prob, dU)
        solve_time = time.perf_counter() - t0
        violation = prob.cons.violation(dU)
        v_cmd = np.minimum(np.maximum(v_prev + dU[:5], -self._vmax), self._vmax)
        qp_cost = gap = math.nan
        if cfg.compute_gap:
            ref = sol if cfg.solver == 'qp' else self._solve_exact(prob)
            if ref[3]:
                qp_cost = self._objective(prob, np.clip(ref[0], prob.cons.lb, prob.cons.ub))
                h0 = self._objective(prob, np.zeros_like(dU))
                gap = (cost - qp_cost) / max(h0 - qp_cost, _TINY)
        if cfg.prediction == 'frozen':
            eta_pred = self.model.predict(jac, eta, v_prev, dU)
        else:
            eta_pred = self.model.rollout(eta, v_prev, dU)[0]
        self._prev_dU, self._prev_cmd = dU, v_cmd
        return GuidanceResult(
            v_cmd=v_cmd, dv_sequence=dU.reshape(cfg.Nc, 5), eta_ref=eta_ref,
            eta_preview=preview, eta_pred=eta_pred, cost=cost, iterations=iterations,
            n_evaluations=n_eval, solve_time_s=solve_time, constraint_violation=violation,
            success=bool(ok and violation <= cfg.feasibility_tol), qp_cost=qp_cost, gap=gap,
            status=status)

    # --- problem pieces -----------------------------------------------------------------
    def _preview(self, reference: Trajectory, t: float,
                 psi: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Reference at ``t + i Ts``, i = 1..Np, with yaw re-anchored at the measured psi,
        and the reference at ``t`` (one evaluation of ``reference.eta`` for both)."""
        times = np.empty(self.config.Np + 1)
        times[0] = t
        np.multiply(self.config.Ts, self.model.steps, out=times[1:])
        times[1:] += t
        both = np.array(reference.eta(times), dtype=float)
        if both.shape != (self.config.Np + 1, 5):
            raise ValueError(f'reference: eta(times) must return finite values of shape '
                             f'({self.config.Np + 1}, 5), got {both.shape}')
        ref = both[1:]
        if not preview_yaw_kernel(both, float(psi)):     # a 2 pi jump in the preview's yaw
            if not np.isfinite(both).all():
                raise ValueError('reference: eta(times) must return finite values')
            seq = np.unwrap(ref[:, 4])
            ref[:, 4] = psi + ssa(seq[0] - psi) + (seq - seq[0])
        return ref, both[0]

    def _objective(self, prob: _Problem, dU: NDArray[np.float64]) -> float:
        if self.config.prediction == 'frozen':
            return float(prob.quad(dU))
        return float(self.model.rollout_cost(prob.eta, prob.v_prev, dU, prob.preview,
                                             self._gx, self._gdv)[0])

    def _solve_swarm(self, prob: _Problem) -> tuple:
        cfg = self.config
        rows = prob.cons.without_redundant_rows()
        if cfg.prediction == 'frozen':
            fitness = QuadraticPenaltyFitness(prob.quad.Hq, prob.quad.f, prob.quad.const,
                                              rows.A, rows.lower, rows.upper, cfg.penalty)
        else:
            fitness = self._rollout_fitness(prob, rows)
        x0 = None
        if cfg.warm_start and self._prev_dU is not None:
            x0 = np.concatenate([self._prev_dU[5:], np.zeros(5)])
        assert self._swarm is not None                 # a swarm solve: the swarm exists
        res: PsoResult = self._swarm.minimize(fitness, prob.cons.lb, prob.cons.ub, x0=x0)
        return res.x, res.iterations, res.n_evaluations, res.success, res.message

    def _rollout_fitness(self, prob: _Problem, rows: LinearConstraints):
        """Rollout cost plus ``rho`` times the squared row violations, vectorised."""
        centre = 0.5 * (rows.lower + rows.upper)
        half = 0.5 * (rows.upper - rows.lower)
        a_t, rho, model, gx, gdv = rows.A.T, self.config.penalty, self.model, self._gx, self._gdv

        def fitness(X: NDArray[np.float64]) -> NDArray[np.float64]:
            out = model.rollout_cost(prob.eta, prob.v_prev, X, prob.preview, gx, gdv)
            if half.size:
                s = np.abs(X @ a_t - centre) - half
                np.maximum(s, 0.0, out=s)
                out += rho * np.einsum('ij,ij->i', s, s)
            return out
        return fitness

    def _solve_exact(self, prob: _Problem) -> tuple:
        """Frozen-J QP by DAQP; with the rollout, Gauss-Newton SQP from that solution."""
        res = self._qp(prob.quad.Hq, prob.quad.f, prob.quad.const, prob.cons)
        x, iters, ok, status = res.x, res.iterations, res.success, res.status
        if not ok:
            return np.zeros(self.model.dim), iters, 0, False, f'QP failed: {status}'
        if self.config.prediction == 'frozen':
            return x, iters, 0, True, status
        return self._gauss_newton(prob, x, iters)

    def _qp(self, Hq, f, const, cons: LinearConstraints) -> QpResult:
        b_upper, b_lower = cons.stacked()
        n_rows = b_upper.shape[0]
        res = solve_stacked(Hq, f, cons.A, b_upper, b_lower, np.zeros(n_rows, dtype=np.int32),
                            const)
        if res.exitflag == -1:  # theta rows soft (velocity rows and box are always feasible)
            sense = np.zeros(n_rows, dtype=np.int32)
            sense[cons.lb.shape[0] + 5 * self.config.Nc:] = SENSE_SOFT
            res = solve_stacked(Hq, f, cons.A, b_upper, b_lower, sense, const)
        return res

    def _gauss_newton(self, prob: _Problem, x: NDArray[np.float64], iters: int) -> tuple:
        """Gauss-Newton SQP on the rollout cost (spec 5.7), Jacobian by forward differences.

        Each iteration linearises ``Y(dU)`` around ``x`` with one vectorised rollout of the
        ``D + 1`` points ``x, x + h e_i``, solves the resulting QP exactly (same linear
        constraints) and backtracks on the true rollout cost.
        """
        model, dim, h = self.model, self.model.dim, 1e-6
        w = np.tile(self._gx, self.config.Np)
        rdiag = 2.0 * np.tile(self._gdv, self.config.Nc)
        ref = prob.preview.ravel()

        def cost_of(z):
            return self._objective(prob, z)

        best, n_eval = cost_of(x), 1
        for _ in range(self.config.rollout_qp_iterations):
            pts = np.vstack([x, x + h * np.eye(dim)])
            ys = model.rollout(prob.eta, prob.v_prev, pts).reshape(dim + 1, -1)
            n_eval += dim + 1
            jr = (ys[1:] - ys[0]).T / h
            hq = 2.0 * (jr.T * w) @ jr
            hq.flat[::dim + 1] += rdiag
            fq = 2.0 * jr.T @ (w * (ys[0] - ref - jr @ x))
            res = self._qp(hq, fq, 0.0, prob.cons)
            iters += res.iterations
            if not res.success:
                break
            step, accepted = res.x - x, False
            for _ in range(4):
                trial = cost_of(x + step)
                n_eval += 1
                if trial < best:
                    x, best, accepted = x + step, trial, True
                    break
                step = 0.5 * step
            if not accepted or np.max(np.abs(step)) < 1e-9:
                break
        return x, iters, n_eval, True, 'Gauss-Newton SQP on the rollout'
