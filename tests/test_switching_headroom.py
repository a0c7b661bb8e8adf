"""experiments/switching_headroom.py: the two headroom estimates by hand, and a set that is the
base set under another index has an advantage of exactly 0 in every crowd replicate (each branch
drives one copied simulation with the replicate's random stream: any difference would be the
copy's, the reseeding's or the bookkeeping's)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import SMALL_HOUSE, compose_config, run_experiment

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
import switching_headroom as sh

from ptdrl.envs.contexts import CONTEXTS
from ptdrl.params import PARAM_NAMES, parameter_sets_from_config


def test_headroom_by_hand():
    # [states, replicates, sets]; set 1 is the base (advantage 0)
    adv = np.array(
        [
            [[2.0, 0.0, -1.0], [-1.0, 0.0, 3.0]],
            [[-1.0, 0.0, -2.0], [1.0, 0.0, 1.0]],
        ]
    )
    cross, in_sample = sh.headroom(adv)
    # state 0: replicate 0 picks set 0 (+2), scored -1 on replicate 1; replicate 1 picks set 2
    # (+3), scored -1 on replicate 0. State 1: replicate 0 picks the base (0), scored 0;
    # replicate 1 picks set 0 (first of the tied +1), scored -1 on replicate 0.
    np.testing.assert_allclose(cross, [-1.0, -0.5])
    np.testing.assert_allclose(in_sample, [2.5, 0.5])
    with pytest.raises(ValueError, match="replicates"):
        sh.headroom(adv[:, :1])


def test_the_base_set_under_another_index_gains_exactly_nothing(tmp_path):
    library = parameter_sets_from_config({"file": None, "select": ["1", "4"]})
    one, slow = (dict(zip(PARAM_NAMES, row.tolist(), strict=True)) for row in library.table)
    sets = tmp_path / "sets.yaml"  # the library's sets 1 and 4, set 1 twice under two names
    sets.write_text(yaml.safe_dump({"sets": [{"name": "a", **one}, {"name": "slow", **slow},
                                             {"name": "b", **one}]}))  # fmt: skip
    cfg = compose_config(
        "switching_headroom",
        [
            *SMALL_HOUSE,
            "crowd.num_humans=3",
            "env.compile=false",
            "env.episode.max_steps=40",
            "params=user",
            f"params.file={sets}",
        ],
    )
    cfg.update(envs=3, base_set=0, hold_steps=5, horizon=40, replicates=2)
    rows = sh.branch(cfg, at=10, seed=0)
    assert rows["adv"].shape == (3, 2, 3) and int(rows["cut"][0]) == 0  # all ended (time-out)
    np.testing.assert_array_equal(rows["adv"][:, :, 2], np.zeros((3, 2)))  # "b": the base again
    np.testing.assert_array_equal(rows["adv"][:, :, 0], np.zeros((3, 2)))  # the base itself
    assert rows["route_steps"].tolist() == [40, 40, 40]  # 10 before the branch, 30 after
    assert set(rows["context"].tolist()) <= set(range(len(CONTEXTS)))


def test_bad_settings_are_refused():
    good = {"replicates": 2, "hold_steps": 10, "horizon": 100, "branch_at": [0, 50]}
    sh.check_config(good)
    for bad in ({"replicates": 1}, {"hold_steps": 100}, {"hold_steps": 0}, {"branch_at": [-1]}):
        with pytest.raises(ValueError):
            sh.check_config({**good, **bad})


@pytest.mark.long  # (~8 s: .ci/run runs it after the suite, which keeps its 6-minute budget)
def test_the_script_writes_its_table_and_data(tmp_path):
    out = run_experiment(
        "switching_headroom.py", *SMALL_HOUSE, "crowd.num_humans=2", "env.compile=false",
        "env.episode.max_steps=30", "envs=2", "branch_at=[5,10]", "hold_steps=5", "horizon=30",
        "progress=false", f"hydra.run.dir={tmp_path}",
    )  # fmt: skip
    text = (tmp_path / "switching_headroom.md").read_text()
    assert text.strip() == out.strip()
    assert "| all | 4 |" in text  # 2 envs x 2 branch points, every one ended (time-out at 30)
    assert (tmp_path / "switching_headroom.png").stat().st_size > 0
    data = np.load(tmp_path / "switching_headroom.npz")
    assert data["adv"].shape == (4, 2, 8)  # states x replicates x sets 0-7
    np.testing.assert_array_equal(data["adv"][:, :, 1], 0.0)  # the base set 1 against itself
