"""Parameter sets: the paper's tables load; bad sets get clear errors."""

from __future__ import annotations

import pytest
import torch
import yaml
from conftest import compose_config

from ptdrl.params import (
    LIBRARY,
    PARAM_NAMES,
    ParameterSetError,
    inline_parameter_config,
    load_parameter_sets,
    param_ranges_from_config,
    parameter_sets_from_config,
    parse_parameter_sets,
)

# The design brief's table (../shared/DESIGN.md; sets 0-7: the paper's appendix), written out by
# hand as the independent reference: v, w, s, t, o, p, g, i.
DESIGN_TABLE = {
    "0": [1.59, 0.89, 12, 18, 0.40, 16, 7, 0.42],
    "1": [0.80, 0.73, 6, 42, 0.04, 32, 20, 0.40],
    "2": [0.71, 0.91, 16, 53, 0.55, 16, 18, 0.39],
    "3": [0.25, 1.34, 8, 59, 0.43, 32, 20, 0.40],
    "4": [0.15, 1.34, 8, 59, 0.43, 32, 20, 0.15],
    "5": [1.00, 0.73, 6, 42, 0.04, 32, 20, 0.35],
    "6": [0.50, 0.91, 16, 53, 0.55, 16, 18, 0.30],
    "7": [0.20, 1.20, 8, 59, 0.43, 32, 20, 0.60],
    "default": [0.50, 1.57, 6, 20, 0.10, 16, 7, 0.42],
}
# The BARN challenge's reference planner (conf/param_sets.yaml cites its source and the
# conversion of occdist_scale); in the library, and in the BARN preset's option "barn".
BARN_TABLE = {"barn_default": [0.50, 1.57, 6, 20, 2.0, 0.75, 1.0, 0.30]}
GROUPS = {
    "ptdrl8": ["0", "1", "2", "3", "4", "5", "6", "7"],
    "ptdrl4": ["0", "1", "2", "3"],
    "ptdrl2": ["0", "3"],
    "default": ["default"],
    "all": ["0", "1", "2", "3", "4", "5", "6", "7", "default"],
    "barn": ["0", "1", "2", "3", "4", "5", "6", "7", "default", "barn_default"],
}


@pytest.mark.parametrize("group", sorted(GROUPS))
def test_each_group_holds_the_design_tables_sets_in_order(group):
    names = GROUPS[group]
    expected = torch.tensor([(DESIGN_TABLE | BARN_TABLE)[n] for n in names], dtype=torch.float32)
    composed = parameter_sets_from_config(compose_config("nav", [f"params={group}"])["params"])
    assert composed.names == tuple(names)
    assert composed.table.dtype == torch.float32 and torch.equal(composed.table, expected)
    by_name = parameter_sets_from_config(group)  # the option's name: what stages look up
    assert by_name.names == tuple(names) and torch.equal(by_name.table, expected)
    inline = parameter_sets_from_config(inline_parameter_config(group))
    assert inline.names == tuple(names) and torch.equal(inline.table, expected)


def test_the_library_holds_each_set_once():
    library = load_parameter_sets(LIBRARY)
    shipped = DESIGN_TABLE | BARN_TABLE
    assert sorted(library.names) == sorted(shipped)
    assert torch.equal(
        library.table, torch.tensor([shipped[n] for n in library.names], dtype=torch.float32)
    )


def test_an_unknown_name_is_an_error_naming_it_and_the_library():
    cfg = compose_config("nav", ["params=ptdrl4", "params.select=[0,1,9]"])
    with pytest.raises(ParameterSetError, match=r"\['9'\]") as err:
        parameter_sets_from_config(cfg["params"])
    assert str(LIBRARY) in str(err.value)
    with pytest.raises(ParameterSetError, match="twice"):
        parameter_sets_from_config({"file": None, "select": ["0", "0"]})
    with pytest.raises(ParameterSetError, match="no params option 'ptdrl9'"):
        parameter_sets_from_config("ptdrl9")
    with pytest.raises(ParameterSetError, match=r"'file' is not set: give params\.file="):
        parameter_sets_from_config(compose_config("nav", ["params=user"])["params"])


