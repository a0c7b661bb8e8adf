"""DDQN stage: learning on toy MDPs with known optima, the Double-DQN target and PER priorities
against hand computations, checkpoints (corrupt, missing, mismatched)."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import compose_config, run_test_script
from scipy import stats
from tensordict import TensorDict
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.envs.utils import check_env_specs

from ptdrl.envs.toy import ChainEnv, ContextEnv
from ptdrl.policies.learned import (
    BEST_CURVE,
    CHECKPOINT,
    CheckpointError,
    load_q_actor,
    policy_state_kind,
    read_ddqn_checkpoint,
)
from ptdrl.stages.ddqn import STAGE_KEYS
from ptdrl.training.ddqn import DDQNConfig, DDQNTrainer
from ptdrl.training.schedules import EpsilonSchedule, linear_anneal


def _context_env(seed: int) -> TransformedEnv:
    return TransformedEnv(ContextEnv(batch_size=8, seed=seed), RewardSum())


def _chain_env(seed: int) -> TransformedEnv:
    return TransformedEnv(ChainEnv(batch_size=8, length=5, max_steps=25, seed=seed), RewardSum())


def _quick_cfg(**kw) -> DDQNConfig:
    base = {
        "total_frames": 4000,
        "steps_per_batch": 10,
        "learning_starts": 200,
        "updates_per_frame": 0.25,
        "batch_size": 64,
        "lr": 1e-3,
        "hard_update_interval": 100,
        "qnet_hidden": (32, 32),
        "exploration": EpsilonSchedule("linear_frames", 1.0, 0.05, 2000),
        "checkpoint_every": 10**9,
        "loss_function": "l2",
        "compile": False,
    }
    return dataclasses.replace(_yaml_cfg(), **(base | kw))


def _yaml_cfg() -> DDQNConfig:
    """The algorithm keys of ``conf/stage/ddqn.yaml`` (the one source of defaults)."""
    section = compose_config("ddqn", ["inputs.vae=x", "inputs.mdnrnn=x"])["ddqn"]
    return DDQNConfig.from_mapping({k: v for k, v in section.items() if k not in STAGE_KEYS})


def _q_values(actor, states: torch.Tensor) -> torch.Tensor:
    with torch.no_grad():
        return actor(TensorDict(state=states, batch_size=[states.shape[0]]))["action_value"]


def test_toy_envs_pass_spec_checks():
    check_env_specs(ContextEnv(batch_size=3))
    check_env_specs(ChainEnv(batch_size=3))


def test_learns_the_best_set_per_context(tmp_path):
    cfg = _quick_cfg(seed=1)
    result = DDQNTrainer(_context_env, cfg, tmp_path, progress=False, logger="").train()
    actor = load_q_actor(tmp_path / CHECKPOINT)
    states = torch.tensor([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    q = _q_values(actor, states)
    assert q.argmax(-1).tolist() == [0, 1]  # the right "parameter set" in each context
    # Under the optimal policy the reward is 0 every step: Q*(c, best) = 0 and
    # Q*(c, a) = r(c, a) for the others (one bad step, then optimal again).
    expected = torch.tensor([[0.0, -1.0, -0.4], [-1.0, 0.0, -0.4]])
    assert torch.allclose(q, expected, atol=0.15), q
    late = result.episodes[-20:]
    assert np.mean([e["reward"] for e in late]) > -3.0  # ε = 0.05 costs ~0.4 per episode


def _chain_values(length: int, gamma: float) -> torch.Tensor:
    """Q* of ChainEnv by value iteration (brute force over the 2 actions)."""
    q = torch.zeros(length, 2)
    for _ in range(500):
        v = q.max(-1).values
        new = torch.zeros_like(q)
        for s in range(length - 1):
            for a, move in ((0, -1), (1, 1)):
                s2 = min(max(s + move, 0), length - 1)
                terminal = s2 == length - 1
                new[s, a] = (1.0 if terminal else 0.0) + (0.0 if terminal else gamma * v[s2])
        q = new
    return q


@pytest.mark.long  # (~8-16 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_chain_values_match_value_iteration(tmp_path):
    gamma = 0.9
    cfg = _quick_cfg(gamma=gamma, total_frames=6000, seed=2)
    DDQNTrainer(_chain_env, cfg, tmp_path, progress=False, logger="").train()
    actor = load_q_actor(tmp_path / CHECKPOINT)
    length = 5
    q = _q_values(actor, torch.eye(length)[: length - 1])
    ref = _chain_values(length, gamma)[: length - 1]
    assert q.argmax(-1).tolist() == [1] * (length - 1)
    assert torch.allclose(q, ref, atol=0.08), (q, ref)


def _filled_trainer(tmp_path, n: int = 256, **kw) -> DDQNTrainer:
    trainer = DDQNTrainer(
        _context_env, _quick_cfg(batch_size=32, **kw), tmp_path, progress=False, logger=""
    )
    g = torch.Generator().manual_seed(0)
    done = torch.rand(n, 1, generator=g) < 0.2
    data = TensorDict(
        {
            "state": torch.randn(n, 4, generator=g),
            "action": torch.randint(3, (n,), generator=g),
            "next": {
                "state": torch.randn(n, 4, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "done": done,
                "terminated": done,
            },
        },
        batch_size=[n],
    )
    trainer.buffer.extend(data)
    return trainer


@pytest.mark.parametrize("double_dqn", [True, False])
def test_update_uses_double_dqn_target_and_abs_td_priorities(tmp_path, double_dqn):
    """Double DQN: the target network's value of the online network's argmax; the plain DQN
    target (``double_dqn=false``, the ablation): the target network's max."""
    trainer = _filled_trainer(tmp_path, double_dqn=double_dqn)
    # Make the target network differ from the online one, as it does between hard updates.
    with torch.no_grad():
        for p in trainer.loss.target_value_network_params.values(True, True):
            p.add_(0.3 * torch.randn_like(p))
    online = {k: v.detach().clone() for k, v in trainer.actor.state_dict().items()}
    target_actor = load_q_actor_from_params(trainer)
    torch.manual_seed(5)
    np.random.seed(5)  # noqa: NPY002 (the sampler draws from numpy's global RNG)
    sample = trainer.buffer.sample()
    index = sample["index"]
    # Hand-computed Double-DQN target with the pre-update networks.
    online_actor = load_state(trainer, online)
    q = _q_values(online_actor, sample["state"])
    q_next_online = _q_values(online_actor, sample["next", "state"])
    q_next_target = _q_values(target_actor, sample["next", "state"])
    a_star = (q_next_online if double_dqn else q_next_target).argmax(-1, keepdim=True)
    not_term = (~sample["next", "terminated"]).float()
    target = sample["next", "reward"] + 0.99 * not_term * q_next_target.gather(-1, a_star)
    delta = q.gather(-1, sample["action"][:, None]) - target
    # Replay the same draw inside the update.
    torch.manual_seed(5)
    np.random.seed(5)  # noqa: NPY002
    trainer._update()
    cfg = trainer.cfg
    expected = (delta.abs().squeeze(-1) + cfg.priority_eps) ** cfg.alpha
    stored = torch.as_tensor(trainer.buffer.sampler._sum_tree[index])
    assert torch.allclose(stored.float(), expected.float(), rtol=1e-4, atol=1e-6)
    untouched = torch.ones(len(trainer.buffer), dtype=torch.bool)
    untouched[index] = False
    others = torch.as_tensor(trainer.buffer.sampler._sum_tree[torch.nonzero(untouched)[:, 0]])
    assert torch.allclose(others.float(), torch.ones_like(others).float())  # max priority (1)


