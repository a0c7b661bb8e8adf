# TurtleBot3 LDS-like 360 degree scanner.
num_beams: 360
max_range: 3.5            # m; no hit reports max_range
angle_min: 0.0            # rad, first beam relative to the heading
noise_std: 0.0            # m, Gaussian noise on hits
