"""Training loops that are more than a loss: the DDQN tuner (``ddqn.py``) and its schedules."""