def test_uniform_replay_samples_every_transition_alike_and_keeps_no_priorities(tmp_path):
    """``prioritized=false`` (the PER ablation): a plain replay buffer; over many draws every
    stored transition comes up about equally often (chi-square against uniform), and an update
    leaves no importance weight in the sample."""
    trainer = _filled_trainer(tmp_path, prioritized=False)
    assert type(trainer.buffer).__name__ == "TensorDictReplayBuffer"
    counts = torch.zeros(len(trainer.buffer))
    torch.manual_seed(0)
    for _ in range(300):
        counts += torch.bincount(trainer.buffer.sample()["index"], minlength=len(counts))
    expected = counts.sum() / len(counts)
    chi2 = float(((counts - expected) ** 2 / expected).sum())
    assert stats.chi2.sf(chi2, len(counts) - 1) > 1e-3, chi2
    assert "_weight" not in trainer.buffer.sample().keys()
    trainer._update()
    assert trainer.counters.updates == 1 and math.isnan(trainer._row_extras()["beta"])


def load_q_actor_from_params(trainer: DDQNTrainer):
    """A copy of the Q-actor carrying the loss module's target parameters."""
    import copy

    actor = copy.deepcopy(trainer.actor)
    trainer.loss.target_value_network_params.to_module(actor)
    return actor


