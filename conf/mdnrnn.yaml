# Stage mdnrnn: the MDN-RNN on VAE latents of the collected cost-maps (cached as latents.pt).
#   python experiments/mdnrnn.py inputs.collect=RUN inputs.vae=RUN
#   python experiments/mdnrnn.py ... mdnrnn.train.max_steps=300 mdnrnn.train.eval_every=50
defaults:
  - nav
  - stage/mdnrnn@mdnrnn
  - _self_

inputs:                # not needed when the run folder already holds latents.pt (they are reused)
  collect: null        # the collect stage's run folder
  vae: null            # the vae stage's run folder (or its vae.pt)
progress: true         # tqdm bars

hydra:
  job:
    name: mdnrnn          # the job log: <run folder>/mdnrnn.log (every stage logs through `logging`)
  run:
    dir: outputs/mdnrnn/${now:%Y-%m-%d_%H-%M-%S}
