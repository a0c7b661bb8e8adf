"""The decision-rate ablation (``tuner.decision_period``): training's semi-MDP env step
(``DecisionPeriod``) against episodes ended by hand on a chain, and against the evaluation's
10 Hz env with the action held (``HoldAction``) on NavEnv with the world model."""

from __future__ import annotations

import pytest
import torch
from conftest import compose_config
from tensordict import TensorDict
from torchrl.envs import Compose, RewardSum, TransformedEnv

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.toy import ChainEnv
from ptdrl.modules.mdnrnn import MDNRNN
from ptdrl.modules.vae import ConvVAE
from ptdrl.modules.world_model import WorldModelTransform
from ptdrl.tuner.decision import DecisionPeriod, HoldAction
from ptdrl.tuner.env import TunerConfig


def test_an_episode_that_ends_inside_the_period_keeps_its_last_step():
    """Chain of 3 cells (the goal, cell 2, pays 1 and terminates), period 3. Env 0 walks right:
    it arrives at the 2nd inner step, so its decision step returns that step (cell 2, done,
    reward 1, 2 steps), not a 3rd step past the goal. Env 1 walks left: 3 steps at cell 0,
    reward 0, not done."""
    env = TransformedEnv(ChainEnv(batch_size=2, length=3, max_steps=50), DecisionPeriod(3))
    td = env.reset()
    td["action"] = torch.tensor([1, 0])
    nxt = env.step(td)["next"]
    assert nxt["done"][:, 0].tolist() == [True, False]
    assert nxt["terminated"][:, 0].tolist() == [True, False]
    assert nxt["reward"][:, 0].tolist() == [1.0, 0.0]
    assert nxt["episode_step"][:, 0].tolist() == [2, 3]
    assert nxt["state"].argmax(-1).tolist() == [2, 0]


def test_a_period_of_one_is_the_plain_env_and_bad_periods_are_refused():
    plain, held = (
        ChainEnv(batch_size=2, seed=1),
        TransformedEnv(ChainEnv(batch_size=2, seed=1), DecisionPeriod(1)),
    )
    a, b = plain.reset(), held.reset()
    for action in ([1, 0], [1, 1], [0, 1]):
        a["action"] = b["action"] = torch.tensor(action)
        a, b = plain.step(a)["next"], held.step(b)["next"]
        assert torch.equal(a["state"], b["state"]) and torch.equal(a["reward"], b["reward"])
    with pytest.raises(ValueError, match="decision_period' must be >= 1 step, got 0"):
        DecisionPeriod(0)
    with pytest.raises(ValueError, match="decision_period' must be >= 1 step, got 0"):
        TunerConfig(encoder_precision="auto", state="zhv", decision_period=0)


def test_hold_action_asks_the_policy_every_period_steps_of_each_episode():
    """Env 0 at episode steps 0..5, env 1 restarted at step 3 (its steps 0..2 again)."""
    calls = []

    def policy(td):
        calls.append(1)
        return td.set("action", torch.full((2,), len(calls)))

    hold = HoldAction(policy, 3)
    steps = [(0, 0), (1, 1), (2, 2), (3, 0), (4, 1), (5, 2)]
    actions = []
    for s0, s1 in steps:
        td = TensorDict(episode_step=torch.tensor([[s0], [s1]]), batch_size=[2])
        actions.append(hold(td)["action"].tolist())
    # new choices where episode_step % 3 == 0: env 0 at steps 0 and 3, env 1 at 0 and its 0
    assert actions == [[1, 1], [1, 1], [1, 1], [4, 4], [4, 4], [4, 4]]


def test_training_decisions_drive_as_the_evaluation_with_the_action_held(hospital):
    """The same deterministic policy of the state: on the training env (one step = 3 NavEnv
    steps) and on the 10 Hz evaluation env with HoldAction(3), the robot, the crowd and the
    world model's memory agree at every decision, and the decision's reward is the sum of the
    three 10 Hz rewards."""
    m, f = hospital
    cfg = compose_config("nav", ["crowd.num_humans=4", "env.episode.max_steps=500"])
    torch.manual_seed(0)
    vae, rnn = ConvVAE(latent_dim=8, channels=(8, 16, 32, 64)), MDNRNN(latent_dim=8, hidden=16)
    weights = torch.randn(8 + 16 + 2, 8, generator=torch.Generator().manual_seed(1))

    def policy(td):
        return td.set("action", (td["state"] @ weights).argmax(-1))

    def env(period):
        nav = make_nav_env(cfg, batch_size=3, seed=4, occ_map=m, fields=f)
        transforms = [WorldModelTransform(vae, rnn, 8, 16)]
        transforms += [DecisionPeriod(period)] if period > 1 else []
        return TransformedEnv(nav, Compose(*transforms, RewardSum()))

    train, evaluate = env(3), env(1)
    hold = HoldAction(policy, 3)
    td_t, td_e = train.reset(), evaluate.reset()
    for _ in range(5):  # decisions
        td_t = train.step(policy(td_t))
        rewards = []
        for _ in range(3):
            td_e = evaluate.step(hold(td_e))
            rewards.append(td_e["next", "reward"])
            td_e = td_e["next"]
        td_t = td_t["next"]
        for key in ("h", "c", "z", "state", "episode_step"):
            torch.testing.assert_close(td_t[key], td_e[key], rtol=0, atol=0)
        torch.testing.assert_close(td_t["episode_reward"], td_e["episode_reward"])
        assert torch.equal(train.base_env.world.robot.pos, evaluate.base_env.world.robot.pos)
        assert torch.equal(train.base_env.world.crowd.pos, evaluate.base_env.world.crowd.pos)
    torch.testing.assert_close(td_t["reward"], sum(rewards), rtol=1e-6, atol=1e-6)