def load_state(trainer: DDQNTrainer, state: dict):
    import copy

    actor = copy.deepcopy(trainer.actor)
    actor.load_state_dict(state)
    return actor


def compiled_against_eager(tmp: Path) -> dict:
    """12 updates of an eager and a compiled trainer on the same samples: the largest
    differences of loss, TD errors and final parameters (run as a script on the background lane:
    compiling takes ~20 s alone, about twice that in-process beside the other lane)."""
    cfg = _quick_cfg(hard_update_interval=5)
    eager = DDQNTrainer(_context_env, cfg, tmp / "eager", logger="", progress=False)
    compiled = DDQNTrainer(
        _context_env,
        dataclasses.replace(cfg, compile=True),
        tmp / "c",
        logger="",
        progress=False,
    )
    compiled.loss.load_state_dict(eager.loss.state_dict())
    n, gen = 512, torch.Generator().manual_seed(0)
    eager.buffer.extend(
        TensorDict(
            state=torch.randn(n, 4, generator=gen),
            action=torch.randint(0, 3, (n,), generator=gen),
            next=TensorDict(
                state=torch.randn(n, 4, generator=gen),
                reward=torch.randn(n, 1, generator=gen),
                done=torch.rand(n, 1, generator=gen) < 0.1,
                terminated=torch.rand(n, 1, generator=gen) < 0.1,
            ),
            batch_size=[n],
        )
    )

    def excess(a: torch.Tensor, b: torch.Tensor) -> float:
        """How far ``a`` is from ``b`` beyond torch.allclose's relative tolerance (1e-5)."""
        return float(((a - b).abs() - 1e-5 * b.abs()).max())

    out = {"loss": 0.0, "td": 0.0}
    for _ in range(12):  # two target copies on the way
        sample = eager.buffer.sample()
        loss_e, td_e = eager._learn(sample.clone())
        loss_c, td_c = compiled._learn(sample.clone())
        eager.updater.step()
        compiled.updater.step()
        out["loss"] = max(out["loss"], excess(loss_e, loss_c))
        out["td"] = max(out["td"], excess(td_e, td_c))
    pairs = zip(eager.loss.parameters(), compiled.loss.parameters(), strict=True)
    out["params"] = max(excess(p_e, p_c) for p_e, p_c in pairs)
    return out


def _compiled_run(tmp: Path) -> dict:
    return run_test_script(__file__, "compiled", str(tmp), cwd=tmp)


@pytest.mark.slow
@pytest.mark.background(run=_compiled_run)
def test_compiled_gradient_step_equals_the_eager_one(background):
    """torch.allclose's criterion (rtol 1e-5; atol 1e-7 for losses and TD errors, 1e-6 for the
    parameters after 12 updates), evaluated in the run."""
    assert background["loss"] <= 1e-7 and background["td"] <= 1e-7, background
    assert background["params"] <= 1e-6, background


