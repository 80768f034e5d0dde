"""The cascade on a full ROS 2 Jazzy install: ``ros2 launch auv_bringup cascade.launch.py``.

Starts the same executables with the same parameter files as the project's own launcher
(``launch_graph`` / ``make run``), which is what runs where ``launch_ros`` is not installed.
Arguments: ``use_sim_time`` (default true: the plant publishes /clock in lockstep),
``bag`` (recorder output directory; empty = no recorder).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

#: (package, executable, node name, parameter file in share/<package>/config)
NODES = (
    ('auv_dynamics', 'disturbance', 'disturbance', 'disturbance.yaml'),
    ('auv_thrust_alloc', 'allocator', 'allocator', 'allocator.yaml'),
    ('auv_velocity_ntsmc', 'velocity_controller', 'velocity_controller',
     'velocity_controller.yaml'),
    ('auv_guidance_mpc', 'guidance', 'guidance', 'guidance.yaml'),
    ('auv_dynamics', 'plant', 'plant', 'plant.yaml'),
)


def generate_launch_description():
    use_sim_time = LaunchConfiguration('use_sim_time')
    bag = LaunchConfiguration('bag')
    actions = [
        DeclareLaunchArgument('use_sim_time', default_value='true'),
        DeclareLaunchArgument('bag', default_value=''),
        Node(package='auv_bringup', executable='recorder', name='recorder',
             parameters=[os.path.join(get_package_share_directory('auv_bringup'), 'config',
                                      'recorder.yaml'),
                         {'output': bag, 'use_sim_time': use_sim_time}],
             condition=IfCondition(PythonExpression(["'", bag, "' != ''"]))),
    ]
    for package, executable, name, params in NODES:
        overrides = {} if name == 'plant' else {'use_sim_time': use_sim_time}
        if name == 'allocator':
            overrides['auto_arm'] = True
        actions.append(Node(
            package=package, executable=executable, name=name, output='screen',
            parameters=[os.path.join(get_package_share_directory(package), 'config', params),
                        overrides]))
    return LaunchDescription(actions)
