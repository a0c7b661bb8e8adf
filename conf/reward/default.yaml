# r = |v| * (-w if min_dist < d else 1) - v_max  (+ terminal terms)
w: 1.0
d: 0.75                   # m
v_max: null               # null: the largest max_vel_x among the parameter sets (1.59)
collision_penalty: null   # null: v_max (1 + w) / (1 - gamma), the worst discounted continuation
success_reward: 0.0
gamma: 0.99
