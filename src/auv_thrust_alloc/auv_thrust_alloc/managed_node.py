"""Managed (lifecycle) start-up shared by the allocator and the thruster drivers.

The nodes that command thrust follow the ROS 2 managed-node state machine
(``rclpy.lifecycle``), as ros2_control and driver stacks bring hardware up and down:

``unconfigured`` --configure--> ``inactive`` --activate--> ``active``
``active`` --deactivate--> ``inactive`` --cleanup--> ``unconfigured``; shutdown from any.

- **configure** reads and validates the parameters and files (a bad one fails the
  transition with one error line naming it; the node stays unconfigured and can be
  configured again) and opens the outputs at neutral: publishers, subscriptions, services,
  timers, the hardware backend of a driver.
- **activate** arms the outputs (what arming means is the node's: the allocator arms when
  ``auto_arm`` is set, a driver starts following armed setpoints).
- **deactivate** sends zero thrust / neutral at once and disarms.
- **cleanup** and **shutdown** release everything configure opened.

An inactive or unconfigured node never sends a non-zero setpoint or pulse: its input
callbacks drop what arrives, and only zero / neutral leaves it.

With ``autostart`` (default true) the node configures and activates itself at start-up, so
``ros2 run`` and graphs without a lifecycle manager work as plain nodes; the project's
launcher sets it false and drives the transitions through ``<node>/change_state``
(:mod:`auv_thrust_alloc.lifecycle_client`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import traceback

import numpy as np
from numpy.typing import NDArray
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from auv_msgs_py import conversions as cv
from auv_msgs_py.config_io import ConfigError
from auv_msgs_py.contract import DEFAULT_NAMESPACE, THRUSTER_NAMES
from auv_msgs_py.node_main import StartupError
from auv_msgs_py.params import declare, ParamSpec, values
from auv_thrust_alloc.node_config import AUTOSTART

__all__ = ['AUTOSTART', 'ManagedNode']

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE

_CONFIG_ERRORS = (StartupError, ConfigError, ValueError, TypeError, KeyError, OSError,
                  NotImplementedError)


class ManagedNode(LifecycleNode):
    """A lifecycle node whose subclass implements four hooks.

    ``configure(cfg)`` (``cfg``: the parameter values; raise ``StartupError``, ``ConfigError``
    or ``ValueError`` naming the problem to fail), ``activate()``, ``deactivate()`` (send
    zero / neutral) and ``release()`` (optional: what :meth:`own` does not cover). Entities
    created during configure and passed through :meth:`own` are destroyed at cleanup and
    shutdown. Subclasses set ``self.rejections`` (a
    :class:`auv_msgs_py.input_guards.RejectionLog`) and call :meth:`start` at the end of their
    ``__init__``.
    """

    def __init__(self, name: str, params: Sequence[ParamSpec]) -> None:
        super().__init__(name, namespace=DEFAULT_NAMESPACE)
        self._params = tuple(params)
        declare(self, self._params)
        self.active = False
        self.configured = False
        self.failure = ''
        self._owned: list[tuple[Callable, object]] = []

    # -- the subclass's hooks ---------------------------------------------------------------
    def configure(self, cfg: dict) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def activate(self) -> None:
        """Arm the outputs."""

    def deactivate(self) -> None:
        """Send zero thrust / neutral at once and disarm."""

    def release(self) -> None:
        """Release what configure opened beyond the entities passed to :meth:`own`."""

    # -- helpers ----------------------------------------------------------------------------
    def own(self, entity):
        """Remember a publisher, subscription, service or timer made during configure (it is
        destroyed at cleanup / shutdown) and return it."""
        from rclpy.publisher import Publisher
        from rclpy.service import Service
        from rclpy.subscription import Subscription
        from rclpy.timer import Timer

        for kind, destroy in ((Publisher, self.destroy_publisher),
                              (Subscription, self.destroy_subscription),
                              (Service, self.destroy_service), (Timer, self.destroy_timer)):
            if isinstance(entity, kind):
                self._owned.append((destroy, entity))
                return entity
        raise TypeError(f'cannot own a {type(entity).__name__}')

    def thrust_setpoint(self, msg) -> NDArray[np.float64] | None:
        """The thrust [N] of a ``JointState`` setpoint, in the order of ``THRUSTER_NAMES``;
        None when the node is not active (an inactive node applies nothing) or the message is
        malformed (rejected with a throttled log line)."""
        if not self.active:
            return None
        try:
            return cv.thrust_from_msg(msg, THRUSTER_NAMES)[1]
        except cv.MessageError as exc:
            self.rejections.reject('setpoint', exc)
            return None

    @property
    def state_label(self) -> str:
        """``unconfigured`` | ``inactive`` | ``active`` | ``finalized`` (or a transition)."""
        return self._state_machine.current_state[1]

    def start(self) -> None:
        """Configure and activate now if ``autostart`` is set; else wait for a manager."""
        if not self.get_parameter('autostart').value:
            self.get_logger().info(f'unconfigured: waiting for {self.get_fully_qualified_name()}'
                                   '/change_state (configure, then activate)')
            return
        if self.trigger_configure() != SUCCESS:
            raise StartupError(self.failure or f'{self.get_name()}: configure failed')
        if self.trigger_activate() != SUCCESS:
            raise StartupError(self.failure or f'{self.get_name()}: activate failed')

    def close(self) -> None:
        """End of the process (after the executor stopped): deactivate and release, best
        effort (the context may be shut down already)."""
        try:
            if self.active:
                self.active = False
                self.deactivate()
        except Exception:  # noqa: BLE001 - exiting anyway; nothing may mask the exit
            pass
        self._release_all()

    # -- lifecycle callbacks ----------------------------------------------------------------
    def _guard(self, what: str, fn: Callable[[], None]) -> TransitionCallbackReturn:
        try:
            fn()
        except _CONFIG_ERRORS as exc:
            self.failure = f'{self.get_name()}: {exc}'
            self.get_logger().error(f'{what} failed: {exc}')
            return FAILURE
        except Exception:  # noqa: BLE001 - rclpy would swallow it silently
            self.failure = f'{self.get_name()}: {what} raised'
            self.get_logger().error(f'{what} raised:\n{traceback.format_exc()}')
            return FAILURE
        return SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.failure = ''
        result = self._guard('configure', lambda: self.configure(values(self, self._params)))
        if result != SUCCESS:
            self._release_all()
            return result
        self.configured = True
        self.get_logger().info('configured: outputs open at neutral (inactive)')
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        def go():
            self.active = True
            self.activate()
        result = self._guard('activate', go)
        if result != SUCCESS:
            self.active = False
            self._guard('deactivate', self.deactivate)
        else:
            self.get_logger().info('active')
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        result = self._guard('deactivate', self.deactivate)
        self.get_logger().info('inactive: zero thrust, disarmed')
        return result

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release_all()
        self.get_logger().info('cleaned up: unconfigured')
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self.active:
            self.active = False
            self._guard('deactivate', self.deactivate)
        self._release_all()
        self.get_logger().info('shut down')
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self._guard('deactivate', self.deactivate)
        self._release_all()
        return SUCCESS                      # back to unconfigured

    def _release_all(self) -> None:
        if self.configured or self._owned:
            self._guard('release', self.release)
        for destroy, entity in reversed(self._owned):
            destroy(entity)
        self._owned.clear()
        self.configured = False
