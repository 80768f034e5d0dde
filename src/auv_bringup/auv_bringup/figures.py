"""PNG figures of recorded runs, in the layout of the paper's Figs. 9-32.

Only matplotlib's object API with the Agg canvas is used (no ``pyplot``, no global backend
switch), so the module is safe in headless processes and threads. Every ``plot_*`` function
writes one PNG and returns its path; :func:`write_run_figures` and
:func:`write_overlay_figures` write the sets and return the list of written paths. Angles are
drawn unwrapped (continuous) in the tracking figure, the actual angle on the reference's
branch, and so is its error; the overlay error figure uses ``ssa``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import pathlib
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np
from numpy.typing import NDArray

from auv_bringup.analysis import DOF, T_MAX, T_MIN, tracking_error, VELOCITY_DOF, WRENCH_DOF
from auv_bringup.run_alignment import RunData
from auv_msgs_py.contract import THRUSTER_NAMES

__all__ = ['plot_path_3d', 'plot_tracking', 'plot_thrust', 'plot_velocity',
           'plot_disturbance', 'plot_path_overlay', 'plot_error_overlay',
           'write_run_figures', 'write_overlay_figures', 'display_error']

_UNITS = {'x': 'm', 'y': 'm', 'z': 'm', 'theta': 'rad', 'psi': 'rad', 'u': 'm/s', 'v': 'm/s',
          'w': 'm/s', 'q': 'rad/s', 'r': 'rad/s', 'X': 'N', 'Y': 'N', 'Z': 'N', 'M': 'N m',
          'N': 'N m'}
_DPI = 100


def _figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (8.0, 9.0),
            sharex: bool = True) -> tuple[Figure, Any]:
    fig = Figure(figsize=size, dpi=_DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig, axes


def _save(fig: Figure, path: str | pathlib.Path) -> pathlib.Path:
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format='png')
    return path


def _unwrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.unwrap`` over the finite entries (NaN stays NaN)."""
    out = np.array(a, dtype=float)
    ok = np.isfinite(out)
    out[ok] = np.unwrap(out[ok])
    return out