def good() -> dict:
    return dict(zip(PARAM_NAMES, [1.0, 1.0, 6, 20, 0.1, 16, 7, 0.4], strict=True))


@pytest.mark.parametrize(
    "change, message",
    [
        ({"max_vel_x": -0.5}, r"set 'bad': field 'max_vel_x' must be positive"),
        ({"vx_samples": 0}, r"field 'vx_samples' must be an integer >= 1"),
        ({"vtheta_samples": 2.5}, r"field 'vtheta_samples' must be an integer >= 1"),
        ({"inflation_radius": -0.1}, r"field 'inflation_radius' must be >= 0"),
        ({"occdist_scale": "high"}, r"field 'occdist_scale' must be a number"),
        ({"sim_time": 1.0}, r"unknown \['sim_time'\]"),
        ({"max_vel_x": 1e300}, r"field 'max_vel_x' must be a finite number \(float32\)"),
        ({"vx_samples": 100, "vtheta_samples": 101}, r"= 10100 velocity samples, more than 10,000"),
        ({"name": None}, r"field 'name' must be a non-empty string"),
    ],
)
def test_invalid_sets_are_rejected_with_the_field(tmp_path, change, message):
    entry = {"name": "bad", **good(), **change}
    path = tmp_path / "my_sets.yaml"
    path.write_text(yaml.safe_dump({"sets": [entry]}))
    with pytest.raises(ParameterSetError, match=message) as err:
        load_parameter_sets(path)
    assert "my_sets.yaml" in str(err.value)


def test_missing_field_wrong_arity_and_bad_files(tmp_path):
    entry = good()
    del entry["goal_distance_bias"]
    with pytest.raises(ParameterSetError, match=r"missing \['goal_distance_bias'\]"):
        parse_parameter_sets([entry])
    with pytest.raises(ParameterSetError, match="wrong arity: 7 values, expected 8"):
        parse_parameter_sets([[1.0, 1.0, 6, 20, 0.1, 16, 7]])
    assert parse_parameter_sets([[1.0, 1.0, 6, 20, 0.1, 16, 7, 0.4]]).names == ("0",)
    with pytest.raises(ParameterSetError, match="non-empty list"):
        parse_parameter_sets([])
    with pytest.raises(ParameterSetError, match="not found"):
        load_parameter_sets(tmp_path / "nope.yaml")
    (tmp_path / "broken.yaml").write_text("sets: [ {")
    with pytest.raises(ParameterSetError, match=r"broken\.yaml: not a readable YAML file"):
        load_parameter_sets(tmp_path / "broken.yaml")
    with pytest.raises(ParameterSetError, match="unique"):
        parse_parameter_sets([{"name": "a", **good()}, {"name": "a", **good()}])
    (tmp_path / "latin1.yaml").write_bytes(b'sets:\n  - {name: "\xff"}\n')
    with pytest.raises(ParameterSetError, match=r"latin1\.yaml: not a readable YAML file"):
        load_parameter_sets(tmp_path / "latin1.yaml")
    assert parse_parameter_sets([dict(good(), vx_samples=100, vtheta_samples=100)]).names == ("0",)


def test_the_env_refuses_a_set_slower_than_the_dwas_least_translation(tmp_path):
    """dwa.min_vel_trans is 0.1 m/s: the DWA drops every sample slower than that that does not
    turn, so a set with max_vel_x 0.09 m/s is refused and one with 0.1 m/s is not."""
    from conftest import SMALL_HOUSE

    from ptdrl.envs.factory import make_nav_env

    def env_with(max_vel_x: float):
        path = tmp_path / "sets.yaml"
        sets = [{"name": "ok", **good()}, {"name": "crawl", **good(), "max_vel_x": max_vel_x}]
        path.write_text(yaml.safe_dump({"sets": sets}))
        cfg = compose_config("nav", [*SMALL_HOUSE, "params=user", f"params.file={path}"])
        return make_nav_env(cfg, batch_size=1)

    with pytest.raises(ParameterSetError, match=r"sets.yaml: set 'crawl': max_vel_x 0.09 m/s is"):
        env_with(0.09)
    assert env_with(0.1).param_sets.names == ("ok", "crawl")


