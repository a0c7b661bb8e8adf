# Fixed-set baselines: every parameter set (default and 0..7) held fixed for a whole episode,
# on paired episodes (same seed and batch size: same routes and crowds at reset).
#   python experiments/fixed_sets.py [episodes=20] [max_steps=2000] [num_humans=20] [seed=1234]
defaults:
  - nav
  - override params: all
  - _self_

episodes: 20           # paired episodes per set (the batch size of each set's NavEnv)
seed: 1234             # world seed shared by all sets (pairing)
max_steps: 2000        # time-out of an episode (env.episode.max_steps)
num_humans: 20         # humans per env (crowd.num_humans)
w_values: [1.0, 2.0]   # proximity weights w of the paper's reward, recomputed per episode
output: fixed_sets     # folder under the Hydra run dir: episodes.csv, table.md, *.png
records: null          # an earlier run's episodes.csv: its tables and figures again, no rollouts
failure_maps: null     # sets whose failures are drawn on the map (failures_<set>.png); null:
                       # the set 'default' where the run has it, else its first set
failures:              # why an episode failed (ptdrl/evaluation/failures.py): a time-out is
  stop_speed: 0.05     # m/s: the robot stands below this speed
  person_range: 1.0    # m: a person this close to the robot's body is near
  stopped_share: 0.25  # standing longer than this share of the episode: blocked by a person
                       # (mostly with someone near) or stuck (nobody near)
  window_s: 30.0       # s: else, over the last window ...
  oscillation_path: 3.0      # m: ... driving more than this ...
  oscillation_progress: 0.5  # m: ... while getting less than this nearer the goal: oscillation;
                             # otherwise too slow

env:
  episode:
    max_steps: ${max_steps}
crowd:
  num_humans: ${num_humans}

hydra:
  run:
    dir: outputs/fixed_sets/${now:%Y-%m-%d_%H-%M-%S}
