# TurtleBot3 LDS-like 360 degree scanner.
num_beams: 360
max_range: 3.5            # m; no hit reports max_range
angle_min: 0.0            # rad, first beam relative to the heading
noise_std: 0.0            # m, Gaussian noise on hits
sphere_iters: 12          # sphere-tracing steps before the exact cell traversal: speed only (the
                          # ranges agree to float rounding, ~3e-5 m; 12 was the fastest at B = 64 in
                          # the hospital: 3.9 ms against 4.4 with 6)
