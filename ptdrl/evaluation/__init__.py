"""Evaluation: paired rollouts of policies on NavEnv, statistics (confidence intervals), tables."""
