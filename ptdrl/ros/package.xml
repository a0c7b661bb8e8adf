<?xml version="1.0"?>
<!-- ptdrl/ros as a ROS 1 package, so that roslaunch finds the node (scripts/ptdrl_tuner) and
     launch/ptdrl_tuner.launch: put this folder on ROS_PACKAGE_PATH (see the README). The Python
     package itself is installed with pip; ROS 1 comes from apt or a ROS distro. -->
<package format="2">
  <name>ptdrl</name>
  <version>0.1.0</version>
  <description>PTDRL: online tuning of move_base's DWA parameters by a DDQN tuner</description>
  <maintainer email="ptdrl@example.invalid">PTDRL</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>dynamic_reconfigure</exec_depend>
</package>
