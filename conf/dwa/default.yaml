# DWA local planner (ROS dwa_local_planner); the 8 tuned parameters come from conf/params.
sim_time: 1.7                 # s, rollout horizon (ROS default)
sim_period: 0.1               # s, control period for the dynamic window (10 Hz)
sim_granularity: 0.1          # m between rollout points: < the 0.4 m wide inscribed zone (253)
                              # around every obstacle, so no rollout can step over a lethal cell
angular_sim_granularity: 0.1  # rad between rollout points (ROS default)
acc_lim_x: ${robot.acc_lim_x}
acc_lim_theta: ${robot.acc_lim_theta}
min_vel_x: 0.0                # m/s, no reversing
min_vel_trans: 0.1            # m/s, a sample must translate at least this ...
min_vel_theta: 0.4            # rad/s, ... or rotate at least this (ROS semantics)
occdist_scale_by_resolution: true   # ROS (APPLD tuned its sets this way); false: DESIGN.md's cost,
                                    # where the obstacle term outweighs progress ~20x
recovery_rotate_vel: 1.0      # rad/s, rotate in place when no trajectory is valid ...
recovery_rotate_steps: 30     # ... for this many control steps, then stop
wavefront_rounds: 2           # row+column sweep rounds: exact for local paths with up to 3 turns
local_goal: reachable         # path: ROS's local goal, the last path point in the window (inside a
                              # person it rejects every rollout: move_base re-plans around people,
                              # our plan is static; it froze the robot in 18 % of its steps);
                              # free: backed off along the path to a cell below the inscribed cost;
                              # reachable: ... to one the robot can reach on the cost-map (people
                              # across a narrow corridor: the robot draws up to them)
