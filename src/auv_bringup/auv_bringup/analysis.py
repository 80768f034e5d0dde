"""Metrics of one recorded run (MODEL_SPEC 9.4): tracking MAE, RMSE, thrust and solver stats.

Windows: the pose and velocity errors, the chattering of the commanded wrench and the RBF
estimate error are taken over the samples with ``t >= mae_from`` (inclusive, compared on the
integer stamps); thrust effort, saturation and the solver statistics over the whole run. Each
section names its window. Samples where an input is NaN (a topic missing at that stamp) are
left out of that metric; a metric without any sample is ``None``.

Everything :func:`compute_metrics` returns is JSON-native (``float``, ``int``, ``str``,
``list``, ``dict``, ``None`` for NaN), ready for ``json.dump(..., allow_nan=False)``.
"""

from __future__ import annotations

from typing import Any
import warnings

import numpy as np
from numpy.typing import NDArray

from auv_bringup.run_alignment import RunData, WRENCH_DIST
from auv_dynamics.kinematics import ssa
from auv_msgs_py.contract import THRUSTER_NAMES

__all__ = ['DOF', 'VELOCITY_DOF', 'WRENCH_DOF', 'T_MIN', 'T_MAX', 'ssa', 'tracking_error',
           'compute_metrics', 'jsonable']

#: Pose components of the tables (MODEL_SPEC 9.4) [m, m, m, rad, rad].
DOF = ('x', 'y', 'z', 'theta', 'psi')
#: Body velocity components [m/s, m/s, m/s, rad/s, rad/s].
VELOCITY_DOF = ('u', 'v', 'w', 'q', 'r')
#: Wrench components [N, N, N, N m, N m].
WRENCH_DOF = ('X', 'Y', 'Z', 'M', 'N')
#: Thrust limits per thruster [N] (paper Sec. 2.3; MODEL_SPEC 11).
T_MIN, T_MAX = -90.0, 135.0
#: A thrust within this distance of a limit counts as saturated when no flag is recorded [N].
SATURATION_TOL = 1e-3


def tracking_error(run: RunData) -> NDArray[np.float64]:
    """Pose error ``eta - eta_ref``, shape (N, 5) [m, rad]; theta and psi wrapped with ssa.

    Wrapping makes the error independent of whether either psi is wrapped or unwrapped.
    """
    err = np.asarray(run.eta, dtype=float) - np.asarray(run.eta_ref, dtype=float)
    err[:, 3:] = ssa(err[:, 3:])
    return err


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars/arrays as Python numbers/lists and NaN/Inf as None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted(jsonable(v) for v in value)
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


def _per(names: tuple[str, ...], values: NDArray[np.float64] | None) -> dict | None:
    if values is None:
        return None
    return {n: (float(v) if np.isfinite(v) else None) for n, v in zip(names, values, strict=True)}


