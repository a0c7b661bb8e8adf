"""Dataset collection: random switching policy, memmap rows, resuming a killed collection."""

from __future__ import annotations

import pytest
import torch
from conftest import compose_config

from ptdrl.collectors.dataset import collect_dataset, load_dataset, read_meta
from ptdrl.collectors.random_switch import RandomSwitchPolicy
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.build import load_map, plan_fields, planning_clearance
from ptdrl.envs.world.robot import RobotConfig


def test_random_switch_holds_each_set_for_1_to_20_steps():
    policy = RandomSwitchPolicy(num_sets=8, batch_size=4, min_hold=1, max_hold=20, seed=0)
    from tensordict import TensorDict

    actions = torch.stack(
        [policy(TensorDict({}, batch_size=[4]))["action"].clone() for _ in range(2000)]
    )
    assert set(actions.unique().tolist()) == set(range(8))
    runs = []
    for b in range(4):
        a = actions[:, b]
        change = torch.nonzero(a[1:] != a[:-1]).squeeze(-1) + 1
        bounds = torch.cat([torch.tensor([0]), change, torch.tensor([len(a)])])
        runs += (bounds[1:] - bounds[:-1])[1:-1].tolist()  # complete runs only
    # A new draw may repeat the same set, so runs can be longer than 20, never shorter than 1.
    assert min(runs) >= 1 and 6 < sum(runs) / len(runs) < 16


class Interrupt(Exception):
    pass


@pytest.fixture(scope="module")
def small():
    cfg = compose_config("nav", ["crowd.num_humans=4"])
    m = load_map(cfg["map"])
    return (
        cfg,
        m,
        plan_fields(m, cfg["map"], planning_clearance(cfg["map"], RobotConfig(**cfg["robot"]))),
    )


def test_collection_resumes_after_a_kill(tmp_path, small):
    cfg, m, f = small
    calls = {"n": 0}

    def make_env(seed):
        return make_nav_env(cfg, batch_size=4, seed=seed, occ_map=m, fields=f)

    def dying_policy(env, seed):
        inner = RandomSwitchPolicy(len(env.param_sets), 4, seed=seed)

        def act(td):
            calls["n"] += 1
            if calls["n"] > 70:  # die in the 3rd batch
                raise Interrupt
            return inner(td)

        return act

    with pytest.raises(Interrupt):
        collect_dataset(
            make_env, dying_policy, tmp_path, total_frames=400, frames_per_batch=100, progress=False
        )
    meta = read_meta(tmp_path)
    assert meta["rows"] == 200
    first = load_dataset(tmp_path)
    first_ep = first["episode"].clone()
    data = collect_dataset(
        make_env,
        lambda env, s: RandomSwitchPolicy(len(env.param_sets), 4, seed=s),
        tmp_path,
        total_frames=400,
        frames_per_batch=100,
        progress=False,
    )
    assert data.shape[0] == 400 and read_meta(tmp_path)["rows"] == 400
    assert torch.equal(data["episode"][:200], first_ep)  # the first part is kept as it was
    assert int(data["episode"][200:].min()) > int(first_ep.max())  # resumed episodes are new
    # Rows are consistent: steps count up within an episode, cost-maps on the 0..100 scale.
    for ep in data["episode"].unique()[:5]:
        steps = data["step"][data["episode"] == ep]
        assert torch.equal(steps, torch.arange(int(steps[0]), int(steps[0]) + len(steps)))
    assert int(data["costmap"].max()) <= 100
    with pytest.raises(ValueError, match="holds a collection of 400 frames"):
        collect_dataset(make_env, dying_policy, tmp_path, total_frames=999, frames_per_batch=100)
