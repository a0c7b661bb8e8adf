# The AWS RoboMaker small house (ROS map_server map), 0.05 m/cell; a small map, so shorter routes.
defaults:
  - hospital
  - _self_
kind: ros
path: ../shared/maps/aws_small_house/map.yaml
num_goals: 24
route_min_length: 6.0
