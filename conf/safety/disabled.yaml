# Collision monitor (ptdrl/envs/navstack/safety.py, nav2 collision_monitor's stop / slowdown
# zones) between the DWA command and the base: off, the default, for the paper's reproduction
# (the paper has none); `safety=enabled` switches it on. The numbers are enabled.yaml's, see there why.
enabled: false
stop_margin: 0.05   # m beyond the robot's radius: the stop zone's disc
slow_margin: 0.3    # m beyond the robot's radius: the slow-down zone's disc
stop_time: 0.5      # s of the commanded arc checked for the stop zone
slow_time: 1.5      # s of the commanded arc checked for the slow-down zone
slow_ratio: 0.4     # twist scale in the slow-down zone, in (0, 1]
time_samples: 15    # poses sampled along the arc over slow_time (0.1 s apart)
ignore_static_map: true   # leave out scan points on the static map's walls
static_tolerance: 0.1     # m: a scan point this close to a mapped wall is the wall
