# The tuner's frozen world model inside the env (ptdrl/tuner/env.py), in training and evaluation
# alike.
encoder_precision: auto   # the VAE encoder's precision: auto | bf16 | fp32. auto: bf16 autocast
                          # where the hardware has native bf16 (a CUDA GPU that supports it; a CPU
                          # with AVX512-BF16 or AMX: ~1.7x faster there), else fp32 (bf16 is
                          # emulated on an AVX2-only CPU, ~6x slower). bf16 moves z by ~1 % of the
                          # VAE posterior's standard deviation (median; 11 % at most)
decision_period: 1        # control steps (0.1 s) per decision: 1 the paper's 10 Hz, 10 for 1 Hz (an
                          # ablation; the chosen set is held between decisions, ptdrl/tuner/decision.py)
state: zhv                # what the tuner sees: zhv ([z, h, v], the paper's), zv ([z, v]: no
                          # memory) or oracle ([ground-truth context one-hot, v, gap to the nearest
                          # person]: a diagnosis of the learner with a perfect state) or scan
                          # ([raw lidar ranges (m), v]: the paper's scan ablation, no world model)
