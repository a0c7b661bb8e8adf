# The AWS RoboMaker hospital of the paper (ROS map_server map). Relative paths are resolved
# against the directory the command was started from.
defaults:
  - hospital
  - _self_
kind: ros
path: ../shared/maps/aws_hospital/map.yaml
