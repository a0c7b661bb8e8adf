# Stage mdnrnn (ptdrl/stages/mdnrnn.py), mounted as `mdnrnn:` by conf/mdnrnn.yaml and conf/pipeline.yaml.
action_keys: [cmd_vel, inflation_radius]   # a_t = [v, ω, inflation_radius] (as WorldModelTransform)
encode_batch: 512         # cost-maps per VAE forward
device: auto              # auto | cpu | cuda
num_threads: 2          # torch intra-op threads (with follow_load: at most)
follow_load: true       # fewer threads while other processes keep cores busy (ptdrl/threads.py)
logger: csv             # TorchRL logger of the validation passes and the hyper-parameters (csv | tensorboard | wandb | "")
seed: 0

mdnrnn:
  latent_dim: 32          # must match the latents (null: take it from them)
  hidden: 256             # LSTM units (h is part of the DDQN state: 32 + 256 + 2 = 290)
  gaussians: 5            # mixture components per latent dim
  residual: true          # predict the means relative to z_t (false: as the reference code)
  log_sigma_min: -7.0     # soft bounds of the components' log std
  log_sigma_max: 2.0

train:
  lr: 1.0e-3              # Adam
  grad_clip: 1.0          # max global grad norm
  batch_size: 32          # windows per batch
  seq_len: 32             # transitions per window (windows of 33 steps, inside one episode)
  max_steps: 20000        # gradient steps at most
  eval_every: 250         # gradient steps between validation passes (and checkpoints)
  patience: 8             # validation passes without improvement before stopping
  min_delta: 1.0e-4       # improvement (nats / latent dim) that counts
  val_fraction: 0.1       # of the episodes: validation (early stopping)
  test_fraction: 0.1      # of the episodes: test (the reported NLL)
