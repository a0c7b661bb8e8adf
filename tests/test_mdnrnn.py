"""MDN-RNN: the GMM NLL against torch.distributions, step == forward, episode-safe windows, and
training that beats persistence on latents with known action-driven dynamics."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import torch
from conftest import compose_config, run_experiment
from tensordict import TensorDict
from torch.distributions import Categorical, MixtureSameFamily, Normal

from ptdrl.collectors.sequences import (
    WindowSampler,
    episode_chunks,
    segment_ids,
    sort_by_episode,
    split_windows,
    window_starts,
)
from ptdrl.collectors.splits import split_episodes
from ptdrl.losses.mdnrnn_loss import MDNRNNLoss, gmm_nll
from ptdrl.modules.mdnrnn import MDNRNN, load_mdnrnn, save_mdnrnn

torch.set_num_threads(1)
REPO = Path(__file__).resolve().parents[1]


def _train_module():
    import ptdrl.training.mdnrnn as module

    return module


# The synthetic dynamics: z relaxes at this rate towards W a, actions are held this many steps.
RATE, HOLD = 0.2, 10


def synthetic_latents(
    latent_dim: int = 8, noise: float = 0.05, n_episodes: int = 24, steps: int = 120
) -> TensorDict:
    """Latents whose dynamics the action drives: ``z_{t+1} = z_t + RATE (W a_t - z_t) + noise ε``
    with ``a_t = [v, ω, inflation_radius]`` random, held for ``HOLD`` steps. Episodes of
    unequal lengths (``steps`` .. ``steps + 40``), rows interleaved as a batched collector
    writes them. The best possible NLL per dim is that of the noise, ``0.5 log(2πe noise²)``."""
    g = torch.Generator().manual_seed(0)
    w = torch.randn(latent_dim, 3, generator=g)
    lengths = steps + torch.randint(0, 41, (n_episodes,), generator=g)
    t_max = int(lengths.max())
    z = torch.randn(n_episodes, latent_dim, generator=g)
    zs, acts = [], []
    for t in range(t_max):
        if t % HOLD == 0:
            u = torch.rand(n_episodes, 3, generator=g)
            a = torch.stack([1.6 * u[:, 0], 2.6 * (u[:, 1] - 0.5), 0.15 + 0.45 * u[:, 2]], -1)
        zs.append(z)
        acts.append(a)
        z = z + RATE * (a @ w.T - z) + noise * torch.randn(n_episodes, latent_dim, generator=g)
    steps_idx = torch.arange(t_max).expand(n_episodes, t_max)
    keep = steps_idx < lengths[:, None]
    td = TensorDict(
        {
            "z": torch.stack(zs, 1),
            "action_feat": torch.stack(acts, 1),
            "episode": (10 + 3 * torch.arange(n_episodes))[:, None].expand(n_episodes, t_max),
            "step": steps_idx,
        },
        batch_size=[n_episodes, t_max],
    )
    return td.transpose(0, 1)[keep.T].contiguous()  # time-major: envs interleaved


# --- GMM NLL ----------------------------------------------------------------------------------


def reference_nll(z, logits, mu, log_sigma):
    mix = MixtureSameFamily(Categorical(logits=logits), Normal(mu, log_sigma.exp()))
    return -mix.log_prob(z)  # [..., L]


def random_mixture(shape, latent_dim, k, dtype, seed=0):
    g = torch.Generator().manual_seed(seed)
    full = (*shape, latent_dim, k)
    logits = 10 * torch.randn(full, generator=g, dtype=dtype)
    mu = 3 * torch.randn(full, generator=g, dtype=dtype)
    log_sigma = torch.empty(full, dtype=dtype).uniform_(-12.0, 3.0, generator=g)
    z = 3 * torch.randn((*shape, latent_dim), generator=g, dtype=dtype)
    # Extremes: tiny sigmas, far targets, a dominant component.
    log_sigma[0, 0] = -12.0
    z[0, 1] = 1e3
    z[1, 0, :2] = -1e3
    logits[1, 1, :, 0] = 60.0
    return z, logits, mu, log_sigma


def test_gmm_nll_equals_mixture_same_family_log_prob():
    z, logits, mu, log_sigma = random_mixture((3, 4), 6, 5, torch.float64)
    ref = reference_nll(z, logits, mu, log_sigma)
    assert torch.isfinite(ref).all()
    per_dim = gmm_nll(z, logits, mu, log_sigma, sum_dims=False)
    assert per_dim.shape == (3, 4, 6)
    torch.testing.assert_close(per_dim, ref, rtol=1e-10, atol=1e-8)
    torch.testing.assert_close(
        gmm_nll(z, logits, mu, log_sigma), ref.sum(-1), rtol=1e-10, atol=1e-8
    )
    # Already log-softmaxed logits (what MDNRNN outputs) give the same value.
    log_pi = torch.log_softmax(logits, -1)
    torch.testing.assert_close(gmm_nll(z, log_pi, mu, log_sigma), ref.sum(-1))


def test_gmm_nll_float32_extremes_are_finite_where_densities_underflow():
    z, logits, mu, log_sigma = random_mixture((3, 4), 6, 5, torch.float32, seed=1)
    mu.requires_grad_(True)
    nll = gmm_nll(z, logits, mu, log_sigma)
    assert torch.isfinite(nll).all()
    nll.sum().backward()
    assert torch.isfinite(mu.grad).all()
    ref64 = reference_nll(z.double(), logits.double(), mu.detach().double(), log_sigma.double())
    torch.testing.assert_close(nll.detach().double(), ref64.sum(-1), rtol=1e-5, atol=1e-2)
    # The naive sum of densities underflows to p = 0 there (NLL = inf): logsumexp is needed.
    dens = (
        torch.softmax(logits, -1)
        * Normal(mu.detach(), log_sigma.exp()).log_prob(z.unsqueeze(-1)).exp()
    )
    assert torch.isinf(-dens.sum(-1).log()).any()


def test_loss_module_masked_mean():
    torch.manual_seed(0)
    model = MDNRNN(latent_dim=4, hidden=16, gaussians=3)
    td = TensorDict(
        {
            "z": torch.randn(3, 5, 4),
            "action_feat": torch.randn(3, 5, 3),
            "z_next": torch.randn(3, 5, 4),
        },
        batch_size=[3, 5],
    )
    pi, mu, log_sigma, _ = model(td["z"], td["action_feat"])
    nll = gmm_nll(td["z_next"], pi, mu, log_sigma)  # [3, 5]
    loss = MDNRNNLoss(model)
    torch.testing.assert_close(loss(td)["loss_nll"], nll.mean())
    mask = torch.rand(3, 5, generator=torch.Generator().manual_seed(1)) < 0.6
    td["mask"] = mask
    out = loss(td)
    torch.testing.assert_close(out["loss_nll"], nll[mask].mean())
    torch.testing.assert_close(out["nll_per_dim"], nll[mask].mean() / 4)
    out["loss_nll"].backward()
    assert all(p.grad is not None for p in model.parameters())


# --- model ------------------------------------------------------------------------------------


@pytest.mark.parametrize("residual", [True, False])
def test_step_repeated_equals_forward(residual):
    torch.manual_seed(0)
    model = MDNRNN(latent_dim=6, action_dim=3, hidden=32, gaussians=5, residual=residual).eval()
    b, t = 4, 9
    z, a = torch.randn(b, t, 6), torch.randn(b, t, 3)
    state0 = (torch.randn(b, 32), torch.randn(b, 32))
    for start in (None, state0):
        pi, mu, log_sigma, (h, c) = model(z, a, start)
        assert pi.shape == mu.shape == log_sigma.shape == (b, t, 6, 5)
        assert h.shape == c.shape == (b, 32)
        torch.testing.assert_close(pi.logsumexp(-1), torch.zeros(b, t, 6), atol=1e-5, rtol=0)
        state = start
        for i in range(t):
            pi_i, mu_i, ls_i, state = model.step(z[:, i], a[:, i], state)
            assert pi_i.shape == (b, 6, 5) and state[0].shape == (b, 32)
            torch.testing.assert_close(pi_i, pi[:, i], atol=1e-5, rtol=1e-5)
            torch.testing.assert_close(mu_i, mu[:, i], atol=1e-5, rtol=1e-5)
            torch.testing.assert_close(ls_i, log_sigma[:, i], atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(state[0], h, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(state[1], c, atol=1e-5, rtol=1e-5)
    assert (log_sigma > model.log_sigma_min).all() and (log_sigma < model.log_sigma_max).all()


def test_checkpoint_round_trip_and_corrupt_file(tmp_path):
    model = MDNRNN(latent_dim=4, hidden=8, gaussians=2)
    save_mdnrnn(model, tmp_path / "m.pt", {"step": 3})
    loaded = load_mdnrnn(tmp_path / "m.pt")
    assert loaded.config() == model.config()
    for p, q in zip(model.parameters(), loaded.parameters(), strict=True):
        assert torch.equal(p, q)
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"bad\.pt"):
        load_mdnrnn(tmp_path / "bad.pt")


# --- sequences --------------------------------------------------------------------------------


def ragged_rows() -> TensorDict:
    """Interleaved rows of episodes of lengths 5..120 (some shorter than a window), one with a
    dropped row; ``row_id`` encodes ``(episode, step)`` to check what a window carries."""
    g = torch.Generator().manual_seed(3)
    lengths = [120, 5, 33, 32, 70, 34, 90, 1]
    episode = torch.cat([torch.full((n,), 7 * i + 2) for i, n in enumerate(lengths)])
    step = torch.cat([torch.arange(n) for n in lengths])
    keep = ~((episode == 2 + 7 * 4) & (step == 40))  # a gap inside the 70-step episode
    episode, step = episode[keep], step[keep]
    perm = torch.randperm(episode.numel(), generator=g)
    episode, step = episode[perm], step[perm]
    return TensorDict(
        {"episode": episode, "step": step, "row_id": 1000 * episode + step},
        batch_size=[episode.numel()],
    )


def brute_force_starts(episode, step, length):
    return [
        i
        for i in range(len(episode) - length + 1)
        if all(episode[i + j] == episode[i] and step[i + j] == step[i] + j for j in range(length))
    ]


def test_window_starts_match_brute_force():
    rows = sort_by_episode(ragged_rows())
    ep, st = rows["episode"], rows["step"]
    assert (torch.diff(ep) >= 0).all()
    for length in (1, 2, 33, 34, 90):
        assert window_starts(ep, st, length).tolist() == brute_force_starts(
            ep.tolist(), st.tolist(), length
        )
    with pytest.raises(ValueError, match="not sorted"):
        segment_ids(ep.flip(0), st.flip(0))
    with pytest.raises(ValueError, match="step 0 twice"):
        segment_ids(torch.tensor([1, 1, 1]), torch.tensor([0, 0, 1]))


def test_sampled_windows_never_mix_episodes_and_cover_every_window():
    rows = ragged_rows()
    sampler = WindowSampler(rows, seq_len=32, batch_size=16, seed=5)
    sorted_rows = sort_by_episode(rows)
    valid = {(int(sorted_rows["episode"][i]), int(sorted_rows["step"][i])) for i in sampler.starts}
    # Windows: 120-step ep 88, 33 -> 1, 34 -> 2, 90 -> 58, 70 with a gap at 40 -> 40 + 29 -> 8.
    assert len(sampler) == len(valid) == 88 + 1 + 2 + 58 + 8
    seen = set()
    for _ in range(400):
        w = sampler.sample()
        assert w.batch_size == (16, 33)
        ep, st = w["episode"], w["step"]
        assert (ep == ep[:, :1]).all(), "a window crosses an episode boundary"
        assert (torch.diff(st, dim=1) == 1).all(), "a window skips or repeats a step"
        assert torch.equal(w["row_id"], 1000 * ep + st)  # the payload travels with its row
        seen |= set(zip(ep[:, 0].tolist(), st[:, 0].tolist(), strict=True))
    assert seen <= valid
    assert seen == valid  # 6400 draws, ~1280 per segment: every window comes up
    # Seeded: the same seed gives the same batches.
    again = WindowSampler(rows, seq_len=32, batch_size=16, seed=5)
    first = WindowSampler(rows, seq_len=32, batch_size=16, seed=5).sample()
    assert torch.equal(again.sample()["row_id"], first["row_id"])


def test_episode_chunks_hold_every_transition_once():
    rows = ragged_rows()
    rows["z"] = rows["row_id"][:, None].float()
    rows["action_feat"] = torch.zeros(rows.shape[0], 3)
    tr = split_windows(episode_chunks(rows, seq_len=32))
    z, z_next, mask = tr["z"][..., 0], tr["z_next"][..., 0], tr["mask"]
    got = sorted(zip(z[mask].long().tolist(), z_next[mask].long().tolist(), strict=True))
    ids = set(rows["row_id"].tolist())
    expected = sorted((i, i + 1) for i in ids if i + 1 in ids)
    assert got == expected


# --- training ---------------------------------------------------------------------------------


def test_training_beats_persistence_on_action_driven_latents(tmp_path):
    train = _train_module()
    noise, latent_dim = 0.05, 8
    latents = synthetic_latents(latent_dim=latent_dim, noise=noise)
    overrides = [
        "mdnrnn.latent_dim=8",
        "mdnrnn.hidden=64",
        "train.max_steps=300",
        "train.eval_every=50",
        "device=cpu",
    ]
    inputs = ["inputs.collect=unused", "inputs.vae=unused"]
    cfg = compose_config("mdnrnn", [*inputs, *(f"mdnrnn.{o}" for o in overrides)])["mdnrnn"]
    res = train.train_mdnrnn(cfg, latents, tmp_path, progress=False)
    floor = 0.5 * math.log(2 * math.pi * math.e * noise**2)  # NLL of the true dynamics' noise
    mdn, pers = res["test_nll_mdnrnn"], res["test_nll_persistence"]
    assert mdn < pers - 0.4, (mdn, pers)
    assert mdn > floor - 0.1, (mdn, floor)  # cannot beat the true conditional density
    per_dim = zip(res["test_nll_mdnrnn_per_dim"], res["test_nll_persistence_per_dim"], strict=True)
    assert all(a < b for a, b in per_dim)
    # Persistence sigma^2 is closed form on the training split: check it independently.
    split_train = latents[torch.isin(latents["episode"], _train_episodes(res, latents, cfg))]
    tr = split_windows(episode_chunks(split_train, 32))
    var = (tr["z_next"] - tr["z"])[tr["mask"]].square().mean(0)
    torch.testing.assert_close(torch.tensor(res["persistence_var"]), var, rtol=1e-4, atol=0)
    with (tmp_path / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["train_nll"]) < float(rows[0]["train_nll"]) - 0.3  # the loss falls
    assert float(rows[-1]["best_val_nll"]) < float(rows[0]["val_nll"])
    for name in ("mdnrnn.pt", "loss_curve.png", "results.json"):
        assert (tmp_path / name).is_file()
    assert not list(tmp_path.glob("*.tmp"))
    assert json.loads((tmp_path / "results.json").read_text())["test_nll_mdnrnn"] == mdn
    assert load_mdnrnn(tmp_path / "mdnrnn.pt").hidden == 64


def _train_episodes(res, latents, cfg):
    tc = cfg["train"]
    split = split_episodes(latents["episode"], tc["val_fraction"], tc["test_fraction"], cfg["seed"])
    assert res["episodes"] == {k: int(v.numel()) for k, v in split.items()}
    assert not set(split["train"].tolist()) & set(split["test"].tolist())
    return split["train"]


class MeanPoolVAE(torch.nn.Module):
    """A stand-in VAE: ``mu`` ``[B, 4]`` = the means of the four 32 x 32 quadrants."""

    def encode(self, x):
        mu = torch.nn.functional.avg_pool2d(x, 32).flatten(1)  # [B, 4]
        return mu, torch.zeros_like(mu)


def test_encode_latents_scales_costmaps_and_orders_action_features():
    train = _train_module()
    n = 10
    costmap = torch.zeros(n, 1, 64, 64, dtype=torch.uint8)
    costmap[:, :, :32, :32] = torch.arange(n, dtype=torch.uint8)[:, None, None, None] * 10
    rows = TensorDict(
        {
            "costmap": costmap,
            "cmd_vel": torch.randn(n, 2),
            "inflation_radius": torch.rand(n, 1),
            "velocity": torch.randn(n, 2),
            "episode": torch.zeros(n, dtype=torch.long),
            "step": torch.arange(n),
        },
        batch_size=[n],
    )
    lat = train.encode_latents(rows, MeanPoolVAE(), ["cmd_vel", "inflation_radius"], batch=3)
    torch.testing.assert_close(lat["z"][:, 0], torch.arange(n) / 10.0)  # 0-100 -> 0-1
    torch.testing.assert_close(
        lat["action_feat"], torch.cat([rows["cmd_vel"], rows["inflation_radius"]], -1)
    )
    with pytest.raises(KeyError, match="'odom'"):
        train.encode_latents(rows, MeanPoolVAE(), ["odom"])


def _stage_main_on_cached_latents(tmp: Path) -> tuple[Path, str]:
    """``experiments/mdnrnn.py`` in a run folder that holds latents.pt: (the folder, stdout)."""
    train = _train_module()
    run = tmp / "run"
    run.mkdir()
    train.save_latents(synthetic_latents(n_episodes=6, steps=40, latent_dim=4), run / "latents.pt")
    stdout = run_experiment(
        "mdnrnn.py",
        f"hydra.run.dir={run}",
        "mdnrnn.mdnrnn.latent_dim=null",
        "mdnrnn.mdnrnn.hidden=16",
        "mdnrnn.train.max_steps=20",
        "mdnrnn.train.eval_every=10",
        "mdnrnn.device=cpu",
        "mdnrnn.num_threads=1",
        "progress=false",
    )
    return run, stdout


@pytest.mark.slow
@pytest.mark.background(run=_stage_main_on_cached_latents)
def test_stage_main_trains_from_the_run_folders_cached_latents(background):
    run, stdout = background
    assert "persistence" in stdout and (run / "mdnrnn.pt").is_file()
    assert len(json.loads((run / "results.json").read_text())["test_nll_mdnrnn_per_dim"]) == 4


class _Killed(Exception):
    """Stands for a kill of the stage's process."""


