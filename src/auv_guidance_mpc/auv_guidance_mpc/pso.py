"""Particle swarm optimisers for the MPC: APSO (paper eqs. 29-31) and standard PSO.

Spec references: MODEL_SPEC 6.1-6.6. One solver, three velocity rules (``variant``):

``'apso'`` (eq. 29-30, corrected)
    ``V <- w_i V + c1 r1 (p_i - x_i) + c2 r2 (g - x_i)`` with the adaptive inertia of eq. 29,
    ``w_i = w_min + (w_max - w_min)(E_i - E_min)/(E_avg - E_min)`` if ``E_i <= E_avg`` else
    ``w_max`` (all ``w_min`` when ``E_avg - E_min < 1e-12``), from the current fitness values.
``'constriction'`` (Clerc-Kennedy / Bratton-Kennedy standard PSO, 6.6)
    ``V <- chi [V + c1 r1 (p_i - x_i) + c2 r2 (g - x_i)]``, ``chi = 0.72984`` for
    ``c1 + c2 = 4.1``.
``'constant'`` (constant-inertia standard PSO, the MPC-PSO-SMC baseline)
    ``V <- w V + c1 r1 (p_i - x_i) + c2 r2 (g - x_i)``, ``w = 0.7298``, ``c1 = c2 = 1.49618``.

Positions move by eq. 31, ``x <- x + V``, and are clamped to the box with absorbing walls
(``V_d = 0`` for each component that hit a bound, 6.4); the velocity clamp
``|V_d| <= v_clamp_frac (ub_d - lb_d)`` is optional (``None`` = the paper's claim that the
adaptive weight needs none). ``r1, r2 ~ U(0, 1)`` are fresh per particle, dimension and
iteration; all random numbers of a solve are drawn in one call from the injected
``numpy.random.Generator``.

Implementation note: the swarm is stored dimension-major, shape (D, N), and each iteration
is compiled (numba): :func:`swarm_move_kernel` (inertia, eq. 30, clamp, eq. 31, walls) and
:func:`swarm_select_kernel` (personal and global bests); with a
:class:`~auv_guidance_mpc.penalty_fitness.QuadraticPenaltyFitness` (the MPC's fitness, its own
module) the whole loop, fitness included, is one kernel call
(:func:`swarm_loop_kernel`), any other fitness is called from Python between the two with
the (N, D) transposed view and checked. All random numbers are still drawn by numpy in one
call, before the loop, in the order of the numpy implementation this replaced (the swarm
replays exactly); the mean fitness is numpy's pairwise sum and the products go through BLAS
as numpy's did, so the results are the same bits. Drawing the ``(2 n_iter + 2) D N``
uniforms (204,000 for the paper's swarm) is a fixed cost (``swarm_draw_ms`` of ``make bench``).

Drawing ahead (``draw_ahead``, what :class:`~auv_guidance_mpc.mpc.MpcGuidance` uses): the
uniforms of a solve do not depend on the problem, so a swarm built for ``D``-dimensional
problems draws the next solve's slab on a worker thread (numpy releases the GIL while it
fills an array) once its owner calls :meth:`ParticleSwarm.draw_next` (the guidance node: after
its command is out, so that the draw does not run beside the rest of the step and the
publish), and the next solve only waits for it if it comes sooner than the draw takes; a
solve with no draw started since the last one draws in the solve. The first slab is drawn
ahead at construction. The generator gives one slab per solve in the same order either
way, so the results are the same bits with and without.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
import math
import os
import threading
import time

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .penalty_fitness import quadratic_cost_kernel, QuadraticPenaltyFitness

__all__ = ['PsoConfig', 'PsoResult', 'ParticleSwarm', 'PSO_VARIANTS']

PSO_VARIANTS = ('apso', 'constriction', 'constant')
_DEFAULT_C = {'apso': 2.05, 'constriction': 2.05, 'constant': 1.49618}

# One worker thread for the draws ahead of every swarm of the process (created at the first
# draw, forgotten in a forked child, where the parent's thread does not exist).
_DRAWER: ThreadPoolExecutor | None = None
_DRAWER_LOCK = threading.Lock()


def _drawer() -> ThreadPoolExecutor:
    global _DRAWER
    with _DRAWER_LOCK:
        if _DRAWER is None:
            _DRAWER = ThreadPoolExecutor(max_workers=1, thread_name_prefix='swarm-draw')
        return _DRAWER


def _forget_drawer() -> None:
    global _DRAWER, _DRAWER_LOCK
    _DRAWER, _DRAWER_LOCK = None, threading.Lock()


os.register_at_fork(after_in_child=_forget_drawer)


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float)) and math.isfinite(value)
    if not ok or value < 0.0 or (value == 0.0 and not allow_zero):
        bound = '>= 0' if allow_zero else '> 0'
        raise ValueError(f'{name}: expected a finite number {bound}, got {value!r}')
    return float(value)


@njit(cache=True)
def _pairwise_block(a: NDArray[np.float64], lo: int, n: int) -> float:
    """numpy's pairwise-sum leaf (``n <= 128``): eight partial sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = np.empty(8)
    for j in range(8):
        r[j] = a[lo + j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True)
