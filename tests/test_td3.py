"""The continuous (APPLR-style) tuner: TD3 on a toy env with a known optimum, its update schedule
against hand computation, its checkpoint and resume, and the applr stage on NavEnv with a tiny
world model, through the evaluation protocol."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from conftest import SMALL_HOUSE, compose_config

from ptdrl.envs.toy import TargetEnv
from ptdrl.evaluation.protocol import MethodSpec, run_evaluation
from ptdrl.modules.mdnrnn import MDNRNN, save_mdnrnn
from ptdrl.modules.vae import ConvVAE, save_vae
from ptdrl.params import PARAM_NAMES, param_ranges_from_config
from ptdrl.policies.continuous import load_param_actor, read_td3_checkpoint
from ptdrl.policies.learned import CHECKPOINT, CheckpointError
from ptdrl.stages import applr as applr_stage
from ptdrl.stages import evaluate as evaluate_stage
from ptdrl.training.td3 import TD3Config, TD3Trainer

TOY = TD3Config(
    total_frames=2000,
    steps_per_batch=5,
    learning_starts=200,
    updates_per_frame=0.3,
    batch_size=64,
    actor_lr=3e-3,
    critic_lr=3e-3,
    grad_clip=10.0,
    gamma=0.0,  # a bandit: Q is the reward
    tau=0.1,
    policy_delay=2,
    policy_noise=0.1,
    noise_clip=0.3,
    exploration_start=0.6,
    exploration_end=0.1,
    exploration_frames=1500,
    buffer_capacity=10_000,
    hidden=(32, 32),
    activation="relu",
    n_step=1,
    reward_scale=1.0,
    checkpoint_every=10**9,
    seed=0,
    compile=False,
)


def _trainer(tmp_path, cfg=TOY, batch=20) -> TD3Trainer:
    torch.set_num_threads(1)
    return TD3Trainer(
        lambda s: TargetEnv(batch_size=batch, seed=s), cfg, tmp_path, logger="", progress=False
    )


def _greedy_error(actor, env: TargetEnv) -> float:
    td = env.reset()
    with torch.no_grad():
        action = actor(td.clone())["action"]
    return float(((action - env.target(td["state"])) ** 2).sum(-1).mean())


def test_td3_finds_the_known_optimal_action(tmp_path):
    """On TargetEnv the best action is ``clip(0.8 s + 0.1)``. The best constant action has an
    expected error of 2 (0.64 / 3 + 0.01) = 0.447 (s ~ U[-1, 1], 2 dimensions), a random one
    ~1.2: the learned actor must be far below both."""
    trainer = _trainer(tmp_path)
    result = trainer.train()
    assert result.counters.updates == int(0.3 * (2000 - 200))
    error = _greedy_error(trainer.actor, TargetEnv(batch_size=512, seed=99))
    assert error < 0.1, error


def test_the_actor_and_the_targets_move_every_policy_delay_updates(tmp_path):
    """Critic every update; actor and Polyak targets ``(1 - tau) target + tau online`` only at
    every ``policy_delay``-th, by hand."""
    trainer = _trainer(tmp_path, dataclasses.replace(TOY, policy_delay=3))
    env = TargetEnv(batch_size=64, seed=1)
    td = env.reset()
    td["action"] = torch.rand(64, 2) * 2 - 1
    trainer.buffer.extend(trainer.transitions(env.step(td)[None].transpose(0, 1)))
    loss = trainer.loss

    def snapshot():
        return {
            "actor": loss.actor_network_params.clone(),
            "critic": loss.qvalue_network_params.clone(),
            "target_actor": loss.target_actor_network_params.clone(),
            "target_critic": loss.target_qvalue_network_params.clone(),
        }

    def same(a, b) -> bool:
        return all(
            torch.equal(x, y)
            for x, y in zip(a.values(True, True), b.values(True, True), strict=True)
        )

    before = snapshot()
    for step in (1, 2):
        trainer._update()
        now = snapshot()
        assert not same(now["critic"], before["critic"]), step
        assert same(now["actor"], before["actor"]) and same(
            now["target_actor"], before["target_actor"]
        )
        before = now
    trainer._update()  # the third: the actor and both targets move
    now = snapshot()
    assert not same(now["actor"], before["actor"])
    tau = TOY.tau
    for kind in ("actor", "critic"):
        expected = before[f"target_{kind}"].apply(lambda t: t * (1 - tau))
        expected = expected.apply(lambda t, o: t + tau * o, now[kind])
        for got, want in zip(
            now[f"target_{kind}"].values(True, True), expected.values(True, True), strict=True
        ):
            torch.testing.assert_close(got, want)


def test_a_checkpoint_restores_the_run_and_resumes_to_the_schedule(tmp_path):
    cfg = dataclasses.replace(TOY, total_frames=800, checkpoint_every=400)
    first = _trainer(tmp_path / "a", cfg)
    first.total_batches = 4  # stop after 400 frames, as a kill after the first checkpoint would
    first.train()
    saved = read_td3_checkpoint(tmp_path / "a" / CHECKPOINT)
    assert saved["counters"]["frames"] == 400
    again = _trainer(tmp_path / "a", cfg)
    again.load_checkpoint(tmp_path / "a" / CHECKPOINT)
    for a, b in zip(
        first.loss.state_dict().values(), again.loss.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b)
    assert len(again.buffer) == 400 and again.counters.updates == int(0.3 * (400 - 200))
    result = again.train(resume=True)
    assert result.counters.frames == 800
    assert result.counters.updates == int(0.3 * (800 - 200))
    other = _trainer(tmp_path / "b", dataclasses.replace(cfg, actor_lr=1e-3))
    with pytest.raises(CheckpointError, match=r"differs from this run's in \['actor_lr'\]"):
        other.load_checkpoint(tmp_path / "a" / CHECKPOINT)


def test_an_env_with_unnormalised_actions_is_refused(tmp_path):
    class Wide(TargetEnv):
        def __init__(self, **kw):
            super().__init__(**kw)
            self.action_spec = self.action_spec.__class__(-2.0, 2.0, shape=(4, 2))

    with pytest.raises(ValueError, match=r"normalised to \[-1, 1\]"):
        TD3Trainer(lambda s: Wide(batch_size=4, seed=s), TOY, tmp_path, logger="")


@pytest.mark.long  # (~6 s: after the suite, .ci/run)
def test_the_applr_stage_trains_on_navenv_and_is_evaluated_paired(tmp_path):
    """The stage end to end on a tiny world model, at 5 Hz: the checkpoint says which ranges its
    actions mean and its decision period; rolled out through the evaluation protocol beside Default on the same routes, every
    parameter it applied lies in those ranges."""
    torch.manual_seed(0)
    vae, rnn = tmp_path / "vae.pt", tmp_path / "mdnrnn.pt"
    save_vae(ConvVAE(latent_dim=8, channels=(8, 16, 32, 64)), vae)
    save_mdnrnn(MDNRNN(latent_dim=8, hidden=16, gaussians=2), rnn)
    overrides = [
        f"inputs.vae={vae}",
        f"inputs.mdnrnn={rnn}",
        *SMALL_HOUSE,
        "crowd.num_humans=2",
        "env.episode.max_steps=40",
        "applr.num_envs=4",
        "applr.total_frames=160",
        "applr.learning_starts=64",
        "applr.updates_per_frame=0.1",
        "applr.batch_size=16",
        "applr.checkpoint_every=80",
        "applr.hidden=[16,16]",
        "applr.num_threads=1",
        "applr.curve.every=80",  # one greedy point mid-run and one at the end
        "applr.curve.episodes=2",
        "applr.compile=false",
        "env.compile=false",
        "tuner.decision_period=2",  # (the decision-rate ablation: trained and evaluated at 5 Hz)
        "progress=false",
    ]
    cfg = compose_config("applr", overrides)
    summary = applr_stage.run(cfg, tmp_path / "run", {"vae": vae, "mdnrnn": rnn})
    assert summary["frames"] == 160 and summary["updates"] == int(0.1 * (160 - 64))
    greedy = (tmp_path / "run" / "greedy.csv").read_text().splitlines()
    assert [row.split(",")[0] for row in greedy[1:]] == ["80", "160"]  # the learning curve
    assert (tmp_path / "run" / "greedy_curve.png").is_file()
    policy = load_param_actor(tmp_path / "run" / CHECKPOINT)
    ranges = policy.ranges
    assert policy.state == "zhv" and policy.decision_period == 2
    assert ranges.as_dict() == param_ranges_from_config(cfg["applr"]["ranges"]).as_dict()
    methods = [
        MethodSpec("Default", "fixed", set_name="default"),
        MethodSpec(
            "APPLR", "applr", td3=str(tmp_path / "run" / CHECKPOINT), vae=str(vae), mdnrnn=str(rnn)
        ),
    ]
    eval_cfg = dict(cfg, params={"file": None, "select": ["default", "0"]})
    inputs = {"applr": tmp_path / "run", "vae": vae, "mdnrnn": rnn}
    evaluate_stage.check(compose_config("evaluate", [*SMALL_HOUSE]), inputs)  # fits: no error
    res = run_evaluation(eval_cfg, methods, 3, 11, progress=False)  # checks the pairing itself
    applr = [r for r in res.records if r["method"] == "APPLR"]
    assert len(applr) == 3
    for record in applr:
        mean = torch.tensor(record["mean_params"])
        assert bool((mean >= ranges.low - 1e-5).all() and (mean <= ranges.high + 1e-5).all())
        assert record["set_usage"] == [0.0, 0.0]  # its values are none of the env's sets
    default = [r for r in res.records if r["method"] == "Default"]
    set_default = res.param_sets.table[res.param_sets.names.index("default")]
    for record in default:
        assert record["mean_params"] == pytest.approx(set_default.tolist())
    assert len(PARAM_NAMES) == len(applr[0]["mean_params"])


def test_the_evaluate_stage_checks_the_applr_input_at_launch(tmp_path):
    """A TD3 checkpoint whose actor reads another state than the world model gives is refused
    by ``evaluate.check`` before any rollout; an applr stage that was off (no checkpoint) adds no
    method."""
    torch.manual_seed(0)
    vae, rnn = tmp_path / "vae.pt", tmp_path / "mdnrnn.pt"
    save_vae(ConvVAE(latent_dim=8, channels=(8, 16, 32, 64)), vae)
    save_mdnrnn(MDNRNN(latent_dim=8, hidden=16, gaussians=2), rnn)
    cfg = compose_config("evaluate", [*SMALL_HOUSE])
    ranges = compose_config("applr", ["inputs.vae=x", "inputs.mdnrnn=x"])["applr"]["ranges"]
    toy = TD3Trainer(  # its actor reads the toy's 2-value state, not [z, h, v] (8 + 16 + 2)
        lambda s: TargetEnv(batch_size=4, seed=s),
        TOY,
        tmp_path / "toy",
        logger="",
        tuner={"state": "zhv", "param_ranges": ranges},
    )
    toy.save_checkpoint(tmp_path / "toy" / CHECKPOINT)
    inputs = {"applr": tmp_path / "toy", "vae": vae, "mdnrnn": rnn}
    with pytest.raises(
        CheckpointError, match=r"reads a state of 2 values, the world model here gives 26"
    ):
        evaluate_stage.check(cfg, inputs)
    (tmp_path / "off").mkdir()
    assert evaluate_stage.applr_files(inputs | {"applr": tmp_path / "off"}) is None
