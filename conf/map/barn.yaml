# A BARN world (../shared/barn/: world_N.yaml + .png, map_server maps at 0.05 m, 6.5 m x 16 m)
# with its fixed route from the sidecar world_N.json beside the YAML (start pose, goal, 1 m goal
# tolerance, 100 s time limit, the challenge's T_opt for the BARN score). Give the world:
#   map=barn map.path=/path/to/barn/world_1.yaml            (or +preset=barn, conf/preset/barn.yaml)
defaults:
  - hospital
  - _self_
kind: ros
path: ???                  # required: a BARN world's map_server YAML
routes: auto               # the sidecar <map stem>.json (conf/map/hospital.yaml: map.routes)
outside_is: free           # the field opens onto open ground past the map's edge
outside_margin: 3.0        # m of it around the map
num_goals: 4               # goal places besides the route's goal (only people walk to them)
route_min_length: 6.0      # m, only for sampled routes (map.routes=null); BARN's are ~10-13 m
