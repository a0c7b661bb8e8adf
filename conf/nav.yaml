# NavEnv: the batched navigation task whose action is the parameter-set index.
defaults:
  - map: hospital
  - crowd: default
  - robot: turtlebot
  - lidar: lds
  - costmap: rolling
  - dwa: default
  - params: ptdrl8
  - env: default
  - reward: default
  - _self_