def test_user_file_through_the_config(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(
        yaml.safe_dump({"sets": [{"name": "slow", **good()}, {"name": "fast", **good()}]})
    )
    cfg = compose_config("nav", ["params=user", f"params.file={path}"])
    sets = parameter_sets_from_config(cfg["params"])
    assert sets.names == ("slow", "fast")


def test_a_user_file_with_its_own_names_resolves_and_selects(tmp_path):
    path = tmp_path / "mine.yaml"
    slow = [0.3, 0.9, 6, 20, 0.5, 32, 20, 0.5]
    fast = dict(zip(PARAM_NAMES, [1.2, 1.0, 10, 20, 0.1, 16, 7, 0.3], strict=True))
    path.write_text(
        yaml.safe_dump({"sets": [{"name": "slow", **good()}, slow, {"name": "fast", **fast}]})
    )
    sets = parameter_sets_from_config(
        compose_config("nav", ["params=user", f"params.file={path}"])["params"]
    )
    assert sets.names == ("slow", "1", "fast") and sets.source == str(path)
    chosen = compose_config(
        "nav", ["params=user", f"params.file={path}", "params.select=[fast,'1']"]
    )
    picked = parameter_sets_from_config(chosen["params"])
    assert picked.names == ("fast", "1")
    expected = torch.tensor([[1.2, 1.0, 10, 20, 0.1, 16, 7, 0.3], slow], dtype=torch.float32)
    assert torch.equal(picked.table, expected)
    # the inline form keeps the names of list entries and re-reads to the same table
    again = parameter_sets_from_config(inline_parameter_config(chosen["params"]))
    assert again.names == picked.names and torch.equal(again.table, picked.table)
    relative = parameter_sets_from_config({"file": "mine.yaml", "select": ["slow"]}, tmp_path)
    assert relative.names == ("slow",)
    with pytest.raises(ParameterSetError, match=r"\['quick'\]") as err:
        parameter_sets_from_config({"file": str(path), "select": ["quick"]})
    assert "mine.yaml" in str(err.value)


def test_inline_union_keeps_order_drops_repeats_and_rejects_a_clash(tmp_path):
    union = inline_parameter_config(["ptdrl4", "all"])
    assert [e["name"] for e in union["sets"]] == GROUPS["ptdrl4"] + ["4", "5", "6", "7", "default"]
    mine = tmp_path / "mine.yaml"
    mine.write_text(yaml.safe_dump({"sets": [{"name": "0", **good()}]}))
    with pytest.raises(ParameterSetError, match=r"set '0' of .*mine\.yaml differs") as err:
        inline_parameter_config(["all", {"file": str(mine), "select": None}])
    assert str(LIBRARY) in str(err.value)


def test_the_evaluation_env_adds_a_user_runs_sets_to_env_params(tmp_path):
    from ptdrl.evaluation.protocol import set_indices
    from ptdrl.stages.evaluate import build_methods, env_parameter_config

    path = tmp_path / "mine.yaml"
    seven = dict(zip(PARAM_NAMES, DESIGN_TABLE["7"], strict=True))  # the library's set 7
    path.write_text(yaml.safe_dump({"sets": [{"name": "slow", **good()}, {"name": "7", **seven}]}))
    full = compose_config("evaluate", ["params=user", f"params.file={path}"])
    cfg = full["evaluate"] | {"baselines": ["default"], "classifier": None}
    assert parameter_sets_from_config(env_parameter_config(cfg)).names == tuple(GROUPS["all"])
    # the evaluate stage's entry for the run's own DDQN carries the run's params (here: user)
    entry = {"ddqn": "q.pt", "vae": "v.pt", "mdnrnn": "m.pt"}
    cfg["ptdrl"] = [
        entry | {"name": "PTDRL-2", "params": full["params"]},
        entry | {"name": "PTDRL-8", "params": "ptdrl8"},
    ]
    env = parameter_sets_from_config(env_parameter_config(cfg))
    assert env.names == (*GROUPS["all"], "slow")  # "7" has the library's values: not repeated
    assert torch.equal(env.table[:9], parameter_sets_from_config("all").table)
    assert env.table[9].tolist() == pytest.approx(list(good().values()))
    user, ptdrl8 = [m for m in build_methods(cfg) if m.kind == "ptdrl"]
    assert user.sets == ("slow", "7") and ptdrl8.sets == tuple(GROUPS["ptdrl8"])
    assert set_indices(user.sets, env, user.name).tolist() == [9, 7]


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_values_are_refused(tmp_path, value):
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump({"sets": [dict(good(), path_distance_bias=value)]}))
    with pytest.raises(
        ParameterSetError, match=r"mine\.yaml.*'path_distance_bias' must be a finite"
    ):
        load_parameter_sets(path)


