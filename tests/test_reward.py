"""The paper's reward (ptdrl.envs.reward) against hand computations."""

from __future__ import annotations

import pytest
import torch

from ptdrl.envs.reward import (
    RewardConfig,
    default_collision_penalty,
    default_v_max,
    step_reward,
)

V_MAX = 1.59  # the largest max_vel_x of the paper's sets


@pytest.mark.parametrize(
    ("speed", "min_dist", "w", "expected"),
    [
        (1.0, 0.5, 1.0, -1.0 - 1.59),  # close (< 0.75 m): -w |v| - v_max
        (1.0, 2.0, 1.0, 1.0 - 1.59),  # clear: |v| - v_max
        (0.5, 0.2, 2.0, -2.0 * 0.5 - 1.59),  # close, w = 2
        (0.5, 0.75, 2.0, 0.5 - 1.59),  # exactly at d counts as clear (min_dist < d is close)
        (0.0, 0.1, 2.0, -1.59),  # standing still costs only time
        (1.59, 3.0, 1.0, 0.0),  # full speed in the open: the best step, 0
    ],
)
def test_step_reward_hand_cases(speed, min_dist, w, expected):
    got = step_reward(torch.tensor([speed]), torch.tensor([min_dist]), w, 0.75, V_MAX)
    assert got.shape == (1,) and got.dtype == torch.float32
    assert float(got[0]) == pytest.approx(expected, abs=1e-6)


def test_step_reward_broadcasts_over_several_w():
    speed = torch.tensor([1.0, 0.5, 0.2])
    min_dist = torch.tensor([0.5, 1.0, 0.1])
    w = torch.tensor([[1.0], [2.0]])
    got = step_reward(speed, min_dist, w, 0.75, 1.0)
    expected = torch.tensor(
        [
            [-1.0 - 1.0, 0.5 - 1.0, -0.2 - 1.0],  # w = 1
            [-2.0 - 1.0, 0.5 - 1.0, -0.4 - 1.0],  # w = 2: only the close steps change
        ]
    )
    assert got.shape == (2, 3)
    torch.testing.assert_close(got, expected)
    for k, x in enumerate((1.0, 2.0)):  # a tensor w gives what the number gives, bit for bit
        assert torch.equal(got[k], step_reward(speed, min_dist, x, 0.75, 1.0))


def test_step_reward_keeps_the_speed_dtype():
    got = step_reward(torch.tensor([0.5], dtype=torch.float64), torch.tensor([0.1]), 2.0, 0.75, 1.0)
    assert got.dtype == torch.float64 and float(got[0]) == -2.0


def test_defaults_v_max_and_collision_penalty():
    max_vel_x = torch.tensor([1.59, 0.80, 0.71, 0.25])
    assert default_v_max(max_vel_x) == pytest.approx(1.59)
    # v_max (1 + w) / (1 - gamma): 1.59 * 2 / 0.01
    assert default_collision_penalty(1.59, 1.0, 0.99) == pytest.approx(318.0)
    derived = RewardConfig(
        w=2.0, d=0.75, v_max=None, collision_penalty=None, success_reward=0.0, gamma=0.9
    )
    v_max = derived.resolve_v_max(max_vel_x)
    assert v_max == pytest.approx(1.59)
    assert derived.resolve_collision_penalty(v_max) == pytest.approx(1.59 * 3 / 0.1)
    given = RewardConfig(
        w=2.0, d=0.75, v_max=1.0, collision_penalty=10.0, success_reward=0.0, gamma=0.9
    )
    assert given.resolve_v_max(max_vel_x) == 1.0 and given.resolve_collision_penalty(1.0) == 10.0
