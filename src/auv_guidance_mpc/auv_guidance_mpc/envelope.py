"""Operational envelope of the guidance command, applied at every odometry sample.

The MPC's pitch rows bound only the *prediction*; in a transient (a far start, a heading
reversal, a strong current) the vehicle's actual pitch can still run far out, because the
velocity loop lags the command and the frozen or rolled-out model is not the vehicle. The
envelope acts on the command that leaves the guidance node, with the *measured* pitch:

* pitch rate: ``q_cmd`` is limited to ``[-k (theta_max + theta), k (theta_max - theta)]``
  (a first-order barrier: with ``q = theta_dot`` at zero roll, a vehicle that follows the
  command cannot cross ``+-theta_max``, and one already outside is commanded back at rate
  ``k`` times its excess); with a lead ``T_l`` (``pitch_lead``) the barrier acts on
  ``theta + T_l q``, the pitch the vehicle reaches while its velocity loop catches up with
  a rate command it lags;
* Munk products: ``|u w|`` and ``|u v|`` at most ``uw_max`` (the translational command is
  scaled down, direction kept). The Munk moments ``(Z_wdot - X_udot) u w`` in pitch and
  ``(Y_vdot - X_udot) u v`` in yaw grow with the product; beyond the thrusters' moment
  authority no velocity law can hold the attitude, which is how the vehicle pitched to
  -80 deg from a far start (115 N m per m^2/s^2 on the Table 1 vehicle against a 100 N m
  moment box, shared by the heave thrusters with the heave force);
* pitch relief (``uw_relief`` = f > 0): as the measured ``|theta|`` nears the bound the Munk
  bound shrinks linearly, from ``uw_max`` at ``(1 - f) theta_max`` to 0 at
  ``(1 + f) theta_max``. The bound acts on the commanded *ground* velocity while the Munk
  moment grows with the velocity relative to the water: in a strong current the product the
  vehicle feels can be twice the commanded one, and a pitch near the bound is the measured
  evidence of it;
* heading barrier (``psi_max`` > 0): ``r_cmd`` is limited to
  ``[r_ref - k (psi_max + e), r_ref + k (psi_max - e)]`` with ``e = ssa(psi - psi_ref)`` and
  ``r_ref = psi_dot_ref cos(theta)``, so the heading stays within ``psi_max`` of the
  reference and one outside it is turned back. Without it, a position-weighted MPC far from
  the path in a strong current turns the vehicle to pursue the path with its surge thruster
  and can end up tracking it backwards;
* velocity box: every component within ``[-v_max, v_max]`` (also after a feed-forward).

Pure numpy; the guidance loop calls :meth:`PitchEnvelope.apply` on every published command.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ['PitchEnvelope']


@dataclass(frozen=True)
class PitchEnvelope:
    """Pitch barrier and velocity box on the body velocity command.

    Attributes
    ----------
    theta_max : float
        Pitch bound [rad], in (0, pi/2) (guidance parameter ``envelope.pitch_max``).
    rate_gain : float
        Barrier gain ``k`` [1/s], > 0: the largest pitch rate towards the bound is ``k``
        times the distance to it.
    v_max : tuple of 5 float
        Velocity box ``|v_i| <= v_max_i`` [m/s, rad/s], > 0.
    uw_max : float
        Bound of ``|u w|`` and ``|u v|`` [m^2/s^2], >= 0 (0 = no bound).
    uw_relief : float
        Pitch relief of the Munk bound, in [0, 1) (0 = off): the bound shrinks linearly from
        ``uw_max`` at ``|theta| = (1 - uw_relief) theta_max`` to 0 at
        ``(1 + uw_relief) theta_max``.
    psi_max : float
        Heading barrier: largest ``|ssa(psi - psi_ref)|`` [rad], in [0, pi) (0 = off).
    pitch_lead : float
        Lead ``T_l`` [s], >= 0, of the pitch barrier: it acts on ``theta + T_l q`` (measured
        pitch and pitch rate), so that a vehicle whose velocity loop lags the rate command
        stops at the bound instead of beyond it (0 = on ``theta`` alone).
    """

    theta_max: float = math.radians(30.0)
    rate_gain: float = 1.0
    v_max: tuple[float, ...] = (2.0, 2.0, 2.0, 0.5, 0.5)
    uw_max: float = 0.5
    uw_relief: float = 0.0
    psi_max: float = 0.0
    pitch_lead: float = 0.0

    def __post_init__(self) -> None:
        th = self.theta_max
        if not (isinstance(th, (int, float)) and 0.0 < th < 0.5 * math.pi):
            raise ValueError(f'theta_max: expected a pitch bound in (0, pi/2) rad, got {th!r}')
        k = self.rate_gain
        if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0.0):
            raise ValueError(f'rate_gain: expected a finite gain > 0 1/s, got {k!r}')
        vmax = np.asarray(self.v_max, dtype=float)
        if vmax.shape != (5,) or not np.all(np.isfinite(vmax)) or np.any(vmax <= 0.0):
            raise ValueError(f'v_max: expected 5 finite bounds > 0, got {self.v_max!r}')
        object.__setattr__(self, 'v_max', tuple(float(v) for v in vmax))
        m = self.uw_max
        if not (isinstance(m, (int, float)) and math.isfinite(m) and m >= 0.0):
            raise ValueError(f'uw_max: expected a finite bound >= 0 m^2/s^2, got {m!r}')
        rel = self.uw_relief
        if not (isinstance(rel, (int, float)) and 0.0 <= rel < 1.0):
            raise ValueError(f'uw_relief: expected a fraction in [0, 1), got {rel!r}')
        p = self.psi_max
        if not (isinstance(p, (int, float)) and 0.0 <= p < math.pi):
            raise ValueError(f'psi_max: expected a heading bound in [0, pi) rad, got {p!r}')
        lead = self.pitch_lead
        if not (isinstance(lead, (int, float)) and math.isfinite(lead) and lead >= 0.0):
            raise ValueError(f'pitch_lead: expected a finite lead >= 0 s, got {lead!r}')

    def apply(self, v_cmd: ArrayLike, theta: float, psi_error: float = 0.0,
              psi_dot_ref: float = 0.0, q: float = 0.0) -> NDArray[np.float64]:
        """``v_cmd`` [m/s, rad/s] limited by the box and the barriers.

        Parameters
        ----------
        v_cmd : array_like, shape (5,)
            Body velocity command ``[u, v, w, q, r]`` [m/s, rad/s].
        theta : float
            Measured pitch [rad].
        psi_error : float
            Measured heading minus the reference's, wrapped to [-pi, pi) [rad] (read only
            with ``psi_max`` > 0).
        psi_dot_ref : float
            Rate of the reference heading [rad/s] (idem).
        q : float
            Measured pitch rate [rad/s] (read only with ``pitch_lead`` > 0).

        Raises
        ------
        ValueError
            If ``v_cmd`` is not 5 finite values or ``theta`` is not finite.
        """
        v = np.asarray(v_cmd, dtype=float)
        if v.shape != (5,) or not np.all(np.isfinite(v)):
            raise ValueError(f'v_cmd: expected 5 finite values, got {v_cmd!r}')
        if not (math.isfinite(theta) and math.isfinite(q)):
            raise ValueError(f'theta, q: expected a finite pitch [rad] and pitch rate '
                             f'[rad/s], got {theta!r}, {q!r}')
        vmax = np.asarray(self.v_max)
        out = np.clip(v, -vmax, vmax)
        uw_max = self.uw_max
        if self.uw_relief > 0.0:
            start = (1.0 - self.uw_relief) * self.theta_max
            if abs(theta) > start:
                uw_max *= max(0.0, 1.0 - (abs(theta) - start) / (2.0 * self.uw_relief
                                                                   * self.theta_max))
        if self.uw_max > 0.0:
            prod = abs(out[0]) * max(abs(out[1]), abs(out[2]))
            if prod > uw_max:
                out[:3] *= math.sqrt(uw_max / prod) if uw_max > 0.0 else 0.0
        if self.psi_max > 0.0:
            if not (math.isfinite(psi_error) and math.isfinite(psi_dot_ref)):
                raise ValueError(f'psi_error, psi_dot_ref: expected finite values, got '
                                 f'{psi_error!r}, {psi_dot_ref!r}')
            bound = self.psi_max
            r_ref = psi_dot_ref * math.cos(theta)
            r_hi = r_ref + self.rate_gain * (bound - psi_error)
            r_lo = r_ref - self.rate_gain * (bound + psi_error)
            out[4] = min(max(out[4], r_lo), r_hi, vmax[4])
            out[4] = max(out[4], -vmax[4])
        th = theta + self.pitch_lead * q           # the pitch the lag will have reached
        q_hi = self.rate_gain * (self.theta_max - th)
        q_lo = -self.rate_gain * (self.theta_max + th)
        out[3] = min(max(out[3], q_lo), q_hi)
        out[3] = min(max(out[3], -vmax[3]), vmax[3])     # the box wins over the barrier
        return out
