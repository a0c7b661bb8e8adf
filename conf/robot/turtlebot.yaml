# Differential drive, ROS dwa_local_planner default acceleration limits.
radius: 0.2               # m
acc_lim_x: 2.5            # m/s^2
acc_lim_theta: 3.2        # rad/s^2
collision_substeps: 2     # motion sub-steps checked for collisions per 0.1 s step
standing_speed: 0.05      # m/s, below this the robot counts as standing (who-hit-whom bookkeeping)
