# The navigation task (NavEnv).
episode:
  dt: 0.1                 # s per control step (10 Hz)
  max_steps: 2000         # time-out (truncation), as the reference code
  route_speed: null       # m/s: a sampled route's time-out is at least its global plan's
                          # length over this speed (e.g. 0.25, half Default's top speed, for
                          # buildings with routes longer than max_steps allows); null: max_steps
  goal_tolerance: 0.3     # m
  goals_per_episode: 1    # >1: the robot goes on to new rooms before the episode ends
  initial_set: 0          # set in force at reset
  observation_size: 64    # cost-map observation zero-padded to 64 x 64 for the VAE
  progress_horizon: 50    # path points searched ahead for the robot's progress
contexts:                 # ground-truth context rule (ptdrl/envs/contexts.py)
  human_distance: 1.5     # m body to body -> obstacles
  corridor_width: 2.5     # m free width across the heading -> corridor
  curve_angle_deg: 45.0   # path turns more than this ...
  curve_lookahead: 2.0    # ... within the next 2 m -> curve
  curve_chord: 0.5        # m, chord for path directions (ignores grid zig-zags)
batch_size: 16
device: cpu
compile: true             # torch.compile the robot's and the crowd's motion, the lidar's ray
                          # casts and the DWA's rollouts (~6 ms less per step of 64 envs on CPU;
                          # trajectories equal eager's to float rounding only; compiling takes
                          # ~10 s at the first steps, per batch size)
seed: 0
