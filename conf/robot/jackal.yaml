# Clearpath Jackal, the BARN challenge's robot (differential drive).
#
# Footprint: Clearpath gives 0.508 m x 0.430 m (also ../shared/barn/README.md); the simulator's
# robot is a disk. We take the inscribed radius, half the width: 0.430 / 2 = 0.215 m. Driving
# forward through a gap, the width is what must fit, so the disk passes the gaps the Jackal
# passes. The circumscribed radius, sqrt(0.254^2 + 0.215^2) = 0.333 m, would be a robot 0.67 m
# wide: on the 250 BARN training worlds the widest disk with a path from start to goal has a
# radius of 0.37 m or more, exactly 0.37 m (a 0.75 m gap) on 86 of them, so that disk plus the
# cost-map's padding (0.368 m of lethal zone) would leave the DWA no room in those gaps. The cost of
# the inscribed disk: contacts of the footprint's ends and corners (up to 0.333 - 0.215 =
# 0.118 m past the disk, when turning close to an obstacle) are not detected, so collisions
# are undercounted. The disk's inscribed cost-map zone (radius + costmap.footprint_padding =
# 0.25 m) is close to that of the challenge's move_base: its footprint is 0.42 m x 0.33 m with
# footprint_padding 0.1 (Daffan/the-barn-challenge,
# jackal_helper/configs/params/costmap_common_params.yaml), an inscribed radius of 0.265 m.
#
# Speed limits (jackal/jackal, jackal_control/config/control.yaml, the diff_drive_controller):
# 2.0 m/s and 4.0 rad/s. They are not a key here: the parameter sets' max_vel_x / max_vel_theta
# cap the commands (at most 1.59 m/s and 1.57 rad/s in conf/param_sets.yaml, below both).
defaults:
  - turtlebot
  - _self_
radius: 0.215             # m, half the Jackal's 0.430 m width (see above)
acc_lim_x: 20.0           # m/s^2, jackal_control/config/control.yaml linear.x max_acceleration
acc_lim_theta: 25.0       # rad/s^2, jackal_control/config/control.yaml angular.z max_acceleration
