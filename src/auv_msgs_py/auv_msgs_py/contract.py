"""The graph's contract: topic names, message types, QoS profiles and frame ids.

Everything a node needs to talk to another node is named here once, so that the nodes, the
launcher, the recorder and the analysis agree. Importing this module does not start ROS.

Frames (REP-103/105 with the maritime suffixes)
-----------------------------------------------
``odom_ned``
    World frame, North-East-Down, origin at the scenario start point [m].
``base_link_frd``
    Body frame, Forward-Right(starboard)-Down, origin at the centre of gravity.

Odometry carries the pose of ``base_link_frd`` in ``odom_ned`` (quaternion of the zyx Euler
angles with roll = 0) and the twist over ground in ``base_link_frd``.

Names and namespaces
--------------------
A vehicle's topics are *relative* names (``odometry``, ``thrusters/setpoint``): the nodes
create their endpoints with them, so they resolve in the node's namespace and
``--ros-args -r __ns:=/auv2`` moves every topic of a node to ``/auv2/...``. The nodes' own
default namespace is :data:`DEFAULT_NAMESPACE` (``/auv``), so a node started without one, the
launcher's default run and every bag recorded so far use the full names ``/auv/...``.
``/clock`` (and ``/diagnostics``) are absolute: they stay where ROS tools look for them.

:data:`TOPICS` and :func:`topic` are keyed by the full names in the default namespace
(``'/auv/odometry'``) and also accept the relative name; :func:`full_name` gives the name of a
contract topic in any namespace, :func:`split_name` maps a recorded name back to its namespace
and topic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ['WORLD_FRAME', 'BODY_FRAME', 'DEFAULT_NAMESPACE', 'Topic', 'TOPICS', 'THRUSTER_NAMES',
           'RECORDED_TOPICS', 'topic', 'relative_name', 'full_name', 'split_name',
           'check_namespace', 'message_class']

WORLD_FRAME = 'odom_ned'
BODY_FRAME = 'base_link_frd'

#: Namespace of a vehicle's nodes when none is given (constructor default of every node).
DEFAULT_NAMESPACE = '/auv'

#: Fixed thruster order of the setpoint message (names in ``JointState.name``).
THRUSTER_NAMES = ('surge', 'sway_fwd', 'sway_aft', 'heave_fwd', 'heave_aft')


def check_namespace(namespace: str) -> str:
    """``namespace`` if it is a valid absolute ROS namespace (``'/'``, ``'/auv2'``,
    ``'/fleet/auv2'``), else ``ValueError`` naming the problem."""
    if not isinstance(namespace, str) or not namespace.startswith('/'):
        raise ValueError(f'namespace {namespace!r}: expected an absolute name such as /auv2')
    if namespace != '/' and not all(
            part and (part[0].isalpha() or part[0] == '_')
            and all(c.isalnum() or c == '_' for c in part)
            for part in namespace[1:].split('/')):
        raise ValueError(f'namespace {namespace!r}: tokens must be letters, digits and _ '
                         '(not starting with a digit), separated by single /')
    return namespace


@dataclass(frozen=True)
class Topic:
    """One topic of the graph.

    Attributes
    ----------
    relative : str
        The name the nodes use: relative (``'odometry'``), or absolute for the topics that
        stay outside the vehicle's namespace (``'/clock'``). Given as a full name in the
        default namespace (``'/auv/odometry'``) it is stored relative.
    type : str
        ROS type name, ``pkg/msg/Type``.
    qos : str
        ``'command'`` (reliable, volatile, depth 1000: lockstep and the recorder must not
        lose a message), ``'latched'`` (reliable, transient local, depth 1) or ``'clock'``.
    publisher : str
        Node that publishes it.
    description : str
        What it carries, with units and frame.
    """

    relative: str
    type: str
    qos: str
    publisher: str
    description: str

    def __post_init__(self) -> None:
        prefix = DEFAULT_NAMESPACE + '/'
        if self.relative.startswith(prefix):
            object.__setattr__(self, 'relative', self.relative[len(prefix):])
        if not self.relative or self.relative.endswith('/') or '//' in self.relative:
            raise ValueError(f'topic name {self.relative!r}: not a valid ROS name')

    @property
    def absolute(self) -> bool:
        """The topic stays outside the vehicle's namespace (``/clock``)."""
        return self.relative.startswith('/')

    @property
    def name(self) -> str:
        """Full name in the default namespace (``/auv/odometry``, ``/clock``)."""
        return self.full(DEFAULT_NAMESPACE)

    def full(self, namespace: str = DEFAULT_NAMESPACE) -> str:
        """Full name of the topic for nodes in ``namespace`` (``'/'``: the root)."""
        if self.absolute:
            return self.relative
        namespace = check_namespace(namespace)
        return f'{namespace.rstrip("/")}/{self.relative}'


