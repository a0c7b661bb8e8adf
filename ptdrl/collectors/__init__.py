"""Data collection: TorchRL collectors over NavEnv, datasets on disk."""
