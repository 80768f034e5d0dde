"""Vehicle parameters of the 5-DOF AUV (paper Table 1, MODEL_SPEC section 2.2 and 2.7).

All hydrodynamic coefficients are stored as **positive magnitudes**, as Table 1 prints them;
Fossen's derivatives are their negatives (``X_udot = -added_mass[0]``, ...). DOF order
everywhere is ``(surge, sway, heave, pitch, yaw) = (u, v, w, q, r)``.
"""

from __future__ import annotations

from collections.abc import Mapping
import dataclasses
from dataclasses import dataclass
import pathlib
from typing import Any

import numpy as np

from auv_msgs_py.config_io import ConfigError, load_yaml, section
from auv_msgs_py.validation import as_scalar, as_tuple

__all__ = ['VehicleParams', 'ConfigError', 'CORIOLIS_MODES', 'DOF_NAMES', 'load_vehicle_file']

DOF_NAMES = ('surge', 'sway', 'heave', 'pitch', 'yaw')
CORIOLIS_MODES = ('full', 'no_munk', 'rigid_only')


def _vec(name: str, value: Any, n: int) -> tuple[float, ...]:
    return as_tuple(name, value, n, error=ConfigError)


def _scalar(name: str, value: Any, **checks: Any) -> float:
    return as_scalar(name, value, error=ConfigError, **checks)


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body, hydrodynamic and hydrostatic data of the vehicle.

    Attributes
    ----------
    mass : float
        m [kg].
    inertia_y, inertia_z : float
        I_y, I_z about the CG [kg m^2].
    added_mass : tuple of 5 float
        ``-X_udot, -Y_vdot, -Z_wdot, -M_qdot, -N_rdot`` [kg, kg, kg, kg m^2, kg m^2].
    linear_damping : tuple of 5 float
        ``-X_u, -Y_v, -Z_w, -M_q, -N_r`` [kg/s, kg/s, kg/s, kg m^2/s, kg m^2/s].
    quadratic_damping : tuple of 5 float
        ``-X_u|u|, ...`` [kg/m, kg/m, kg/m, kg m^2, kg m^2].
    gravity : float
        g [m/s^2].
    weight, buoyancy : float
        W = m g and B [N]. Defaults to neutral buoyancy (paper Assumption 1).
    r_b : tuple of 3 float
        Centre of buoyancy w.r.t. the CG in body FRD axes [m]; z_B < 0 is above the CG.
    coriolis : str
        ``'full'`` (Fossen C_RB + C_A, passive), ``'no_munk'`` (rows q, r of C_A removed, the
        paper-literal +-20 N m configuration) or ``'rigid_only'`` (C_A = 0).
    """

    mass: float = 183.0
    inertia_y: float = 56.1
    inertia_z: float = 54.5
    added_mass: tuple[float, ...] = (35.78, 159.26, 151.31, 39.29, 41.71)
    linear_damping: tuple[float, ...] = (5.77, 37.13, 35.94, 10.71, 9.96)
    quadratic_damping: tuple[float, ...] = (17.77, 150.23, 147.76, 26.55, 26.71)
    gravity: float = 9.81
    weight: float = 183.0 * 9.81
    buoyancy: float = 183.0 * 9.81
    r_b: tuple[float, ...] = (0.0, 0.0, -0.02)
    coriolis: str = 'full'

    def __post_init__(self) -> None:
        for name in ('mass', 'inertia_y', 'inertia_z', 'gravity', 'weight', 'buoyancy'):
            object.__setattr__(self, name,
                               _scalar(name, getattr(self, name), lower=0.0, strict=True))
        for name in ('added_mass', 'linear_damping', 'quadratic_damping'):
            vec = _vec(name, getattr(self, name), 5)
            if min(vec) < 0.0:
                raise ConfigError(
                    f'{name}: magnitudes must be >= 0 (Table 1 lists positive magnitudes; '
                    f'Fossen signs are applied by the model), got {list(vec)}')
            object.__setattr__(self, name, vec)
        r_b = _vec('r_b', self.r_b, 3)
        if r_b[1] != 0.0:
            raise ConfigError(
                'r_b: y_B must be 0; a lateral CB offset breaks the passivity of the 5-DOF '
                'model (MODEL_SPEC 2.8)')
        object.__setattr__(self, 'r_b', r_b)
        if self.coriolis not in CORIOLIS_MODES:
            raise ConfigError(f'coriolis: expected one of {CORIOLIS_MODES}, got {self.coriolis!r}')

    @property
    def inertia_diagonal(self) -> np.ndarray:
        """Diagonal of ``M = M_RB + M_A`` [kg, kg, kg, kg m^2, kg m^2], shape (5,)."""
        rigid = np.array([self.mass, self.mass, self.mass, self.inertia_y, self.inertia_z])
        return rigid + np.asarray(self.added_mass)

    def with_model_error(self, added_mass_scale: float = 1.0,
                         damping_scale: float = 1.0) -> VehicleParams:
        """Return a copy with scaled added mass and damping (nominal-model mismatch, spec 7.5).

        Parameters
        ----------
        added_mass_scale, damping_scale : float
            Factors > 0 on the added masses and on both damping vectors. Mass and
            rigid-body inertia stay exact.
        """
        for name, val in (('added_mass_scale', added_mass_scale),
                          ('damping_scale', damping_scale)):
            _scalar(name, val, lower=0.0, strict=True)
        return dataclasses.replace(
            self,
            added_mass=tuple(added_mass_scale * a for a in self.added_mass),
            linear_damping=tuple(damping_scale * d for d in self.linear_damping),
            quadratic_damping=tuple(damping_scale * d for d in self.quadratic_damping),
        )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> VehicleParams:
        """Build from a mapping with the field names as keys (e.g. a YAML section).

        ``weight`` defaults to ``mass * gravity`` and ``buoyancy`` to ``weight`` when absent.
        Unknown keys raise :class:`ConfigError` naming them.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f'vehicle: expected a mapping, got {type(data).__name__}')
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ConfigError(f'vehicle: unknown key(s) {unknown}; allowed: {sorted(names)}')
        kwargs = dict(data)
        mass = _scalar('mass', kwargs.get('mass', cls.mass))
        gravity = _scalar('gravity', kwargs.get('gravity', cls.gravity))
        kwargs.setdefault('weight', mass * gravity)
        kwargs.setdefault('buoyancy', kwargs['weight'])
        return cls(**kwargs)

    def to_mapping(self) -> dict[str, Any]:
        """Plain-python mapping of every field (for manifests and ROS parameters)."""
        out = dataclasses.asdict(self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in out.items()}


def load_vehicle_file(path: str | pathlib.Path) -> tuple[VehicleParams, dict[str, Any]]:
    """Load ``config/vehicle.yaml``: the vehicle parameters and the raw ``thrusters`` section.

    Every error message starts with the file name and names the offending key.
    """
    data = load_yaml(path)
    try:
        params = VehicleParams.from_mapping(section(data, 'vehicle', str(path)))
    except ConfigError as exc:
        raise ConfigError(f'{path}: {exc}') from None
    return params, section(data, 'thrusters', str(path))
