"""Several methods in one batch (issue 21, item 4): a replicated world steps each copy as a world
of its own would (the reference: separate worlds of one copy's size), and an evaluation that
batches its methods gives the records, traces and GIF frames of one rollout per method."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import SMALL_HOUSE, compose_config
from tensordict import TensorDict

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.world.replicas import draw_replicated, tile
from ptdrl.evaluation.batched import CopiesPolicy, split_copies
from ptdrl.evaluation.protocol import MethodSpec, RolloutCache, run_evaluation
from ptdrl.policies.context import APPLD_SETS
from ptdrl.policies.fixed import FixedSetPolicy

NOISY = [
    *SMALL_HOUSE,
    "params=all",
    "crowd.num_humans=4",
    "crowd.noise_std=0.3",  # (a large random force: copies that drew other numbers part at once)
    "lidar.noise_std=0.05",
]


def test_draw_replicated_tiles_one_copys_draw():
    g = torch.Generator().manual_seed(3)
    x = draw_replicated(lambda shape: torch.randn(shape, generator=g), (6, 2), 3)
    ref = torch.randn((2, 2), generator=torch.Generator().manual_seed(3))
    assert torch.equal(x, torch.cat([ref, ref, ref]))
    assert torch.equal(tile(torch.arange(2), 2), torch.tensor([0, 1, 0, 1]))
    with pytest.raises(ValueError, match="divide the batch size"):
        draw_replicated(lambda shape: torch.zeros(shape), (5, 2), 3)


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=pytest.mark.long)])
def test_each_copy_of_a_replicated_env_steps_as_an_env_of_its_own(compiled):
    """A NavEnv of 3 copies of 4 envs (noisy crowd and lidar), each copy under its own random
    switching, against 3 NavEnvs of 4 envs with the same seed: robots, crowds and scans are equal
    bit for bit after 60 steps, and the copies differ from each other."""
    from ptdrl.policies.random_switch import RandomSwitchPolicy

    cfg = compose_config("nav", [*NOISY, f"env.compile={str(compiled).lower()}"])
    e, copies, steps = 4, 3, 60

    def policies():
        return [RandomSwitchPolicy(8, e, 1, 4, seed=k) for k in range(copies)]

    big = make_nav_env(cfg, batch_size=e * copies, seed=9, replicas=copies)
    own = policies()
    td = big.reset()
    for _ in range(steps):
        td["action"] = torch.cat([p(td[k * e : (k + 1) * e])["action"] for k, p in enumerate(own)])
        td = big.step(td)["next"]
    world = big.world
    for k, policy in enumerate(policies()):
        alone = make_nav_env(cfg, batch_size=e, seed=9)
        td = alone.reset()
        for _ in range(steps):
            td = alone.step(policy(td))["next"]
        rows = slice(k * e, (k + 1) * e)
        assert torch.equal(world.robot.pos[rows], alone.world.robot.pos), k
        assert torch.equal(world.crowd.pos[rows], alone.world.crowd.pos), k
        assert torch.equal(world.ranges[rows], alone.world.ranges), k
    assert not torch.equal(world.robot.pos[:e], world.robot.pos[e : 2 * e])


def test_a_replicated_world_refuses_what_would_break_its_copies():
    cfg = compose_config("nav", NOISY)
    with pytest.raises(ValueError, match="divide the batch size"):
        make_nav_env(cfg, batch_size=5, seed=1, replicas=2)
    env = make_nav_env(cfg, batch_size=4, seed=1, replicas=2)
    env.reset()
    part = TensorDict({"_reset": torch.tensor([True, False, False, False])[:, None]}, [4])
    with pytest.raises(ValueError, match="resets all its 4 envs at once"):
        env.reset(part)
    with pytest.raises(ValueError, match="replicated World"):
        env.world.new_goals(torch.ones(4, dtype=torch.bool))
    with pytest.raises(ValueError, match="2 copies of 3"):
        CopiesPolicy([FixedSetPolicy(0)] * 2, [None, None], 3)(env.reset())


def test_split_copies_gives_each_method_its_rows_and_its_own_trace_length():
    """By hand: 2 copies of 2 envs; copy 0's longest episode is 3 steps, copy 1's 1 step."""
    records = [
        {"method": "2 methods", "episode": i, "steps": s} for i, s in enumerate([2, 3, 1, 1])
    ]
    extra = {
        "robot_pos": torch.arange(8.0).reshape(4, 2),
        "goal": torch.arange(4),
        "humans": torch.zeros(4, 1, 2),
        "trace_pos": torch.arange(24.0).reshape(3, 4, 2),
        "trace_active": torch.ones(3, 4, dtype=torch.bool),
    }
    (r0, x0), (r1, x1) = split_copies(records, extra, ["a", "b"], 2)
    assert r0 == [
        {"method": "a", "episode": 0, "steps": 2},
        {"method": "a", "episode": 1, "steps": 3},
    ]
    assert [r["method"] for r in r1] == ["b", "b"] and [r["episode"] for r in r1] == [0, 1]
    assert torch.equal(x1["goal"], torch.tensor([2, 3]))
    assert torch.equal(x1["robot_pos"], torch.tensor([[4.0, 5.0], [6.0, 7.0]]))
    assert x0["trace_pos"].shape == (3, 2, 2) and x1["trace_pos"].shape == (1, 2, 2)
    assert torch.equal(x1["trace_pos"][0], torch.tensor([[4.0, 5.0], [6.0, 7.0]]))
    assert records[0]["method"] == "2 methods"  # (the input is left as it was)


def _methods(files):
    ctx = {k: str(v) for k, v in APPLD_SETS.items()}
    sets = tuple(str(i) for i in range(8))
    return [
        MethodSpec("Default", "fixed", set_name="default"),
        MethodSpec("APPLD", "appld", context_sets=ctx),
        MethodSpec("PTDRL", "ptdrl", sets=sets, **files),
        MethodSpec("oracle", "appld_oracle", context_sets=ctx),
        MethodSpec("Random", "random", sets=("0", "7"), min_hold=1, max_hold=3),
    ]


@pytest.mark.long  # (~8 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_methods_in_one_batch_give_the_records_of_their_own_rollouts(tmp_path, monkeypatch):
    """run_evaluation with ``batched``: every kind of method (a PTDRL policy with its world model,
    APPLD with its classifier, ...) in one rollout of 5 copies gives exactly the records and
    traces of one rollout per method, and the GIF of the PTDRL copy has the frames of the
    PTDRL rollout's own GIF."""
    from test_evaluation import _policy_checkpoints

    from ptdrl.evaluation import episode_gif
    from ptdrl.evaluation.episode_gif import EpisodeGif
    from ptdrl.modules.context_classifier import ContextClassifier

    saved = {}
    monkeypatch.setattr(
        episode_gif, "save_episode", lambda frames, path, fps: saved.setdefault(path, frames)
    )
    torch.manual_seed(0)  # (the untrained networks: the same whatever ran before)
    files = {k: str(v) for k, v in _policy_checkpoints(tmp_path).items()}
    cfg = compose_config("evaluate", [*NOISY, "env.episode.max_steps=40"])
    model = ContextClassifier(num_beams=cfg["lidar"]["num_beams"], hidden=(8,), max_range=3.5)
    methods = _methods(files)
    runs, gifs = {}, {}
    for batched in (False, True):
        gifs[batched] = EpisodeGif("PTDRL", tmp_path / f"{batched}.gif", index=2, max_frames=8)
        runs[batched] = run_evaluation(
            cfg, methods, 3, 11, (1.0, 2.0), model.predict, False, gif=gifs[batched],
            batched=batched,
        )  # fmt: skip
    one, each = runs[True], runs[False]
    assert [r["method"] for r in one.records] == [r["method"] for r in each.records]
    assert one.records == each.records
    for name, traces in each.traces.items():
        assert traces.keys() == one.traces[name].keys()
        for key, value in traces.items():
            assert torch.equal(one.traces[name][key], value), (name, key)
    frames, ref = saved[gifs[True].path], saved[gifs[False].path]
    assert len(frames) == len(ref) > 1
    assert all(np.array_equal(a, b) for a, b in zip(frames, ref, strict=True))
    rewards = {round(r["reward_w1"], 6) for r in each.records if r["episode"] == 0}
    assert len(rewards) > 1  # (the methods drove differently)


