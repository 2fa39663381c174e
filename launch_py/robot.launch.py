"""The stack on the real delivery robot, all on one computer (no simulator, wall-clock time).

    ros2 launch launch_py/robot.launch.py map_file:=/maps/floor2.yaml \
        front_scan_topic:=/lidar_front/scan rear_scan_topic:=/lidar_rear/scan

The robot's drivers provide /odom, /tf (odom -> base_link), the lidar scans and a consumer
of /cmd_vel; the user's localisation provides map -> odom. The lidar mounts (base_link ->
laser_front, laser_rear) are published here from the `lidar_mounts` section of
params/robot.yaml by tf2_ros's static_transform_publisher. For the Orin NX / NUC split use
nuc.launch.py and orin.launch.py instead.
"""

import os
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from swan_launch_common import DEFAULT_BIN_DIR, PARAMS, REPO, swan_node  # noqa: E402
from swan_nuc_stack import lidar_mount_publishers, nuc_arguments, nuc_nodes  # noqa: E402


def generate_launch_description():
    args = [
        DeclareLaunchArgument('bin_dir', default_value=DEFAULT_BIN_DIR,
                              description='Folder of the cargo-built Swan binaries'),
        DeclareLaunchArgument('model_path',
                              default_value=os.path.join(REPO, 'train', 'models', 'weight_policy.onnx'),
                              description='The weight policy ONNX model (docs/nodes/weight_policy.md)'),
    ] + nuc_arguments()
    nodes = nuc_nodes() + lidar_mount_publishers() + [
        # The weight policy on the same computer (see orin.launch.py for the split).
        swan_node('weight_policy', params=['weight_policy.yaml', 'robot.yaml'],
                  overrides={'use_sim_time': LaunchConfiguration('use_sim_time'),
                             'model_path': LaunchConfiguration('model_path')}),
    ]
    return LaunchDescription(args + nodes)
