"""A recorded run's series aligned on its odometry stamps: :class:`RunData`, :func:`load_run`.

:class:`RunData` takes :func:`~auv_bringup.bag_io.read_bag`'s topics (a vehicle recorded in
another namespace under the default names) and puts the contract's topics on the odometry
stamps that have a reference message: exact stamps (up to 1 us) or the last value held up to
``hold_max``. Pure numpy, no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import pathlib

import numpy as np
from numpy.typing import NDArray

from auv_bringup.bag_io import BagContents, BagError, read_bag, TopicSeries
from auv_msgs_py.contract import DEFAULT_NAMESPACE, split_name, TOPICS

__all__ = ['RunData', 'load_run']

# Topic names, checked against the contract at import time (a rename fails loudly here).
(ODOM, REFERENCE, CMD_VEL, WRENCH_CMD, SETPOINT, GUIDANCE_STATUS, VELOCITY_STATUS,
 THRUSTER_STATUS, CURRENT, WRENCH_DIST) = (TOPICS[n].name for n in (
    '/auv/odometry', '/auv/guidance/reference', '/auv/cmd_vel', '/auv/wrench_cmd',
    '/auv/thrusters/setpoint', '/auv/guidance/status', '/auv/velocity_controller/status',
    '/auv/thrusters/status', '/auv/disturbance/current', '/auv/disturbance/wrench'))



def _default_names(bag: BagContents) -> BagContents:
    """``bag`` with the topics of a vehicle recorded in another namespace (``/auv2/odometry``,
    a clock of its own ``/auv2/clock``) under the default names (``/auv/odometry``,
    ``/clock``); the namespace is the one of the odometry."""
    split = {name: split_name(name) for name in bag}
    found = {hit[0] for hit in split.values() if hit and hit[1].name == ODOM}
    if len(found) != 1 or found == {DEFAULT_NAMESPACE}:
        return bag
    namespace = found.pop()
    series = {}
    for name, value in bag.items():
        hit = split[name]
        series[hit[1].name if hit and hit[0] == namespace else name] = value
    return BagContents(bag.path, series, bag.truncated,
                       [*bag.notes, f'recorded in namespace {namespace}'], bag.expected_counts)


_EXACT_TOL_NS = 1000


def _last_per_stamp(stamps: NDArray[np.int64]) -> NDArray[np.intp]:
    """Indices of the last message of each distinct stamp (``stamps`` sorted)."""
    return np.flatnonzero(np.append(stamps[1:] != stamps[:-1], stamps.size > 0))


def _align(target: NDArray[np.int64], stamps: NDArray[np.int64], values: NDArray,
           join: str, hold_max_ns: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Values of a sorted series at the ``target`` stamps; NaN rows where nothing matches."""
    keep = _last_per_stamp(stamps)
    stamps, values = stamps[keep], np.asarray(values, dtype=float)[keep]
    out = np.full((target.size,) + values.shape[1:], np.nan)
    if not stamps.size:
        return out, np.zeros(target.size, dtype=bool)
    if join == 'exact':
        # 'Exact' up to 1 us: status topics carry their stamp as float seconds, which cannot
        # hold a wall-clock stamp (real-time runs) to the nanosecond.
        hi = np.clip(np.searchsorted(stamps, target), 0, stamps.size - 1)
        lo = np.maximum(hi - 1, 0)
        idx = np.where(np.abs(stamps[lo] - target) < np.abs(stamps[hi] - target), lo, hi)
        ok = np.abs(stamps[idx] - target) <= _EXACT_TOL_NS
    else:
        idx = np.maximum(np.searchsorted(stamps, target, side='right') - 1, 0)
        ok = (stamps[idx] <= target) & (target - stamps[idx] <= hold_max_ns)
    out[ok] = values[idx[ok]]
    return out, ok


def _status_dict(series: TopicSeries | None) -> dict[str, NDArray] | None:
    return {**series.fields, 't': series.t} if series is not None and len(series) else None


def _manifest_str(manifest: dict | None, key: str) -> str | None:
    value = (manifest or {}).get(key)
    return value if isinstance(value, str) else None


