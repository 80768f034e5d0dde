"""Fixed-step simulation of the 5-DOF plant (MODEL_SPEC sections 2-3 and 11).

:meth:`Plant.step` advances one fixed step ``dt`` (lockstep simulation);
:meth:`Plant.advance` advances a given elapsed time in ``ceil(elapsed / dt)`` equal RK4
sub-steps of at most ``dt`` (the real-time plant, which integrates over the ROS time that
actually elapsed between two timer ticks). For ``elapsed == dt`` both give the same bits.

The integrated state is ``x = [eta; nu_r]``: pose in NED [m, rad] and the body velocity
relative to the water [m/s, rad/s]. The plant reports the velocity over ground
``nu = nu_r + nu_c``. Yaw is integrated continuously (unwrapped); wrapping happens only at
the message interface.

The integrator is a compiled kernel (numba, :func:`rk4_kernel`) around the model's derivative
kernel (:func:`auv_dynamics.model.derivative_kernel`); the Python methods validate the inputs
and check the result. :func:`rk4_step` is the generic RK4 for any Python callable (tests,
other models); the plant does not use it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math

from numba import njit
import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.kinematics import THETA_ABORT
from auv_dynamics.model import derivative_kernel, VehicleModel
from auv_dynamics.params import VehicleParams
from auv_msgs_py.validation import as_dt, as_scalar, as_vector

__all__ = ['rk4_step', 'Plant', 'PlantState', 'PitchLimitExceeded']


class PitchLimitExceeded(RuntimeError):  # noqa: N818 (reads as the event)
    """The simulated pitch left the region where the Euler-angle model is valid."""


def rk4_step(f: Callable[[NDArray[np.float64]], NDArray[np.float64]],
             x: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """One classical 4th-order Runge-Kutta step of ``x_dot = f(x)`` with step ``dt`` [s]."""
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(cache=True)
def rk4_kernel(coef: NDArray[np.float64], x: NDArray[np.float64], tau: NDArray[np.float64],
               current_ned: NDArray[np.float64], h: float,
               substeps: int) -> NDArray[np.float64]:
    """``substeps`` classical RK4 steps of ``h`` [s] of the model of ``coef`` (inputs held).

    Same arithmetic, operation by operation, as :func:`rk4_step` on
    :meth:`VehicleModel.state_derivative`.
    """
    half, sixth = 0.5 * h, h / 6.0
    for _ in range(substeps):
        k1 = derivative_kernel(coef, x, tau, current_ned)
        k2 = derivative_kernel(coef, x + half * k1, tau, current_ned)
        k3 = derivative_kernel(coef, x + half * k2, tau, current_ned)
        k4 = derivative_kernel(coef, x + h * k3, tau, current_ned)
        x = x + sixth * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@dataclass(frozen=True)
class PlantState:
    """Snapshot of the plant at time ``t`` [s].

    Attributes
    ----------
    t : float
        Simulation time [s].
    eta : ndarray, shape (5,)
        ``[x, y, z, theta, psi]`` in NED [m, rad]; psi unwrapped.
    nu : ndarray, shape (5,)
        Body velocity over ground ``[u, v, w, q, r]`` [m/s, rad/s].
    nu_r : ndarray, shape (5,)
        Body velocity relative to the water.
    """

    t: float
    eta: NDArray[np.float64]
    nu: NDArray[np.float64]
    nu_r: NDArray[np.float64]


class Plant:
    """The simulated vehicle: holds the state and advances it with RK4.

    Parameters
    ----------
    params : VehicleParams
        The *true* vehicle (the controllers have their own nominal parameters).
    dt : float
        Integration step [s] (default 0.01 s, MODEL_SPEC 11).
    substeps : int
        RK4 sub-steps per :meth:`step` call (``dt / substeps`` each).
    eta0, nu0 : array_like, shape (5,)
        Initial pose [m, rad] and initial velocity over ground [m/s, rad/s].
    current0 : array_like, shape (3,)
        Current at t = 0 [m/s, NED], so that ``nu(0) = nu0`` over ground (spec 3.3).
    """

    def __init__(self, params: VehicleParams, dt: float = 0.01, substeps: int = 1,
                 eta0: ArrayLike = (0.0,) * 5, nu0: ArrayLike = (0.0,) * 5,
                 current0: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        dt = as_dt(dt)
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f'substeps: must be an integer >= 1, got {substeps}')
        self.model = VehicleModel(params)
        self.dt = float(dt)
        self.substeps = int(substeps)
        self._initial = (as_vector('eta0', eta0, 5), as_vector('nu0', nu0, 5),
                         as_vector('current0', current0, 3))
        self.reset()

    def reset(self, eta0: ArrayLike | None = None, nu0: ArrayLike | None = None,
              current0: ArrayLike | None = None) -> None:
        """Return to the initial state (or to a new one) at t = 0."""
        eta = self._initial[0] if eta0 is None else as_vector('eta0', eta0, 5)
        nu = self._initial[1] if nu0 is None else as_vector('nu0', nu0, 5)
        cur = self._initial[2] if current0 is None else as_vector('current0', current0, 3)
        self._x = np.concatenate([eta, nu - self.model.current_body(eta, cur)])
        self._current = cur.copy()
        self._t = 0.0
        self._t_base = 0.0       # time reached by advance(); step() counts dt from here
        self._steps = 0

    def warm_up(self) -> None:
        """Load the compiled kernels of the integration (numba's on-disk cache, read at a
        kernel's first call) before the first step: a step and an advance of a throwaway
        plant of the same parameters. This plant's state is untouched."""
        plant = Plant(self.model.params, dt=self.dt, substeps=self.substeps)
        plant.step(np.zeros(5))
        plant.advance(self.dt, np.zeros(5))

    @property
    def t(self) -> float:
        """Simulation time [s]: ``step count * dt`` (no accumulated rounding) after the
        time reached by the last :meth:`advance` (0 when only :meth:`step` is used)."""
        return self._t

    @property
    def current_ned(self) -> NDArray[np.float64]:
        """NED current [m/s] held by the state (that of the last step, or ``current0``)."""
        return self._current.copy()

    @property
    def state(self) -> PlantState:
        """Current state; ``nu`` uses the current of the last step (held)."""
        eta = self._x[:5].copy()
        nu_r = self._x[5:].copy()
        nu = nu_r + self.model.current_body(eta, self._current)
        return PlantState(t=self._t, eta=eta, nu=nu, nu_r=nu_r)

    def step(self, tau: ArrayLike, current_ned: ArrayLike = (0.0, 0.0, 0.0),
             tau_disturbance: ArrayLike = (0.0,) * 5) -> PlantState:
        """Advance one step ``dt`` with ``tau`` and the current held (zero-order hold).

        Parameters
        ----------
        tau : array_like, shape (5,)
            Generalised thruster force ``B T`` [N, N, N, N m, N m].
        current_ned : array_like, shape (3,)
            NED current [m/s] held over the step.
        tau_disturbance : array_like, shape (5,)
            External disturbance wrench [N, N m], added to ``tau``.

        Returns
        -------
        PlantState
            The state at ``t + dt``.

        Raises
        ------
        ValueError
            Non-finite or wrongly shaped input (the state is left unchanged).
        PitchLimitExceeded
            ``|theta|`` beyond 85 deg, where the 5-DOF Euler model is invalid.
        """
        total, cur = self._inputs(tau, current_ned, tau_disturbance)
        self._commit(self._integrate(total, cur, self.dt), cur)
        self._steps += 1
        self._t = self._t_base + self._steps * self.dt
        return self.state

    def advance(self, elapsed: float, tau: ArrayLike, current_ned: ArrayLike = (0.0, 0.0, 0.0),
                tau_disturbance: ArrayLike = (0.0,) * 5) -> PlantState:
        """Advance ``elapsed`` seconds with the inputs held, in sub-steps of at most ``dt``.

        The interval is split into ``n = ceil(elapsed / dt)`` equal sub-steps of
        ``elapsed / n`` (each of them made of :attr:`substeps` RK4 steps, as in
        :meth:`step`). For ``elapsed == dt`` this is exactly :meth:`step` (same bits);
        ``elapsed == 0`` leaves the state as it is.

        Parameters
        ----------
        elapsed : float
            Time to advance [s], finite and >= 0.
        tau, current_ned, tau_disturbance : array_like
            As in :meth:`step`, held over the whole interval.

        Returns
        -------
        PlantState
            The state at ``t + elapsed``.

        Raises
        ------
        ValueError
            Negative or non-finite ``elapsed``, or bad inputs (the state is left unchanged).
        PitchLimitExceeded
            As in :meth:`step`.
        """
        elapsed = as_scalar('elapsed', elapsed, lower=0.0, unit='s')
        total, cur = self._inputs(tau, current_ned, tau_disturbance)
        if elapsed == 0.0:
            return self.state
        n = max(1, math.ceil(elapsed / self.dt))
        h = elapsed / n
        x = self._x
        for _ in range(n):
            x = self._integrate(total, cur, h, x)
            self._check(x)
        self._commit(x, cur)
        self._t_base = self._t + elapsed
        self._steps = 0
        self._t = self._t_base
        return self.state

    def _inputs(self, tau: ArrayLike, current_ned: ArrayLike, tau_disturbance: ArrayLike
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        total = as_vector('tau', tau, 5) + as_vector('tau_disturbance', tau_disturbance, 5)
        return total, as_vector('current_ned', current_ned, 3)

    def _integrate(self, total: NDArray[np.float64], cur: NDArray[np.float64], span: float,
                   x: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """``x`` (default: the state) advanced ``span`` seconds in :attr:`substeps` RK4 steps."""
        x = self._x if x is None else x
        return rk4_kernel(self.model._coef, x, total, cur, span / self.substeps, self.substeps)

    def _check(self, x: NDArray[np.float64]) -> None:
        if not all(map(math.isfinite, x.tolist())):     # numpy's reduction: 10x slower
            raise FloatingPointError(f'plant state became non-finite at t = {self._t:.3f} s')
        if abs(x[3]) > THETA_ABORT:
            raise PitchLimitExceeded(
                f'|theta| = {abs(x[3]):.3f} rad exceeds {THETA_ABORT:.3f} rad at '
                f't = {self._t:.3f} s: the Euler-angle model is invalid near +-pi/2')

    def _commit(self, x: NDArray[np.float64], cur: NDArray[np.float64]) -> None:
        self._check(x)
        self._x = x
        self._current = cur
