"""The deployable tuner: its choices equal the evaluation policy's on a recorded simulator
episode, step by step; bad inputs and old checkpoints are refused clearly."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from conftest import SMALL_HOUSE, compose_config, run_experiment
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.modules.mdnrnn import MDNRNN, save_mdnrnn
from ptdrl.modules.vae import ConvVAE, save_vae
from ptdrl.params import INFLATION_RADIUS
from ptdrl.policies.learned import CHECKPOINT, CheckpointError, load_q_actor
from ptdrl.stages.ddqn import STAGE_KEYS
from ptdrl.training.ddqn import DDQNConfig, DDQNTrainer
from ptdrl.tuner.decision import HoldAction
from ptdrl.tuner.env import load_world_model, make_tuner_env
from ptdrl.tuner.inference import Tuner, tuner_record


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Random VAE / MDN-RNN checkpoints and a short DDQN run (with a few updates) on them."""
    tmp = tmp_path_factory.mktemp("tuner")
    torch.manual_seed(0)
    save_vae(ConvVAE(latent_dim=8), tmp / "vae.pt")
    save_mdnrnn(MDNRNN(latent_dim=8, action_dim=3, hidden=16, gaussians=2), tmp / "mdnrnn.pt")
    cfg = compose_config(
        "ddqn",
        [
            *SMALL_HOUSE,
            "crowd.num_humans=3",
            "env.compile=false",
            "params=ptdrl4",
            "inputs.vae=x",
            "inputs.mdnrnn=x",
        ],
    )
    occ = load_map(cfg["map"])
    fields = plan_fields(occ, cfg["map"], cfg["robot"]["radius"])
    wm = load_world_model(tmp / "vae.pt", tmp / "mdnrnn.pt")
    section = {k: v for k, v in cfg["ddqn"].items() if k not in STAGE_KEYS}
    algo = dataclasses.replace(
        DDQNConfig.from_mapping(section),
        total_frames=160,
        learning_starts=40,
        batch_size=16,
        compile=False,
        qnet_hidden=(16, 16),
        checkpoint_every=10**9,
    )
    DDQNTrainer(
        lambda seed: make_tuner_env(cfg, wm, 4, seed, occ, fields),
        algo,
        tmp / "ddqn",
        progress=False,
        logger="",
        tuner=tuner_record(cfg, "zhv", False),
    ).train()
    return tmp, cfg, occ, fields, wm


@pytest.mark.parametrize("period", [1, 3])
def test_choices_equal_the_evaluation_policy_step_by_step(run, period):
    """The deployable tuner against the evaluation's policy (at 10 Hz, and holding its choice
    for 3 calls as a run with ``tuner.decision_period=3`` does)."""
    tmp, cfg, occ, fields, wm = run
    ckpt = tmp / "ddqn" / CHECKPOINT
    env = make_tuner_env(cfg, wm, 1, 77, occ, fields)
    actor = HoldAction(load_q_actor(ckpt), period)
    tuner = Tuner.load(vae=tmp / "vae.pt", mdnrnn=tmp / "mdnrnn.pt", ddqn=ckpt)
    tuner.decision_period = period  # (as its record would say)
    s, size = cfg["costmap"]["size_cells"], cfg["env"]["episode"]["observation_size"]
    lo = (size - s) // 2
    td, cmd = env.reset(), None
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for step in range(120 if period == 1 else 45):
            td = actor(td)
            window = td["costmap"][0, 0, lo : lo + s, lo : lo + s]  # what a robot publishes
            choice = tuner.step(window.numpy(), td["velocity"][0].numpy(), cmd)
            assert choice.index == int(td["action"][0]), f"step {step}"
            # the whole recurrence, not only the argmax: the Q-values agree
            want = td["action_value"][0]
            torch.testing.assert_close(torch.tensor(choice.q_values), want, atol=1e-5, rtol=1e-5)
            assert choice.name == ("0", "1", "2", "3")[choice.index]
            td = env.step(td)
            nxt = td["next"]
            if bool(nxt["done"][0]):
                break
            cmd = nxt["cmd_vel"][0].numpy()
            td = env.step_mdp(td)
    assert step > 20  # an episode of some length was compared
    params = tuner.step(window.numpy(), (0.1, 0.0), (0.1, 0.0)).params
    assert set(params) >= {"max_vel_x", "inflation_radius"}


