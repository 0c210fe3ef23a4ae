"""The whole AEM graph (full ROS 2 install: ros2 launch aem_bringup aem.launch.py).

The same as `aem launch --multiprocess`: simulator, behaviour and recogniser, each with its
package's config/<package>.yaml; `with_evolver:=true` adds the evolver, which runs the GA
described by aem_evolver's config once the graph is up.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

NODES = (
    ('khepera_sim', 'khepera_sim_node'),
    ('aem_behavior', 'aem_behavior_node'),
    ('aem_recognizer', 'aem_recognizer_node'),
)


def config(package):
    return os.path.join(get_package_share_directory(package), 'config', f'{package}.yaml')


def generate_launch_description():
    actions = [
        DeclareLaunchArgument('with_evolver', default_value='false'),
        SetEnvironmentVariable(
            'ROS_AUTOMATIC_DISCOVERY_RANGE',
            os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')),
    ]
    actions += [
        Node(package=package, executable=executable, name=executable,
             parameters=[config(package)], output='screen')
        for package, executable in NODES
    ]
    actions.append(Node(
        package='aem_evolver', executable='aem_evolver_node', name='aem_evolver_node',
        parameters=[config('aem_evolver')], output='screen',
        condition=IfCondition(LaunchConfiguration('with_evolver'))))
    return LaunchDescription(actions)
