# The embedded default: a seeded procedural hospital (~25 m x 50 m), see ptdrl/envs/world/hospital.py.
kind: procedural_hospital
seed: 0                    # layout seed; different seeds give different buildings
resolution: 0.05           # m / cell of the simulation grid
path: null
planning_resolution: 0.1   # m / cell of the geodesic fields (routes, global plans)
num_goals: 48              # goal places: named rooms first, then farthest-point samples
lookahead_steps: 8         # planning cells between a human and the waypoint it walks to
route_min_length: 15.0     # m, planned-path length of a sampled route
planning_clearance: 0.3    # m: global paths keep out of the cost-map's inscribed zone (radius +
                           # padding = 0.235 m), else the DWA's path term pulls the robot into it
start_clearance: 0.5       # m from walls for route starts and sampled goal places
wall_cost_distance: 0.8    # m: like a ROS global planner on an inflated cost-map, moves closer
wall_cost_weight: 0.3      # than this to a wall cost up to (1 + weight) x their length
hospital: {}               # overrides of generate_hospital()'s layout knobs, e.g. {carts: 0}
unknown_is: occupied       # unknown pixels of a ROS map (between its thresholds): occupied | free
outside_is: occupied       # the space past the map's edge: occupied | free (e.g. a field that
                           # opens onto free ground, as BARN's)
outside_margin: 3.0        # m of free ground added around the map when outside_is is free; the
                           # world ends at its outer edge
routes: null               # null: routes are sampled. Fixed routes: auto (the sidecar
                           # <map stem>.json beside a ROS map's YAML, if there is one) or a routes
                           # file (JSON/YAML, ptdrl/envs/world/routes.py; a relative path from the
                           # launch directory). Env i of a batch drives route i mod R from its
                           # start pose; the route's goal tolerance and time limit replace
                           # env.episode's (conf/map/barn.yaml: auto).
places: null               # more named goal places, {name: [x, y]} in m (the map's frame): people
                           # walk between goal places, so places set where they go (e.g. the
                           # two sides of a BARN field: conf/preset/dynabarn.yaml); each must get a
                           # free cell within 0.5 m, else an error. They count in num_goals.
pool: null                 # null: the envs drive this map. Train on several maps in turn
                           # (ptdrl/envs/world/pool.py; the collect and DDQN stages only, the
                           # evaluation and the baselines drive this map):
                           #   {every: 2000, maps: [{seed: 1}, {seed: 2}]}  (overrides of this group)
                           #   {every: 2000, glob: /data/barn/world_*.yaml, split: {modulo: 5, keep: [1, 2, 3, 4]}}
                           # every: batch steps on one map, then all episodes in flight are
                           # truncated and every env moves on to the next map; or "spread": all
                           # maps at once, env i of the batch on map i mod N (sampled routes,
                           # one resolution; ptdrl/envs/world/spread.py)
