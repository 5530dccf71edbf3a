"""Bring up the HIL node set on a real ROS 2 install: `ros2 launch clutch_sim_ros clutch_hil.launch.py`.

Arguments: `params_file` (default: the installed config/hil.yaml), `use_sim_time` (false), `replay_log`
(empty = no bench_replay node), `drive_plant` (replay drives the plant instead of the TCU), `shift_target_Pa`
(scripted shift of the TCU; 0 = wait for /clutch/shift_request). `clutch-sim hil` starts the same
executables with the same parameter file where the `launch` packages are not installed.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    share = get_package_share_directory("clutch_sim_ros")
    params_file = LaunchConfiguration("params_file")
    use_sim_time = LaunchConfiguration("use_sim_time")
    replay_log = LaunchConfiguration("replay_log")
    drive_plant = LaunchConfiguration("drive_plant")
    shift_target = LaunchConfiguration("shift_target_Pa")
    plant_rt = {"realtime_priority": ParameterValue(LaunchConfiguration("realtime_priority"), value_type=int)}
    tcu_rt = {"realtime_priority": ParameterValue(LaunchConfiguration("tcu_realtime_priority"), value_type=int)}
    sim_time = {"use_sim_time": ParameterValue(use_sim_time, value_type=bool)}
    has_log = PythonExpression(["'", replay_log, "' != ''"])
    tcu_on = PythonExpression(["not (", has_log, " and '", drive_plant, "'.lower() == 'true')"])

    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=os.path.join(share, "config", "hil.yaml"),
                              description="ROS parameter file of the node set"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              description="sim time: the plant publishes /clock and lock-steps to its inputs"),
        DeclareLaunchArgument("replay_log", default_value="", description="bench log for bench_replay"),
        DeclareLaunchArgument("drive_plant", default_value="false",
                              description="bench_replay drives the plant (the TCU is not started)"),
        DeclareLaunchArgument("shift_target_Pa", default_value="0.0",
                              description="scripted TCU shift target [Pa]; 0 = wait for a shift request"),
        DeclareLaunchArgument("realtime_priority", default_value="0",
                              description="SCHED_FIFO priority (1-98) of the plant; 0 = normal scheduling"),
        DeclareLaunchArgument("tcu_realtime_priority", default_value="0",
                              description="SCHED_FIFO priority of the virtual TCU (below the plant's); 0 = normal"),
        Node(package="clutch_sim_ros", executable="valve_plant", name="valve_plant", output="screen",
             parameters=[params_file, sim_time, plant_rt]),
        Node(package="clutch_sim_ros", executable="tcu_controller", name="tcu_controller", output="screen",
             parameters=[params_file, sim_time, tcu_rt,
                         {"auto_shift_target_Pa": ParameterValue(shift_target, value_type=float)}],
             condition=IfCondition(tcu_on)),
        Node(package="clutch_sim_ros", executable="bench_replay", name="bench_replay", output="screen",
             parameters=[params_file, sim_time, {"log_path": replay_log,
                                                 "drive_plant": ParameterValue(drive_plant, value_type=bool)}],
             condition=IfCondition(has_log)),
    ])
