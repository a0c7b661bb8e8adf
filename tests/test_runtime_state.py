"""NavEnv's runtime state (ptdrl.envs.runtime_state): an env built from the same config with
another seed, given a copy of a running env's state, continues exactly as the running env does,
through auto-resets and crowds; a state that does not fit is refused naming the attribute."""

from __future__ import annotations

import pytest
import torch
from conftest import compose_config

from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.runtime_state import RuntimeStateError


@pytest.fixture(scope="module")
def nav_cfg():
    cfg = compose_config("nav", ["params=all", "env.compile=false"])
    # short episodes: the continuation runs through auto-resets (new routes, new crowds)
    return dict(cfg, env=dict(cfg["env"], episode=dict(cfg["env"]["episode"], max_steps=12)))


def _drive(env, td, actions):
    """Step with the given actions ``[T, B]`` (auto-reset); the observations of every step."""
    out = []
    for a in actions:
        td["action"] = a
        stepped, td = env.step_and_maybe_reset(td)
        out.append(stepped.get("next").clone())
    return out, td


def test_a_restored_env_continues_bit_for_bit(nav_cfg, hospital):
    m, f = hospital
    gen = torch.Generator().manual_seed(5)
    actions = torch.randint(0, 9, (40, 4), generator=gen)
    env = make_nav_env(nav_cfg, batch_size=4, seed=3, occ_map=m, fields=f)
    _, td = _drive(env, env.reset(), actions[:17])
    saved, carried = env.runtime_state(), td.clone()
    expected, _ = _drive(env, td, actions[17:])

    other = make_nav_env(nav_cfg, batch_size=4, seed=99, occ_map=m, fields=f)
    other.reset()
    other.load_runtime_state(saved)
    got, _ = _drive(other, carried, actions[17:])

    assert sum(int(e["done"].sum()) for e in expected) >= 4  # the continuation reset envs
    for step, (e, g) in enumerate(zip(expected, got, strict=True)):
        for key in e.keys(True, True):
            assert torch.equal(e.get(key), g.get(key)), (step, key)


def test_a_state_that_does_not_fit_names_the_attribute(nav_cfg, hospital):
    m, f = hospital
    saved = make_nav_env(nav_cfg, batch_size=4, seed=0, occ_map=m, fields=f).runtime_state()
    smaller = make_nav_env(nav_cfg, batch_size=2, seed=0, occ_map=m, fields=f)
    with pytest.raises(RuntimeStateError, match=r"env\.step_count: saved \(4,\)"):
        smaller.load_runtime_state(saved)
    del saved["world"]["crowd"]
    with pytest.raises(RuntimeStateError, match=r"env\.world: saved attributes"):
        make_nav_env(nav_cfg, batch_size=4, seed=0, occ_map=m, fields=f).load_runtime_state(saved)
