"""The velocity loop as the node runs it, without ROS: one call per (command, odometry) pair.

:class:`VelocityLoop` is what the ``velocity_controller`` node and the in-process runner both
call, so the two produce the same numbers. Per sample at stamp ``t_n``: the held guidance
command passes the prefilter (spec 5.9), the controller law (NTSMC + RBF, linear SMC or PD)
gives the wrench, with ``dt = t_n - t_{n-1}`` from the stamps (the configured ``dt`` for the
first sample). A repeated stamp returns the previous output without stepping.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from auv_dynamics.model import VehicleModel
from auv_dynamics.params import VehicleParams

from .current_observer import CurrentObserver, CurrentObserverConfig
from .limits import TauLimits, VelocityControlResult
from .ntsmc import NtsmcConfig, NtsmcController
from .pd_inner import PdConfig, VelocityPdController
from .prefilter import CommandPrefilter
from .rbf import RbfConfig
from .smc import SmcConfig, SmcController

__all__ = ['VelocitySettings', 'VelocityLoop', 'STATUS_FIELDS', 'NO_CURRENT', 'LAWS']

LAWS = ('ntsmc', 'smc', 'pd')

#: Controller state carried over by :meth:`VelocityLoop.retune` (error integral, last
#: output for the anti-windup, dirty-derivative filter of the PD).
_STATE_ATTRIBUTES = ('_eps', '_tau_prev', '_x')

#: Labelled fields of the velocity-controller status message (sizes in brackets).
STATUS_FIELDS = ('stamp', 'error[5]', 's[5]', 'eps[5]', 'disturbance_estimate[5]',
                 'rbf_weight_norm', 'saturated[5]', 'v_ref[5]', 'current_estimate[3]', 'stale')

#: ``current_estimate`` of a loop without a current observer (not estimated).
NO_CURRENT = (float('nan'),) * 3


@dataclass(frozen=True)
class VelocitySettings:
    """Everything that defines a velocity loop.

    Attributes
    ----------
    law : str
        ``'ntsmc'`` (paper), ``'smc'`` (MPC-PSO-SMC baseline) or ``'pd'`` (PD-PD baseline).
    nominal : VehicleParams
        The controller's model of the vehicle (with any deliberate mismatch applied).
    ntsmc, smc, pd : configs
        Gains of each law (only the one of ``law`` is used).
    rbf : RbfConfig
        RBF compensator of the NTSMC (``enabled=False`` turns it off).
    limits : TauLimits
        Output box [N, N m], shared by all laws.
    prefilter_tf : float
        Time constant of the command prefilter [s]; 0 passes the held command through.
    dt : float
        Step assumed for the first sample [s].
    current_observer : CurrentObserverConfig or None
        Water-current estimate for the NTSMC's model terms
        (:mod:`~auv_velocity_ntsmc.current_observer`); None = off (spec 7.5: the terms at
        the ground velocity). NTSMC only.
    """

    law: str = 'ntsmc'
    nominal: VehicleParams = field(default_factory=VehicleParams)
    ntsmc: NtsmcConfig = field(default_factory=NtsmcConfig)
    smc: SmcConfig = field(default_factory=SmcConfig)
    pd: PdConfig = field(default_factory=PdConfig)
    rbf: RbfConfig = field(default_factory=RbfConfig)
    limits: TauLimits = field(default_factory=TauLimits)
    prefilter_tf: float = 0.25
    dt: float = 0.01
    current_observer: CurrentObserverConfig | None = None

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ValueError(f'law: expected one of {LAWS}, got {self.law!r}')
        if self.current_observer is not None and self.law != 'ntsmc':
            raise ValueError(f'current_observer: only the ntsmc law has model terms to '
                             f'correct, got law {self.law!r}')
        if not (np.isfinite(self.prefilter_tf) and self.prefilter_tf >= 0.0):
            raise ValueError(f'prefilter_tf: expected a time >= 0 s, got {self.prefilter_tf}')
        if not (np.isfinite(self.dt) and self.dt > 0.0):
            raise ValueError(f'dt: expected a step > 0 s, got {self.dt}')


def build_controller(settings: VelocitySettings
                     ) -> NtsmcController | SmcController | VelocityPdController:
    """The controller object of ``settings.law`` with the shared output box."""
    nominal = VehicleModel(settings.nominal)
    if settings.law == 'ntsmc':
        return NtsmcController(replace(settings.ntsmc, limits=settings.limits), nominal,
                               settings.rbf if settings.rbf.enabled else None)
    if settings.law == 'smc':
        return SmcController(replace(settings.smc, limits=settings.limits), nominal)
    return VelocityPdController(replace(settings.pd, limits=settings.limits))


class VelocityLoop:
    """Prefilter + velocity controller driven by stamps.

    Parameters
    ----------
    settings : VelocitySettings
    """

    def __init__(self, settings: VelocitySettings) -> None:
        self.settings = settings
        self.controller = build_controller(settings)
        self.prefilter = CommandPrefilter(settings.prefilter_tf)
        self.observer = (None if settings.current_observer is None else
                         CurrentObserver(VehicleModel(settings.nominal),
                                         settings.current_observer))
        self.reset()

    def reset(self) -> None:
        """Zero the controller state, the prefilter, the current estimate and the stamp
        history."""
        self.controller.reset()
        self.prefilter.reset()
        if self.observer is not None:
            self.observer.reset()
        self._last_ns: int | None = None
        self._last: tuple[NDArray[np.float64], dict] | None = None

    def retune(self, settings: VelocitySettings) -> None:
        """Swap in new gains, keeping the controller's state (error integral, RBF weights,
        derivative filter) and the prefilter.

        Raises
        ------
        ValueError
            The law, the nominal model, the RBF structure or the current observer differ:
            those need a restart.
        """
        old = self.settings
        if (settings.law, settings.nominal, settings.rbf.enabled, settings.rbf.n,
                settings.current_observer) != (old.law, old.nominal, old.rbf.enabled,
                                               old.rbf.n, old.current_observer):
            raise ValueError('retune: law, nominal model, RBF structure and current observer '
                             'are fixed while running')
        new = build_controller(settings)
        for name in _STATE_ATTRIBUTES:
            if hasattr(self.controller, name):
                setattr(new, name, getattr(self.controller, name))
        old_rbf = getattr(self.controller, 'rbf', None)
        new_rbf = getattr(new, 'rbf', None)
        if old_rbf is not None and new_rbf is not None:
            new_rbf.set_weights(old_rbf.weights)
        self.controller = new
        self.settings = settings

    def resume(self, nu: NDArray[np.float64]) -> None:
        """Start again after a gap in the input (a stale period of a real-time run, an
        operator pausing a teleop): the next sample steps with the configured ``dt`` instead
        of the gap, the prefilter restarts from the measured velocity ``nu`` (no step in the
        reference), the error integral and the anti-windup memory are cleared; the RBF
        weights (the learned disturbance), the current estimate and the gains are kept."""
        self._last_ns = None
        self._last = None
        self.prefilter.reset(nu)
        if self.observer is not None:
            self.observer.restart()
        if hasattr(self.controller, '_eps'):
            self.controller._eps = np.zeros_like(self.controller._eps)
        if hasattr(self.controller, '_tau_prev'):
            self.controller._tau_prev = None

    def warm_up(self) -> None:
        """Load the compiled kernels of this loop's law (numba's on-disk cache, read at a
        kernel's first call) before the first sample: two updates of a throwaway loop of the
        same settings, at rest. This loop's state is untouched."""
        loop = VelocityLoop(self.settings)
        for ns in (0, int(round(self.settings.dt * 1e9))):
            loop.update(ns, np.zeros(5), np.zeros(5), np.zeros(5))

    def update(self, ns: int, eta: NDArray[np.float64], nu: NDArray[np.float64],
               v_cmd: NDArray[np.float64]) -> tuple[NDArray[np.float64], dict]:
        """Wrench [N, N m] (5,) and labelled status for the sample at ``ns`` [ns].

        Raises
        ------
        ValueError
            Non-finite or wrongly shaped input (the node turns it into a zero wrench).
        """
        if self._last_ns is not None and ns == self._last_ns and self._last is not None:
            return self._last
        if self._last_ns is not None and ns < self._last_ns:
            raise ValueError(f'stamp: {ns} ns is older than the last sample {self._last_ns} ns')
        dt = self.settings.dt if self._last_ns is None else (ns - self._last_ns) * 1e-9
        v_ref, v_ref_dot = self.prefilter.step(dt, v_cmd)
        if self.observer is None:
            res: VelocityControlResult = self.controller.step(dt, eta, nu, v_ref, v_ref_dot)
            current: tuple[float, ...] | NDArray[np.float64] = NO_CURRENT
        else:
            nu_c = self.observer.update(dt, eta, nu)
            assert isinstance(self.controller, NtsmcController)   # VelocitySettings checks
            res = self.controller.step(dt, eta, nu, v_ref, v_ref_dot, current_body=nu_c)
            self.observer.applied(res.tau)
            current = self.observer.current_ned.copy()
        self._last_ns = ns
        status = {'stamp': ns * 1e-9, 'error': res.e, 's': res.s, 'eps': res.eps,
                  'disturbance_estimate': res.disturbance_estimate,
                  'rbf_weight_norm': res.rbf_weight_norm,
                  'saturated': res.saturated.astype(float), 'v_ref': v_ref,
                  'current_estimate': current, 'stale': 0.0}
        self._last = (res.tau, status)
        return self._last