def test_sampling_follows_priorities(tmp_path):
    trainer = _filled_trainer(tmp_path, n=8, alpha=0.6)
    priorities = torch.tensor([0.01, 0.1, 0.5, 1.0, 2.0, 4.0, 0.2, 3.0])
    trainer.buffer.update_priority(torch.arange(8), priorities)
    np.random.seed(0)  # noqa: NPY002
    counts = torch.zeros(8)
    for _ in range(400):
        counts += torch.bincount(trainer.buffer.sample()["index"], minlength=8)
    expected = (priorities + trainer.cfg.priority_eps) ** 0.6
    expected = expected / expected.sum()
    freq = counts / counts.sum()
    assert torch.allclose(freq, expected, atol=0.01), (freq, expected)
    # Importance weights: (p_i / p_min)^-beta, the sampler's normalisation.
    trainer.buffer.sampler.beta = 0.7
    s = trainer.buffer.sample()
    p = expected[s["index"]]
    assert torch.allclose(s["priority_weight"], (p / expected.min()) ** -0.7, rtol=1e-4)


def test_counts_follow_the_schedule(tmp_path):
    cfg = _quick_cfg(total_frames=1000, learning_starts=300, updates_per_frame=0.3)
    result = DDQNTrainer(_context_env, cfg, tmp_path, progress=False, logger="").train()
    frames_per_batch = 8 * 10
    batches = math.ceil(1000 / frames_per_batch)
    assert result.counters.frames == batches * frames_per_batch
    assert result.counters.updates == math.floor(0.3 * (batches * frames_per_batch - 300))
    assert len(result.history) == batches
    # episodes of 20 steps in 8 envs: every 20th step ends 8 of them
    assert result.counters.episodes == 8 * (batches * 10 // 20)


def test_epsilon_and_beta_schedules():
    ref = EpsilonSchedule("exp_episodes", 1.0, 0.01, 500)
    assert ref(0, 0) == pytest.approx(1.0)
    assert ref(500, 123) == pytest.approx(0.01 + 0.99 * math.exp(-1))
    lin = EpsilonSchedule("linear_frames", 1.0, 0.1, 1000)
    assert lin(7, 500) == pytest.approx(0.55)
    assert lin(7, 5000) == pytest.approx(0.1)
    assert linear_anneal(0.4, 1.0, 0.5) == pytest.approx(0.7)
    assert linear_anneal(0.4, 1.0, 2.0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match=r"exploration\.schedule"):
        EpsilonSchedule("cosine", 1.0, 0.01, 500)


def test_config_errors_name_the_field():
    with pytest.raises(ValueError, match="batch_size"):
        dataclasses.replace(_yaml_cfg(), batch_size=0)
    with pytest.raises(ValueError, match="unknown keys \\['bogus'\\]"):
        DDQNConfig.from_mapping({"bogus": 1})
    with pytest.raises(ValueError, match="target_update"):
        dataclasses.replace(_yaml_cfg(), target_update="polyak")
    values = dataclasses.asdict(_yaml_cfg())
    with pytest.raises(ValueError, match=r"missing keys \['lr'\]"):
        DDQNConfig.from_mapping({k: v for k, v in values.items() if k != "lr"})
    with pytest.raises(TypeError, match=r"ddqn\.batch_size.*an integer"):
        DDQNConfig.from_mapping(values | {"batch_size": "many"})
    with pytest.raises(TypeError, match=r"ddqn\.exploration\.decay.*a number"):
        DDQNConfig.from_mapping(values | {"exploration": values["exploration"] | {"decay": "x"}})


def test_greedy_evaluations_follow_their_schedule_and_survive_a_resume(tmp_path):
    """Every 240 frames of a 1000-frame run (batches of 80: at 240, 480, 720, 960) and at the
    end (1040), with the actor in eval mode; the rows are in greedy.csv and the checkpoint, and
    a resume of the finished run returns them."""
    seen = []

    def probe(actor):
        seen.append(actor.training)
        return {"calls": float(len(seen))}

    cfg = _quick_cfg(total_frames=1000, learning_starts=100)
    run = DDQNTrainer(
        _context_env, cfg, tmp_path, progress=False, logger="", greedy_eval=probe, eval_every=240
    )
    result = run.train()
    assert [g["frames"] for g in result.greedy] == [240, 480, 720, 960, 1040]
    assert [g["calls"] for g in result.greedy] == [1, 2, 3, 4, 5] and seen == [False] * 5
    rows = list(csv.DictReader((tmp_path / "greedy.csv").open()))
    assert [int(r["frames"]) for r in rows] == [240, 480, 720, 960, 1040]
    again = DDQNTrainer(
        _context_env, cfg, tmp_path, progress=False, logger="", greedy_eval=probe, eval_every=240
    ).train(resume=True)
    assert again.greedy == result.greedy and len(seen) == 5  # nothing evaluated twice


def test_the_best_curve_point_keeps_its_weights_and_loads_as_a_policy(tmp_path):
    """Scripted curve rewards -5, -1, -3, -1, -2 (at 240 ... 960 frames and the end): the
    weights in best_curve.pt are the actor's at the second point (the first of the two ties),
    as copied by the probe itself, and load_q_actor gives that network; without a ``reward``
    metric no file is written."""
    rewards, weights = iter([-5.0, -1.0, -3.0, -1.0, -2.0]), []

    def probe(actor):
        weights.append({k: v.clone() for k, v in actor.state_dict().items()})
        return {"reward": next(rewards)}

    cfg = _quick_cfg(total_frames=1000, learning_starts=100)
    DDQNTrainer(
        _context_env, cfg, tmp_path, progress=False, logger="", greedy_eval=probe, eval_every=240
    ).train()
    saved = torch.load(tmp_path / BEST_CURVE, weights_only=False)
    assert saved["greedy_row"]["frames"] == 480 and saved["greedy_row"]["reward"] == -1.0
    assert len(weights) == 5 and not all(
        torch.equal(weights[1][k], weights[-1][k]) for k in weights[1]
    )  # (the network changed after that point: the check can fail)
    loaded = load_q_actor(tmp_path / BEST_CURVE).state_dict()
    assert all(torch.equal(loaded[k], weights[1][k]) for k in weights[1])
    assert policy_state_kind(tmp_path / BEST_CURVE) == "zhv"
    DDQNTrainer(
        _context_env,
        cfg,
        tmp_path / "b",
        progress=False,
        logger="",
        greedy_eval=lambda actor: {"calls": 1.0},
        eval_every=240,
    ).train()
    assert not (tmp_path / "b" / BEST_CURVE).exists()


def test_the_checkpoint_says_which_state_its_policy_reads(tmp_path):
    cfg = _quick_cfg(total_frames=160, learning_starts=80)
    DDQNTrainer(
        _context_env, cfg, tmp_path / "a", progress=False, logger="", tuner={"state": "oracle"}
    ).train()
    assert policy_state_kind(tmp_path / "a" / CHECKPOINT) == "oracle"
    DDQNTrainer(_context_env, cfg, tmp_path / "b", progress=False, logger="").train()
    assert policy_state_kind(tmp_path / "b" / CHECKPOINT) == "zhv"  # (older checkpoints too)


def test_missing_and_corrupt_checkpoints_fail_clearly(tmp_path):
    cfg = _quick_cfg(total_frames=400, learning_starts=100)
    trainer = DDQNTrainer(_context_env, cfg, tmp_path, progress=False, logger="")
    with pytest.raises(CheckpointError, match="no DDQN checkpoint"):
        trainer.train(resume=True)
    trainer.train()
    path = tmp_path / CHECKPOINT
    assert read_ddqn_checkpoint(path)["counters"]["frames"] == 400
    # A second start in the same folder without resume must not overwrite the run.
    with pytest.raises(CheckpointError, match="resume=true"):
        DDQNTrainer(_context_env, cfg, tmp_path, progress=False, logger="").train()
    # A checkpoint of another configuration is refused, naming what differs.
    other = dataclasses.replace(cfg, lr=0.5)
    with pytest.raises(CheckpointError, match=r"'config' differs.*lr"):
        DDQNTrainer(_context_env, other, tmp_path, progress=False, logger="").train(resume=True)
    state = torch.load(path, weights_only=False)
    del state["buffer"]
    torch.save(state, path)
    with pytest.raises(CheckpointError, match="no field 'buffer'"):
        read_ddqn_checkpoint(path)
    path.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="not a readable DDQN checkpoint"):
        load_q_actor(path)


