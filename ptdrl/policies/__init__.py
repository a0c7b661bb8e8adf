"""Policies over a NavEnv's parameter sets (batched, no env loop): fixed (Default, each fixed
set), random switching, context-mapped (APPLD and its oracle) and learned (the DDQN's greedy
Q-network)."""
