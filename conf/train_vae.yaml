# Stage 2 of the world model: the ConvVAE on the collected cost-maps (World Models' objective).
#   python experiments/train_vae.py data=outputs/collect/<run>/dataset
#   python experiments/train_vae.py data=synthetic smoke=true    # CI: generated data, 2 epochs
# Writes to the run folder: vae.pt (best val loss), metrics.csv, loss_curves.png,
# reconstructions.png (held-out maps beside their reconstructions), split.json.
defaults:
  - stage/vae@_here_
  - _self_

data: ???              # required: dataset folder of experiments/collect.py (relative to the
                       # launch dir), or "synthetic": generate one in the run folder (below)

hydra:
  run:
    dir: outputs/train_vae/${now:%Y-%m-%d_%H-%M-%S}
