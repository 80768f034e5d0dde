"""Parameters of the ``plant`` node (spec table).

Pure (no rclpy): the node declares :data:`PARAMS`; the in-process runner uses the same table.
"""

from __future__ import annotations

from auv_msgs_py.params import ParamSpec

__all__ = ['PARAMS']

PARAMS = (
    ParamSpec('vehicle_file', '', 'vehicle YAML (empty: share/auv_dynamics/config/vehicle.yaml)',
              read_only=True),
    ParamSpec('mode', 'lockstep', "'lockstep' (owns /clock, waits for commands) or 'realtime'",
              read_only=True),
    ParamSpec('dt', 0.01, 'integration step [s]', (1e-4, 0.1), read_only=True),
    ParamSpec('substeps', 1, 'RK4 sub-steps per step [-]', (1, 100), read_only=True),
    ParamSpec('initial_pose', [0.0, 10.0, 0.0, 0.0, 0.0],
              'eta(0) = [x, y, z, theta, psi] in odom_ned [m, m, m, rad, rad]', read_only=True),
    ParamSpec('initial_velocity', [0.0] * 5,
              'nu(0) over ground = [u, v, w, q, r] [m/s, rad/s]', read_only=True),
    ParamSpec('duration', 100.0, 'simulated time after which the run ends, 0 = never [s]',
              (0.0, 1e7), read_only=True),
    ParamSpec('thruster_table', '', 'thrust-vs-PWM table file (auv_dynamics.thrust_table): the '
              'thrust applied is the setpoint through the table, so a simulation sees what the '
              "thrusters can give (empty: off, the vehicle's limits only)", read_only=True),
    ParamSpec('input_timeout', 0.1, 'realtime: a setpoint whose stamp is older than this counts '
              'as missing: zero thrust [s, ROS time]', (1e-3, 10.0)),
    ParamSpec('realtime.overrun_margin', 0.01,
              'realtime: a tick whose interval exceeds dt + this margin is an overrun (counted '
              'in /auv/plant/status, warned); the default flags a missed period [s]',
              (0.0, 10.0)),
    ParamSpec('lockstep.expect_disturbance', True,
              'lockstep: also wait for the disturbance stamped t_n before stepping',
              read_only=True),
    ParamSpec('lockstep.wait_subscribers', 1,
              'lockstep: odometry subscribers that must be present before t = 0 [-]', (0, 64),
              read_only=True),
    ParamSpec('lockstep.wait_for_recorder', False,
              'lockstep: start only once /auv/recorder/ready is true (nothing goes unrecorded)',
              read_only=True),
    ParamSpec('lockstep.resend_period', 1.0,
              'lockstep: wall time without an answer before the odometry is re-sent [s]',
              (0.01, 60.0)),
)
