# ROS costmap_2d rolling window (local cost-map): obstacle layer from the scan + inflation.
size_cells: 60            # 60 x 60 cells = 3 m x 3 m
resolution: 0.05          # m / cell
cost_scaling_factor: 10.0 # ROS default
inscribed_radius: ${robot.radius}
footprint_padding: 0.035   # m (ROS footprint_padding): hits mark cell centres, walls start at cell edges
obstacle_range: 3.5       # m
egocentric: false         # false: world-aligned like ROS; true: rotated with the heading
