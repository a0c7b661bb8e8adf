"""TorchRL loss modules of PTDRL (VAE, MDN-RNN); the DDQN uses TorchRL's ``DQNLoss``."""
