<?xml version="1.0"?>
<!-- The PTDRL tuner node (ptdrl/ros/node.py: its docstring and the README list every parameter).
       export ROS_PACKAGE_PATH=$(python -c "import ptdrl.ros, os; print(os.path.dirname(ptdrl.ros.__file__))"):$ROS_PACKAGE_PATH
       roslaunch ptdrl ptdrl_tuner.launch run:=/path/to/outputs/pipeline/<date> python:=/path/to/.venv/bin/python
-->
<launch>
  <arg name="run" doc="the trained run folder (its vae, mdnrnn and ddqn stage links)"/>
  <arg name="python" default="python3" doc="the Python where ptdrl is installed"/>
  <arg name="costmap_topic" default="/move_base/local_costmap/costmap"/>
  <arg name="odom_topic" default="/odom"/>
  <arg name="cmd_vel_topic" default="/cmd_vel"/>
  <arg name="rate" default="10.0" doc="Hz, the planner rate"/>
  <arg name="fallback_set" default="" doc="set name ('': the lowest max_vel_x)"/>
  <arg name="stale_after" default="0.5" doc="s without cost-map or odometry before the fallback"/>
  <arg name="dwa_server" default="/move_base/DWAPlannerROS"/>
  <arg name="inflation_server" default="/move_base/local_costmap/inflation_layer"/>
  <arg name="resample" default="false" doc="resample another cost-map geometry, not fall back"/>

  <node name="ptdrl_tuner" pkg="ptdrl" type="ptdrl_tuner" output="screen" required="false">
    <env name="PTDRL_PYTHON" value="$(arg python)"/>
    <param name="run" type="str" value="$(arg run)"/>
    <param name="costmap_topic" type="str" value="$(arg costmap_topic)"/>
    <param name="odom_topic" type="str" value="$(arg odom_topic)"/>
    <param name="cmd_vel_topic" type="str" value="$(arg cmd_vel_topic)"/>
    <param name="rate" type="double" value="$(arg rate)"/>
    <param name="fallback_set" type="str" value="$(arg fallback_set)"/>
    <param name="stale_after" type="double" value="$(arg stale_after)"/>
    <param name="dwa_server" type="str" value="$(arg dwa_server)"/>
    <param name="inflation_server" type="str" value="$(arg inflation_server)"/>
    <param name="resample" type="bool" value="$(arg resample)"/>
  </node>
</launch>
