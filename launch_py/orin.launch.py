"""The Orin NX side of the real robot: the weight policy alone, publishing
/st_planner/weights at 1 Hz to the planner on the NUC (nuc.launch.py).

    SWAN_DDS_INTERFACES=eth0 ros2 launch launch_py/orin.launch.py

The model is `model_path` (default: the shipped train/models/weight_policy.onnx). Without a
usable model the node exits with the reason, and the planner on the NUC plans with its default
weights (it falls back to them when /st_planner/weights is older than 2 s).
"""

import os
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from swan_launch_common import DEFAULT_BIN_DIR, REPO, swan_node  # noqa: E402


def generate_launch_description():
    args = [
        DeclareLaunchArgument('bin_dir', default_value=DEFAULT_BIN_DIR,
                              description='Folder of the cargo-built Swan binaries'),
        DeclareLaunchArgument('model_path',
                              default_value=os.path.join(REPO, 'train', 'models', 'weight_policy.onnx'),
                              description='The weight policy ONNX model (docs/nodes/weight_policy.md)'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='Follow /clock (true only against a bag or the simulator)'),
    ]
    nodes = [
        swan_node('weight_policy', params=['weight_policy.yaml', 'robot.yaml'],
                  overrides={'use_sim_time': LaunchConfiguration('use_sim_time'),
                             'model_path': LaunchConfiguration('model_path')}),
    ]
    return LaunchDescription(args + nodes)