def pairwise_sum_kernel(a: NDArray[np.float64], lo: int, n: int) -> float:
    """``np.add.reduce(a[lo:lo + n])`` with numpy's pairwise summation (same bits).

    Above 128 elements numpy splits ``n`` at ``n/2`` rounded down to a multiple of 8 and adds
    the two halves' sums; that recursion runs here on an explicit stack (a recursive kernel
    cannot be loaded back from numba's cache).
    """
    if n <= 128:
        return _pairwise_block(a, lo, n)
    los, ns = np.empty(64, np.int64), np.empty(64, np.int64)
    stage, left = np.zeros(64, np.int64), np.zeros(64)
    los[0], ns[0], stage[0] = lo, n, 0
    sp, value = 0, 0.0
    while True:
        m = ns[sp]
        half = m // 2
        half -= half % 8
        if stage[sp] == 0 and m > 128:          # descend into the left half
            stage[sp] = 1
            sp += 1
            los[sp], ns[sp], stage[sp] = los[sp - 1], half, 0
            continue
        if stage[sp] == 1:                      # left done: descend into the right half
            left[sp] = value
            stage[sp] = 2
            sp += 1
            los[sp], ns[sp], stage[sp] = los[sp - 1] + half, m - half, 0
            continue
        if stage[sp] == 2:
            value = left[sp] + value
        else:
            value = _pairwise_block(a, los[sp], m)
        if sp == 0:
            return value
        sp -= 1


