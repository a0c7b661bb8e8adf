# Stage evaluate (ptdrl/stages/evaluate.py), mounted as `evaluate:` by conf/evaluate.yaml and conf/pipeline.yaml.
episodes: 70             # paired routes per method (the paper: 70), per map
maps: null               # null: the map group's map. Several maps, each with `episodes` routes,
                         # as map.pool lists them (no `every`): {maps: [{seed: 5}, {seed: 6}]} or
                         # {glob: /data/barn/world_*.yaml, split: {modulo: 5, keep: [0]}}; the
                         # records carry `map`, their episodes are numbered across the maps (the
                         # pairing), results.md adds a table per map; the figures and the GIF
                         # are of the first map
seed: 4321               # routes and crowds: unseen in training (seeds 1, 2, ...) and the report (1234)
env_params: all          # params option (conf/params/<name>.yaml): the sets of every evaluation env
                         # (all a method may use: 0..7 and default; v_max = 1.59 as in training),
                         # then, appended, the sets of each PTDRL method (the run's `params`, each
                         # ptdrl entry's `params`) that it lacks: with params=user the user's sets.
                         # A user set named like a library set must have its values (else an
                         # error). reward.v_max null: the largest max_vel_x of all these sets.
w_values: [1.0, 2.0]     # proximity weights of the reported reward (d: reward.d)
baselines: [default, appld, appld_oracle, best_fixed, tuned_oracle, random]   # families beside
                         # PTDRL (appld: needs inputs.appld; best_fixed, tuned_oracle: inputs.baselines,
                         # the baselines stage); add "fixed" for one method per fixed_sets entry
                         # (~2-3 min each at 70 episodes on 2 cores)
ptdrl: []                # more PTDRL policies (other runs): {name, ddqn, vae, mdnrnn (checkpoint
                         # files), params (the params option it was trained with, or a mapping
                         # {file, select}) or sets: [names among the env's sets]}, and optionally
                         # fallback: {set: <one of its sets, or best_fixed: the baselines stage's>,
                         # margin: <Q units>}: that set unless the Q-argmax beats it by more
                         # (ptdrl.policies.learned.FallbackQPolicy), and ensemble: [more ddqn
                         # files of the same world model, sets and decision period]: the greedy
                         # policy on the mean of their and ddqn's Q-values (EnsembleQPolicy)
ddqn_weights: null       # the weights of the ddqn input (a run folder) that PTDRL drives: null
                         # or last (its checkpoint.pt), best_curve (best_curve.pt: the greedy
                         # tuner's best point on the learning curve's held-out routes, which are
                         # neither training's nor these; a stage trained before 2026-12-24 has none)
default_set: default     # the Default method's set (a name among the env's sets)
fixed_sets: ["0", "1", "2", "3", "4", "5", "6", "7"]       # the "fixed" family: one method each
random:                  # random switching among these sets, each held U{min_hold..max_hold} steps
  sets: ["0", "1", "2", "3", "4", "5", "6", "7"]
  min_hold: 1
  max_hold: 20
appld:                   # APPLD's set per context (the paper's appendix)
  context_sets: {open: "0", curve: "1", obstacles: "2", corridor: "3"}
plots:
  methods: null          # rows of the value-function figure (null: Default, APPLD, every PTDRL)
  trajectory_episodes: [0, 1, 2]
  gif_method: null       # episode GIF of this method (null: the first PTDRL; "" for none)
  gif_episode: 0
  gif_max_frames: 600
num_threads: 2            # torch intra-op threads (with workers > 1: split among them, >= 1 each)
workers: auto             # rollout processes: "auto" (one per core: methods side by side, one
                          # torch thread each) or a count; 1: one method after the other, here
batch_methods: auto       # every method but APPLR in one batched rollout (70 envs per method, the
                          # same records; ptdrl/evaluation/batched.py): true, false or auto (on a
                          # GPU). One task: with no APPLR it runs here on num_threads threads and
                          # `workers` plays no part