def test_a_batched_evaluation_fills_and_reads_the_rollout_cache(tmp_path, monkeypatch):
    """The baselines of a batched evaluation go into the rollout cache as one rollout each would
    put them there, and a second batched evaluation reads them all from it."""
    from ptdrl.evaluation import protocol

    cfg = compose_config("evaluate", [*NOISY, "env.episode.max_steps=30"])
    methods = [
        MethodSpec("Default", "fixed", set_name="default"),
        MethodSpec("Random", "random", sets=("0", "7"), min_hold=1, max_hold=3),
    ]
    fresh = run_evaluation(cfg, methods, 2, 5, (1.0,), progress=False)
    rc = RolloutCache.for_evaluation(tmp_path, cfg, 2, 5, (1.0,), "abc", None)
    first = run_evaluation(cfg, methods, 2, 5, (1.0,), None, False, rc, batched=True)
    assert all(rc.path(m).is_file() for m in methods)
    monkeypatch.setattr(protocol, "rollout_episodes", _must_not_roll_out)
    again = run_evaluation(cfg, methods, 2, 5, (1.0,), None, False, rc, batched=True)
    for res in (first, again):
        assert res.records == fresh.records
        for name, traces in fresh.traces.items():
            for key, value in traces.items():
                assert torch.equal(res.traces[name][key], value), (name, key)


def _must_not_roll_out(*args, **kwargs):
    raise AssertionError("rolled out although cached")


def test_the_stage_batches_its_methods_on_request_with_the_same_records(tmp_path):
    """evaluate.batch_methods=true on two maps gives the records of one rollout per method;
    ``auto`` batches on a GPU only; another value is refused at launch."""
    from test_evaluation import _stage_evaluation

    from ptdrl.stages.evaluate import batches_methods

    maps = "evaluate.maps={maps: [{seed: 1}, {seed: 2}]}"
    each = _stage_evaluation(tmp_path / "each", maps, "evaluate.batch_methods=false")
    one = _stage_evaluation(tmp_path / "one", maps, "evaluate.batch_methods=true")
    assert one == each
    assert not batches_methods({"batch_methods": "auto", "env": {"device": "cpu"}})
    assert batches_methods({"batch_methods": "auto", "env": {"device": "cuda:0"}})
    with pytest.raises(ValueError, match="batch_methods"):
        _stage_evaluation(tmp_path / "bad", "evaluate.batch_methods=sometimes")
