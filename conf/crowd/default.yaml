# Social-force crowd (Helbing & Molnar 1995); units m, s, m/s, m^2/s^2.
num_humans: 20            # per environment (0 allowed)
wheelchair_fraction: 0.1
radius: 0.25              # walking person
wheelchair_radius: 0.35
speed_mean: 1.0           # preferred speed, N(mean, std) clipped to [min, max]
speed_std: 0.15
speed_min: 0.6
speed_max: 1.4
wheelchair_speed: 0.6
relaxation_time: 0.5      # tau
ped_v0: 2.1               # pedestrian potential V0
ped_sigma: 0.3            # pedestrian potential sigma
ellipse_time: 1.0         # step time of the elliptical potential
body_radius_factor: 1.0   # potential on the gap between bodies (0: point agents as in the 1995 paper)
side_preference: 0.5      # keep-right evasion: this fraction of the braking repulsion pushes to the right
fov_deg: 200.0
fov_factor: 0.5           # weight of forces from behind
wall_u0: 10.0             # wall potential U0
wall_r: 0.2               # wall potential R
# People see the robot (docs/crowd.md): its repulsion is a person's (amplitude x robot_factor)
# with the gap seen robot_distance_scale times smaller (pedsim_ros robotPosDiffScalingFactor, 5
# there), and a guard keeps everyone robot_clearance off its body: nobody walks into a robot.
robot_factor: 1.0         # amplitude of the robot's repulsion, relative to a person's
robot_distance_scale: 2.0 # people keep about twice the berth they give a person
robot_clearance: 0.05     # m, the smallest gap a person leaves to the robot's body
max_speed_factor: 1.3     # speed cap = factor x preferred speed
substeps: 2               # crowd sub-steps per 0.1 s world step
arrival_distance: 0.5     # a goal place is reached within this path distance; then re-plan
stuck_time: 5.0           # re-plan after this long slower than stuck_speed
stuck_speed: 0.1
spawn_clearance: 0.1      # spawned humans keep this much beyond their radius from walls
robot_spawn_distance: 1.5 # ... and this far from the robot
resolve_overlaps: true    # push overlapping bodies apart after each sub-step
noise_std: 0.05           # random force (m/s^2) breaking symmetric deadlocks
max_density: 1.0          # persons per m^2 of walkable floor: a denser crowd is refused at launch
