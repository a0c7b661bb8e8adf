# APPLD baseline: a lidar-scan -> context classifier (open, corridor, curve, obstacles) trained on
# the simulator's ground-truth context labels under random parameter switching.
#   python experiments/train_appld.py
#   python experiments/train_appld.py total_frames=4000 crowd.num_humans=20 train.epochs=15
# Writes to the run folder: context_data/ (the collected scans, a memory-mapped TensorDict),
# context_classifier.pt (best held-out accuracy), results.json, confusion.png, metrics.csv.
defaults:
  - nav
  - stage/appld@_here_
  - _self_

hydra:
  run:
    dir: outputs/train_appld/${now:%Y-%m-%d_%H-%M-%S}
