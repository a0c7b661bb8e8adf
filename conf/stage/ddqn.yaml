# Stage ddqn (ptdrl/stages/ddqn.py), mounted as `ddqn:` by conf/ddqn.yaml and conf/pipeline.yaml:
# the DDQN tuner (ptdrl.training.ddqn.DDQNConfig binds the algorithm keys) and the
# stage around it (num_envs, logger, report, num_threads). Frames = env steps summed over all envs
# (decisions, with tuner.decision_period > 1).
num_envs: 64                 # parallel NavEnvs of the collector
logger: csv                  # TorchRL logger: csv | tensorboard | "" (none)
num_threads: 2               # torch intra-op threads (with follow_load: at most)
follow_load: true            # fewer threads while other processes keep cores busy (ptdrl/threads.py:
                             # 2 spinning threads beside a busy core ran 4.7x slower); false: fixed
report:                      # after training: the greedy tuner vs a fixed baseline on paired routes
  episodes: 16               # routes (0: no report)
  seed: 1234                 # route / crowd seed (training uses seed + 1, + 2, ...)
  baseline: default          # params option (conf/params/<name>.yaml): the fixed set(s) to compare
curve:                       # learning curve: the greedy tuner on fixed held-out routes (greedy.csv,
  every: 100000              # greedy_curve.png) every this many frames (0: none) and at the end,
  episodes: 16               # beside Default, the best fixed set and the tuned oracle on the same
  seed: 2468                 # routes (the last two with the baselines input); routes' seed
total_frames: 300000
steps_per_batch: 10          # env steps per env between update phases (frames_per_batch = B x this)
learning_starts: 5000        # frames of ε-greedy data before the first update
updates_per_frame: 0.0625    # gradient updates per frame (1 per 16 frames: 4 per step of 64 envs)
batch_size: 128
lr: 5.0e-4                   # Adam
grad_clip: 10.0
gamma: 0.99
loss_function: smooth_l1     # l2 | smooth_l1 | l1
target_update: hard          # hard (copy every hard_update_interval updates; reference 1000) | soft
hard_update_interval: 1000
soft_update_tau: 0.005
buffer_capacity: 100000      # transitions (PER, TorchRL TensorDictPrioritizedReplayBuffer)
alpha: 0.6                   # priority exponent; priority = |TD error| + priority_eps
beta_start: 0.4              # importance-sampling exponent, annealed linearly to beta_end
beta_end: 1.0
priority_eps: 1.0e-6
qnet_hidden: [128, 128]      # 290 -> 128 -> 128 -> N
qnet_activation: relu
dueling: false               # dueling head (TorchRL DuelingMlpDQNet: V + A - mean A); false: the paper's MLP
double_dqn: true             # Double DQN target (online argmax, target value); false: the plain DQN
                             # target, max over the target network (an ablation)
prioritized: true            # prioritized replay (PER); false: uniform replay (an ablation; alpha,
                             # beta_* and priority_eps then unused)
n_step: 1                    # n-step returns (TorchRL MultiStep on each collected batch); 1: one-step TD
reward_scale: 1.0            # rewards are multiplied by this before they are learned (logs stay in reward units)
exploration:                 # ε-greedy (ptdrl.training.schedules.EpsilonSchedule)
  kind: exp_frames           # exp_episodes (reference: 0.01 + 0.99 exp(-episode/500)) | exp_frames | linear_frames
  start: 1.0
  end: 0.01
  decay: 50000               # episodes (exp_episodes) or frames
checkpoint_every: 50000      # frames between checkpoints (resume=true continues from the last)
seed: 0
compile: true                # torch.compile the gradient step and the VAE encoder (~1.2x frames/s
                             # on CPU; compiling takes ~20 s at the start of a run)
