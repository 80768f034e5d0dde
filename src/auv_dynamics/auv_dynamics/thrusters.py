"""The five thrusters as the plant sees them: geometry, limits, setpoints -> wrench (spec 4.1).

Thrusters, in the fixed order of :data:`auv_msgs_py.contract.THRUSTER_NAMES`,
``T = [T_x, T_y1, T_y2, T_z1, T_z2]`` [N]:

* ``T_x``  surge thruster on the centre line, force along +x_b;
* ``T_y1`` / ``T_y2`` sway thrusters at ``x = +l_y`` / ``x = -l_y``, force along +y_b;
* ``T_z1`` / ``T_z2`` heave thrusters at ``x = +l_z`` / ``x = -l_z``, force along +z_b (down).

The generalised force is ``tau = B_T T`` with ``tau = [X, Y, Z, M, N]`` [N, N, N, N m, N m]
(spec 4.1); ``B_T`` is invertible for ``l_y, l_z > 0`` (``det B_T = -4 l_y l_z``, spec 4.2).
Each thruster saturates at ``[t_min, t_max]`` (paper: [-90, 135] N).

:class:`ThrusterModel` is what a simulated vehicle does with the setpoints it receives: clip
them to the limits, optionally pass them through a thrust-vs-PWM table (the thrusters' real
limits, :mod:`auv_dynamics.thrust_table`), and apply ``B_T``. The plant node and the
in-process runner both use it; the allocator (``auv_thrust_alloc``) inverts the same ``B_T``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.thrust_table import through_table, ThrustTable
from auv_msgs_py.contract import THRUSTER_NAMES
from auv_msgs_py.validation import as_scalar, as_vector

__all__ = ['T_MIN', 'T_MAX', 'check_arm', 'allocation_matrix', 'ThrusterGeometry',
           'thruster_geometry', 'ThrusterModel']

#: Default thrust limits of every thruster (paper Table 2) [N].
T_MIN = -90.0
T_MAX = 135.0

_N = len(THRUSTER_NAMES)


def check_arm(name: str, value: float) -> float:
    """Return ``value`` [m] as float, or raise ValueError if it would make ``B_T`` singular."""
    try:
        return as_scalar(name, value, lower=0.0, strict=True, unit='m')
    except ValueError as exc:
        raise ValueError(f'{exc}; a moment arm <= 0 gives a singular allocation matrix '
                         f'(det B_T = -4 l_y l_z)') from None


def allocation_matrix(l_y: float = 0.8, l_z: float = 0.8) -> NDArray[np.float64]:
    """Thrust configuration matrix ``B_T`` of spec 4.1 (paper eq. 7, signs restored).

    Parameters
    ----------
    l_y, l_z : float
        Longitudinal arms of the sway and heave thruster pairs [m], both > 0.

    Returns
    -------
    ndarray, shape (5, 5)
        ``tau = B_T @ T``; rows ``[X, Y, Z, M, N]`` [N, N, N, N m, N m], columns in the order
        of ``THRUSTER_NAMES`` [N].

    Raises
    ------
    ValueError
        If an arm is not finite and > 0 (singular allocation matrix).
    """
    l_y, l_z = check_arm('l_y', l_y), check_arm('l_z', l_z)
    return np.array([
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 1.0],
        [0.0, 0.0, 0.0, -l_z, l_z],
        [0.0, l_y, -l_y, 0.0, 0.0],
    ])


@dataclass(frozen=True)
class ThrusterGeometry:
    """Arms and limits of the five thrusters (the ``thrusters`` section of ``vehicle.yaml``).

    Attributes
    ----------
    l_y : float
        Arm of the sway pair, thrusters at ``x = +-l_y`` [m], > 0.
    l_z : float
        Arm of the heave pair, thrusters at ``x = +-l_z`` [m], > 0.
    t_min, t_max : tuple of float, length 5
        Thrust limits [N], ``t_min[i] < 0 < t_max[i]``, in the order of ``THRUSTER_NAMES``.
    """

    l_y: float = 0.8
    l_z: float = 0.8
    t_min: tuple[float, ...] = (T_MIN,) * _N
    t_max: tuple[float, ...] = (T_MAX,) * _N

    def __post_init__(self) -> None:
        object.__setattr__(self, 'l_y', check_arm('l_y', self.l_y))
        object.__setattr__(self, 'l_z', check_arm('l_z', self.l_z))
        t_min = as_vector('t_min', self.t_min, _N, unit='N')
        t_max = as_vector('t_max', self.t_max, _N, unit='N')
        for i, name in enumerate(THRUSTER_NAMES):
            if not t_min[i] < 0.0 < t_max[i]:
                raise ValueError(
                    f'thruster {i} ({name!r}) needs t_min[{i}] < 0 < t_max[{i}] [N], '
                    f'got t_min[{i}] = {t_min[i]}, t_max[{i}] = {t_max[i]}')
        object.__setattr__(self, 't_min', tuple(t_min.tolist()))
        object.__setattr__(self, 't_max', tuple(t_max.tolist()))


def thruster_geometry(thrusters: Mapping[str, Any]) -> ThrusterGeometry:
    """:class:`ThrusterGeometry` from the ``thrusters`` section of ``vehicle.yaml``."""
    unknown = sorted(set(thrusters) - {'l_y', 'l_z', 't_min', 't_max'})
    if unknown:
        raise ValueError(f'thrusters: unknown key(s) {unknown}; allowed: l_y, l_z, t_min, '
                         't_max')
    return ThrusterGeometry(**dict(thrusters))


class ThrusterModel:
    """Setpoints [N] -> applied thrusts [N] and the generalised force they produce.

    Parameters
    ----------
    geometry : ThrusterGeometry
        Arms and limits.
    table : ThrustTable, optional
        Thrust-vs-PWM table: each clipped setpoint is mapped to its pulse and back (the
        thrusters' real limits); ``None``: the limits of ``geometry`` only.
    """

    def __init__(self, geometry: ThrusterGeometry, table: ThrustTable | None = None) -> None:
        self.geometry = geometry
        self.table = table
        self.matrix = allocation_matrix(geometry.l_y, geometry.l_z)
        self._lo = np.asarray(geometry.t_min)
        self._hi = np.asarray(geometry.t_max)

    def apply(self, setpoints: ArrayLike
              ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The thrusts the thrusters give for ``setpoints`` (5,) [N] and ``B_T`` times them.

        Returns
        -------
        thrust : ndarray, shape (5,)
            Setpoints clipped to ``[t_min, t_max]`` (and through the table if one is set) [N].
        tau : ndarray, shape (5,)
            ``B_T @ thrust`` [N, N, N, N m, N m].
        """
        thrust = np.minimum(np.maximum(setpoints, self._lo), self._hi)    # np.clip's values
        if self.table is not None:
            thrust = through_table(self.table, thrust)
        return thrust, self.matrix @ thrust
