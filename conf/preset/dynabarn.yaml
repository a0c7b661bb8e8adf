# @package _global_
# BARN with moving obstacles (issue 19, item 5; after DynaBARN, Nair et al. 2022, whose obstacles
# move through the field): the BARN preset (conf/preset/barn.yaml) and a few people who walk
# through the cylinder field. A BARN field's side walls (x = 1.0 and 5.4 m) and the containment
# behind the start close it on three sides; its far end (y > 11 m) opens onto the free margin,
# where the route's goal lies (3.25, 14) m. The goal places are that goal and the four places
# below (map.places): two inside the containment beside the robot's start and two on the open
# ground past the far end. People pick their next goal place at random
# (ptdrl/envs/world/crowd.py); between an inside and an outside place they walk through the
# field, towards the robot or behind it. They see the robot and give way to it as in the hospital.
#   python experiments/evaluate.py +preset=dynabarn map.path=/path/to/barn/world_1.yaml
defaults:
  - barn
  - _self_
crowd:
  num_humans: 4
map:
  num_goals: 5             # the route's goal and the four places (no sampled goal places)
  places:
    start_west: [1.8, 5.0]   # inside the containment, beside the robot's start (3.25, 4)
    start_east: [4.7, 5.0]
    west: [-2.0, 13.0]       # on the open ground past the field's far end
    east: [8.5, 13.0]