@dataclass
class RunData:
    """One recorded run, aligned on the odometry stamps.

    Samples: the odometry stamps that also have a reference message (inner join by exact
    stamp; without a reference topic every odometry stamp, ``eta_ref`` NaN). Other arrays have
    a NaN row where their topic has no message at that stamp (``join='exact'``) or in the last
    ``hold_max`` seconds (``join='hold'``); an absent topic gives an all-NaN array.

    Attributes
    ----------
    path : str
        The bag.
    stamps_ns, t : NDArray, shape (N,)
        Sample stamps [ns] (int64) and time since the first sample [s]: the simulation time
        in lockstep and in-process runs (which start at 0), the mission time in real-time
        runs (whose stamps are wall-clock).
    eta, nu : NDArray[np.float64], shape (N, 5)
        ``/auv/odometry``: pose ``[x, y, z, theta, psi]`` [m, rad] (psi wrapped to
        [-pi, pi]) and body velocity ``[u, v, w, q, r]`` [m/s, rad/s].
    eta_ref, eta_ref_dot : NDArray[np.float64], shape (N, 5)
        ``/auv/guidance/reference``: reference pose (psi wrapped) and rate ``eta_dot_d``.
    v_cmd, tau_cmd : NDArray[np.float64], shape (N, 5)
        ``/auv/cmd_vel`` [m/s, rad/s] and ``/auv/wrench_cmd`` ``[X, Y, Z, M, N]`` [N, N m].
    thrust, thrust_saturated : NDArray[np.float64], shape (N, 5)
        Thrust [N] (``/auv/thrusters/setpoint``, else the thruster status) and the status's
        saturation flags (0/1, NaN where missing).
    current : NDArray[np.float64], shape (N, 3)
        Injected NED ocean current [m/s].
    wrench_dist, disturbance_estimate : NDArray[np.float64], shape (N, 5)
        Injected disturbance wrench and the velocity controller's RBF estimate [N, N m].
    guidance, velocity_status, thruster_status : dict[str, NDArray] or None
        The raw status series on their own stamps (``t`` [s] added), None when absent.
    manifest : dict or None
        The run manifest, None when absent.
    present, coverage : frozenset[str], dict[str, float]
        Topics with messages; the fraction of the N samples each aligned topic filled.
    truncated, notes : bool, list[str]
        Only a prefix of a damaged bag was read; remarks of the reader and the alignment.
    """

    path: str
    stamps_ns: NDArray[np.int64]
    t: NDArray[np.float64]
    eta: NDArray[np.float64]
    nu: NDArray[np.float64]
    eta_ref: NDArray[np.float64]
    eta_ref_dot: NDArray[np.float64]
    v_cmd: NDArray[np.float64]
    tau_cmd: NDArray[np.float64]
    thrust: NDArray[np.float64]
    thrust_saturated: NDArray[np.float64]
    current: NDArray[np.float64]
    wrench_dist: NDArray[np.float64]
    disturbance_estimate: NDArray[np.float64]
    guidance: dict[str, NDArray] | None = None
    velocity_status: dict[str, NDArray] | None = None
    thruster_status: dict[str, NDArray] | None = None
    manifest: dict | None = None
    present: frozenset[str] = frozenset()
    coverage: dict[str, float] = field(default_factory=dict)
    truncated: bool = False
    notes: list[str] = field(default_factory=list)

    scenario = property(lambda self: _manifest_str(self.manifest, 'scenario'),
                        doc="``manifest['scenario']`` (e.g. ``'case1_wave'``), or None.")
    controller = property(lambda self: _manifest_str(self.manifest, 'controller'),
                          doc="``manifest['controller']`` (e.g. ``'pd_pd'``), or None.")

    @property
    def label(self) -> str:
        """``scenario/controller`` from the manifest, else the bag's name."""
        if self.scenario and self.controller:
            return f'{self.scenario}/{self.controller}'
        return pathlib.Path(self.path).name

    @classmethod
    def from_bag(cls, path: str | pathlib.Path | BagContents, join: str = 'exact',
                 hold_max: float = 1.0) -> RunData:
        """Build the run from a bag path (or :func:`read_bag`'s result).

        ``join`` (``'exact'`` or ``'hold'``) puts the topics other than the reference on the
        sample stamps; ``hold_max`` [s] is the largest age of a held value. Raises
        :class:`BagError` for an unreadable bag or one without odometry, ``ValueError`` for
        an unknown ``join``.
        """
        if join not in ('exact', 'hold'):
            raise ValueError(f"join must be 'exact' or 'hold', got {join!r}")
        bag = _default_names(path if isinstance(path, BagContents) else read_bag(path))
        notes = list(bag.notes)
        odom = bag.get(ODOM)
        if odom is None or not len(odom):
            raise BagError(f'{bag.path}: no {ODOM} messages (topics: {sorted(bag)})')
        keep = _last_per_stamp(odom.stamps)
        if keep.size < len(odom):
            notes.append(f'{ODOM}: {len(odom) - keep.size} duplicate stamps (kept the last)')
        stamps, n_odom = odom.stamps[keep], keep.size
        eta, nu = odom.fields['eta'][keep], odom.fields['twist5'][keep]
        if REFERENCE in bag:
            ok = np.isin(stamps, bag[REFERENCE].stamps)
            stamps, eta, nu = stamps[ok], eta[ok], nu[ok]
            if stamps.size < n_odom:
                notes.append(f'{n_odom - stamps.size} of {n_odom} odometry samples have no '
                             'reference at the same stamp and were left out')
        else:
            notes.append(f'{REFERENCE} absent: eta_ref is NaN')
        hold_ns = int(round(hold_max * 1e9))
        coverage: dict[str, float] = {}

        def aligned(topic: str, key: str, width: int, join_: str = join) -> NDArray:
            series = bag.get(topic)
            if series is None or key not in series.fields or not len(series):
                coverage[topic] = 0.0
                return np.full((stamps.size, width), np.nan)
            values, ok = _align(stamps, series.stamps, series.fields[key], join_, hold_ns)
            coverage[topic] = float(ok.mean()) if ok.size else 0.0
            values = values.reshape(stamps.size, -1)
            if values.shape[1] != width:
                notes.append(f'{topic}.{key}: width {values.shape[1]}, expected {width}')
                return np.full((stamps.size, width), np.nan)
            return values

        thrust = aligned(SETPOINT, 'effort', 5)
        if coverage[SETPOINT] == 0.0 and THRUSTER_STATUS in bag:
            thrust = aligned(THRUSTER_STATUS, 'thrust', 5)
        return cls(
            path=str(bag.path), stamps_ns=stamps,
            t=(stamps - (stamps[0] if stamps.size else 0)).astype(float) * 1e-9,
            eta=eta, nu=nu,
            eta_ref=aligned(REFERENCE, 'eta', 5, 'exact'),
            eta_ref_dot=aligned(REFERENCE, 'twist5', 5, 'exact'),
            v_cmd=aligned(CMD_VEL, 'twist5', 5), tau_cmd=aligned(WRENCH_CMD, 'wrench5', 5),
            thrust=thrust, thrust_saturated=aligned(THRUSTER_STATUS, 'saturated', 5),
            current=aligned(CURRENT, 'linear', 3), wrench_dist=aligned(WRENCH_DIST, 'wrench5', 5),
            disturbance_estimate=aligned(VELOCITY_STATUS, 'disturbance_estimate', 5),
            guidance=_status_dict(bag.get(GUIDANCE_STATUS)),
            velocity_status=_status_dict(bag.get(VELOCITY_STATUS)),
            thruster_status=_status_dict(bag.get(THRUSTER_STATUS)),
            manifest=bag.manifest(), present=frozenset(t for t, s in bag.items() if len(s)),
            coverage=coverage, truncated=bag.truncated, notes=notes)


def load_run(path: str | pathlib.Path, join: str = 'exact', hold_max: float = 1.0) -> RunData:
    """Shorthand for :meth:`RunData.from_bag`."""
    return RunData.from_bag(path, join=join, hold_max=hold_max)
