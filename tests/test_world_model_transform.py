"""The world-model transform: state = [z, h, v], memory reset only where episodes restart."""

from __future__ import annotations

import pytest
import torch
from conftest import compose_config
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from ptdrl.envs.factory import make_nav_env
from ptdrl.modules.mdnrnn import MDNRNN, action_features
from ptdrl.modules.vae import ConvVAE
from ptdrl.modules.world_model import WorldModelTransform


@pytest.fixture(scope="module")
def env_parts(hospital):
    return (compose_config("nav", ["crowd.num_humans=6"]), *hospital)


def make(env_parts, batch, compile_encoder=False, encoder_bf16=False, state="zhv"):
    cfg, m, f = env_parts
    torch.manual_seed(0)
    vae, rnn = ConvVAE(latent_dim=32), MDNRNN(latent_dim=32, action_dim=3, hidden=256, gaussians=5)
    base = make_nav_env(cfg, batch_size=batch, seed=1, occ_map=m, fields=f)
    wm = WorldModelTransform(vae, rnn, 32, 256, compile_encoder, encoder_bf16, state)
    return TransformedEnv(base, wm), vae, rnn


@pytest.mark.parametrize("batch", [1, 4])
def test_transformed_env_specs(env_parts, batch):
    env, _, _ = make(env_parts, batch)
    check_env_specs(env, seed=0)
    assert env.observation_spec["state"].shape == (batch, 290)


@pytest.mark.parametrize(("state", "dim"), [("zv", 34), ("oracle", 7), ("scan", 362)])
def test_diagnosis_states(env_parts, state, dim):
    """``zv``: [z, v]; ``scan``: [the 360 lidar ranges, v]; ``oracle``: [context one-hot, v,
    human_gap], where human_gap is the gap from the robot's body to the nearest person's, capped
    at the lidar range (brute force)."""
    env, _, _ = make(env_parts, 3, state=state)
    check_env_specs(env, seed=0)
    assert env.observation_spec["state"].shape == (3, dim)
    td = env.reset()
    nav = env.base_env
    for _ in range(3):
        td = env.step_mdp(env.rand_step(td.clone()))
        v = td["velocity"]
        if state == "zv":
            assert torch.equal(td["state"], torch.cat([td["z"], v], -1))
            continue
        if state == "scan":  # the base env's own scan of this step
            assert torch.equal(td["state"], torch.cat([nav.world.ranges, v], -1))
            continue
        w, max_range = nav.world, nav.world.lidar_cfg.max_range
        for b in range(3):
            gaps = [
                float((w.crowd.pos[b, i] - w.robot.pos[b]).norm())
                - float(w.crowd.radius[b, i])
                - w.robot_cfg.radius
                for i in range(w.crowd.pos.shape[1])
            ]
            want = min(max(min(gaps), 0.0), max_range)
            assert float(td["human_gap"][b, 0]) == pytest.approx(want, abs=1e-5)
            onehot = [0.0] * 4
            onehot[int(td["context"][b])] = 1.0
            expected = torch.tensor([*onehot, *v[b].tolist(), want])
            torch.testing.assert_close(td["state"][b], expected, atol=1e-5, rtol=0)


@pytest.mark.parametrize("state", ["zv", "oracle", "scan"])
def test_networks_a_state_does_not_read_are_not_run(env_parts, state):
    """``oracle`` and ``scan`` never encode a cost-map and no state but ``zhv`` steps the
    MDN-RNN: either call raises here, and the keys they would fill stay zero."""
    env, vae, rnn = make(env_parts, 3, state=state)

    def boom(*args, **kwargs):
        raise AssertionError("a network the state does not read was run")

    rnn.step = boom
    if state != "zv":
        vae.encode = boom
        env.transform._step_encoder = boom
    td = env.reset()
    for _ in range(4):  # (rand_step also resets envs whose episodes end)
        td = env.step_mdp(env.rand_step(td.clone()))
        assert not td["h"].any() and not td["c"].any()
        assert td["z"].any() == (state == "zv")


@pytest.mark.parametrize("compile_encoder", [False, True])
def test_state_is_z_h_v_and_h_follows_the_mdnrnn(env_parts, compile_encoder):
    env, vae, rnn = make(env_parts, 3, compile_encoder)
    td = env.reset()
    assert torch.all(td["h"] == 0) and torch.all(td["c"] == 0)
    for _ in range(4):
        prev = td
        td = env.rand_step(td.clone())
        nxt = td["next"]
        assert nxt["costmap"].dtype == torch.uint8  # ROS's 0-100; the VAE reads it / 100
        with torch.no_grad():
            z_ref = vae.encode(nxt["costmap"].float() / 100)[0]
            a = action_features(nxt["cmd_vel"], nxt["inflation_radius"])
            _, _, _, (h_ref, c_ref) = rnn.step(prev["z"], a, (prev["h"], prev["c"]))
        assert torch.allclose(nxt["z"], z_ref, atol=1e-5)
        assert torch.allclose(nxt["h"], h_ref, atol=1e-5) and torch.allclose(
            nxt["c"], c_ref, atol=1e-5
        )
        assert torch.equal(nxt["state"], torch.cat([nxt["z"], nxt["h"], nxt["velocity"]], -1))
        td = env.step_mdp(td)
    assert float(td["h"].abs().sum()) > 0


@pytest.mark.parametrize("compile_encoder", [False, True])
def test_bf16_encoder_stays_close_to_fp32(env_parts, compile_encoder):
    """``encoder_bf16``: z from bf16 convolutions is within bf16's rounding of the fp32 encoding
    (and not equal to it: the autocast is in force), on reset and on steps."""
    env, vae, _ = make(env_parts, 4, compile_encoder, encoder_bf16=True)
    td = env.reset()
    for k in range(3):
        obs = td if k == 0 else td["next"]
        with torch.no_grad():
            z_ref = vae.encode(obs["costmap"].float() / 100)[0]
        assert obs["z"].dtype == torch.float32
        err = (obs["z"] - z_ref).abs().max()
        assert 0 < err < 0.02 * z_ref.abs().max()
        td = env.rand_step(td.clone() if k == 0 else env.step_mdp(td))


def test_partial_reset_zeroes_memory_only_where_reset(env_parts):
    env, vae, _ = make(env_parts, 4)
    td = env.reset()
    for _ in range(3):
        td = env.step_mdp(env.rand_step(td))
    mask = torch.tensor([False, True, False, True])[:, None]
    before = td.clone()
    after = env.reset(td.clone().set("_reset", mask))
    keep = ~mask[:, 0]
    assert torch.equal(after["h"][keep], before["h"][keep]) and torch.equal(
        after["c"][keep], before["c"][keep]
    )
    assert torch.all(after["h"][~keep] == 0) and torch.all(after["c"][~keep] == 0)
    assert torch.equal(after["state"][:, 32:288], after["h"])
    # z: the envs not reset keep theirs; the new episodes' z encodes their new cost-map.
    assert torch.equal(after["z"][keep], before["z"][keep])
    with torch.no_grad():
        z_new = vae.encode(after["costmap"][~keep].float() / 100)[0]
    assert torch.allclose(after["z"][~keep], z_new, atol=1e-5)
    assert not torch.allclose(after["z"][~keep], before["z"][~keep], atol=1e-3)
    assert torch.equal(after["state"][:, :32], after["z"])
