"""The NUC side of the real robot: everything but the weight policy (which runs on the Orin NX,
orin.launch.py). The two computers find each other over their Ethernet link by DDS discovery;
give both the same ROS_DOMAIN_ID and, to keep DDS on that link, SWAN_DDS_INTERFACES=<interface>.

    SWAN_DDS_INTERFACES=eth0 ros2 launch launch_py/nuc.launch.py map_file:=/maps/floor2.yaml

Without weights from the Orin for 2 s the planner falls back to its default weights.
"""

import os
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from swan_launch_common import DEFAULT_BIN_DIR  # noqa: E402
from swan_nuc_stack import lidar_mount_publishers, nuc_arguments, nuc_nodes  # noqa: E402


def generate_launch_description():
    args = [
        DeclareLaunchArgument('bin_dir', default_value=DEFAULT_BIN_DIR,
                              description='Folder of the cargo-built Swan binaries'),
    ] + nuc_arguments()
    return LaunchDescription(args + nuc_nodes() + lidar_mount_publishers())
