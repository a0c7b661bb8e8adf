# The library of parameter sets: every set the project ships, each once, by name. Not a config
# group: the options of conf/params/ select from it by name (`select: [names]`, in action order),
# and ptdrl.params.parameter_sets_from_config turns a selection into the [N, 8] table.
#
# Sources: sets 0-7 are the paper's appendix table (reference/ptdrl_paper.tex, "PTDRL 4 and APPLD
# parameters followed by PTDRL 8 extra parameters"): 0-3 are APPLD's sets, one per context (the
# comment on each line), 4-7 the extra sets of PTDRL-8. "default" is the Default baseline's set
# (the design brief's table, ../shared/DESIGN.md; it is not in the paper's appendix).
# "barn_default" is the BARN challenge's reference planner (see its line).
#
# Fields (the columns of the table, in this order): max_vel_x (m/s), max_vel_theta (rad/s),
# vx_samples, vtheta_samples (integers >= 1), occdist_scale, path_distance_bias,
# goal_distance_bias, inflation_radius (m).
sets:
  - {name: "0", max_vel_x: 1.59, max_vel_theta: 0.89, vx_samples: 12, vtheta_samples: 18, occdist_scale: 0.4, path_distance_bias: 16, goal_distance_bias: 7, inflation_radius: 0.42}  # APPLD: open
  - {name: "1", max_vel_x: 0.8, max_vel_theta: 0.73, vx_samples: 6, vtheta_samples: 42, occdist_scale: 0.04, path_distance_bias: 32, goal_distance_bias: 20, inflation_radius: 0.4}  # APPLD: curve
  - {name: "2", max_vel_x: 0.71, max_vel_theta: 0.91, vx_samples: 16, vtheta_samples: 53, occdist_scale: 0.55, path_distance_bias: 16, goal_distance_bias: 18, inflation_radius: 0.39}  # APPLD: obstacles
  - {name: "3", max_vel_x: 0.25, max_vel_theta: 1.34, vx_samples: 8, vtheta_samples: 59, occdist_scale: 0.43, path_distance_bias: 32, goal_distance_bias: 20, inflation_radius: 0.4}  # APPLD: corridor (gap)
  - {name: "4", max_vel_x: 0.15, max_vel_theta: 1.34, vx_samples: 8, vtheta_samples: 59, occdist_scale: 0.43, path_distance_bias: 32, goal_distance_bias: 20, inflation_radius: 0.15}
  - {name: "5", max_vel_x: 1.0, max_vel_theta: 0.73, vx_samples: 6, vtheta_samples: 42, occdist_scale: 0.04, path_distance_bias: 32, goal_distance_bias: 20, inflation_radius: 0.35}
  - {name: "6", max_vel_x: 0.5, max_vel_theta: 0.91, vx_samples: 16, vtheta_samples: 53, occdist_scale: 0.55, path_distance_bias: 16, goal_distance_bias: 18, inflation_radius: 0.3}
  - {name: "7", max_vel_x: 0.2, max_vel_theta: 1.2, vx_samples: 8, vtheta_samples: 59, occdist_scale: 0.43, path_distance_bias: 32, goal_distance_bias: 20, inflation_radius: 0.6}
  - {name: "default", max_vel_x: 0.5, max_vel_theta: 1.57, vx_samples: 6, vtheta_samples: 20, occdist_scale: 0.1, path_distance_bias: 16, goal_distance_bias: 7, inflation_radius: 0.42}
# BARN's reference planner: Daffan/the-barn-challenge, jackal_helper/configs/params/
# base_local_planner_params.yaml (TrajectoryPlannerROS with dwa: true, meter_scoring: true):
# max_vel_x 0.5, max_vel_theta 1.57, vx_samples 6, vtheta_samples 20, pdist_scale 0.75 and
# gdist_scale 1.0 (ROS Noetic reads them as path_distance_bias / goal_distance_bias; meter_scoring
# multiplies them by the resolution, as our DWA does); costmap_common_params.yaml
# inflation_radius 0.30. occdist_scale: the file's 0.1 weighs the cost-map cost itself (the
# TrajectoryPlanner does not scale it by the resolution); our DWA multiplies occdist_scale by the
# cost-map's resolution (dwa.occdist_scale_by_resolution: true, 0.05 m), so 0.1 / 0.05 = 2.0 is
# the same obstacle term. Not carried over (not per-set parameters here): sim_time 2.0 s,
# min_vel_x 0.1 m/s, sim_granularity 0.02 m, the 10 m local cost-map, 20 Hz control.
  - {name: "barn_default", max_vel_x: 0.5, max_vel_theta: 1.57, vx_samples: 6, vtheta_samples: 20, occdist_scale: 2.0, path_distance_bias: 0.75, goal_distance_bias: 1.0, inflation_radius: 0.3}
