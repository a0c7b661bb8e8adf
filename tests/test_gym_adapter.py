"""The Gymnasium adapter of NavEnv (``PTDRL/Nav-v0``)."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from conftest import compose_config
from gymnasium.utils.env_checker import check_env

from ptdrl.envs.contexts import CONTEXTS
from ptdrl.envs.gym_adapter import ENV_ID, NavGymEnv
from ptdrl.envs.navstack.costmap import to_occupancy_grid
from ptdrl.params import parameter_sets_from_config

SMALL = ["crowd.num_humans=4"]


@pytest.fixture(scope="module")
def cfg() -> dict:
    return compose_config("nav", SMALL)


@pytest.mark.long  # (~6 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_check_env_through_make(cfg):
    env = gymnasium.make(ENV_ID, cfg=cfg)
    assert isinstance(env.unwrapped, NavGymEnv)
    num_sets = len(parameter_sets_from_config(cfg["params"]))
    assert env.action_space == gymnasium.spaces.Discrete(num_sets)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # The only expected advice: distance_to_goal / progress are unbounded on one side.
    other = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert other == []
    env.close()


def test_make_step_and_info(cfg):
    env = gymnasium.make(ENV_ID, cfg=cfg)
    obs, info = env.reset(seed=0)
    space = env.observation_space
    assert obs in space
    # ROS's OccupancyGrid unit, as the NavEnv observes it (uint8 0-100).
    assert obs["costmap"].shape == (1, 64, 64) and obs["costmap"].dtype == np.uint8
    grid = to_occupancy_grid(env.unwrapped.nav_env.local_costmap.costs[0]).numpy()  # 60 x 60
    assert np.array_equal(obs["costmap"][0, 2:62, 2:62], grid) and grid.max() > 0
    assert obs["costmap"].sum() == grid.sum()  # zero padding
    assert space["context"] == gymnasium.spaces.Discrete(4)
    obs, reward, terminated, truncated, info = env.step(3)
    assert obs in space
    assert isinstance(reward, float) and isinstance(terminated, bool)
    assert isinstance(truncated, bool)
    names = parameter_sets_from_config(cfg["params"]).names
    assert info["param_set"] == 3 and info["param_set_name"] == names[3]
    assert info["context"] in CONTEXTS
    assert info["context"] == CONTEXTS[int(obs["context"])]
    for key in ("step_reward", "collision", "success"):
        assert key in info
    with pytest.raises(ValueError):
        env.unwrapped.step(len(names))
    env.close()


@pytest.mark.parametrize("action", [8, -1, 1.7, np.float32(3.0), "3", [1, 2]])
def test_bad_actions_are_refused_with_the_space(cfg, action):
    """Only an integer set index: a float (1.7) is not truncated to a set (params: 8 sets)."""
    env = gymnasium.make(ENV_ID, cfg=cfg)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"is not in Discrete\(8\): a parameter-set index"):
        env.unwrapped.step(action)
    env.close()


def test_same_seed_same_observations(cfg):
    def rollout(env: NavGymEnv, seed: int) -> list[dict]:
        obs, _ = env.reset(seed=seed)
        frames = [obs]
        for t in range(10):
            obs, *_ = env.step(t % env.action_space.n)
            frames.append(obs)
        return frames

    a, b = NavGymEnv(cfg), NavGymEnv(cfg, seed=99)  # different initial seeds ...
    first, second = rollout(a, 7), rollout(b, 7)  # ... but the same reset seed
    again = rollout(a, 7)  # and the same env re-seeded after an episode
    for x, y, z in zip(first, second, again, strict=True):
        for key in x:
            np.testing.assert_array_equal(x[key], y[key], err_msg=key)
            np.testing.assert_array_equal(x[key], z[key], err_msg=key)
    other = rollout(a, 8)
    assert not np.array_equal(first[0]["scan"], other[0]["scan"])


def test_default_config_and_render():
    # The adapter composes its own config; eager (compiling costs a minute for one step, and
    # the compiled motion, ray casts and rollouts are checked against eager in their tests).
    env = NavGymEnv(render_mode="rgb_array", overrides=[*SMALL, "env.compile=false"])
    env.reset(seed=1)
    env.step(0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.close()


def test_a_finished_episode_must_be_reset_and_any_seed_is_taken():
    """env.episode.max_steps=2: the second step truncates, a third is refused until reset; a
    seed beyond 64 bits (Gymnasium takes any int >= 0) re-seeds as that seed mod 2^63 does."""
    from conftest import SMALL_HOUSE

    env = NavGymEnv(compose_config("nav", [*SMALL_HOUSE, *SMALL, "env.episode.max_steps=2"]))
    env.reset(seed=2**70)
    first = env.nav_env.world.robot.pos.clone()
    assert not env.step(0)[3] and env.step(0)[3]  # (truncated at step 2)
    with pytest.raises(RuntimeError, match=r"the episode has ended .*: call reset\(\)"):
        env.step(0)
    env.reset(seed=2**70 % 2**63)
    assert np.array_equal(env.nav_env.world.robot.pos.numpy(), first.numpy())
    env.step(0)
    env.close()
