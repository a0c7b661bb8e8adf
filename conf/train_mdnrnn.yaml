# Stage 3 of the world model: the MDN-RNN on VAE latents of the collected cost-maps.
#   python experiments/train_mdnrnn.py dataset=DIR vae=VAE.pt     # encode (cached to latents.pt)
#   python experiments/train_mdnrnn.py latents=RUN/latents.pt     # reuse the encoded latents
#   python experiments/train_mdnrnn.py latents=... train.max_steps=300 train.eval_every=50
defaults:
  - stage/mdnrnn@_here_
  - _self_

dataset: null             # folder written by experiments/collect.py (memmap TensorDict)
vae: null                 # checkpoint of the ConvVAE (ptdrl.modules.vae.load_vae)
latents: null             # a latents.pt of an earlier run: skips dataset + VAE

hydra:
  run:
    dir: outputs/train_mdnrnn/${now:%Y-%m-%d_%H-%M-%S}