TOPICS: dict[str, Topic] = {t.name: t for t in (
    Topic('/clock', 'rosgraph_msgs/msg/Clock', 'clock', 'plant',
          'simulation time (lockstep and sim-time modes)'),
    Topic('odometry', 'nav_msgs/msg/Odometry', 'command', 'plant',
          'pose in odom_ned, twist over ground in base_link_frd [m, rad, m/s, rad/s]'),
    Topic('disturbance/current', 'geometry_msgs/msg/TwistStamped', 'command',
          'disturbance', 'ocean current, linear part in odom_ned [m/s] (angular zero)'),
    Topic('disturbance/wrench', 'geometry_msgs/msg/WrenchStamped', 'command',
          'disturbance', 'external disturbance wrench in base_link_frd [N, N m]'),
    Topic('guidance/reference', 'nav_msgs/msg/Odometry', 'command', 'guidance',
          'reference pose in odom_ned and reference rate eta_dot_d [m, rad, m/s, rad/s]'),
    Topic('cmd_vel', 'geometry_msgs/msg/TwistStamped', 'command', 'guidance',
          'desired body velocity v_d in base_link_frd [m/s, rad/s]'),
    Topic('guidance/status', 'std_msgs/msg/Float64MultiArray', 'command', 'guidance',
          'solver statistics (labelled fields, see auv_msgs_py.conversions)'),
    Topic('wrench_cmd', 'geometry_msgs/msg/WrenchStamped', 'command',
          'velocity_controller', 'commanded body wrench tau_c in base_link_frd [N, N m]'),
    Topic('velocity_controller/status', 'std_msgs/msg/Float64MultiArray', 'command',
          'velocity_controller', 'velocity error, sliding variable, RBF estimate per DOF'),
    Topic('thrusters/setpoint', 'sensor_msgs/msg/JointState', 'command', 'allocator',
          'thrust per thruster in JointState.effort [N], names in THRUSTER_NAMES order'),
    Topic('thrusters/status', 'std_msgs/msg/Float64MultiArray', 'command', 'allocator',
          'achieved wrench, shortfall and saturation flags of the allocation'),
    Topic('thrusters/applied', 'sensor_msgs/msg/JointState', 'command', 'driver',
          'thrust a driver applies [N] (effort), the driver contract of docs/DRIVERS.md'),
    Topic('plant/status', 'std_msgs/msg/Float64MultiArray', 'command', 'plant',
          'realtime: per tick, the elapsed ROS time, sub-steps, overruns and the inputs used'),
    Topic('armed', 'std_msgs/msg/Bool', 'latched', 'allocator',
          'true while thrust may be commanded'),
    Topic('recorder/ready', 'std_msgs/msg/Bool', 'latched', 'recorder',
          'true once the recorder has found a publisher for every topic it records'),
    Topic('run_manifest', 'std_msgs/msg/String', 'latched', 'recorder',
          'JSON manifest of the run (scenario, parameters, seed, commit); written into the bag'),
    Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', 'command', 'every node',
          'node health, one DiagnosticStatus per node at 1 Hz of node time (absolute name, '
          'as diagnostic_updater publishes; see auv_msgs_py.diagnostics)'),
)}

_BY_RELATIVE: dict[str, Topic] = {t.relative: t for t in TOPICS.values()}

#: Topics the recorder writes by default (everything but its own ready flag).
RECORDED_TOPICS = tuple(name for name in TOPICS
                        if name not in ('/auv/recorder/ready', '/auv/thrusters/applied'))


def topic(name: str) -> Topic:
    """Look up a topic of the contract by its full default name (``'/auv/odometry'``) or its
    relative name (``'odometry'``); ``KeyError`` names the unknown one."""
    found = TOPICS.get(name) or _BY_RELATIVE.get(name)
    if found is None:
        raise KeyError(f'unknown topic {name!r}; known: {sorted(TOPICS)}')
    return found


def relative_name(name: str) -> str:
    """The name a node creates its endpoint with (``'/auv/odometry'`` -> ``'odometry'``;
    ``'/clock'`` stays absolute)."""
    return topic(name).relative


def full_name(name: str, namespace: str = DEFAULT_NAMESPACE) -> str:
    """Full name of contract topic ``name`` (default or relative name) in ``namespace``:
    ``full_name('/auv/odometry', '/auv2') == '/auv2/odometry'``; ``/clock`` stays."""
    return topic(name).full(namespace)


def split_name(name: str) -> tuple[str | None, Topic] | None:
    """``(namespace, topic)`` of a recorded full name, None if it is no contract topic:
    ``'/auv2/odometry'`` -> ``('/auv2', <odometry>)``, ``'/clock'`` -> ``(None, <clock>)``,
    and a per-vehicle clock (``'/auv2/clock'``, the launcher's ``clock_topic``) ->
    ``('/auv2', <clock>)``. The longest matching topic name wins."""
    for t in sorted(TOPICS.values(), key=lambda t: -len(t.relative)):
        rel = t.relative.lstrip('/')
        if name == '/' + rel:
            return (None if t.absolute else '/'), t
        if name.endswith('/' + rel):
            try:
                return check_namespace(name[:-len(rel) - 1]), t
            except ValueError:
                continue
    return None


def message_class(type_name: str) -> Any:
    """The Python class of a ROS message type ``pkg/msg/Type`` (imports its package)."""
    import importlib

    try:
        pkg, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise KeyError(f'unknown message type {type_name!r}: {exc}') from None
