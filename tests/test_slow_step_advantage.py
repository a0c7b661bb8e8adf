"""experiments/slow_step_advantage.py: the discounted sums by hand, and a detour that is no
detour (the slow set is the fast one) has an advantage of exactly 0 at every discount (the two
branches drive one copied simulation: any difference would be the copy's or the bookkeeping's)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch
from conftest import SMALL_HOUSE, compose_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
import slow_step_advantage as ssa


def test_discounted_returns_match_a_hand_sum():
    rewards = torch.tensor([[-1.0, -2.0], [-1.5, 0.0], [-0.5, 0.0]], dtype=torch.float64)
    got = ssa._discounted(rewards, 0.9)
    assert torch.allclose(
        got, torch.tensor([-1 - 0.9 * 1.5 - 0.81 * 0.5, -2.0], dtype=torch.float64)
    )


def test_a_detour_with_the_fast_set_itself_gains_nothing():
    cfg = compose_config(
        "slow_step_advantage",
        [*SMALL_HOUSE, "crowd.num_humans=3", "env.compile=false", "env.episode.max_steps=40"],
    )
    cfg.update(envs=3, fast_set=1, slow_set=1, slow_steps=5, horizon=40)
    rows = ssa.branch(cfg, at=10, seed=0)
    assert rows["near"].size == 3 and int(rows["cut"][0]) == 0  # all ended (time-out at 40)
    for g in cfg["gammas"]:
        assert np.array_equal(rows[f"adv_{g:g}"], np.zeros(3)), g
