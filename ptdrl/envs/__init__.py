"""The navigation task: simulator world, navigation stack, and (later) the TorchRL env."""
