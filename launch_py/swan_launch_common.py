"""Shared pieces of Swan's ROS 2 launch files (imported by the *.launch.py beside it).

Every Swan node is a cargo-built binary of the `swan` crate, not a ROS package, so the
launch files start them with `Node(executable=<path>)` and no `package` (launch_ros then runs
the binary directly). `swan_node()` is the one way the launch files make such a node: the
executable's name and the params files are plain strings there, so
`launch_py/check_launch_files.py` can list them statically and `nodes/swan/tests/launch_files.rs`
checks each binary exists and accepts its params (`--check-params`).
"""

import os

from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
PARAMS = os.path.join(REPO, 'params')
DEFAULT_BIN_DIR = os.path.join(REPO, 'target', 'release')

# Binaries a launch file may name before they exist (documented in launch_py/README.md);
# none now: weight_policy is built (its model file is a launch argument, `model_path`).
PENDING_BINARIES = ()


def swan_node(executable, params=(), overrides=None, remappings=(), name=None):
    """A Swan node: `<bin_dir>/<executable>` with `params/<file>` for each of `params` (in order,
    later files win), then `overrides` (a dict of parameter values, may hold substitutions),
    and topic `remappings` (pairs `(from, to)`)."""
    parameters = [os.path.join(PARAMS, f) for f in params]
    if overrides:
        parameters.append(dict(overrides))
    return Node(
        executable=PathJoinSubstitution([LaunchConfiguration('bin_dir'), executable]),
        name=name or executable,
        parameters=parameters,
        remappings=list(remappings),
        output='screen',
        emulate_tty=True,
    )