def test_a_killed_run_goes_on_after_its_last_round_to_the_uninterrupted_result(
    tmp_path, monkeypatch
):
    """Killed in the third validation pass (after round 2 was saved), run again in the same
    folder: the same best checkpoint, rows of metrics.csv (but their times) and results as a
    run never killed; the saved run is gone once the outputs are written."""
    from ptdrl.training.loop import RESUME

    train = _train_module()
    latents = synthetic_latents(latent_dim=4, n_episodes=12, steps=80)
    overrides = [
        "mdnrnn.latent_dim=4",
        "mdnrnn.hidden=16",
        "train.max_steps=120",
        "train.eval_every=30",
        "train.patience=10",
        "device=cpu",
    ]
    inputs = ["inputs.collect=unused", "inputs.vae=unused"]
    cfg = compose_config("mdnrnn", [*inputs, *(f"mdnrnn.{o}" for o in overrides)])["mdnrnn"]
    whole = train.train_mdnrnn(cfg, latents, tmp_path / "whole", progress=False)
    real, calls = train.evaluate_nll, []

    def dies_in_round_3(model, windows):
        calls.append(1)
        if len(calls) == 3:
            raise _Killed
        return real(model, windows)

    monkeypatch.setattr(train, "evaluate_nll", dies_in_round_3)
    with pytest.raises(_Killed):
        train.train_mdnrnn(cfg, latents, tmp_path / "killed", progress=False)
    assert (tmp_path / "killed" / RESUME).is_file()
    monkeypatch.setattr(train, "evaluate_nll", real)
    resumed = train.train_mdnrnn(cfg, latents, tmp_path / "killed", progress=False)
    assert not (tmp_path / "killed" / RESUME).exists()
    a = torch.load(tmp_path / "whole" / "mdnrnn.pt", weights_only=False)["state_dict"]
    b = torch.load(tmp_path / "killed" / "mdnrnn.pt", weights_only=False)["state_dict"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    rows = []
    for run in ("whole", "killed"):
        with (tmp_path / run / "metrics.csv").open() as f:
            rows.append(
                [{k: v for k, v in r.items() if k != "elapsed_s"} for r in csv.DictReader(f)]
            )
    assert rows[0] == rows[1] and len(rows[0]) == 4
    assert {k: v for k, v in whole.items() if k != "checkpoint"} == {
        k: v for k, v in resumed.items() if k != "checkpoint"
    }