def _reference_n_step(batch: TensorDict, n: int, gamma: float, scale: float) -> dict:
    """n-step transitions of a ``[B, T]`` batch by brute force: the window of step t runs until
    n steps, the episode's end or the batch's end; its return, last state, flags and length."""
    b, t_len = batch.shape
    nxt = batch["next"]
    out = {k: [] for k in ("reward", "state", "terminated", "done", "steps")}
    for i in range(b):
        for t in range(t_len):
            ret, k = 0.0, 0
            while True:
                ret += gamma**k * float(nxt["reward"][i, t + k])
                k += 1
                if k == n or bool(nxt["done"][i, t + k - 1]) or t + k == t_len:
                    break
            last = t + k - 1
            out["reward"].append(scale * ret)
            out["state"].append(nxt["state"][i, last])
            out["terminated"].append(bool(nxt["terminated"][i, last]))
            out["done"].append(bool(nxt["done"][i, last]))
            out["steps"].append(k)
    return out


def test_n_step_transitions_match_a_hand_computation(tmp_path):
    """What the buffer stores with ``n_step`` = 3 and ``reward_scale`` = 2: brute-force n-step
    windows that stop at an episode's end (terminal or time-out) and at the batch's end."""
    trainer = DDQNTrainer(
        _context_env,
        _quick_cfg(n_step=3, gamma=0.9, reward_scale=2.0),
        tmp_path,
        progress=False,
        logger="",
    )
    g = torch.Generator().manual_seed(3)
    b, t_len = 4, 9
    terminated = torch.zeros(b, t_len, 1, dtype=torch.bool)
    truncated = torch.zeros(b, t_len, 1, dtype=torch.bool)
    terminated[0, 2], terminated[1, 7], terminated[2, 0], terminated[2, 1] = True, True, True, True
    truncated[0, 5], truncated[3, 4] = True, True  # time-outs: they bootstrap
    batch = TensorDict(
        {
            "state": torch.randn(b, t_len, 4, generator=g),
            "action": torch.randint(3, (b, t_len), generator=g),
            "next": {
                "state": torch.randn(b, t_len, 4, generator=g),
                "reward": torch.randn(b, t_len, 1, generator=g),
                "done": terminated | truncated,
                "terminated": terminated,
                "truncated": truncated,
            },
        },
        batch_size=[b, t_len],
    )
    got = trainer.transitions(batch.clone())
    want = _reference_n_step(batch, 3, 0.9, 2.0)
    torch.testing.assert_close(got["next", "reward"][:, 0], torch.tensor(want["reward"]))
    torch.testing.assert_close(got["next", "state"], torch.stack(want["state"]))
    assert got["next", "terminated"][:, 0].tolist() == want["terminated"]
    assert got["next", "done"][:, 0].tolist() == want["done"]
    assert got["steps_to_next_obs"].reshape(-1).tolist() == want["steps"]
    torch.testing.assert_close(got["state"], batch["state"].reshape(-1, 4))  # the first state
    # the loss discounts the bootstrap by gamma^k (TorchRL's TD(0) with steps_to_next_obs)
    sample = got.clone()
    trainer.loss(sample)
    with torch.no_grad():
        actor = load_q_actor_from_params(trainer)  # (target = online before any update)
        q = _q_values(trainer.actor, sample["state"]).gather(-1, sample["action"][:, None])
        q_next = _q_values(actor, sample["next", "state"]).max(-1, keepdim=True).values
    k = sample["steps_to_next_obs"].reshape(-1, 1).float()
    not_term = (~sample["next", "terminated"]).float()
    target = sample["next", "reward"] + 0.9**k * not_term * q_next
    torch.testing.assert_close(sample["td_error"].reshape(-1), ((q - target) ** 2).reshape(-1))