def _display_pose(run: RunData) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(actual, reference) poses for plotting, angles continuous and on the same branch.

    Each angle is unwrapped on its own, then the actual curve is moved by the multiple of
    2 pi that puts it on the reference's branch (the median of ``ref - act`` over the
    samples that have both, rounded to 2 pi): neither curve jumps by 2 pi, and a real turn
    of the vehicle through a full circle stays visible instead of being wrapped away.
    """
    ref = np.array(run.eta_ref, dtype=float)
    act = np.array(run.eta, dtype=float)
    for j in (3, 4):
        ref[:, j] = _unwrap(ref[:, j])
        act[:, j] = _unwrap(act[:, j])
        both = np.isfinite(ref[:, j]) & np.isfinite(act[:, j])
        if np.any(both):
            turns = np.round(np.median(ref[both, j] - act[both, j]) / (2.0 * np.pi))
            act[:, j] += 2.0 * np.pi * turns
    return act, ref


def display_error(run: RunData) -> NDArray[np.float64]:
    """Error ``act - ref`` of :func:`_display_pose` (angles continuous, no 2 pi jumps).

    The MAE of the metrics wraps the angle error with ``ssa``; on a tracked run the two agree
    wherever ``|error| < pi``.
    """
    act, ref = _display_pose(run)
    return act - ref


def _mark_window(ax: Any, mae_from: float | None) -> None:
    if mae_from is not None:
        ax.axvline(mae_from, color='0.6', linestyle=':', linewidth=1.0)


def plot_path_3d(run: RunData, path: str | pathlib.Path) -> pathlib.Path:
    """3-D path of the vehicle and the reference in ``odom_ned`` (z down: axis inverted)."""
    return plot_path_overlay({'actual': run}, path, reference=run,
                             title=f'Path: {run.label}')


def plot_tracking(run: RunData, path: str | pathlib.Path,
                  mae_from: float | None = 20.0) -> pathlib.Path:
    """Per-DOF tracking: left actual vs reference, right error (5 rows)."""
    act, ref = _display_pose(run)
    err = act - ref
    fig, axes = _figure(5, 2, size=(11.0, 10.0))
    for j, name in enumerate(DOF):
        ax, ax_e = axes[j]
        ax.plot(run.t, ref[:, j], 'k--', linewidth=1.0, label='reference')
        ax.plot(run.t, act[:, j], 'C0', linewidth=1.2, label='actual')
        ax.set_ylabel(f'{name} [{_UNITS[name]}]')
        ax_e.plot(run.t, err[:, j], 'C3', linewidth=1.0)
        ax_e.axhline(0.0, color='0.7', linewidth=0.8)
        ax_e.set_ylabel(f'e_{name} [{_UNITS[name]}]')
        _mark_window(ax, mae_from)
        _mark_window(ax_e, mae_from)
    axes[0, 0].legend(loc='best', fontsize='small')
    axes[0, 0].set_title('actual vs reference')
    axes[0, 1].set_title('error eta - eta_d')
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')
    fig.suptitle(f'Tracking: {run.label}')
    fig.tight_layout()
    return _save(fig, path)


def _rows(run: RunData, path: str | pathlib.Path, series: list[tuple[str, NDArray, str]],
          names: Sequence[str], title: str,
          limits: tuple[float, float] | None = None) -> pathlib.Path:
    fig, axes = _figure(len(names), 1)
    for j, name in enumerate(names):
        ax = axes[j, 0]
        for k, (label, values, style) in enumerate(series):
            ax.plot(run.t, values[:, j], style, linewidth=1.1 if k == 0 else 1.0, label=label)
        if limits is not None:
            for lim in limits:
                ax.axhline(lim, color='r', linestyle='--', linewidth=0.9)
        unit = _UNITS.get(name, 'N')
        ax.set_ylabel(f'{name} [{unit}]')
    if len(series) > 1 or limits is not None:
        handles, labels = axes[0, 0].get_legend_handles_labels()
        if limits is not None:
            labels = [*labels, f'limits {limits[1]:+.0f} / {limits[0]:+.0f} N']
            handles = [*handles, axes[0, 0].lines[-1]]
        axes[0, 0].legend(handles, labels, loc='best', fontsize='small')
    axes[-1, 0].set_xlabel('t [s]')
    fig.suptitle(f'{title}: {run.label}')
    fig.tight_layout()
    return _save(fig, path)


def plot_thrust(run: RunData, path: str | pathlib.Path,
                limits: tuple[float, float] = (T_MIN, T_MAX)) -> pathlib.Path:
    """Thrust per thruster [N] (5 rows) with the thrust limits drawn."""
    return _rows(run, path, [('thrust', np.asarray(run.thrust), 'C0')], THRUSTER_NAMES,
                 'Thrust', limits=limits)


def plot_velocity(run: RunData, path: str | pathlib.Path) -> pathlib.Path:
    """Commanded (``/auv/cmd_vel``) vs actual body velocity (5 rows)."""
    return _rows(run, path, [('actual nu', np.asarray(run.nu), 'C0'),
                             ('commanded v_d', np.asarray(run.v_cmd), 'k--')],
                 VELOCITY_DOF, 'Body velocity')


def plot_disturbance(run: RunData, path: str | pathlib.Path) -> pathlib.Path:
    """RBF disturbance estimate vs the injected wrench (5 rows)."""
    return _rows(run, path, [('RBF estimate', np.asarray(run.disturbance_estimate), 'C2'),
                             ('injected wrench', np.asarray(run.wrench_dist), 'k--')],
                 WRENCH_DOF, 'Disturbance')


def plot_path_overlay(runs: Mapping[str, RunData], path: str | pathlib.Path,
                      reference: RunData | None = None, title: str = 'Paths') -> pathlib.Path:
    """3-D paths of several runs (label -> run) over the reference of ``reference``.

    The reference defaults to that of the first run. z points down (axis inverted).
    """
    import mpl_toolkits.mplot3d  # noqa: F401 - registers the '3d' projection

    if not runs:
        raise ValueError('plot_path_overlay: no runs given')
    reference = reference if reference is not None else next(iter(runs.values()))
    fig = Figure(figsize=(8.0, 7.0), dpi=_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection='3d')
    ref = np.asarray(reference.eta_ref)
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], 'k--', linewidth=1.0, label='reference')
    for k, (label, run) in enumerate(runs.items()):
        eta = np.asarray(run.eta)
        ax.plot(eta[:, 0], eta[:, 1], eta[:, 2], color=f'C{k}', linewidth=1.2, label=label)
        ax.scatter(eta[:1, 0], eta[:1, 1], eta[:1, 2], color=f'C{k}', marker='o', s=15)
    ax.set_xlabel('x (north) [m]')
    ax.set_ylabel('y (east) [m]')
    ax.set_zlabel('z (down) [m]')
    ax.invert_zaxis()
    ax.legend(loc='upper left', fontsize='small')
    ax.set_title(title)
    return _save(fig, path)


def plot_error_overlay(runs: Mapping[str, RunData], path: str | pathlib.Path,
                       mae_from: float | None = 20.0) -> pathlib.Path:
    """Per-DOF tracking errors of several runs (label -> run), 5 rows."""
    if not runs:
        raise ValueError('plot_error_overlay: no runs given')
    fig, axes = _figure(5, 1)
    for k, (label, run) in enumerate(runs.items()):
        err = tracking_error(run)
        for j in range(5):
            axes[j, 0].plot(run.t, err[:, j], color=f'C{k}', linewidth=1.0, label=label)
    for j, name in enumerate(DOF):
        axes[j, 0].axhline(0.0, color='0.7', linewidth=0.8)
        axes[j, 0].set_ylabel(f'e_{name} [{_UNITS[name]}]')
        _mark_window(axes[j, 0], mae_from)
    axes[0, 0].legend(loc='best', fontsize='small')
    axes[-1, 0].set_xlabel('t [s]')
    fig.suptitle('Tracking errors eta - eta_d')
    fig.tight_layout()
    return _save(fig, path)


def _has(values: NDArray) -> bool:
    return bool(np.isfinite(np.asarray(values, dtype=float)).any())


def write_run_figures(run: RunData, out_dir: str | pathlib.Path, prefix: str = '',
                      mae_from: float | None = 20.0) -> list[pathlib.Path]:
    """Write the figures of one run into ``out_dir``; figures without data are skipped.

    Returns
    -------
    list of pathlib.Path
        ``path3d``, ``tracking`` always; ``thrust``, ``velocity`` and ``disturbance`` when
        their topics were recorded.
    """
    out = pathlib.Path(out_dir)
    written = [plot_path_3d(run, out / f'{prefix}path3d.png'),
               plot_tracking(run, out / f'{prefix}tracking.png', mae_from=mae_from)]
    if _has(run.thrust):
        written.append(plot_thrust(run, out / f'{prefix}thrust.png'))
    if _has(run.v_cmd):
        written.append(plot_velocity(run, out / f'{prefix}velocity.png'))
    if _has(run.disturbance_estimate):
        written.append(plot_disturbance(run, out / f'{prefix}disturbance.png'))
    return written


def write_overlay_figures(runs: Mapping[str, RunData], out_dir: str | pathlib.Path,
                          prefix: str = 'overlay_', mae_from: float | None = 20.0
                          ) -> list[pathlib.Path]:
    """Write the path and per-DOF error overlays of several runs (label -> run)."""
    out = pathlib.Path(out_dir)
    return [plot_path_overlay(runs, out / f'{prefix}path3d.png'),
            plot_error_overlay(runs, out / f'{prefix}errors.png', mae_from=mae_from)]
