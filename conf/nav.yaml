# NavEnv: the batched navigation task whose action is the parameter-set index.
defaults:
  - map: hospital
  - crowd: default
  - robot: turtlebot
  - lidar: lds
  - costmap: rolling
  - dwa: default
  - safety: disabled        # the collision monitor between the DWA and the base (safety=enabled)
  - params: ptdrl8
  - env: default
  - reward: default
  - tuner: default          # the world model's precision in the tuner env
  - _self_
