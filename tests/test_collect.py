"""Dataset collection: random switching policy, memmap rows, resuming a killed collection."""

from __future__ import annotations

import itertools

import pytest
import torch
from conftest import compose_config
from tensordict import TensorDict

from ptdrl.collectors import dataset as dataset_module
from ptdrl.collectors.dataset import collect_dataset, load_dataset, read_meta, rollout_file
from ptdrl.envs.factory import make_nav_env
from ptdrl.policies.random_switch import RandomSwitchPolicy


def _actions(policy: RandomSwitchPolicy, batch: int, steps: int) -> torch.Tensor:
    td = TensorDict({}, batch_size=[batch])
    return torch.stack([policy(td)["action"].clone() for _ in range(steps)])  # [steps, batch]


def _complete_runs(actions: torch.Tensor) -> list[int]:
    """Lengths of the runs of equal consecutive actions per env, without each env's first and
    last run (cut by the start and the end of the record)."""
    runs = []
    for a in actions.T.tolist():
        bounds = [0] + [t for t in range(1, len(a)) if a[t] != a[t - 1]] + [len(a)]
        runs += [hi - lo for lo, hi in itertools.pairwise(bounds[1:-1])]
    return runs


@pytest.mark.parametrize(("min_hold", "max_hold"), [(1, 20), (3, 7)])
def test_random_switch_holds_each_draw_for_min_to_max_hold_steps(min_hold, max_hold):
    # So many sets that a new draw (practically) never repeats the set in force: each run of
    # equal actions is one hold, whose length must be U{min_hold..max_hold}.
    policy = RandomSwitchPolicy(10**12, 4, min_hold=min_hold, max_hold=max_hold, seed=0)
    runs = _complete_runs(_actions(policy, 4, 3000))
    assert min(runs) >= min_hold and max(runs) <= max_hold, (min(runs), max(runs))
    lengths = range(min_hold, max_hold + 1)
    counts = [runs.count(k) for k in lengths]
    assert sum(counts) == len(runs) > 50 * len(lengths)
    # Roughly uniform: Pearson's chi-square against U{min..max}, by hand (a seeded draw, so
    # deterministic; the 0.1 % critical value of chi2 with 19 dof is 43.8, with 4 dof 18.5).
    expected = len(runs) / len(lengths)
    chi2 = sum((c - expected) ** 2 / expected for c in counts)
    assert chi2 < {20: 43.8, 5: 18.5}[len(lengths)], (chi2, counts)


def test_random_switch_draws_the_sets_uniformly():
    policy = RandomSwitchPolicy(num_sets=8, batch_size=4, min_hold=1, max_hold=20, seed=0)
    actions = _actions(policy, 4, 8000)
    # Steps per set: ~3,050 holds of U{1..20} steps, each given a uniform set, so each set's
    # count has mean 4,000 and standard deviation sqrt(3050 (E[h^2] / 8 - (E[h] / 8)^2)) ~ 220
    # (E[h] = 10.5, E[h^2] = 143.5): 25 % of the mean is 4.5 standard deviations.
    counts = torch.bincount(actions.reshape(-1), minlength=8).tolist()
    assert len(counts) == 8
    expected = actions.numel() / 8
    assert max(abs(c - expected) for c in counts) < 0.25 * expected, counts
    # A new draw may repeat the set in force (probability 1/8): runs of equal actions are then
    # longer than 20 steps, with mean E[hold] / (1 - 1/8) = 12 steps.
    runs = _complete_runs(actions)
    assert max(runs) > 20 and 10.5 < sum(runs) / len(runs) < 13.5


class Interrupt(Exception):
    pass


@pytest.fixture(scope="module")
def small(hospital):
    return (compose_config("nav", ["crowd.num_humans=4"]), *hospital)


