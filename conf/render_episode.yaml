# Roll out one NavEnv episode and write it as a GIF: python experiments/render_episode.py
#   [policy=random | policy=tuner run=<pipeline run>] [steps=150] [every=1] [zoom=null]
#   [crowd.num_humans=40] [env.seed=3]
defaults:
  - nav
  - _self_

policy: 0              # parameter-set index held fixed for the whole episode, "random", or
                       # "tuner": the trained tuner of `run` (ptdrl.tuner.inference.Tuner)
run: null              # policy=tuner: a finished pipeline run folder (vae/, mdnrnn/, ddqn/)
steps: 300             # max frames rendered (the rollout stops earlier at the episode's end)
every: 2               # render every k-th env step (the first and the last state are rendered too)
env_index: 0           # env of the batch to roll out and draw (batch size env_index + 1)
zoom: 4.0              # m, half-width of the local view around the robot; null: the whole map
fps: null              # GIF frame rate; null: real time, 1 / (env.episode.dt * every)
output: episode.gif    # .gif (or .mp4 with imageio-ffmpeg), relative to the Hydra run folder
hydra:
  run:
    dir: outputs/render_episode/${now:%Y-%m-%d_%H-%M-%S}