@njit(cache=True)
def swarm_move_kernel(x: NDArray[np.float64], vel: NDArray[np.float64],
                      pbest: NDArray[np.float64], gbest: NDArray[np.float64],
                      cost: NDArray[np.float64], rand: NDArray[np.float64], k: int,
                      c1: float, c2: float, apso: bool, inertia: float, w_lo: float,
                      w_hi: float, clamp: bool, v_hi: NDArray[np.float64],
                      lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
    """Iteration ``k``: inertia (eq. 29 for apso), velocity (eq. 30, clamp), position
    (eq. 31) with absorbing walls (6.4), in place on ``x`` and ``vel`` (D, N).

    ``rand`` is the solve's slab of uniforms: ``rand[2 + 2k]`` = r1, ``rand[3 + 2k]`` = r2.
    """
    dim, n = x.shape
    weight = np.full(n, inertia)
    if apso:
        e_min = cost.min()
        spread = pairwise_sum_kernel(cost, 0, n) * (1.0 / n) - e_min
        if spread > 1e-12:
            gain = (w_hi - w_lo) / spread
            offset = w_lo - e_min * gain
            for i in range(n):
                weight[i] = min(cost[i] * gain + offset, w_hi)
        else:
            weight[:] = w_lo
    r1, r2 = rand[2 + 2 * k], rand[3 + 2 * k]
    for d in range(dim):
        lo_d, hi_d, g_d = lo[d], hi[d], gbest[d]
        for i in range(n):
            xi = x[d, i]
            v = vel[d, i] * weight[i]
            v = v + (pbest[d, i] - xi) * (r1[d, i] * c1)
            v = v + (g_d - xi) * (r2[d, i] * c2)
            if clamp:
                v = max(min(v, v_hi[d]), -v_hi[d])
            raw = xi + v
            moved = max(min(raw, hi_d), lo_d)
            x[d, i] = moved
            vel[d, i] = 0.0 if moved != raw else v


@njit(cache=True)
def swarm_select_kernel(x: NDArray[np.float64], cost: NDArray[np.float64],
                        pbest: NDArray[np.float64], pcost: NDArray[np.float64],
                        gbest: NDArray[np.float64], gcost: float) -> float:
    """Personal bests (strict improvement), then the global best (first minimum, strict);
    in place on ``pbest, pcost, gbest``; returns the new global best fitness."""
    dim, n = x.shape
    for i in range(n):
        if cost[i] < pcost[i]:
            pcost[i] = cost[i]
            for d in range(dim):
                pbest[d, i] = x[d, i]
    i_best = pcost.argmin()
    if pcost[i_best] < gcost:
        gcost = pcost[i_best]
        for d in range(dim):
            gbest[d] = pbest[d, i_best]
    return gcost


@njit(cache=True)
def stalled_kernel(history: NDArray[np.float64], k: int, window: int, tol: float) -> bool:
    """Early stop after iteration ``k``: progress over ``window`` iterations <= tol
    (relative); ``history[j]`` is the best fitness after iteration j (0: the initial)."""
    if k + 1 < window:
        return False
    old = history[k + 1 - window]
    return old - history[k + 1] <= tol * max(abs(old), 1e-300)


@njit(cache=True)
def swarm_loop_kernel(W: NDArray[np.float64], ones: NDArray[np.float64], shift: float,
                      x_aug: NDArray[np.float64], vel: NDArray[np.float64],
                      rand: NDArray[np.float64], n_iter: int, c1: float, c2: float,
                      apso: bool, inertia: float, w_lo: float, w_hi: float, clamp: bool,
                      v_hi: NDArray[np.float64], lo: NDArray[np.float64],
                      hi: NDArray[np.float64], early: bool, window: int, tol: float):
    """The whole swarm on a quadratic-penalty fitness; returns ``gbest, gcost, iterations,
    stopped`` (``gcost`` without ``shift``)."""
    dim = x_aug.shape[0] - 1
    n = x_aug.shape[1]
    x = x_aug[:dim]
    cost = np.empty(n)
    quadratic_cost_kernel(W, ones, dim, x_aug, cost)
    pbest = x.copy()
    pcost = cost.copy()
    i_best = pcost.argmin()
    gcost = pcost[i_best]
    gbest = pbest[:, i_best].copy()
    history = np.empty(n_iter + 1)
    history[0] = gcost + shift
    iterations, stopped = 0, False
    for k in range(n_iter):
        swarm_move_kernel(x, vel, pbest, gbest, cost, rand, k, c1, c2, apso, inertia, w_lo,
                          w_hi, clamp, v_hi, lo, hi)
        quadratic_cost_kernel(W, ones, dim, x_aug, cost)
        gcost = swarm_select_kernel(x, cost, pbest, pcost, gbest, gcost)
        iterations = k + 1
        if early:
            history[k + 1] = gcost + shift
            if stalled_kernel(history, k, window, tol):
                stopped = True
                break
    return gbest, gcost, iterations, stopped


@dataclass(frozen=True)
class PsoConfig:
    """Swarm settings (paper Table 2 defaults; [D] = our default, spec 6).

    Attributes
    ----------
    variant : str
        ``'apso'`` | ``'constriction'`` | ``'constant'`` (module docstring).
    n_particles : int
        Swarm size ``N_ps`` (100), >= 2.
    n_iter : int
        Iterations ``N_max`` (50), >= 1.
    c1, c2 : float or None
        Cognitive and social coefficients; ``None`` resolves to 2.05 (``'apso'``,
        ``'constriction'``) or 1.49618 (``'constant'``).
    w_max, w_min : float
        Bounds ``Upsilon_max = 0.9``, ``Upsilon_min = 0.4`` of the adaptive inertia (apso).
    w : float
        Constant inertia of the ``'constant'`` variant (0.7298).
    chi : float
        Constriction factor of the ``'constriction'`` variant (0.72984).
    v_clamp_frac : float or None
        Velocity clamp as a fraction of the box range [D: 0.5 in the 'improved' profile];
        ``None`` disables the clamp.
    v_init_frac : float
        Initial velocities ``~ U(-a, a)`` with ``a = v_init_frac (ub - lb)`` (0.05, i.e.
        0.1 of the 0.5-range clamp, spec 6.5).
    early_stop : bool
        Stop when the best fitness improved by less than ``early_stop_tol`` (relative) over
        ``early_stop_window`` iterations.
    early_stop_window : int
    early_stop_tol : float
    """

    variant: str = 'apso'
    n_particles: int = 100
    n_iter: int = 50
    c1: float | None = None
    c2: float | None = None
    w_max: float = 0.9
    w_min: float = 0.4
    w: float = 0.7298
    chi: float = 0.72984
    v_clamp_frac: float | None = None
    v_init_frac: float = 0.05
    early_stop: bool = False
    early_stop_window: int = 10
    early_stop_tol: float = 1e-9

    def __post_init__(self) -> None:
        if self.variant not in PSO_VARIANTS:
            raise ValueError(f'variant: expected one of {PSO_VARIANTS}, got {self.variant!r}')
        for name, low in (('n_particles', 2), ('n_iter', 1), ('early_stop_window', 1)):
            val = getattr(self, name)
            if not isinstance(val, (int, np.integer)) or isinstance(val, bool) or val < low:
                raise ValueError(f'{name}: expected an integer >= {low}, got {val!r}')
        for name in ('c1', 'c2'):
            val = getattr(self, name)
            val = _DEFAULT_C[self.variant] if val is None else _positive(name, val)
            object.__setattr__(self, name, float(val))
        w_min = _positive('w_min', self.w_min, allow_zero=True)
        w_max = _positive('w_max', self.w_max, allow_zero=True)
        if not w_min <= w_max <= 1.5:
            raise ValueError(f'w_min, w_max: expected 0 <= w_min <= w_max <= 1.5, '
                             f'got w_min={w_min}, w_max={w_max}')
        if not 0.0 <= _positive('w', self.w, allow_zero=True) < 1.0:
            raise ValueError(f'w: expected a constant inertia in [0, 1), got {self.w!r}')
        if not 0.0 < _positive('chi', self.chi) <= 1.0:
            raise ValueError(f'chi: expected a constriction factor in (0, 1], got {self.chi!r}')
        if self.v_clamp_frac is not None:
            _positive('v_clamp_frac', self.v_clamp_frac)
        _positive('v_init_frac', self.v_init_frac, allow_zero=True)
        _positive('early_stop_tol', self.early_stop_tol, allow_zero=True)
        if not isinstance(self.early_stop, bool):
            raise ValueError(f'early_stop: expected a bool, got {self.early_stop!r}')


@dataclass(frozen=True)
class PsoResult:
    """Outcome of one swarm solve.

    Attributes
    ----------
    x : ndarray, shape (D,)
        Global best position.
    cost : float
        Its fitness ``E(x)``.
    iterations : int
        Update iterations performed (<= n_iter; fewer after an early stop).
    n_evaluations : int
        Particle fitness evaluations, ``N (iterations + 1)``.
    success : bool
        ``cost`` is finite (a swarm has no optimality certificate).
    message : str
    solve_time_s : float
        Wall time of the solve [s] (``time.perf_counter``).
    """

    x: NDArray[np.float64]
    cost: float
    iterations: int
    n_evaluations: int
    success: bool
    message: str
    solve_time_s: float


Fitness = Callable[[NDArray[np.float64]], NDArray[np.float64]]


class _Workspace:
    """Buffers of one swarm shape (D, N, n_iter), reused from solve to solve.

    Reusing them saves the allocation (and the page faults) of the 1.6 MB random slab of the
    paper's swarm on every MPC step. ``x_aug`` holds the positions in its first ``D`` rows and
    ones in the last, the input of :func:`quadratic_cost_kernel`.
    """

    def __init__(self, dim: int, n: int, n_iter: int, rand: bool = True) -> None:
        # the slab of uniforms (a swarm that draws ahead keeps its own two)
        self.rand = np.empty((2 * n_iter + 2, dim, n) if rand else (0, dim, n))
        self.x_aug = np.empty((dim + 1, n))
        self.x_aug[dim] = 1.0
        self.x = self.x_aug[:dim]
        self.x_view = self.x.T
        self.x_view.flags.writeable = False
        self.vel = np.empty((dim, n))


class ParticleSwarm:
    """Box-constrained swarm minimiser ``min E(x), lb <= x <= ub`` (spec 6.5).

    Parameters
    ----------
    config : PsoConfig
    rng : numpy.random.Generator
        Seeded generator; the only source of randomness.
    draw_ahead : int, optional
        Dimension ``D`` of every problem this swarm will solve: the uniforms of the next
        solve are drawn on a worker thread from :meth:`draw_next` on (module note), and a
        problem of another dimension is refused. ``None`` (default): drawn at each solve.

    Notes
    -----
    The loop is compiled (module note): with a :class:`QuadraticPenaltyFitness` the whole
    solve after the random draw is one kernel call; any other fitness is called from Python
    once per iteration with the (N, D) view and checked.
    """

    def __init__(self, config: PsoConfig, rng: np.random.Generator,
                 draw_ahead: int | None = None) -> None:
        if not isinstance(config, PsoConfig):
            raise ValueError(f'config: expected a PsoConfig, got {type(config).__name__}')
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f'rng: expected a seeded numpy.random.Generator, got {rng!r}')
        if draw_ahead is not None and (not isinstance(draw_ahead, (int, np.integer))
                                       or isinstance(draw_ahead, bool) or draw_ahead < 1):
            raise ValueError(f'draw_ahead: expected the problem dimension D >= 1 or None, '
                             f'got {draw_ahead!r}')
        self.config = config
        self.rng = rng
        self._workspaces: dict[tuple[int, int, int], _Workspace] = {}
        self.draw_ahead = None if draw_ahead is None else int(draw_ahead)
        # drawing ahead: the slab and the pending draw into it (future, pid of the drawer)
        self._slab = np.empty((0, 0, 0))
        self._pending: tuple[Future, int] | None = None
        if self.draw_ahead is not None:
            self._slab = np.empty((2 * config.n_iter + 2, self.draw_ahead, config.n_particles))
            self._draw_next()

    def _draw_next(self) -> None:
        """Start drawing the next solve's uniforms (the last solve is done with the slab)."""
        self._pending = (_drawer().submit(self.rng.random, out=self._slab), os.getpid())

    def draw_next(self) -> None:
        """Start drawing the next solve's uniforms on the worker thread, unless they are
        drawn or being drawn already (no-op without ``draw_ahead``). Call it once the
        results of a solve are out; the next solve waits for the draw if it has not ended.
        """
        if self.draw_ahead is not None and self._pending is None:
            self._draw_next()

    def wait_for_draw(self) -> None:
        """Block until the uniforms drawn ahead for the next solve are ready (no-op without
        ``draw_ahead``); for benchmarks that time a solve as a caller between samples sees it.
        """
        if self._pending is not None and self._pending[1] == os.getpid():
            self._pending[0].result()

    def _uniforms(self, ws: _Workspace) -> NDArray[np.float64]:
        """This solve's slab of uniforms, drawn now or ahead (in the generator's order)."""
        if self.draw_ahead is None:
            self.rng.random(out=ws.rand)
            return ws.rand
        pending, self._pending = self._pending, None
        if pending is None:                 # no draw_next since the last solve: draw now
            self.rng.random(out=self._slab)
        elif pending[1] != os.getpid():
            raise RuntimeError('ParticleSwarm: the next uniforms were drawn ahead in process '
                               f'{pending[1]}; a forked child cannot use this swarm '
                               f'(build it there)')
        else:
            pending[0].result()
        return self._slab

    def _workspace(self, dim: int, n: int, n_iter: int) -> _Workspace:
        key = (dim, n, n_iter)
        ws = self._workspaces.get(key)
        if ws is None:
            if len(self._workspaces) >= 4:  # a few shapes at most (D changes rarely)
                self._workspaces.clear()
            ws = self._workspaces[key] = _Workspace(dim, n, n_iter, self.draw_ahead is None)
        return ws

    def minimize(self, fitness: Fitness, lb: ArrayLike, ub: ArrayLike,
                 x0: ArrayLike | None = None) -> PsoResult:
        """Run the swarm.

        Parameters
        ----------
        fitness : callable
            ``fitness(X) -> E`` with ``X`` of shape (N, D) (a read-only view; do not keep it)
            and ``E`` of shape (N,), finite. Called ``n_iter + 1`` times. A
            :class:`QuadraticPenaltyFitness` is evaluated through its fast swarm kernel.
        lb, ub : array_like, shape (D,)
            Finite box, ``lb <= ub`` (``lb == ub`` fixes a coordinate).
        x0 : array_like, shape (D,), optional
            Warm start: replaces particle 0 (clipped to the box).

        Returns
        -------
        PsoResult
        """
        t_start = time.perf_counter()
        cfg = self.config
        lo = np.asarray(lb, dtype=float)
        hi = np.asarray(ub, dtype=float)
        if lo.ndim != 1 or lo.shape != hi.shape or lo.size == 0:
            raise ValueError(f'lb, ub: expected two arrays of equal shape (D,), '
                             f'got {lo.shape} and {hi.shape}')
        if not (np.isfinite(lo).all() and np.isfinite(hi).all() and (lo <= hi).all()):
            raise ValueError('lb, ub: expected finite bounds with lb <= ub')
        dim, n, n_iter = lo.size, cfg.n_particles, cfg.n_iter
        start = None
        if x0 is not None:
            start = np.asarray(x0, dtype=float)
            if start.shape != (dim,) or not np.isfinite(start).all():
                raise ValueError(f'x0: expected a finite array of shape ({dim},), '
                                 f'got shape {start.shape}')
        if self.draw_ahead is not None and dim != self.draw_ahead:
            raise ValueError(f'lb, ub: this swarm draws ahead for {self.draw_ahead}-dimensional '
                             f'problems, got dimension {dim}')
        quad = isinstance(fitness, QuadraticPenaltyFitness) and fitness.dim == dim
        ws = self._workspace(dim, n, n_iter)
        span = hi - lo

        # One draw for the whole solve: slabs 0, 1 initialise x and V, then (r1, r2) per iter.
        rand = self._uniforms(ws)
        return self._run(fitness, ws, rand, lo, hi, span, start, quad, t_start)

    def _run(self, fitness: Fitness, ws: _Workspace, rand: NDArray[np.float64],
             lo: NDArray[np.float64], hi: NDArray[np.float64], span: NDArray[np.float64],
             start: NDArray[np.float64] | None, quad: bool, t_start: float) -> PsoResult:
        """The solve of :meth:`minimize` from its slab of uniforms on."""
        cfg = self.config
        n, n_iter = cfg.n_particles, cfg.n_iter
        x, x_aug = ws.x, ws.x_aug
        np.multiply(rand[0], span[:, None], out=x)
        x += lo[:, None]
        if start is not None:
            x[:, 0] = np.minimum(np.maximum(start, lo), hi)     # np.clip's bits
        vel = ws.vel
        np.subtract(rand[1], 0.5, out=vel)
        vel *= (2.0 * cfg.v_init_frac * span)[:, None]
        c1, c2 = cfg.c1, cfg.c2
        assert c1 is not None and c2 is not None      # filled by PsoConfig.__post_init__
        if cfg.variant == 'constriction':
            c1, c2 = c1 * cfg.chi, c2 * cfg.chi
        clamp = cfg.v_clamp_frac is not None
        v_hi = span if cfg.v_clamp_frac is None else cfg.v_clamp_frac * span
        apso = cfg.variant == 'apso'
        inertia = cfg.chi if cfg.variant == 'constriction' else cfg.w
        args = (c1, c2, apso, inertia, cfg.w_min, cfg.w_max, clamp, v_hi, lo, hi)
        early, window, tol = cfg.early_stop, cfg.early_stop_window, cfg.early_stop_tol
        if quad and isinstance(fitness, QuadraticPenaltyFitness):
            gbest, gcost, iterations, stopped = swarm_loop_kernel(
                fitness._W, fitness._ones, fitness._shift, x_aug, vel, rand, n_iter, *args,
                early, window, tol)
            shift = fitness._shift
        else:
            gbest, gcost, iterations, stopped = self._generic_loop(
                fitness, ws, rand, n_iter, args, early, window, tol)
            shift = 0.0
        message = (f'early stop: no progress over {window} iterations' if stopped
                   else 'maximum number of iterations reached')
        gcost = float(gcost) + shift
        return PsoResult(x=gbest.copy(), cost=gcost, iterations=int(iterations),
                         n_evaluations=n * (int(iterations) + 1),
                         success=math.isfinite(gcost), message=message,
                         solve_time_s=time.perf_counter() - t_start)

    def _generic_loop(self, fitness: Fitness, ws: _Workspace, rand: NDArray[np.float64],
                      n_iter: int, args: tuple, early: bool, window: int,
                      tol: float) -> tuple[NDArray[np.float64], float, int, bool]:
        """The swarm loop of :meth:`minimize` with a Python fitness between the kernels."""
        x, x_view, vel = ws.x, ws.x_view, ws.vel
        n = x.shape[1]
        cost = np.array(self._evaluate(fitness, x_view, n), dtype=float)
        pbest = x.copy()
        pcost = cost.copy()
        i_best = int(pcost.argmin())
        gcost = float(pcost[i_best])
        gbest = pbest[:, i_best].copy()
        history = np.empty(n_iter + 1)
        history[0] = gcost
        for k in range(n_iter):
            swarm_move_kernel(x, vel, pbest, gbest, cost, rand, k, *args)
            cost = np.array(self._evaluate(fitness, x_view, n), dtype=float)
            gcost = swarm_select_kernel(x, cost, pbest, pcost, gbest, gcost)
            if early:
                history[k + 1] = gcost
                if stalled_kernel(history, k, window, tol):
                    return gbest, gcost, k + 1, True
        return gbest, gcost, n_iter, False

    @staticmethod
    def _evaluate(fitness: Fitness, x_view: NDArray[np.float64], n: int) -> NDArray[np.float64]:
        cost = fitness(x_view)
        if not isinstance(cost, np.ndarray) or cost.shape != (n,):
            raise ValueError(f'fitness: expected an array of shape ({n},), '
                             f'got {getattr(cost, "shape", type(cost).__name__)}')
        return cost
