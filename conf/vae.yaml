# Stage vae: the ConvVAE on the collected cost-maps (World Models' objective).
#   python experiments/vae.py inputs.collect=outputs/collect/<run>
# Writes to the run folder: vae.pt (best val loss), metrics.csv, loss_curves.png,
# reconstructions.png (held-out maps beside their reconstructions), split.json.
defaults:
  - nav
  - stage/vae@vae
  - _self_

inputs:
  collect: ???         # the collect stage's run folder (or its dataset folder)
progress: true         # tqdm bars

hydra:
  job:
    name: vae          # the job log: <run folder>/vae.log (every stage logs through `logging`)
  run:
    dir: outputs/vae/${now:%Y-%m-%d_%H-%M-%S}
