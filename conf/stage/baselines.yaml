# Stage baselines (ptdrl/stages/baselines.py), mounted as `baselines:` by conf/baselines.yaml and
# conf/pipeline.yaml: the best fixed set and the tuned oracle (context -> set, by coordinate ascent),
# both chosen on training routes for the run's reward.w / reward.d; the evaluation's best_fixed and
# tuned_oracle families read them. Cost: one rollout of `episodes` routes per mapping tried, at most
# len(sets) + max_passes * 4 * (candidates_per_context - 1) (9 + 8 by default; under a minute each
# at 20 routes on 2 cores, most of it the slow sets' time-outs: an estimate, not timed yet).
episodes: 20             # paired training routes per mapping
seed: 1                  # training routes (the evaluation uses 4321, the fixed-set report 1234)
maps: null               # null: the map group's map. Several training maps, each with `episodes`
                         # routes, as evaluate.maps lists them ({maps: [{seed: 1}, ...]} or
                         # {glob: ..., split: ...}); a mapping's score is its mean over all routes
env_params: all          # params option: the sets of the rollout envs (as evaluate.env_params)
sets: [default, "0", "1", "2", "3", "4", "5", "6", "7"]   # candidates (names among env_params' sets)
candidates_per_context: 2  # per context, the sets with the most reward per metre there when held fixed
candidate_rank: metre    # metre | step: reward per metre driven in the context, or per step (as
                         # before 2026-12-24: the reward is paid per second, so a crawling set paid
                         # less per step in BARN's corridors and ranked first there)
max_passes: 2            # coordinate-ascent passes at most (it stops after a pass without a change)
num_threads: 2           # torch intra-op threads (with workers > 1: split among them, >= 1 each)
workers: auto            # rollout processes: "auto" (one per core: the search rolls out the
                         # mappings it may try next beside the one it needs) or a count
