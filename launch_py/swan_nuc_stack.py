"""The real robot's NUC-side nodes, shared by robot.launch.py and nuc.launch.py."""

import os

import yaml
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from swan_launch_common import PARAMS, swan_node


def nuc_arguments():
    return [
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='Follow /clock (true only when replaying a bag with --clock)'),
        DeclareLaunchArgument('map_file', default_value=os.path.join(PARAMS, 'maps', 'test3_indoor.yaml'),
                              description='Prior map (map_server YAML) for the route planner'),
        DeclareLaunchArgument('front_scan_topic', default_value='/scan_front',
                              description="The front lidar driver's sensor_msgs/LaserScan topic"),
        DeclareLaunchArgument('rear_scan_topic', default_value='/scan_rear',
                              description="The rear lidar driver's sensor_msgs/LaserScan topic"),
        DeclareLaunchArgument('odom_topic', default_value='/odom',
                              description="The base driver's nav_msgs/Odometry topic"),
        DeclareLaunchArgument('cmd_vel_topic', default_value='/cmd_vel',
                              description="The base controller's geometry_msgs/Twist command topic"),
    ]


def nuc_nodes():
    t = {'use_sim_time': LaunchConfiguration('use_sim_time')}
    scans = [('scan_front', LaunchConfiguration('front_scan_topic')),
             ('scan_rear', LaunchConfiguration('rear_scan_topic'))]
    odom = [('odom', LaunchConfiguration('odom_topic'))]
    return [
        swan_node('route_planner', params=['route_planner.yaml', 'robot.yaml'],
                  overrides={**t, 'map_file': LaunchConfiguration('map_file')}),
        swan_node('leg_tracker', params=['leg_tracker.yaml', 'robot.yaml'], overrides=t,
                  remappings=scans + odom),
        swan_node('local_maps', params=['local_maps.yaml', 'robot.yaml'], overrides=t,
                  remappings=scans + odom),
        swan_node('st_planner', params=['st_planner.yaml', 'robot.yaml'], overrides=t,
                  remappings=odom),
        swan_node('traj_tracker', params=['traj_tracker.yaml', 'robot.yaml'], overrides=t,
                  remappings=scans + odom + [('cmd_vel', LaunchConfiguration('cmd_vel_topic'))]),
    ]


def lidar_mount_publishers():
    """base_link -> each lidar, from the `lidar_mounts` section of params/robot.yaml."""
    with open(os.path.join(PARAMS, 'robot.yaml')) as f:
        mounts = yaml.safe_load(f)['lidar_mounts']['ros__parameters']
    return [
        Node(package='tf2_ros', executable='static_transform_publisher',
             name=f'{frame}_mount',
             arguments=['--x', str(m['x_m']), '--y', str(m['y_m']), '--z', str(m['z_m']),
                        '--yaw', str(m['yaw_rad']),
                        '--frame-id', mounts['base_frame'], '--child-frame-id', frame])
        for frame, m in mounts['lidars'].items()
    ]