def test_bad_inputs_and_old_checkpoints_are_refused(run, tmp_path):
    tmp, cfg, *_ = run
    ckpt = tmp / "ddqn" / CHECKPOINT
    tuner = Tuner.load(vae=tmp / "vae.pt", mdnrnn=tmp / "mdnrnn.pt", ddqn=ckpt)
    s = cfg["costmap"]["size_cells"]
    with pytest.raises(ValueError, match=rf"costmap must be {s} x {s} cells"):
        tuner.step(torch.zeros(10, 10), (0.0, 0.0))
    with pytest.raises(ValueError, match="OccupancyGrid's -1"):
        tuner.step(torch.full((s, s), 200), (0.0, 0.0))
    with pytest.raises(ValueError, match="velocity must be 2 finite"):
        tuner.step(torch.zeros(s, s), (float("nan"), 0.0))
    tuner.step(torch.zeros(s, s), (0.0, 0.0))
    with pytest.raises(ValueError, match=r"cmd_vel .* is required"):
        tuner.step(torch.zeros(s, s), (0.0, 0.0))
    tuner.reset()
    tuner.step(torch.full((s, s), -1), (0.0, 0.0))  # unknown reads as free
    old = torch.load(ckpt, weights_only=False)
    del old["tuner"]
    torch.save(old, tmp_path / "old.pt")
    with pytest.raises(CheckpointError, match=r"old\.pt: field 'tuner' lacks"):
        Tuner.load(vae=tmp / "vae.pt", mdnrnn=tmp / "mdnrnn.pt", ddqn=tmp_path / "old.pt")


def _other_seed(ckpt, path, **tuner_changes):
    """``ckpt`` with perturbed Q-network weights (another training of the same run, as far as
    an ensemble can tell) and, optionally, a changed ``tuner`` record."""
    state = torch.load(ckpt, weights_only=False)
    gen = torch.Generator().manual_seed(5)
    state["actor"] = {
        k: v + 0.5 * torch.randn(v.shape, generator=gen) if v.is_floating_point() else v
        for k, v in state["actor"].items()
    }
    state["tuner"] = state["tuner"] | tuner_changes
    torch.save(state, path)
    return path


def test_an_ensemble_tuner_acts_on_the_mean_of_its_members_q_values(run, tmp_path):
    """Tuner.load(ensemble=...) against two single tuners fed the same calls: its Q-values are
    their mean and its choice the mean's argmax; the exported step averages the same way; a
    member with other sets is refused, naming its file."""
    from ptdrl.tuner.export import TunerStep, example_inputs

    tmp, cfg, *_ = run
    files = {"vae": tmp / "vae.pt", "mdnrnn": tmp / "mdnrnn.pt"}
    first, second = (
        tmp / "ddqn" / CHECKPOINT,
        _other_seed(tmp / "ddqn" / CHECKPOINT, tmp_path / "b.pt"),
    )
    alone = [Tuner.load(**files, ddqn=p) for p in (first, second)]
    both = Tuner.load(**files, ddqn=first, ensemble=[second])
    s = cfg["costmap"]["size_cells"]
    gen = torch.Generator().manual_seed(3)
    cmd, picks = None, set()
    for _ in range(12):
        grid = (torch.rand(s, s, generator=gen) * 100).round()
        vel = (0.3, 0.1)
        qs = [torch.tensor(t.step(grid, vel, cmd).q_values) for t in alone]
        choice = both.step(grid, vel, cmd)
        mean = (qs[0] + qs[1]) / 2
        torch.testing.assert_close(torch.tensor(choice.q_values), mean, atol=1e-5, rtol=1e-5)
        assert choice.index == int(mean.argmax())
        picks.add(int(qs[0].argmax()) != int(qs[1].argmax()))
        for t in alone:  # (the memory reads the set in force: the ensemble's choice)
            t.last = choice.index
        cmd = (0.3, 0.1)
    assert True in picks  # (the members disagreed at some call: the mean decided)
    inputs = example_inputs(both)
    with torch.no_grad():
        q_each = [TunerStep(t)(*inputs)[0] for t in alone]
        torch.testing.assert_close(TunerStep(both)(*inputs)[0], (q_each[0] + q_each[1]) / 2)
    renamed = {"names": ["a", "b", "c", "d"], "table": both.table.tolist()}
    other = _other_seed(first, tmp_path / "c.pt", param_sets=renamed)
    with pytest.raises(CheckpointError, match=r"c\.pt: field 'tuner' differs .*'param_sets'"):
        Tuner.load(**files, ddqn=first, ensemble=[other])