def _column_stats(err: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """MAE, RMSE and max |e| per column over the finite entries (NaN for an empty column)."""
    out = {k: np.full(err.shape[1], np.nan) for k in ('mae', 'rmse', 'max_abs')}
    for j in range(err.shape[1]):
        e = err[np.isfinite(err[:, j]), j]
        if e.size:
            out['mae'][j] = np.mean(np.abs(e))
            out['rmse'][j] = np.sqrt(np.mean(e * e))
            out['max_abs'][j] = np.max(np.abs(e))
    return out


def _velocity(run: RunData, window: NDArray[np.bool_], mae_from: float) -> dict | None:
    err = (run.nu - run.v_cmd)[window]
    source = '/auv/cmd_vel (nu - v_cmd)'
    if not np.isfinite(err).any() and run.velocity_status is not None \
            and 'error' in run.velocity_status:
        status = run.velocity_status
        err = np.atleast_2d(status['error'])[status['t'] >= mae_from]
        source = '/auv/velocity_controller/status error (nu - v_d)'
    if not np.isfinite(err).any():
        return None
    stats = _column_stats(err)
    return {'window': f't >= {mae_from} s', 'source': source,
            'mae': _per(VELOCITY_DOF, stats['mae']), 'rmse': _per(VELOCITY_DOF, stats['rmse'])}


def _thrust(run: RunData) -> dict | None:
    thrust = np.asarray(run.thrust, dtype=float)
    ok = np.isfinite(thrust).all(axis=1)
    if not ok.any():
        return None
    absolute = np.abs(thrust)
    dt = np.diff(run.t)
    # Zero-order hold: |T_n| acts over [t_n, t_n+1]; the last sample has no interval.
    held = ok[:-1] & (dt > 0)
    integral = float(np.sum(absolute[:-1][held].sum(axis=1) * dt[held]))
    flags = np.asarray(run.thrust_saturated, dtype=float)
    if np.isfinite(flags).any():
        sat = np.nanmean(flags, axis=0)
        source = '/auv/thrusters/status saturated'
    else:
        at_limit = (thrust >= T_MAX - SATURATION_TOL) | (thrust <= T_MIN + SATURATION_TOL)
        sat = at_limit[ok].mean(axis=0)
        source = f'thrust within {SATURATION_TOL} N of [{T_MIN}, {T_MAX}] N'
    return {'window': 'whole run', 'n_samples': int(ok.sum()),
            'mean_abs': _per(THRUSTER_NAMES, np.mean(absolute[ok], axis=0)),
            'max_abs': _per(THRUSTER_NAMES, np.max(absolute[ok], axis=0)),
            'effort_integral': integral,
            'effort_integral_note': 'integral of sum_i |T_i| dt [N s], zero-order hold',
            'saturated_fraction': _per(THRUSTER_NAMES, sat), 'saturation_source': source}


def _chattering(run: RunData, window: NDArray[np.bool_], mae_from: float) -> dict | None:
    tau = np.asarray(run.tau_cmd, dtype=float)[window]
    t = run.t[window]
    pair = np.isfinite(tau).all(axis=1)
    pair = pair[1:] & pair[:-1]
    dt = np.diff(t)[pair]
    if not dt.size or dt.sum() <= 0.0:
        return None
    variation = np.abs(np.diff(tau, axis=0))[pair].sum(axis=0)
    return {'window': f't >= {mae_from} s',
            'total_variation_per_s': _per(WRENCH_DOF, variation / dt.sum()),
            'note': 'sum |delta tau| / elapsed time [N/s, N m/s] of /auv/wrench_cmd '
                    '(= mean |delta tau| / dt at a fixed step)'}


def _rbf(run: RunData, window: NDArray[np.bool_], mae_from: float) -> dict | None:
    est = np.asarray(run.disturbance_estimate, dtype=float)[window]
    if not np.isfinite(est).any():
        return None
    injected_all = np.asarray(run.wrench_dist, dtype=float)
    injected = WRENCH_DIST in run.present and bool(np.any(np.nan_to_num(injected_all) != 0.0))
    out = {'window': f't >= {mae_from} s', 'injected': injected,
           'estimate_rms': _per(WRENCH_DOF, np.sqrt(np.nanmean(est * est, axis=0))),
           'rms_error': None}
    if injected:
        diff = est - injected_all[window]
        diff = diff[np.isfinite(diff).all(axis=1)]
        if diff.size:
            out['rms_error'] = _per(WRENCH_DOF, np.sqrt(np.mean(diff * diff, axis=0)))
        out['note'] = ('RMS of (RBF estimate - injected wrench); the estimate also absorbs '
                       'model error and current effects, so it is not zero for a perfect '
                       'estimator of the injected part alone')
    else:
        out['note'] = ('no wrench disturbance was injected (topic absent or all zero): the '
                       'estimate has no ground truth, rms_error is not meaningful (None)')
    return out


def _quantiles(x: NDArray[np.float64]) -> dict | None:
    x = x[np.isfinite(x)]
    if not x.size:
        return None
    return {'median': float(np.median(x)), 'p99': float(np.percentile(x, 99.0)),
            'max': float(np.max(x)), 'mean': float(np.mean(x)), 'n': int(x.size)}


def _guidance(run: RunData) -> dict | None:
    g = run.guidance
    if g is None:
        return None
    n = int(np.size(g['t']))
    solved = np.asarray(g['solved'], dtype=float) == 1.0 if 'solved' in g else np.ones(n, bool)
    out: dict[str, Any] = {'window': 'whole run', 'n_samples': n, 'n_solved': int(solved.sum()),
                           'solved_source': "'solved' flag" if 'solved' in g else 'all samples'}
    for key, name in (('solve_time_s', 'solve_time_s'), ('gap', 'gap'),
                      ('iterations', 'iterations'), ('cost', 'cost')):
        if key in g:
            out[name] = _quantiles(np.asarray(g[key], dtype=float)[solved])
    if 'success' in g and solved.any():
        out['success_fraction'] = float(np.nanmean(np.asarray(g['success'])[solved]))
    if 'constraint_violation' in g and solved.any():
        out['max_constraint_violation'] = float(np.nanmax(
            np.asarray(g['constraint_violation'])[solved]))
    if 'stale' in g:
        out['stale_fraction'] = float(np.nanmean(np.asarray(g['stale'], dtype=float)))
    return out


def compute_metrics(run: RunData, mae_from: float = 20.0) -> dict:
    """Metrics of one run (MODEL_SPEC 9.4 plus thrust, chattering, RBF and solver statistics).

    Parameters
    ----------
    run : RunData
        The aligned run.
    mae_from : float
        Start of the error window [s] (simulation time, inclusive).

    Returns
    -------
    dict
        JSON-native. ``mae``, ``rmse``, ``max_abs``: per DOF ``x, y, z, theta, psi`` [m, rad]
        over ``t >= mae_from``; ``velocity``: MAE/RMSE of ``nu - v_cmd`` per ``u, v, w, q, r``
        [m/s, rad/s]; ``thrust``: ``mean_abs``/``max_abs`` per thruster [N],
        ``effort_integral`` [N s], ``saturated_fraction``; ``chattering``: total variation
        per second of ``tau_cmd`` per ``X, Y, Z, M, N``; ``rbf_estimate``: RMS of estimate
        minus injected wrench (``None`` unless a wrench was injected); ``guidance``:
        ``solve_time_s``/``gap`` median, p99, max over the solved samples. A section whose
        topics are absent is ``None``. Also ``n_samples``, ``n_window``, ``coverage``,
        ``notes``, ``truncated``, ``scenario``, ``controller``, ``manifest``.
    """
    with warnings.catch_warnings():  # all-NaN columns give None, not 'Mean of empty slice'
        warnings.simplefilter('ignore', RuntimeWarning)
        return _compute(run, mae_from)


def _compute(run: RunData, mae_from: float) -> dict:
    t = np.asarray(run.t, dtype=float)
    stamps = np.asarray(run.stamps_ns)
    window = stamps - (stamps[0] if stamps.size else 0) >= int(round(mae_from * 1e9))
    err = tracking_error(run)[window]
    stats = _column_stats(err)
    n_window = int(np.isfinite(err).all(axis=1).sum())
    metrics = {
        'bag': run.path, 'label': run.label, 'scenario': run.scenario,
        'controller': run.controller, 'truncated': run.truncated, 'notes': list(run.notes),
        'n_samples': int(t.size), 't_start': float(t[0]) if t.size else None,
        't_end': float(t[-1]) if t.size else None, 'mae_from': float(mae_from),
        'n_window': n_window,
        'mae': _per(DOF, stats['mae']), 'rmse': _per(DOF, stats['rmse']),
        'max_abs': _per(DOF, stats['max_abs']),
        'velocity': _velocity(run, window, mae_from), 'thrust': _thrust(run),
        'chattering': _chattering(run, window, mae_from),
        'rbf_estimate': _rbf(run, window, mae_from), 'guidance': _guidance(run),
        'coverage': dict(run.coverage), 'manifest': run.manifest,
    }
    if n_window == 0:
        metrics['notes'].append(f'no sample with a reference at t >= {mae_from} s: MAE is None')
    return jsonable(metrics)