class DyingSwitchPolicy(RandomSwitchPolicy):
    """Random switching that dies (as a SIGKILL would) at its call ``die_at``."""

    def __init__(self, *args, die_at: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.calls, self.die_at = 0, die_at

    def forward(self, td):
        self.calls += 1
        if self.calls == self.die_at:
            raise Interrupt
        return super().forward(td)


def _collect(tmp, cfg, m, f, die_at: int = 0, identity: str | None = None):
    """400 rows (4 envs, batches of 25 steps, episodes cut at 30 steps) into ``tmp``."""
    cfg = dict(cfg, env=dict(cfg["env"], episode=dict(cfg["env"]["episode"], max_steps=30)))

    def make_env(seed):
        return make_nav_env(cfg, batch_size=4, seed=seed, occ_map=m, fields=f)

    def make_policy(env, seed):
        return DyingSwitchPolicy(len(env.param_sets), 4, seed=seed, die_at=die_at)

    return collect_dataset(
        make_env,
        make_policy,
        tmp,
        total_frames=400,
        frames_per_batch=100,
        progress=False,
        identity=identity,
    )


def test_a_folder_holding_another_configs_rows_is_refused_finished_or_not(tmp_path, small):
    cfg, m, f = small
    with pytest.raises(Interrupt):
        _collect(tmp_path / "part", cfg, m, f, die_at=70, identity="seed0")
    with pytest.raises(ValueError, match=r"another config \(key seed0; this run's is seed1"):
        _collect(tmp_path / "part", cfg, m, f, identity="seed1")
    whole = _collect(tmp_path / "part", cfg, m, f, identity="seed0")  # its own: resumed
    assert whole.shape[0] == 400 and read_meta(tmp_path / "part")["identity"] == "seed0"
    with pytest.raises(ValueError, match="another config"):
        _collect(tmp_path / "part", cfg, m, f, identity="seed1")


def test_a_killed_collection_resumes_to_the_rows_of_an_uninterrupted_one(tmp_path, small):
    cfg, m, f = small
    whole = _collect(tmp_path / "whole", cfg, m, f)
    with pytest.raises(Interrupt):
        _collect(tmp_path / "killed", cfg, m, f, die_at=70)  # in the 3rd batch of 25 steps
    assert read_meta(tmp_path / "killed")["rows"] == 200
    resumed = _collect(tmp_path / "killed", cfg, m, f)
    assert read_meta(tmp_path / "killed")["rows"] == 400
    assert not list((tmp_path / "killed").glob("rollout-*.pt"))  # a finished one drops them
    for key in whole.keys(True, True):
        assert torch.equal(whole.get(key), resumed.get(key)), key
    assert int(whole["done"].sum()) >= 8  # episodes ended (and restarted) along the way


def test_a_kill_between_the_saved_rollout_and_meta_resumes_exactly(tmp_path, small, monkeypatch):
    """Killed after the rollout of 300 rows is saved but before meta.json says 300: meta still
    says 200, the rollout after 200 rows is still there, and the resumed rows are the
    uninterrupted run's (an older single rollout file would have been the 300 rows' one)."""
    cfg, m, f = small
    whole = _collect(tmp_path / "whole", cfg, m, f)
    real, writes = dataset_module.atomic_write_json, []

    def dies_at_third_meta(path, data, **kw):
        writes.append(data["rows"])
        if len(writes) == 3:
            raise Interrupt
        real(path, data, **kw)

    monkeypatch.setattr(dataset_module, "atomic_write_json", dies_at_third_meta)
    with pytest.raises(Interrupt):
        _collect(tmp_path / "killed", cfg, m, f)
    monkeypatch.setattr(dataset_module, "atomic_write_json", real)
    killed = tmp_path / "killed"
    assert read_meta(killed)["rows"] == 200 and rollout_file(killed, 300).is_file()
    assert rollout_file(killed, 200).is_file()
    resumed = _collect(killed, cfg, m, f)
    for key in whole.keys(True, True):
        assert torch.equal(whole.get(key), resumed.get(key)), key


def test_without_a_usable_rollout_a_collection_resumes_with_new_episodes(tmp_path, small):
    """A truncated saved rollout is not loaded (a missing one, as an older collection left it,
    takes the same path)."""
    cfg, m, f = small
    with pytest.raises(Interrupt):
        _collect(tmp_path, cfg, m, f, die_at=70)
    first_ep = load_dataset(tmp_path)["episode"].clone()
    rollout = rollout_file(tmp_path, 200)
    rollout.write_bytes(rollout.read_bytes()[:1000])
    data = _collect(tmp_path, cfg, m, f)
    assert data.shape[0] == 400 and read_meta(tmp_path)["rows"] == 400
    assert torch.equal(data["episode"][:200], first_ep)  # the first part is kept as it was
    assert int(data["episode"][200:].min()) > int(first_ep.max())  # resumed episodes are new
    # Rows are consistent: steps count up within an episode, cost-maps on the 0..100 scale.
    for ep in data["episode"].unique()[:5]:
        steps = data["step"][data["episode"] == ep]
        assert torch.equal(steps, torch.arange(int(steps[0]), int(steps[0]) + len(steps)))
    assert int(data["costmap"].max()) <= 100
