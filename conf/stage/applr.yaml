# Stage applr (ptdrl/stages/applr.py), mounted as `applr:` by conf/applr.yaml and
# conf/pipeline.yaml: an APPLR-style baseline (Xu et al. 2021; its code, Daffan/ros_jackal): TD3
# over the 8 DWA parameters themselves, continuous within `ranges`, on the same state as PTDRL
# (tuner.state) and the same frozen world model. ptdrl.training.td3.TD3Config binds the algorithm
# keys; num_envs, logger, num_threads and ranges are the stage's.
enabled: false               # the pipeline trains it (and evaluate adds "APPLR") only when true
num_envs: 64                 # parallel NavEnvs of the collector (as ddqn.num_envs)
logger: csv                  # TorchRL logger: csv | tensorboard | "" (none)
num_threads: 2               # torch intra-op threads (with follow_load: at most)
follow_load: true            # fewer threads while other processes keep cores busy (ptdrl/threads.py:
                             # 2 spinning threads beside a busy core ran 4.7x slower); false: fixed
curve:                       # learning curve: the greedy tuner on the DDQN curve's held-out routes
  every: 100000              # (greedy.csv, greedy_curve.png) every this many frames (0: none) and
  episodes: 16               # at the end, beside Default, the best fixed set and the tuned oracle
  seed: 2468                 # (with the baselines input); the routes' seed, as ddqn.curve.seed
# APPLR's ranges (ros_jackal envs/parameter_tuning_envs.py, RANGE_DICT). path_distance_bias and
# goal_distance_bias are in TrajectoryPlannerROS units with meter_scoring, which this DWA uses
# (conf/param_sets.yaml, barn_default). APPLR does not tune occdist_scale; its range here is
# ours: from below the PTDRL sets' 0.04 to the BARN reference's 2.0 (this DWA's units).
ranges:
  max_vel_x: [0.2, 2.0]          # m/s
  max_vel_theta: [0.314, 3.14]   # rad/s
  vx_samples: [4, 12]            # rounded to integers when applied
  vtheta_samples: [8, 40]
  occdist_scale: [0.01, 2.0]
  path_distance_bias: [0.1, 1.5]
  goal_distance_bias: [0.1, 2.0]
  inflation_radius: [0.1, 0.6]   # m
# The same env steps and update count as the DDQN tuner (the pipeline's ddqn section, when there
# is one).
total_frames: ${oc.select:ddqn.total_frames,300000}
updates_per_frame: ${oc.select:ddqn.updates_per_frame,0.0625}   # critic updates per frame
steps_per_batch: 10
learning_starts: ${oc.select:ddqn.learning_starts,5000}   # as the DDQN tuner's
batch_size: 128
actor_lr: 3.0e-4             # Adam (Fujimoto et al. 2018's TD3)
critic_lr: 3.0e-4
grad_clip: 10.0
gamma: 0.99                  # PTDRL's: the same reward and horizon
tau: 0.005
policy_delay: 2              # critic updates per actor / target update (TD3; APPLR's 2)
policy_noise: 0.2            # target smoothing, in normalised action units ([-1, 1]); APPLR's
noise_clip: 0.5
exploration_start: 0.2       # σ of the exploration noise, linear over exploration_frames
exploration_end: 0.05        # (APPLR: 0.2 -> 0.05 over its run)
exploration_frames: ${oc.select:ddqn.total_frames,300000}
buffer_capacity: 100000
hidden: [256, 256]           # actor and each of the two critics
activation: relu
n_step: 1
reward_scale: 1.0
checkpoint_every: 50000
seed: 0
compile: true                # torch.compile the world model's encoder (the updates run eager)
