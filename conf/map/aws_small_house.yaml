# The AWS RoboMaker small house (ROS map_server map), 0.05 m/cell; a small map, so shorter routes.
defaults:
  - hospital
  - _self_
kind: ros
path: pkg://aws_small_house/map.yaml   # the package's copy (ptdrl/maps/); or any map_server YAML
num_goals: 24
route_min_length: 6.0
