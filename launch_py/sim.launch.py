"""The whole stack against the headless simulator, each node its own process.

    cargo build --release -p swan
    ros2 launch launch_py/sim.launch.py scene:=test3_indoor real_time_factor:=3.0

The same set of processes as `swan sim` (which also supervises them, records a bag and draws
each run); this file is for users with ROS 2 who want rviz, ros2 topic and friends beside it.

The weight policy (`weight_policy`, /st_planner/weights at 1 Hz of sim time) runs the model
`model_path` (default: the shipped train/models/weight_policy.onnx); it needs the ONNX Runtime
library (`export ORT_DYLIB_PATH=$(tools/onnxruntime-lib.sh)`). Without a usable model the node
exits with the reason and the planner plans on its default weights (it falls back to them when
no weights come for 2 s); `swan sim --no-policy` is the supervised way to run without it.
"""

import os
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from swan_launch_common import DEFAULT_BIN_DIR, PARAMS, REPO, swan_node  # noqa: E402


def generate_launch_description():
    args = [
        DeclareLaunchArgument('bin_dir', default_value=DEFAULT_BIN_DIR,
                              description='Folder of the cargo-built Swan binaries'),
        DeclareLaunchArgument('use_sim_time', default_value='true',
                              description='Follow /clock from the simulator (keep true here)'),
        DeclareLaunchArgument('scene', default_value='test3_indoor',
                              description='Simulator scene: a built-in name or a scene file'),
        DeclareLaunchArgument('real_time_factor', default_value='3.0',
                              description='Simulated seconds per wall-clock second'),
        DeclareLaunchArgument('episodes', default_value='1',
                              description='Episodes before the simulator exits (0: forever)'),
        DeclareLaunchArgument('map_file',
                              default_value=os.path.join(PARAMS, 'maps', 'test3_indoor.yaml'),
                              description='Prior map (map_server YAML) of the scene for the route planner'),
        DeclareLaunchArgument('model_path',
                              default_value=os.path.join(REPO, 'train', 'models', 'weight_policy.onnx'),
                              description='The weight policy ONNX model (docs/nodes/weight_policy.md)'),
    ]
    sim_time = {'use_sim_time': LaunchConfiguration('use_sim_time')}
    nodes = [
        swan_node('headless_sim', params=['headless_sim.yaml', 'stack_sim.yaml'],
                  overrides={'sim.scene_file': LaunchConfiguration('scene'),
                             'real_time_factor': LaunchConfiguration('real_time_factor'),
                             'episodes': LaunchConfiguration('episodes')}),
        swan_node('route_planner', params=['route_planner.yaml', 'stack_sim.yaml'],
                  overrides={**sim_time, 'map_file': LaunchConfiguration('map_file')}),
        swan_node('leg_tracker', params=['leg_tracker.yaml', 'stack_sim.yaml'], overrides=sim_time),
        swan_node('local_maps', params=['local_maps.yaml', 'stack_sim.yaml'], overrides=sim_time),
        swan_node('st_planner', params=['st_planner.yaml', 'stack_sim.yaml'], overrides=sim_time),
        swan_node('traj_tracker', params=['traj_tracker.yaml', 'stack_sim.yaml'], overrides=sim_time),
        swan_node('weight_policy', params=['weight_policy.yaml', 'stack_sim.yaml'],
                  overrides={**sim_time, 'model_path': LaunchConfiguration('model_path')}),
    ]
    return LaunchDescription(args + nodes)
