# The ROS Default parameters alone.
# Parameter sets (the paper's appendix). Fields: max_vel_x, max_vel_theta, vx_samples, vtheta_samples, occdist_scale, path_distance_bias, goal_distance_bias, inflation_radius.
file: null
sets:
  - {name: "default", max_vel_x: 0.5, max_vel_theta: 1.57, vx_samples: 6, vtheta_samples: 20, occdist_scale: 0.1, path_distance_bias: 16, goal_distance_bias: 7, inflation_radius: 0.42}
