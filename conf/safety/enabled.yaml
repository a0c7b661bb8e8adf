# Collision monitor (ptdrl/envs/navstack/safety.py, nav2 collision_monitor's stop / slowdown
# zones) between the DWA command and the base: on. Off by default (safety/disabled.yaml) for the
# paper's reproduction; `safety=enabled` switches it on. Values for a TurtleBot (radius 0.2 m,
# acc_lim_x 2.5 m/s², speeds up to ~1 m/s, 10 Hz).
enabled: true
stop_margin: 0.05   # m beyond the radius: one cost-map cell (0.25 m stop disc), tight enough to
                    # pass doors and people the planner already keeps clear of
slow_margin: 0.3    # m beyond the radius (0.5 m slow-down disc)
stop_time: 0.5      # s of the arc for the stop zone: braking from 1 m/s at 2.5 m/s² takes 0.4 s
                    # (0.2 m), plus one control step
slow_time: 1.5      # s of the arc for the slow-down zone: about the DWA horizon (sim_time 1.7 s)
slow_ratio: 0.4     # twist scale in the slow-down zone: 1 m/s -> 0.4 m/s, which brakes in 0.16 s
time_samples: 15    # poses over slow_time: 0.1 s apart (the control period), stop_time on the
                    # 5th; at 1 m/s 0.1 m apart, far less than the 0.5 m stop disc, so no point
                    # slips between two poses
ignore_static_map: true   # leave out scan points on the static map's walls: the monitor guards
                          # against people and unmapped things; the cost-map keeps the DWA off
                          # walls (seeing them, the monitor slowed the robot in every door:
                          # timeouts 162 -> 232 of 630 fixed-set episodes)
static_tolerance: 0.1     # m: a scan point this close to a mapped wall is the wall (2 cells at 0.05)
