# Stage vae (ptdrl/stages/vae.py), mounted as `vae:` by conf/vae.yaml and conf/pipeline.yaml.
frame_stride: 4         # train on every 4th control step (at 10 Hz neighbours are near-duplicates)
num_threads: 2          # torch intra-op threads (with follow_load: at most)
follow_load: true       # fewer threads while other processes keep cores busy (ptdrl/threads.py)
logger: csv             # TorchRL logger of the epochs' metrics and the hyper-parameters (csv | tensorboard | wandb | "")
max_episodes: null     # train on the first N episode ids only (null: all)
val_fraction: 0.1      # held-out fraction of the episodes (split by episode id, seeded)
seed: 0                # model init, shuffling, split
device: auto           # auto (cuda if available), cpu, cuda, cuda:1, ...
vae:                   # ptdrl.modules.vae.ConvVAE
  latent_dim: 32       # the reference code's (and the 290-wide DDQN input's) 32
  channels: [32, 64, 128, 256]
loss:                  # ptdrl.losses.vae_loss.VAELoss; objective = loss_reconstruction + loss_kl
  reconstruction: mse  # mse (World Models: squared error summed over pixels) or bce
  kl_tolerance: 0.5    # free bits: nats per latent dim not penalised
  kl_weight: 1.0
batch_size: 64
lr: 1.0e-3             # Adam
max_epochs: 8          # early stopping usually ends it first; ~1 min/epoch on 2 cores
early_stopping:        # stop after `patience` epochs without a val loss below best - min_delta
  patience: 8
  min_delta: 0.0
scheduler:             # ReduceLROnPlateau on the val loss
  factor: 0.5
  patience: 3
  min_lr: 1.0e-5
preload: true          # copy the cost-maps (uint8) to the training device once; false: read
                       # each batch from the memory-mapped dataset
num_preview: 8         # held-out cost-maps in reconstructions.png
smoke: false           # true: apply smoke_overrides (a CI run in seconds)
smoke_overrides:
  frame_stride: 1
  max_epochs: 2
  batch_size: 32
  max_episodes: 8