def test_dueling_network_loads_back_and_combines_value_and_advantage(tmp_path):
    """A dueling run's checkpoint loads into the same network (Q = V + A - mean A)."""
    cfg = _quick_cfg(dueling=True, total_frames=400, learning_starts=100)
    trainer = DDQNTrainer(_context_env, cfg, tmp_path, progress=False, logger="")
    trainer.train()
    actor = load_q_actor(tmp_path / CHECKPOINT)
    states = torch.randn(6, 4)
    q = _q_values(actor, states)
    torch.testing.assert_close(q, _q_values(trainer.actor, states))
    net = trainer.actor.module[0].module  # QValueActor: [TensorDictModule(net), QValueModule]
    with torch.no_grad():  # the dueling combination, by hand from the two heads
        features = net.features(states)
        adv, value = net.advantage(features), net.value(features)
    torch.testing.assert_close(q, value + adv - adv.mean(-1, keepdim=True))


def _wide_context_env(seed: int) -> TransformedEnv:
    # (the real state's width, 290, and 9 sets)
    rewards = (tuple(-0.1 * a for a in range(9)), tuple(-0.1 * (8 - a) for a in range(9)))
    env = ContextEnv(batch_size=64, noise_dims=288, rewards=rewards, seed=seed)
    return TransformedEnv(env, RewardSum())


