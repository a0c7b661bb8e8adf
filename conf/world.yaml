# Render one simulated world: python experiments/render_world.py [map=aws_hospital] [crowd.num_humans=40]
defaults:
  - map: hospital
  - crowd: default
  - robot: turtlebot
  - lidar: lds
  - costmap: rolling
  - _self_

batch_size: 1
seed: 0
device: cpu
warmup_steps: 30          # world steps simulated before the picture (humans start at rest)
command: [0.3, 0.0]       # (v m/s, w rad/s) driven during the warm-up
inflation_radius: 0.42    # m, cost-map inflation (the default parameter set's)
output: world.png
hydra:
  run:
    dir: outputs/world/${now:%Y-%m-%d_%H-%M-%S}
