"""The Orin NX side of the real robot: the weight policy alone, publishing
/st_planner/weights at 1 Hz to the planner on the NUC (nuc.launch.py).

    SWAN_DDS_INTERFACES=eth0 ros2 launch launch_py/orin.launch.py

`weight_policy` is a pending binary (its node is not built yet; launch_py/README.md): until it
exists the planner on the NUC plans with its default weights.
"""

import os
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from swan_launch_common import DEFAULT_BIN_DIR, swan_node  # noqa: E402


def generate_launch_description():
    args = [
        DeclareLaunchArgument('bin_dir', default_value=DEFAULT_BIN_DIR,
                              description='Folder of the cargo-built Swan binaries'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='Follow /clock (true only against a bag or the simulator)'),
    ]
    nodes = [
        swan_node('weight_policy', params=['robot.yaml'],
                  overrides={'use_sim_time': LaunchConfiguration('use_sim_time')}),
    ]
    return LaunchDescription(args + nodes)