# --- continuous parameter ranges (the APPLR-style action) --------------------------------------


def _applr_ranges() -> dict:
    return dict(compose_config("applr", ["inputs.vae=x", "inputs.mdnrnn=x"])["applr"]["ranges"])


def test_the_applr_stage_ships_applrs_ranges():
    """APPLR's RANGE_DICT (Daffan/ros_jackal, envs/parameter_tuning_envs.py), by hand."""
    r = param_ranges_from_config(_applr_ranges())
    by_name = dict(zip(PARAM_NAMES, zip(r.low.tolist(), r.high.tolist(), strict=True), strict=True))
    expected = {
        "max_vel_x": (0.2, 2.0),
        "max_vel_theta": (0.314, 3.14),
        "vx_samples": (4, 12),
        "vtheta_samples": (8, 40),
        "path_distance_bias": (0.1, 1.5),
        "goal_distance_bias": (0.1, 2.0),
        "inflation_radius": (0.1, 0.6),
    }
    for name, (lo, hi) in expected.items():
        assert by_name[name] == pytest.approx((lo, hi), rel=1e-6), name


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"max_vel_x": [2.0, 0.2]}, r"'max_vel_x': need low < high"),
        ({"vx_samples": [4.5, 12]}, r"'vx_samples': sample counts need integer bounds >= 1"),
        ({"vx_samples": [0, 12]}, r"'vx_samples': sample counts need integer bounds >= 1"),
        ({"max_vel_theta": [0, 3]}, r"'max_vel_theta': the velocity limit must be positive"),
        ({"inflation_radius": [-0.1, 0.5]}, r"'inflation_radius': bounds must be finite and >= 0"),
        ({"occdist_scale": [0.1, float("inf")]}, r"bounds must be finite"),
        ({"occdist_scale": 0.5}, r"'occdist_scale' must be \[low, high\]"),
        ({"path_distance_bias": ["a", 1]}, r"bounds must be numbers"),
        ({"sim_time": [1, 2]}, r"unknown \['sim_time'\]"),
    ],
)
def test_bad_ranges_are_refused_naming_the_field(change, message):
    with pytest.raises(ParameterSetError, match=message):
        param_ranges_from_config(_applr_ranges() | change, "config 'applr.ranges'")


def test_a_missing_range_is_named():
    ranges = _applr_ranges()
    del ranges["goal_distance_bias"]
    with pytest.raises(ParameterSetError, match=r"missing \['goal_distance_bias'\]"):
        param_ranges_from_config(ranges)


def test_applying_ranges_rounds_counts_and_clamps_only_rounding_errors():
    r = param_ranges_from_config(_applr_ranges())
    values = torch.stack([r.low, r.high, (r.low + r.high) / 2])
    values[2, 2], values[2, 3] = 7.5001, 23.49  # vx, vtheta samples: to 8 and 23
    values[1, 0] += 1e-5  # max_vel_x a rounding error above 2.0: clamped to 2.0
    out = r.apply(values)
    assert out[2, 2] == 8 and out[2, 3] == 23
    assert out[1, 0] == pytest.approx(2.0) and bool((out <= r.high).all())
    assert torch.equal(out[0], r.low)
    values[1, 0] = 2.01  # beyond the tolerance: an error naming the field and the env
    with pytest.raises(
        ValueError, match=r"'max_vel_x' = 2\.01 \(env 1\) is outside its range \[0\.2, 2\]"
    ):
        r.apply(values)
