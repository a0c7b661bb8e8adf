"""The tuner's env: NavEnv + the frozen world model (``state = [z, h, v]``), shared by training
and evaluation."""
