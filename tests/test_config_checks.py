"""Bad values refused where they are read, with the key in the message: the evaluate and ddqn
sections, devices, the crowd, and the deployed tuner's inputs (cost-maps from a robot)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from conftest import SMALL_HOUSE, compose_config

from ptdrl.devices import resolve_device
from ptdrl.envs.factory import check_nav_config
from ptdrl.ros.logic import Costmap, Geometry, TunerLoop, name_map
from ptdrl.stages.ddqn import STAGE_KEYS
from ptdrl.training.ddqn import DDQNConfig
from ptdrl.tuner.inference import Tuner

EVAL = [*SMALL_HOUSE, "params=all", "crowd.num_humans=3"]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("evaluate.random.min_hold=0", r"evaluate.random.min_hold must be >= 1 step, got 0"),
        ("evaluate.random.max_hold=0", r"evaluate.random.max_hold must be >= min_hold, got 0"),
        ("evaluate.random.sets=[x9]", r"'evaluate.random.sets': \['x9'\] are not sets of the eval"),
        ("evaluate.num_threads=0", r"evaluate.num_threads must be >= 1, got 0"),
        ("evaluate.w_values=[nan]", r"evaluate.w_values must be a non-empty list of finite"),
        ("evaluate.w_values=[]", r"evaluate.w_values must be a non-empty list of finite"),
        ("evaluate.default_set=fast", r"'evaluate.default_set': \['fast'\] are not sets"),
    ],
)
def test_bad_evaluate_values_are_refused_at_launch(override, message):
    from ptdrl.stages.evaluate import check

    with pytest.raises(ValueError, match=message):
        check(compose_config("evaluate", [*EVAL, override]))


def test_fixed_sets_are_checked_only_when_the_fixed_family_runs():
    from ptdrl.stages.evaluate import check

    check(compose_config("evaluate", [*EVAL, "evaluate.fixed_sets=[x]"]))  # (not evaluated)
    with pytest.raises(ValueError, match=r"'evaluate.fixed_sets': \['x'\] are not sets"):
        check(
            compose_config(
                "evaluate", [*EVAL, "evaluate.fixed_sets=[x]", "evaluate.baselines=[fixed]"]
            )
        )


def test_plot_rows_must_be_methods_of_the_evaluation(tmp_path):
    """Refused after the methods are known (Default and Random here) and before any rollout."""
    from ptdrl.stages import nav_config
    from ptdrl.stages.evaluate import evaluate

    cfg = compose_config(
        "evaluate", [*EVAL, "evaluate.baselines=[default,random]", "evaluate.plots.methods=[x]"]
    )
    with pytest.raises(ValueError, match=r"plots.methods': \['x'\] are not methods of this eval"):
        evaluate(nav_config(cfg) | dict(cfg["evaluate"]) | {"progress": False}, tmp_path)
    assert not (tmp_path / "records.csv").exists()


def test_a_ddqn_run_that_would_never_update_is_refused():
    cfg = compose_config("ddqn")["ddqn"]
    section = {k: v for k, v in cfg.items() if k not in STAGE_KEYS}
    algo = DDQNConfig.from_mapping(section)
    with pytest.raises(ValueError, match=r"total_frames 5000 must exceed learning_starts 5000"):
        dataclasses.replace(algo, total_frames=5000, learning_starts=5000)
    dataclasses.replace(algo, total_frames=5001, learning_starts=5000)
    with pytest.raises(ValueError, match=r"invalid values \{'updates_per_frame': 0\.0\}"):
        dataclasses.replace(algo, updates_per_frame=0.0)


def test_devices_are_checked_naming_the_key():
    assert resolve_device("cpu", "env.device") == torch.device("cpu")
    assert resolve_device("auto").type in ("cpu", "cuda")
    with pytest.raises(ValueError, match=r"config 'env.device': 'banana' is not a torch device"):
        resolve_device("banana", "env.device")
    with pytest.raises(ValueError, match=r"'auto' is not a torch device"):
        resolve_device("auto", "env.device", auto=False)
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    with pytest.raises(ValueError, match=r"config 'vae.device': 'cuda:\d+', but this machine has"):
        resolve_device(f"cuda:{count}", "vae.device")
    with pytest.raises(ValueError, match=r"config 'env.device': 'banana'"):
        check_nav_config(compose_config("nav", [*SMALL_HOUSE, "env.device=banana"]))


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("crowd.fov_deg=nan", r"crowd.fov_deg must be a finite number, got nan"),
        ("crowd.fov_deg=0", r"crowd.fov_deg must be in \(0, 360\] degrees, got 0"),
        ("crowd.fov_factor=1.5", r"crowd.fov_factor must be in \[0, 1\], got 1.5"),
    ],
)
def test_bad_crowd_values_are_refused(override, message):
    with pytest.raises(ValueError, match=message):
        check_nav_config(compose_config("nav", [*SMALL_HOUSE, override]))


def _grid(costmap):
    """:meth:`Tuner._grid` of a tuner trained on 3 x 3 cells at 0.05 m, observed padded to 5."""
    geometry = {"size_cells": 3, "resolution": 0.05, "observation_size": 5}
    return Tuner._grid(SimpleNamespace(costmap_geometry=geometry, device="cpu"), costmap)


def test_the_tuner_reads_occupancy_grid_integers_and_refuses_other_cost_maps():
    ok = np.array([[-1, 0, 100], [50, 7, 0], [0, 0, 1]], np.int8)
    want = np.pad(np.array([[0, 0, 100], [50, 7, 0], [0, 0, 1]], np.uint8), 1)
    for given in (ok, ok.astype(np.int32), ok.astype(np.float32), torch.as_tensor(ok)):
        assert np.array_equal(_grid(given).numpy(), want)
    fractional = ok.astype(np.float32) / 100.0  # (a map scaled to 0-1)
    for bad, words in (
        (fractional, "fractional"),
        (ok.astype(np.float32) + 0.5, "fractional"),
        (np.full((3, 3), np.nan), "non-finite"),
        (np.full((3, 3), 65536, np.int32), "-1 \\(unknown\\) or 0-100"),  # (int16: 0)
        (np.full((3, 3), -2, np.int64), "-1 \\(unknown\\) or 0-100"),
        (ok > 50, "array of bool"),
        (ok.astype(np.complex64), "array of complex64"),
        (np.full((3, 3), "a"), "array of <U1"),
    ):
        with pytest.raises(ValueError, match=words):
            _grid(bad)


class _Tuner:
    names, table = ("fast", "slow"), np.array([[1.0] * 8, [0.2] * 8], np.float32)

    def __init__(self, error: Exception | None = None) -> None:
        self.error = error

    def reset(self) -> None:
        pass

    def step(self, costmap, velocity, cmd_vel=None):
        if self.error is not None:
            raise self.error
        return SimpleNamespace(index=0, name="fast", params={}, q_values=(0.0, 0.0))


@pytest.mark.parametrize(
    ("width", "resolution", "words"),
    [
        (4, 0.0, "4 x 4 cells at 0.0 m"),
        (4, float("nan"), "4 x 4 cells at nan m"),
        (4, -0.05, "4 x 4 cells at -0.05 m"),
        (0, 0.05, "0 x 0 cells at 0.05 m"),
        (4, 0.05 / 65, "over 64x finer than the training's 0.05 m"),
    ],
)
def test_the_node_falls_back_on_a_cost_map_it_cannot_resample(width, resolution, words):
    loop = TunerLoop(_Tuner(), Geometry(4, 0.05), fallback=1, resample=True)
    costmap = Costmap(np.zeros(width * width, np.int8), width, width, resolution, "", 1.0)
    tick = loop.tick(10.0, costmap, 9.9, (0.1, 0.0), 9.9)
    assert tick.reason == "fallback:geometry" and words in tick.detail, tick.detail
    assert tick.name == "slow"


def test_the_node_falls_back_when_the_tuner_raises_a_torch_error():
    loop = TunerLoop(_Tuner(RuntimeError("mat1 and mat2 shapes")), Geometry(4, 0.05), fallback=1)
    costmap = Costmap(np.zeros(16, np.int8), 4, 4, 0.05, "", 1.0)
    tick = loop.tick(10.0, costmap, 9.9, (0.1, 0.0), 9.9)
    assert tick.reason == "fallback:error" and "mat1 and mat2" in tick.detail
    assert tick.name == "slow"
    with pytest.raises(ValueError, match=r"must be a mapping \{tuner name: ROS name\}"):
        name_map("max_vel_x", {})


def test_a_tuner_needs_two_sets_to_choose_from():
    from ptdrl.stages.ddqn import check

    with pytest.raises(
        ValueError, match=r"config 'params': .* gives 1 \(\['0'\]\): give at least 2"
    ):
        check(compose_config("ddqn", [*SMALL_HOUSE, 'params.select=["0"]']))
    check(compose_config("ddqn", [*SMALL_HOUSE, 'params.select=["0","1"]']))


def test_an_unreadable_ddqn_checkpoint_is_moved_aside_and_the_stage_starts_over(tmp_path):
    from ptdrl.stages.ddqn import readable_checkpoint

    path = tmp_path / "checkpoint.pt"
    assert not readable_checkpoint(path)  # none: a fresh start
    path.write_bytes(bytes(range(256)) * 40)  # (not a torch file)
    assert not readable_checkpoint(path)
    assert (
        not path.exists() and (tmp_path / "checkpoint.pt.unreadable").read_bytes()[:3] == b"\0\1\2"
    )


@pytest.mark.parametrize(
    ("stage", "override", "message"),
    [
        ("mdnrnn", "mdnrnn.train.batch_size=0", r"mdnrnn.train.batch_size must be >= 1 window"),
        ("mdnrnn", "mdnrnn.train.lr=0", r"mdnrnn.train.lr must be a finite number > 0"),
        ("mdnrnn", "mdnrnn.train.lr=nan", r"mdnrnn.train.lr must be a finite number > 0"),
        ("mdnrnn", "mdnrnn.train.eval_every=0", r"mdnrnn.train.eval_every must be >= 1"),
        ("mdnrnn", "mdnrnn.train.seq_len=0", r"mdnrnn.train.seq_len must be >= 1"),
        ("mdnrnn", "mdnrnn.train.max_steps=0", r"mdnrnn.train.max_steps must be >= 1"),
        ("mdnrnn", "mdnrnn.num_threads=0", r"mdnrnn.num_threads must be >= 1"),
        ("mdnrnn", "mdnrnn.logger=mlflow", r"'mdnrnn.logger': must be one of"),
        ("vae", "vae.logger=mlflow", r"'vae.logger': must be one of"),
        ("vae", "vae.num_threads=0", r"'vae.num_threads': must be >= 1"),
        ("appld", "appld.model.hidden=[0]", r"appld.model.hidden widths must be >= 1"),
        ("appld", "appld.train.val_fraction=0", r"appld.train.val_fraction must be in \(0, 1\)"),
        ("appld", "appld.num_threads=0", r"\['num_threads'\] out of range"),
        ("applr", "applr.curve.episodes=0", r"'applr.curve': need every >= 0 and episodes >= 1"),
        ("ddqn", "ddqn.curve.every=-1", r"'ddqn.curve': need every >= 0 and episodes >= 1"),
    ],
)
def test_bad_training_stage_values_are_refused_at_launch(stage, override, message):
    import importlib

    check = importlib.import_module(f"ptdrl.stages.{stage}").check
    with pytest.raises(ValueError, match=message):
        check(compose_config(stage, [*SMALL_HOUSE, override]))


def test_a_logger_whose_package_is_missing_is_refused_naming_the_key(monkeypatch):
    import importlib.util

    from ptdrl.training import loop

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda n: None if n == "wandb" else real(n))
    with pytest.raises(ValueError, match=r"'ddqn.logger': 'wandb' needs the 'wandb' package"):
        loop.check_logger("wandb", "ddqn.logger")
    loop.check_logger("csv", "ddqn.logger")
    loop.check_logger("", "ddqn.logger")


def test_an_applr_run_that_would_never_update_is_refused():
    from ptdrl.training.td3 import TD3Config

    cfg = compose_config("applr")["applr"]
    from ptdrl.stages.applr import STAGE_KEYS as APPLR_KEYS

    algo = TD3Config.from_mapping({k: v for k, v in cfg.items() if k not in APPLR_KEYS})
    with pytest.raises(ValueError, match=r"total_frames 100 must exceed learning_starts 100"):
        dataclasses.replace(algo, total_frames=100, learning_starts=100)
    with pytest.raises(ValueError, match=r"'updates_per_frame': 0\.0"):
        dataclasses.replace(algo, updates_per_frame=0.0)


def test_mdnrnn_latents_of_other_inputs_are_encoded_again(tmp_path):
    from tensordict import TensorDict

    from ptdrl.training.mdnrnn import LATENT_KEYS, latents_meta, save_latents

    n = 3
    latents = TensorDict({k: torch.zeros(n, 2) for k in LATENT_KEYS}, batch_size=[n])
    meta = {"dataset": "d", "vae": "v1.pt", "action_keys": ["a"]}
    save_latents(latents, tmp_path / "latents.pt", meta)
    assert latents_meta(tmp_path / "latents.pt") == meta
    assert latents_meta(tmp_path / "latents.pt") != meta | {"vae": "v2.pt"}
    (tmp_path / "bad.pt").write_bytes(b"not torch")
    assert latents_meta(tmp_path / "bad.pt") == {}


def test_a_stages_dir_that_cannot_be_written_is_a_clear_error(tmp_path, monkeypatch):
    from pathlib import Path

    from ptdrl.pipeline import StageStore

    def refuse(self, *args, **kwargs):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)  # (root writes anywhere: chmod proves nothing)
    with pytest.raises(
        ValueError,
        match=r"'stages_dir': cannot write the vae stage's folder .*"
        r"Permission denied",
    ):
        StageStore(tmp_path / "stages").folder("vae", {"x": 1})


def test_an_unreadable_stage_record_is_a_warning_not_silence(tmp_path, caplog):
    from ptdrl.pipeline import STAGE_CONFIG, StageStore

    folder = StageStore(tmp_path).folder("vae", {"x": 1})
    (folder / STAGE_CONFIG).write_text('{"config": {"x": 1}, "git": {"comm')  # cut short
    with caplog.at_level("WARNING"):
        assert StageStore.git(folder) is None
    assert "stage.json: unreadable" in caplog.text
    (folder / STAGE_CONFIG).unlink()
    caplog.clear()
    assert StageStore.git(folder) is None and not caplog.text  # missing: unknown, no warning