@pytest.mark.long  # two 760-update trainings, ~14 s: after the suite in .ci/run (pytest -m long)
def test_training_on_one_or_two_threads_ends_with_the_same_networks(tmp_path):
    """The thread governor changes torch's thread count with the machine's load: training must
    not depend on it. The updates run on one thread (off_policy.py); before that, 1 and 2
    threads gave different networks here (the default config's learner, 760 updates)."""
    cfg = dataclasses.replace(
        _yaml_cfg(), total_frames=12800, learning_starts=640, checkpoint_every=10**9, compile=False
    )
    before = torch.get_num_threads()
    weights = []
    try:
        for n in (1, 2):
            torch.set_num_threads(n)
            folder = tmp_path / f"threads{n}"
            result = DDQNTrainer(_wide_context_env, cfg, folder, progress=False, logger="").train()
            assert torch.get_num_threads() == n  # (the updates' one thread is given back)
            assert result.counters.updates == 760
            state = torch.load(folder / CHECKPOINT, weights_only=False)
            weights.append((state["actor"], state["optimizer"]["state"]))
    finally:
        torch.set_num_threads(before)
    (actor1, adam1), (actor2, adam2) = weights
    for key, value in actor1.items():
        assert torch.equal(value, actor2[key]), key
    for param, moments in adam1.items():
        for key, value in moments.items():
            assert torch.equal(value, adam2[param][key]), (param, key)


if __name__ == "__main__":  # the background run of the compiled-step test
    if sys.argv[1:2] != ["compiled"] or len(sys.argv) != 3:
        raise SystemExit("usage: test_ddqn.py compiled <folder>")
    torch.set_num_threads(1)
    print(json.dumps(compiled_against_eager(Path(sys.argv[2]))))
