# The AWS RoboMaker hospital of the paper (ROS map_server map). A relative path is resolved
# against the directory the command was started from; pkg://<folder>/map.yaml is a shipped map.
defaults:
  - hospital
  - _self_
kind: ros
path: pkg://aws_hospital/map.yaml   # the package's copy (ptdrl/maps/); or any map_server YAML
