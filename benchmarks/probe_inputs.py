"""Probe the entry points with bad inputs, as a new user would (issue 20): prints a Markdown table.

    .venv/bin/python benchmarks/probe_inputs.py [--only SUBSTR ...] [--timeout 60] [--keep]

Every case runs in a subprocess of its own (an ``experiments/*.py`` entry point with Hydra
overrides, or a short ``python -c`` for the NavEnv / Gymnasium / API cases) under a time limit,
on the AWS small house with 3 humans and the simulator eager where the map is not the point. The
files it feeds them (broken map YAMLs, parameter-set files, route sidecars, checkpoints, stage
folders) are written into a temporary folder first. Each row gives the input, the entry point,
the exit status, the seconds to exit, the result and the message (the last exception's, shortened):

- ``clear``: an expected error: one message that holds the file / key / value the case names
  (``needs``), the last traceback frame in this repository (not in torch, numpy, scipy, ...), and
  nothing of the work the entry point does after its launch checks in the output (a rollout, a
  simulation, a collection: ``WORK``);
- ``ok``: a legal input, and the entry point ran to its end;
- ``unclear``: anything else (accepted, a library traceback, a message that names too little, an
  error after work was done, a time-out); the reason is given.

The rules are mechanical; read the messages too. Subprocesses get one thread
(``OMP_NUM_THREADS=1``, ``NUMBA_NUM_THREADS=1``) and no git (``GIT_DIR`` points nowhere, so the
stage folders record no commit). ~50 cases, ~10 min on a busy 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
SMALL_HOUSE = REPO / "ptdrl" / "maps" / "aws_small_house"
BARN_WORLD = SHARED / "barn" / "world_1"  # .yaml, .png, .json (skipped when absent)
# Where the map is not the point: the small house (8 goal places plan in ~0.1 s), 3 humans.
SMALL = ["map=aws_small_house", "map.num_goals=8", "crowd.num_humans=3"]
NAV = [*SMALL, "env.compile=false"]  # configs with the env group (conf/nav.yaml and its users)
WORLD = [*SMALL, "warmup_steps=2"]  # experiments/render_world.py (conf/world.yaml)
COLLECT = [  # a collection of 8 rows: the legal cases run to the end in seconds
    *NAV,
    "collect.total_frames=8",
    "collect.batch_size=2",
    "collect.frames_per_batch=8",
    "collect.num_threads=1",
    "env.episode.max_steps=10",
]
EVALUATE = [  # 2 routes of 30 steps, Default beside PTDRL: cheap, and any rollout shows
    *NAV,
    "evaluate.episodes=2",
    "env.episode.max_steps=30",
    "evaluate.baselines=[default]",
    "evaluate.num_threads=1",
    "evaluate.plots.gif_method=''",
    "progress=false",
]
# Output that shows an entry point got past its launch checks (work started).
WORK = {
    "render_world.py": ("simulating",),
    "collect.py": ("collecting",),
    "evaluate.py": ("episodes, ", "rolled out", "[evaluate] Default"),
    "pipeline.py": ("running in",),
}
LIBRARIES = ("torch", "numpy", "scipy", "tensordict", "torchrl", "PIL", "gymnasium", "numba")


@dataclass
class Case:
    """One probe: ``argv`` (after the interpreter), what a user gave (``label``), ``expect``
    (``error`` or ``ok``), the strings a clear message holds (``needs``, case-insensitive)."""

    group: str
    label: str
    entry: str
    argv: list[str]
    expect: str = "error"
    needs: tuple[str, ...] = ()


@dataclass
class Result:
    rc: int | None  # None: killed at the time limit
    seconds: float
    verdict: str
    message: str


# --- fixtures ------------------------------------------------------------------------------


def write_fixtures(root: Path) -> dict[str, Path]:
    """The bad (and legal) files the cases feed the entry points, under ``root``."""
    f: dict[str, Path] = {}
    maps = root / "maps"
    maps.mkdir()
    meta = yaml.safe_load((SMALL_HOUSE / "map.yaml").read_text())
    shutil.copy(SMALL_HOUSE / "map.pgm", maps / "house.pgm")

    def map_yaml(name: str, text: str | None = None, **change) -> Path:
        path = maps / name
        data = {**meta, "image": "house.pgm", **change}
        path.write_text(text if text is not None else yaml.safe_dump(data))
        return path

    f["map_ok"] = map_yaml("house.yaml")
    f["map_not_yaml"] = map_yaml("not_yaml.yaml", "::: [\n")
    f["map_list"] = map_yaml("a_list.yaml", "- image: house.pgm\n- resolution: 0.05\n")
    f["map_missing"] = maps / "no_such_map.yaml"
    f["map_no_image"] = map_yaml("no_image.yaml", image="nowhere.pgm")
    (maps / "text.pgm").write_text("this is not an image\n")
    f["map_bad_image"] = map_yaml("bad_image.yaml", image="text.pgm")
    f["map_negative_res"] = map_yaml("negative_res.yaml", resolution=-0.05)
    f["map_params"] = REPO / "conf" / "param_sets.yaml"  # valid YAML, not a map_server file

    sets = root / "sets"
    sets.mkdir()
    good = {
        "max_vel_x": 0.8,
        "max_vel_theta": 1.0,
        "vx_samples": 6,
        "vtheta_samples": 20,
        "occdist_scale": 0.1,
        "path_distance_bias": 16,
        "goal_distance_bias": 7,
        "inflation_radius": 0.4,
    }

    def sets_file(name: str, *entries: dict, text: str | None = None) -> Path:
        path = sets / name
        path.write_text(text if text is not None else yaml.safe_dump({"sets": list(entries)}))
        return path

    f["sets_ok"] = sets_file("ok.yaml", {"name": "slow", **good}, {"name": "fast", **good})
    f["sets_nan"] = sets_file("nan.yaml", {"name": "a", **good, "path_distance_bias": math.nan})
    missing = {k: v for k, v in good.items() if k != "inflation_radius"}
    f["sets_missing"] = sets_file("missing.yaml", {"name": "a", **missing})
    f["sets_unknown"] = sets_file("unknown.yaml", {"name": "a", **good, "sim_time": 1.7})
    f["sets_not_yaml"] = sets_file("not_yaml.yaml", text="sets: [ {\n")
    f["sets_missing_file"] = sets / "no_such_sets.yaml"

    if BARN_WORLD.with_suffix(".yaml").is_file():
        barn = root / "barn"
        barn.mkdir()
        route = json.loads(BARN_WORLD.with_suffix(".json").read_text())
        for kind, sidecar in (
            ("ok", json.dumps(route)),
            ("missing", json.dumps({k: v for k, v in route.items() if k != "goal_tolerance_m"})),
            ("not_json", "{ this is not JSON"),
        ):
            folder = barn / kind
            folder.mkdir()
            for suffix in (".yaml", ".png"):
                shutil.copy(BARN_WORLD.with_suffix(suffix), folder / f"world_1{suffix}")
            (folder / "world_1.json").write_text(sidecar)
            f[f"barn_{kind}"] = folder / "world_1.yaml"
        f["routes_missing"] = barn / "no_such_routes.json"

    write_checkpoints(root / "ckpt", f)
    write_stage_folder(root, f)
    return f


def write_checkpoints(folder: Path, f: dict[str, Path]) -> None:
    """A VAE, an MDN-RNN and DDQN checkpoints with untrained weights in the shapes the stages
    write (the DDQN's in every field :func:`ptdrl.policies.learned.read_ddqn_checkpoint` reads),
    and broken or mismatched copies."""
    import torch

    from ptdrl.modules.mdnrnn import MDNRNN, save_mdnrnn
    from ptdrl.modules.qnet import make_q_actor
    from ptdrl.modules.vae import ConvVAE, save_vae
    from ptdrl.policies.learned import CHECKPOINT_VERSION

    folder.mkdir()
    torch.manual_seed(0)
    f["vae"], f["mdnrnn"] = folder / "vae.pt", folder / "mdnrnn.pt"
    save_vae(ConvVAE(latent_dim=32), f["vae"])
    save_mdnrnn(MDNRNN(latent_dim=32, hidden=256), f["mdnrnn"])
    f["vae_latent16"] = folder / "vae_latent16.pt"
    save_vae(ConvVAE(latent_dim=16), f["vae_latent16"])

    def ddqn(name: str, state_dim: int, num_actions: int) -> Path:
        config = {"qnet_hidden": [128, 128], "qnet_activation": "relu", "dueling": False}
        actor = make_q_actor(state_dim, num_actions, tuple(config["qnet_hidden"]))
        state = {
            "version": CHECKPOINT_VERSION,
            "config": config,
            "shape": {"state_dim": state_dim, "num_actions": num_actions},
            "tuner": {"state": "zhv"},
            "counters": {},
            "actor": actor.state_dict(),
            "loss_module": {},
            "optimizer": {},
            "buffer": {},
            "episodes": [],
            "history": [],
            "rng": {},
        }
        torch.save(state, folder / name)
        return folder / name

    f["ddqn"] = ddqn("checkpoint.pt", 32 + 256 + 2, 8)  # state [z, h, v], the 8 sets of ptdrl8
    f["ddqn_state100"] = ddqn("state100.pt", 100, 8)
    f["ddqn_4sets"] = ddqn("four_sets.pt", 290, 4)
    f["ddqn_truncated"] = folder / "truncated.pt"
    f["ddqn_truncated"].write_bytes(f["ddqn"].read_bytes()[:2000])
    f["vae_truncated"] = folder / "vae_truncated.pt"
    f["vae_truncated"].write_bytes(f["vae"].read_bytes()[:2000])
    f["ddqn_missing"] = folder / "no_such_checkpoint.pt"
    f["empty_run"] = folder / "empty_run"
    f["empty_run"].mkdir()


PIPELINE = [*NAV, "preset=smoke"]


def write_stage_folder(root: Path, f: dict[str, Path]) -> None:
    """The collect stage folder that ``experiments/pipeline.py`` with :data:`PIPELINE` would use,
    with a ``done.json`` that is not JSON (a stage folder a user edited or a disk truncated)."""
    from ptdrl.config import compose_config
    from ptdrl.pipeline import DONE, config_key, stage_configs

    f["stages"] = root / "stages"
    cfg = compose_config("pipeline", [*PIPELINE, f"stages_dir={f['stages']}"])
    folder = f["stages"] / f"collect-{config_key(stage_configs(cfg)['collect'])}"
    folder.mkdir(parents=True)
    (folder / DONE).write_text('{"rows": 8, "episodes"')
    f["done_json"] = folder / DONE


# --- cases ---------------------------------------------------------------------------------

PY = sys.executable

ACTION = """
import torch
from ptdrl.config import compose_config
from ptdrl.envs.factory import make_nav_env
env = make_nav_env(compose_config('nav', {overrides!r}), batch_size=2)
td = env.reset()
td['action'] = torch.tensor({action!r})
env.step(td)
print('stepped; sets in force:', env.param_set.tolist())
"""

GYM = """
import gymnasium
import ptdrl.envs.gym_adapter  # registers PTDRL/Nav-v0
env = gymnasium.make('PTDRL/Nav-v0', overrides={overrides!r})
env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step({action!r})
print('stepped; set in force:', info['param_set'])
"""


def experiment(script: str, *overrides: str) -> list[str]:
    return [str(REPO / "experiments" / script), *overrides]


def cases(f: dict[str, Path]) -> list[Case]:
    def world(label, *o, expect="error", needs=()):
        argv = experiment("render_world.py", *WORLD, *o)
        return Case("map", label, "render_world.py", argv, expect, needs)

    def collect(group, label, *o, expect="error", needs=()):
        return Case(
            group, label, "collect.py", experiment("collect.py", *COLLECT, *o), expect, needs
        )

    def evaluate(label, *o, expect="error", needs=()):
        argv = experiment("evaluate.py", *EVALUATE, *o)
        return Case("checkpoint", label, "evaluate.py", argv, expect, needs)

    def ptdrl(ddqn, vae=f["vae"], mdnrnn=f["mdnrnn"]):
        return (f"inputs.ddqn={ddqn}", f"inputs.vae={vae}", f"inputs.mdnrnn={mdnrnn}")

    def action(label, value, expect="error", needs=()):
        code = ACTION.format(overrides=NAV, action=value)
        return Case("action", label, "NavEnv.step", ["-c", code], expect, needs)

    def gym(label, value, expect="error", needs=()):
        code = GYM.format(overrides=NAV, action=value)
        return Case("action", label, "gymnasium step", ["-c", code], expect, needs)

    def path(key):
        return str(f[key])

    out = [
        world(
            "map YAML that is not YAML (`::: [`)",
            f"map.path={f['map_not_yaml']}",
            needs=(path("map_not_yaml"), "not valid YAML"),
        ),
        world(
            "map YAML that does not exist",
            f"map.path={f['map_missing']}",
            needs=(path("map_missing"), "not found"),
        ),
        world(
            "map YAML that is a list, not a mapping",
            f"map.path={f['map_list']}",
            needs=(path("map_list"), "mapping"),
        ),
        world(
            "a parameter-set YAML as `map.path`",
            f"map.path={f['map_params']}",
            needs=(path("map_params"), "field", "missing"),
        ),
        world(
            "map YAML whose image is missing",
            f"map.path={f['map_no_image']}",
            needs=(path("map_no_image"), "image", "nowhere.pgm"),
        ),
        world(
            "map YAML whose image is a text file",
            f"map.path={f['map_bad_image']}",
            needs=(path("map_bad_image"), "image", "text.pgm"),
        ),
        world(
            "map YAML with `resolution: -0.05`",
            f"map.path={f['map_negative_res']}",
            needs=(path("map_negative_res"), "resolution", "-0.05"),
        ),
        world("`map.unknown_is=maybe`", "map.unknown_is=maybe", needs=("unknown_is", "maybe")),
        world("`map=barn` without `map.path`", "map=barn", needs=("map", "path")),
        world(
            "`map.places={p: [1.0]}` (not `[x, y]`)",
            "map.places={p: [1.0]}",
            needs=("places", "'p'", "[x, y]"),
        ),
        world(
            "`map.places` far outside the map",
            "map.places={far_away: [1000.0, 1000.0]}",
            needs=("places", "far_away"),
        ),
        world("legal: a copy of the small house by path", f"map.path={f['map_ok']}", expect="ok"),
    ]
    if "barn_ok" in f:
        barn = ("map=barn", "crowd.num_humans=3")
        out += [
            Case(
                "routes",
                "BARN sidecar without `goal_tolerance_m`",
                "render_world.py",
                experiment("render_world.py", *WORLD, *barn, f"map.path={f['barn_missing']}"),
                needs=(str(f["barn_missing"].with_suffix(".json")), "goal_tolerance_m"),
            ),
            Case(
                "routes",
                "BARN sidecar that is not JSON",
                "render_world.py",
                experiment("render_world.py", *WORLD, *barn, f"map.path={f['barn_not_json']}"),
                needs=(str(f["barn_not_json"].with_suffix(".json")),),
            ),
            Case(
                "routes",
                "`map.routes=` a file that does not exist",
                "render_world.py",
                experiment(
                    "render_world.py",
                    *WORLD,
                    *barn,
                    f"map.path={f['barn_ok']}",
                    f"map.routes={f['routes_missing']}",
                ),
                needs=("routes", path("routes_missing")),
            ),
            Case(
                "routes",
                "legal: a BARN world with its sidecar",
                "render_world.py",
                experiment("render_world.py", *WORLD, *barn, f"map.path={f['barn_ok']}"),
                expect="ok",
            ),
        ]
    user = "params=user"
    out += [
        collect(
            "parameter set",
            "set with `path_distance_bias: .nan`",
            user,
            f"params.file={f['sets_nan']}",
            needs=(path("sets_nan"), "path_distance_bias"),
        ),
        collect(
            "parameter set",
            "set without `inflation_radius`",
            user,
            f"params.file={f['sets_missing']}",
            needs=(path("sets_missing"), "inflation_radius"),
        ),
        collect(
            "parameter set",
            "set with an unknown field `sim_time`",
            user,
            f"params.file={f['sets_unknown']}",
            needs=(path("sets_unknown"), "sim_time"),
        ),
        collect(
            "parameter set",
            "set file that is not YAML",
            user,
            f"params.file={f['sets_not_yaml']}",
            needs=(path("sets_not_yaml"), "YAML"),
        ),
        collect(
            "parameter set",
            "set file that does not exist",
            user,
            f"params.file={f['sets_missing_file']}",
            needs=(path("sets_missing_file"),),
        ),
        collect("parameter set", "`params=user` without `params.file`", user, needs=("file",)),
        collect(
            "parameter set",
            "`params.select=[nope]` (no such set)",
            "params.select=[nope]",
            needs=("nope", "select"),
        ),
        collect(
            "parameter set",
            "legal: a user file of 2 sets",
            user,
            f"params.file={f['sets_ok']}",
            expect="ok",
        ),
        collect(
            "config value", "`env.episode.dt=0`", "env.episode.dt=0", needs=("env.episode.dt", "0")
        ),
        collect("config value", "`reward.w=-1`", "reward.w=-1", needs=("reward.w", "-1")),
        collect("config value", "`crowd.radius=0`", "crowd.radius=0", needs=("crowd.radius", "0")),
        collect(
            "config value",
            "`crowd.speed_min=2 crowd.speed_max=1`",
            "crowd.speed_min=2",
            "crowd.speed_max=1",
            needs=("crowd.speed_min", "2"),
        ),
        Case(
            "config value",
            "`crowd.num_humans=3000` (procedural hospital)",
            "render_world.py",
            experiment("render_world.py", "crowd.num_humans=3000", "warmup_steps=2"),
            needs=("num_humans", "3000"),
        ),
        Case(
            "config value",
            "`render_world.py batch_size=0`",
            "render_world.py",
            experiment("render_world.py", *WORLD, "batch_size=0"),
            needs=("batch_size", "0"),
        ),
        collect(
            "config value",
            "`+env.episode.dtt=0.1` (unknown key)",
            "+env.episode.dtt=0.1",
            needs=("env.episode", "dtt"),
        ),
        collect(
            "config value",
            "`crowd.num_humans=many` (mistyped)",
            "crowd.num_humans=many",
            needs=("crowd.num_humans", "many"),
        ),
        collect("config value", "legal: `reward.w=2`", "reward.w=2", expect="ok"),
        action("`NavEnv.step` with action 99 (8 sets)", [99, 0], needs=("99", "0..7")),
        action("`NavEnv.step` with action -1", [0, -1], needs=("-1", "0..7")),
        action("`NavEnv.step` with action 1.7", [1.7, 0.0], needs=("integer", "float")),
        action("legal: `NavEnv.step` with action 3", [3, 3], expect="ok"),
        gym("Gymnasium `step(99)`", 99, needs=("99", "Discrete(8)")),
        gym("Gymnasium `step(-1)`", -1, needs=("-1", "Discrete(8)")),
        gym("Gymnasium `step(1.7)`", 1.7, needs=("1.7",)),
        gym("legal: Gymnasium `step(3)`", 3, expect="ok"),
        evaluate(
            "a missing DDQN checkpoint (`inputs.ddqn`)",
            *ptdrl(f["ddqn_missing"]),
            needs=(path("ddqn_missing"),),
        ),
        evaluate(
            "a truncated DDQN checkpoint",
            *ptdrl(f["ddqn_truncated"]),
            needs=(path("ddqn_truncated"),),
        ),
        evaluate(
            "a DDQN checkpoint of state 100 (world model: 290)",
            *ptdrl(f["ddqn_state100"]),
            needs=(path("ddqn_state100"), "100", "290"),
        ),
        evaluate(
            "a DDQN checkpoint of 4 actions (`params`: 8 sets)",
            *ptdrl(f["ddqn_4sets"]),
            needs=(path("ddqn_4sets"), "4", "8"),
        ),
        evaluate(
            "a truncated VAE checkpoint",
            *ptdrl(f["ddqn"], vae=f["vae_truncated"]),
            needs=(path("vae_truncated"),),
        ),
        evaluate(
            "a VAE of latent 16 beside an MDN-RNN of 32",
            *ptdrl(f["ddqn"], f["vae_latent16"]),
            needs=(path("vae_latent16"), "16", "32"),
        ),
        evaluate(
            "`evaluate.ptdrl` entry with a missing checkpoint",
            f"+evaluate.ptdrl=[{{name: mine, ddqn: {f['ddqn_missing']}, vae: {f['vae']}, "
            f"mdnrnn: {f['mdnrnn']}, params: ptdrl8}}]",
            needs=("evaluate.ptdrl[0].ddqn", path("ddqn_missing")),
        ),
        evaluate(
            "legal: untrained checkpoints of the right shapes", *ptdrl(f["ddqn"]), expect="ok"
        ),
        Case(
            "stage folder",
            "`done.json` that is not JSON (pipeline rerun)",
            "pipeline.py",
            experiment("pipeline.py", *PIPELINE, f"stages_dir={f['stages']}"),
            needs=(path("done_json"),),
        ),
        Case(
            "stage folder",
            "`inputs.ddqn=` a run folder without `checkpoint.pt`",
            "evaluate.py",
            experiment("evaluate.py", *EVALUATE, *ptdrl(f["empty_run"])),
            needs=(path("empty_run"), "checkpoint.pt"),
        ),
    ]
    return out


# --- running and judging -------------------------------------------------------------------

_EXC = re.compile(r"^(?:[a-z_]\w*\.)*[A-Z]\w*(?:Error|Exception|Exit|Interrupt|Warning|Value)\b:?")
_FRAME = re.compile(r'^\s*File "([^"]+)", line \d+')


def last_exception(text: str) -> tuple[str, str | None]:
    """The last exception of ``text`` (its first line and continuation lines, joined) and the
    file of the innermost frame of its traceback (``None`` without a traceback)."""
    lines = text.splitlines()
    for i in range(len(lines) - 1, -1, -1):
        if _EXC.match(lines[i]):
            message = [lines[i]]
            for more in lines[i + 1 :]:
                if not more.strip() or more.startswith("Set the environment variable"):
                    break
                message.append(more.strip())
            frames = [m.group(1) for line in lines[:i] if (m := _FRAME.match(line))]
            return " ".join(message), frames[-1] if frames else None
    return "", None


def in_library(file: str | None) -> bool:
    if not file or "site-packages" not in file:
        return False
    package = file.split("site-packages/", 1)[1].split("/", 1)[0]
    return package in LIBRARIES


def judge(case: Case, rc: int | None, out: str, stdout_tail: str = "") -> tuple[str, str]:
    """``(verdict, message)`` of one run (see the module docstring); ``out``: its stdout and
    stderr, ``stdout_tail``: the last line of its stdout."""
    message, frame = last_exception(out)
    tail = [line.strip() for line in out.splitlines() if line.strip()]
    if rc is None:
        return "unclear", f"killed at the time limit; last output: {tail[-1] if tail else ''}"
    if case.expect == "ok":
        if rc == 0:
            return "ok", stdout_tail or (tail[-1] if tail else "exit 0")
        return "unclear", f"legal input refused: {message or (tail[-1] if tail else '')}"
    if rc == 0:
        return "unclear", f"accepted: {tail[-1] if tail else 'exit 0'}"
    if not message and tail:  # a clean exit (SystemExit with a message): its last line is it
        message = tail[-1]
    if not message:
        return "unclear", "no exception message and no output"
    if in_library(frame):
        return "unclear", f"from inside {frame.split('site-packages/')[1]}: {message}"
    started = [m for m in WORK.get(case.entry, ()) if m in out]
    if started:
        return "unclear", f"after work was done ({started[0]!r} in the output): {message}"
    lacking = [n for n in case.needs if n.lower() not in message.lower()]
    if lacking:
        return "unclear", f"does not name {lacking}: {message}"
    return "clear", message


def run_case(case: Case, timeout: float, cwd: Path, index: int) -> Result:
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1", GIT_DIR="/nonexistent")
    env.pop("HYDRA_FULL_ERROR", None)
    argv = [PY, *case.argv]
    if case.entry.endswith(".py"):
        argv.append(f"hydra.run.dir={cwd / 'runs' / str(index)}")
    start = time.perf_counter()
    try:
        proc = subprocess.run(
            argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
        )
        rc, out = proc.returncode, proc.stdout + "\n" + proc.stderr
        lines = [line.strip() for line in proc.stdout.splitlines() if line.strip()]
        stdout_tail = lines[-1] if lines else ""
    except subprocess.TimeoutExpired as err:
        rc, stdout_tail = None, ""
        out = (err.stdout or b"").decode(errors="replace") + (err.stderr or b"").decode(
            errors="replace"
        )
    seconds = time.perf_counter() - start
    verdict, message = judge(case, rc, out, stdout_tail)
    return Result(rc, seconds, verdict, message)


def shorten(text: str, root: Path, width: int = 220) -> str:
    text = text.replace(str(root), "$TMP").replace(str(REPO) + "/", "")
    text = re.sub(r"\s+", " ", text).replace("|", "\\|")
    return text if len(text) <= width else text[: width - 1] + "…"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", default=[], help="cases whose label holds one of these")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per case")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="ptdrl_probe_"))
    try:
        fixtures = write_fixtures(root)
        selected = [
            c for c in cases(fixtures) if not args.only or any(s in c.label for s in args.only)
        ]
        print("| # | input class | input | entry point | exit | s | result | message |")
        print("|---|---|---|---|---|---|---|---|")
        counts: dict[str, int] = {}
        for i, case in enumerate(selected, 1):
            r = run_case(case, args.timeout, root, i)
            counts[r.verdict] = counts.get(r.verdict, 0) + 1
            exit_ = "timeout" if r.rc is None else str(r.rc)
            print(
                f"| {i} | {case.group} | {case.label} | `{case.entry}` | {exit_} | "
                f"{r.seconds:.1f} | **{r.verdict}** | {shorten(r.message, root)} |",
                flush=True,
            )
        total = ", ".join(f"{counts.get(k, 0)} {k}" for k in ("clear", "ok", "unclear"))
        print(f"\n{len(selected)} cases: {total}. `$TMP`: the probe's temporary folder.")
    finally:
        if args.keep:
            print(f"kept {root}", file=sys.stderr)
        else:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
