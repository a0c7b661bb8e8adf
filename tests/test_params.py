"""Parameter sets: the paper's tables load; bad sets get clear errors."""

from __future__ import annotations

import pytest
import yaml
from conftest import compose_config

from ptdrl.params import (
    PARAM_NAMES,
    ParameterSetError,
    load_parameter_sets,
    parameter_sets_from_config,
    parse_parameter_sets,
)


def test_shipped_sets_match_the_papers_appendix():
    sets8 = parameter_sets_from_config(compose_config("nav", ["params=ptdrl8"])["params"])
    assert sets8.names == tuple(str(i) for i in range(8))
    assert sets8.table[0].tolist() == pytest.approx([1.59, 0.89, 12, 18, 0.40, 16, 7, 0.42])
    assert sets8.table[7].tolist() == pytest.approx([0.20, 1.20, 8, 59, 0.43, 32, 20, 0.60])
    sets4 = parameter_sets_from_config(compose_config("nav", ["params=ptdrl4"])["params"])
    assert len(sets4) == 4 and sets4.table.equal(sets8.table[:4])
    default = parameter_sets_from_config(compose_config("nav", ["params=default"])["params"])
    assert default.table[0].tolist() == pytest.approx([0.50, 1.57, 6, 20, 0.10, 16, 7, 0.42])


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
    with pytest.raises(ParameterSetError, match=r"broken\.yaml: not valid YAML"):
        load_parameter_sets(tmp_path / "broken.yaml")
    with pytest.raises(ParameterSetError, match="unique"):
        parse_parameter_sets([{"name": "a", **good()}, {"name": "a", **good()}])


def test_user_file_through_the_config(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(
        yaml.safe_dump({"sets": [{"name": "slow", **good()}, {"name": "fast", **good()}]})
    )
    cfg = compose_config("nav", ["params=user", f"params.file={path}"])
    sets = parameter_sets_from_config(cfg["params"])
    assert sets.names == ("slow", "fast")