def test_exported_step_matches_the_tuner_on_a_recorded_episode(run, tmp_path):
    """torch.export and ONNX (onnxruntime) versions of the step, fed their own recurrent outputs,
    give the Q-values of :class:`Tuner` at every step of a simulator episode."""
    from ptdrl.tuner.export import INPUT_NAMES, export

    tmp, cfg, occ, fields, wm = run
    ckpt = tmp / "ddqn" / CHECKPOINT
    tuner = Tuner.load(vae=tmp / "vae.pt", mdnrnn=tmp / "mdnrnn.pt", ddqn=ckpt)
    onnxruntime = _optional("onnxruntime")  # the onnx extra (installed by .ci/run)
    paths = export(tuner, tmp_path, onnx=onnxruntime is not None)
    program = torch.export.load(paths["pt2"]).module()
    session = None
    if onnxruntime is not None:
        session = onnxruntime.InferenceSession(str(paths["onnx"]))
    env = make_tuner_env(cfg, wm, 1, 78, occ, fields)
    actor = load_q_actor(ckpt)
    s, size = cfg["costmap"]["size_cells"], cfg["env"]["episode"]["observation_size"]
    lo = (size - s) // 2
    hidden, latent = wm.hidden, wm.latent_dim
    z, h, c = torch.zeros(1, latent), torch.zeros(1, hidden), torch.zeros(1, hidden)
    cmd, infl, started = torch.zeros(1, 2), torch.zeros(1, 1), torch.zeros(1, 1)
    td = env.reset()
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for _ in range(60):
            td = actor(td)
            window = td["costmap"][0, 0, lo : lo + s, lo : lo + s]
            want = tuner.step(
                window.numpy(), td["velocity"][0].numpy(), cmd[0] if started else None
            )
            x = td["costmap"].float() / 100
            inputs = (x, td["velocity"], cmd, infl, z, h, c, started)
            q, z_next, h_next, c_next = program(*inputs)
            torch.testing.assert_close(q[0], torch.tensor(want.q_values), atol=1e-5, rtol=1e-5)
            if session is not None:
                feed = {n: t.numpy() for n, t in zip(INPUT_NAMES, inputs, strict=True)}
                q_onnx = session.run(None, feed)[0]
                torch.testing.assert_close(torch.from_numpy(q_onnx)[0], q[0], atol=1e-4, rtol=1e-4)
            z, h, c = z_next, h_next, c_next
            infl = tuner.table[want.index, INFLATION_RADIUS].reshape(1, 1)
            td = env.step(td)
            if bool(td["next"]["done"][0]):
                break
            cmd, started = td["next"]["cmd_vel"].clone(), torch.ones(1, 1)
            td = env.step_mdp(td)


