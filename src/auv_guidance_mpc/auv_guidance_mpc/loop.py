"""The guidance loop as the node runs it, without ROS: one call per odometry sample.

:class:`GuidanceLoop` is what the ``guidance`` node and the in-process runner both call, so
the two produce the same numbers. Per odometry sample at stamp ``t_n``:

* ``method='mpc'``: the MPC is solved when ``t_n`` is at least ``Ts`` after the last solve
  (``t_n = 0`` solves), otherwise the held command is returned again (zero-order hold,
  spec 5.9);
* ``method='pd'``: the PD outer loop of spec 8.1 runs at every sample.

Options of the improved combination (off in the paper-faithful ones): ``feedforward``
adds, between two MPC solves, the change of the reference velocity since the solve mapped
to the body (``J(eta)^-1 (eta_dot_d(t) - eta_dot_d(t_k))``), so the held command follows the
reference's acceleration instead of a staircase; ``pitch_max > 0`` puts every published
command through :class:`~auv_guidance_mpc.envelope.PitchEnvelope` (barrier on the measured
pitch, velocity box) and bounds the MPC's predicted pitch by the same angle.

Times are integer nanoseconds so that "every Ts" is exact on a 0.01 s grid. The reference
time starts at the first odometry sample: ``t = 0`` in lockstep and in-process runs (whose
stamps start at 0), the start of the mission in real time (whose stamps are wall-clock).

Operator control (:data:`MODES`, :meth:`GuidanceLoop.set_mode`): ``track`` follows the
reference (the configured trajectory, or the last path given with
:meth:`GuidanceLoop.set_path`); ``hold`` keeps the pose of the last sample before hold was
entered (:class:`~auv_guidance_mpc.runtime_reference.HoldPose`); ``off`` computes nothing (the
node publishes no command; it feeds the samples to :meth:`GuidanceLoop.observe`). Entering
``track`` or ``hold`` and a new path solve at the next sample. A new path starts at the
current state (:func:`~auv_guidance_mpc.runtime_reference.joined_path`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auv_dynamics.kinematics import jacobian, jacobian_inverse, ssa

from .envelope import PitchEnvelope
from .mpc import MpcGuidance, profile_config, PROFILES
from .pd_outer import PdOuterConfig, PdOuterLoop
from .runtime_reference import HoldPose, joined_path
from .trajectories import make_trajectory, Trajectory

__all__ = ['GuidanceSettings', 'GuidanceOutput', 'GuidanceLoop', 'STATUS_FIELDS', 'MODES']

#: Operator modes of the guidance (see the module docstring).
MODES = ('track', 'hold', 'off')

#: Labelled fields of the guidance status message, in order.
STATUS_FIELDS = ('stamp', 'cost', 'iterations', 'n_evaluations', 'solve_time_s',
                 'constraint_violation', 'success', 'qp_cost', 'gap', 'solved', 'stale')


@dataclass(frozen=True)
class GuidanceSettings:
    """Everything that defines a guidance loop.

    Attributes
    ----------
    method : str
        ``'mpc'`` or ``'pd'``.
    profile : str
        MPC profile (:data:`auv_guidance_mpc.mpc.PROFILES`).
    overrides : mapping
        MpcConfig / PsoConfig field overrides (e.g. ``{'prediction': 'rollout', 'Ts': 0.1}``).
    seed : int
        Seed of the swarm's generator.
    trajectory : mapping
        Reference spec for :func:`make_trajectory`.
    pd : PdOuterConfig
        Gains of the PD outer loop.
    feedforward : bool
        Reference-velocity feed-forward between MPC solves (MPC only).
    pitch_max : float
        Pitch envelope [rad] on the measured pitch, 0 = off; in (0, pi/2) otherwise.
    pitch_rate_gain : float
        Barrier gain of the envelope [1/s], > 0.
    munk_max : float
        Envelope bound of ``|u w|`` and ``|u v|`` [m^2/s^2], 0 = none.
    munk_relief : float
        Pitch relief of the envelope's Munk bound, a fraction in [0, 1), 0 = off
        (:class:`~auv_guidance_mpc.envelope.PitchEnvelope` ``uw_relief``).
    heading_max : float
        Envelope heading barrier: largest heading error [rad] in [0, pi), 0 = off.
    pitch_lead : float
        Lead of the envelope's pitch barrier [s], >= 0
        (:class:`~auv_guidance_mpc.envelope.PitchEnvelope` ``pitch_lead``).
    """

    method: str = 'mpc'
    profile: str = 'paper'
    overrides: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    trajectory: Mapping[str, Any] = field(default_factory=lambda: {'kind': 'case1'})
    pd: PdOuterConfig = field(default_factory=PdOuterConfig)
    feedforward: bool = False
    pitch_max: float = 0.0
    pitch_rate_gain: float = 1.0
    munk_max: float = 0.5
    munk_relief: float = 0.0
    heading_max: float = 0.0
    pitch_lead: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.feedforward, bool):
            raise ValueError(f'feedforward: expected a bool, got {self.feedforward!r}')
        if self.pitch_max != 0.0:        # validated here, not at the first odometry sample
            PitchEnvelope(self.pitch_max, self.pitch_rate_gain, uw_max=self.munk_max,
                          uw_relief=self.munk_relief, psi_max=self.heading_max,
                          pitch_lead=self.pitch_lead)
        if self.method not in ('mpc', 'pd'):
            raise ValueError(f"method: expected 'mpc' or 'pd', got {self.method!r}")
        if self.method == 'mpc' and self.profile not in PROFILES:
            raise ValueError(f'profile: expected one of {tuple(PROFILES)}, got {self.profile!r}')
        if int(self.seed) != self.seed or self.seed < 0:
            raise ValueError(f'seed: expected an integer >= 0, got {self.seed!r}')

    def command_hold(self) -> float:
        """How long [s] the loop's command stays what the last solve gave: ``Ts`` for the
        MPC without feed-forward and envelope (zero-order hold, spec 5.9), 0 when the command
        may change at every sample (PD outer loop, feed-forward, envelope). A velocity
        controller may serve the samples in between with it without waiting
        (``command_hold`` of the velocity controller node)."""
        if self.method != 'mpc' or self.feedforward or self.pitch_max != 0.0:
            return 0.0
        return float(profile_config(self.profile, **dict(self.overrides))[0].Ts)


@dataclass(frozen=True)
class GuidanceOutput:
    """What the node publishes for one odometry sample.

    Attributes
    ----------
    v_cmd : ndarray, shape (5,)
        Desired body velocity [m/s, rad/s].
    eta_ref, eta_dot_ref : ndarray, shape (5,)
        Reference pose [m, rad] and its rate [m/s, rad/s] at the sample time.
    status : dict
        :data:`STATUS_FIELDS` -> float.
    """

    v_cmd: NDArray[np.float64]
    eta_ref: NDArray[np.float64]
    eta_dot_ref: NDArray[np.float64]
    status: dict[str, float]


class GuidanceLoop:
    """Guidance loop with held command, driven by odometry stamps.

    Parameters
    ----------
    settings : GuidanceSettings
    """

    def __init__(self, settings: GuidanceSettings) -> None:
        self.settings = settings
        self.reference: Trajectory = make_trajectory(dict(settings.trajectory))
        overrides = dict(settings.overrides)
        if settings.pitch_max != 0.0:
            overrides.setdefault('theta_max', float(settings.pitch_max))
        if settings.method == 'mpc':
            mpc_cfg, pso_cfg = profile_config(settings.profile, **overrides)
            rng = np.random.default_rng(settings.seed)
            self.mpc: MpcGuidance | None = MpcGuidance(mpc_cfg, pso_cfg, rng)
            self.period_ns = int(round(mpc_cfg.Ts * 1e9))
            self.pd: PdOuterLoop | None = None
        else:
            self.mpc = None
            self.pd = PdOuterLoop(settings.pd)
            self.period_ns = 0
        self.mode = 'track'
        self.envelope: PitchEnvelope | None = None
        if settings.pitch_max != 0.0:
            v_max = mpc_cfg.v_max if self.mpc is not None else PitchEnvelope().v_max
            self.envelope = PitchEnvelope(float(settings.pitch_max),
                                          float(settings.pitch_rate_gain), v_max,
                                          float(settings.munk_max),
                                          float(settings.munk_relief),
                                          float(settings.heading_max),
                                          float(settings.pitch_lead))
        self.feedforward = bool(settings.feedforward) and self.mpc is not None
        self.reset()

    def reset(self) -> None:
        """Forget the held command and the solver state."""
        self._last_solve_ns: int | None = None
        self._t0_ns: int | None = None
        self._held = np.zeros(5)
        self._rate_at_solve = np.zeros(5)
        self._last_status = dict.fromkeys(STATUS_FIELDS, float('nan'))
        self._path: Trajectory | None = None         # a path given at run time
        self._hold: HoldPose | None = None
        self._sample: tuple | None = None            # (ns, eta, nu) of the last sample
        if self.mpc is not None:
            self.mpc.reset()

    def draw_next(self) -> None:
        """Once a sample's output is out: start drawing the MPC swarm's uniforms for its next
        solve between solves (:meth:`MpcGuidance.draw_next`; a no-op when they are drawn
        already, and for the QP and the PD outer loop). Without it a solve draws them."""
        if self.mpc is not None:
            self.mpc.draw_next()

    def warm_up(self) -> None:
        """Load the compiled kernels of this loop's laws (numba's on-disk cache, read at a
        kernel's first call: a few tenths of a second in a fresh process) before the first
        sample: one update of a throwaway loop of the same settings, at rest at t = 0. This
        loop, its reference and its seeded generator are untouched."""
        GuidanceLoop(self.settings).update(0, np.zeros(5), np.zeros(5))

    # -- operator control ---------------------------------------------------------------------
    @property
    def active_reference(self) -> Trajectory:
        """The reference in use: the hold pose in ``hold``, else the last path given at run
        time, else the configured trajectory."""
        if self.mode == 'hold' and self._hold is not None:
            return self._hold
        return self.reference if self._path is None else self._path

    def observe(self, ns: int, eta: NDArray[np.float64], nu: NDArray[np.float64]) -> None:
        """Note a sample without computing a command (mode ``off``)."""
        if self._t0_ns is None:
            self._t0_ns = ns
        self._sample = (ns, eta, nu)

    def set_mode(self, mode: str) -> None:
        """Switch to ``mode`` (:data:`MODES`); ``hold`` holds the last sample's pose.

        Raises
        ------
        ValueError
            Unknown mode.
        """
        if mode not in MODES:
            raise ValueError(f'mode: expected one of {MODES}, got {mode!r}')
        if mode == self.mode:
            return
        if mode == 'hold':
            self._hold = None if self._sample is None else HoldPose(self._sample[1])
        self.mode = mode
        self._last_solve_ns = None                   # act on the new reference at once

    def set_path(self, stamps_ns: ArrayLike, waypoints: ArrayLike,
                 absolute: bool = False) -> Trajectory:
        """Follow a timed path from the current state on; returns the new reference.

        Parameters
        ----------
        stamps_ns : array_like of int, shape (K,)
            Pose times [ns]: ROS times when ``absolute``, else offsets from the last sample.
        waypoints : array_like, shape (K, 5)
            Poses ``[x, y, z, theta, psi]`` [m, rad].
        absolute : bool

        Raises
        ------
        ValueError
            No sample yet, or a malformed path (the message names the problem); the reference
            in use is kept.
        """
        if self._sample is None:
            raise ValueError('path: no odometry yet (a path starts from the current state)')
        ns, eta, nu = self._sample
        assert self._t0_ns is not None               # set with the first sample
        t_now = (ns - self._t0_ns) * 1e-9
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        times = ((stamps - self._t0_ns) * 1e-9 if absolute else t_now + stamps * 1e-9)
        path = joined_path(t_now, eta, jacobian(eta) @ nu, times, waypoints)
        self._path = path
        if self.mode == 'track':
            self._last_solve_ns = None
        return path

    def update(self, ns: int, eta: NDArray[np.float64],
               nu: NDArray[np.float64]) -> GuidanceOutput:
        """Command for the odometry sample at ``ns`` [ns] with pose ``eta`` and velocity ``nu``.

        Raises
        ------
        ValueError
            From the guidance law for non-finite or out-of-range input (the node turns it
            into its safe output).
        """
        self.observe(ns, eta, nu)
        if self.mode == 'hold' and self._hold is None:
            self._hold = HoldPose(eta)                 # hold entered before any sample
        reference = self.active_reference
        assert self._t0_ns is not None               # set by observe()
        t = (ns - self._t0_ns) * 1e-9              # reference time [s]
        eta_ref, eta_dot_ref = reference.eta_and_rate(t)
        status = dict(self._last_status)
        status.update(stamp=ns * 1e-9, solved=0.0, stale=0.0)
        if self.pd is not None:
            self._held = self.pd.command(eta, nu, eta_ref, eta_dot_ref)
            status.update(solved=1.0, success=1.0)
        elif self._last_solve_ns is None or ns - self._last_solve_ns >= self.period_ns:
            assert self.mpc is not None                # no PD outer loop: the MPC exists
            res = self.mpc.step(t, eta, nu, reference)
            self._held = np.asarray(res.v_cmd, dtype=float)
            self._last_solve_ns = ns
            status.update(cost=res.cost, iterations=float(res.iterations),
                          n_evaluations=float(res.n_evaluations),
                          solve_time_s=res.solve_time_s,
                          constraint_violation=res.constraint_violation,
                          success=float(res.success), qp_cost=res.qp_cost, gap=res.gap,
                          solved=1.0)
            self._last_status = {**status, 'solved': 0.0}
            self._rate_at_solve = eta_dot_ref
        v_cmd = self._held.copy()
        if self.feedforward:
            d_rate = eta_dot_ref - self._rate_at_solve
            if np.any(d_rate):
                v_cmd = v_cmd + jacobian_inverse(eta) @ d_rate
        if self.envelope is not None:
            v_cmd = self.envelope.apply(v_cmd, float(eta[3]), float(ssa(eta[4] - eta_ref[4])),
                                        float(eta_dot_ref[4]), float(nu[3]))
        return GuidanceOutput(v_cmd, eta_ref, eta_dot_ref, status)