@pytest.mark.long  # (~9 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_render_episode_drives_with_the_trained_tuner(run, tmp_path):
    """``render_episode.py policy=tuner run=<folder>``: the deployment path (Tuner on what a robot
    publishes) drives the rendered episode with the run's own sets and writes the GIF."""
    tmp, *_ = run
    folder = tmp_path / "run"
    for stage, name in (("vae", "vae.pt"), ("mdnrnn", "mdnrnn.pt"), ("ddqn", CHECKPOINT)):
        (folder / stage).mkdir(parents=True)
        src = tmp / name if stage != "ddqn" else tmp / "ddqn" / CHECKPOINT
        (folder / stage / name).symlink_to(src)
    gif = tmp_path / "tuner.gif"
    common = [*SMALL_HOUSE, "crowd.num_humans=3", "env.compile=false", "steps=6", "every=1"]
    out = run_experiment(
        "render_episode.py", *common, "policy=tuner", f"run={folder}", f"output={gif}",
        f"hydra.run.dir={tmp_path / 'hydra'}",
    )  # fmt: skip
    assert gif.stat().st_size > 0
    line = next(x for x in out.splitlines() if x.startswith("the tuner chose: "))
    shares = [part.split()[1] for part in line.removeprefix("the tuner chose: ").split(", ")]
    assert shares and set(shares) <= {"0", "1", "2", "3"}  # the run's sets (params=ptdrl4)


def _optional(name: str):
    try:
        return __import__(name)
    except ImportError:
        return None


def test_a_run_trained_with_a_bf16_encoder_loads_and_exports_in_fp32(run, tmp_path):
    """The checkpoint's record says how the encoder ran in training; Tuner.load follows it unless
    told otherwise, and the export (fp32 graph) takes the fp32 tuner, recording the training's."""
    import json

    from ptdrl.tuner.export import TunerStep, export

    tmp = run[0]
    from ptdrl.policies.learned import read_ddqn_checkpoint

    state = read_ddqn_checkpoint(tmp / "ddqn" / CHECKPOINT)
    state["tuner"]["encoder_bf16"] = True  # as on a CPU with native bf16 (encoder_precision auto)
    torch.save(state, tmp_path / "bf16.pt")
    files = {"vae": tmp / "vae.pt", "mdnrnn": tmp / "mdnrnn.pt", "ddqn": tmp_path / "bf16.pt"}
    assert Tuner.load(**files).world_model.encoder_bf16
    with pytest.raises(ValueError, match=r"Tuner.load\(\.\.\., encoder_bf16=False\)"):
        TunerStep(Tuner.load(**files))
    fp32 = Tuner.load(**files, encoder_bf16=False)
    assert not fp32.world_model.encoder_bf16 and fp32.trained_encoder_bf16
    paths = export(fp32, tmp_path / "out", onnx=False)
    assert json.loads(paths["json"].read_text())["encoder_bf16_in_training"] is True
    with pytest.raises(ValueError, match=r"config 'device': 'banana' is not a torch device"):
        Tuner.load(**files, device="banana")


def test_a_q_network_that_does_not_fit_the_world_model_or_the_sets_is_refused(run, tmp_path):
    """Tuner.load checks the Q-network against the world model's state size and the record's
    number of sets (a DDQN file from another run, or a record edited by hand)."""
    tmp, *_ = run
    ckpt = tmp / "ddqn" / CHECKPOINT
    files = {"vae": tmp / "vae.pt", "mdnrnn": tmp / "mdnrnn.pt"}
    state = torch.load(ckpt, weights_only=False)
    names = state["tuner"]["param_sets"]["names"]
    fewer = {**state["tuner"]["param_sets"], "names": names[:-1]}
    torch.save({**state, "tuner": {**state["tuner"], "param_sets": fewer}}, tmp_path / "sets.pt")
    with pytest.raises(
        CheckpointError, match=rf"sets\.pt: field 'shape.num_actions' is {len(names)}"
    ):
        Tuner.load(**files, ddqn=tmp_path / "sets.pt")
    wider = {**state["shape"], "state_dim": state["shape"]["state_dim"] + 1}
    torch.save({**state, "shape": wider}, tmp_path / "state.pt")
    with pytest.raises(CheckpointError, match=r"state\.pt: field 'shape.state_dim'"):
        Tuner.load(**files, ddqn=tmp_path / "state.pt")
