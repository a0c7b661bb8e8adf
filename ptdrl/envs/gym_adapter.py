"""Gymnasium adapter: one :class:`NavEnv` (batch size 1) behind the ``gymnasium.Env`` API.

``import ptdrl.envs.gym_adapter`` registers the id ``"PTDRL/Nav-v0"``::

    import gymnasium
    import ptdrl.envs.gym_adapter  # noqa: F401  (registers PTDRL/Nav-v0)

    env = gymnasium.make("PTDRL/Nav-v0", overrides=["crowd.num_humans=10"])
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

The action is the index of the parameter set the DWA uses for the next step. The observation is a
dict of numpy arrays (see :meth:`NavGymEnv._make_spaces`); ``info`` holds ``step_reward``,
``collision``, ``success``, ``planner_failed``, ``context`` (its name), ``param_set`` (index),
``param_set_name`` and ``episode_step``. Episodes end as NavEnv's do (collision or success:
terminated; its ``env.episode.max_steps`` time-out: truncated), so the registration adds no
``TimeLimit``; a step after the end needs a ``reset()`` first.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from tensordict import TensorDict, TensorDictBase

from ptdrl.config import compose_config
from ptdrl.envs.contexts import CONTEXTS
from ptdrl.envs.factory import make_nav_env
from ptdrl.envs.nav_env import NavEnv
from ptdrl.envs.world.build import load_map, plan_fields
from ptdrl.envs.world.geodesic import GoalFields
from ptdrl.envs.world.maps import OccupancyMap
from ptdrl.params import INFLATION_RADIUS, MAX_VEL_THETA, MAX_VEL_X

ENV_ID = "PTDRL/Nav-v0"

# Observation keys passed through as float32 Boxes (plus ``costmap``, a uint8 Box of ROS's
# OccupancyGrid values 0-100, and ``context``, a Discrete).
BOX_KEYS = (
    "scan",
    "velocity",
    "inflation_radius",
    "min_dist",
    "distance_to_goal",
    "progress",
)

# Static map and geodesic fields per (map config, robot radius): building them takes seconds and
# they are read-only, so envs built from the same map share them.
_STATIC_CACHE: dict[str, tuple[OccupancyMap, GoalFields]] = {}
_STATIC_CACHE_SIZE = 4


def default_nav_config(overrides: Sequence[str] | None = None, config_name: str = "nav") -> dict:
    """The resolved ``conf/<config_name>.yaml`` of this repository as a plain dict."""
    return compose_config(config_name, overrides)


def _static_world(cfg: Mapping[str, Any]) -> tuple[OccupancyMap, GoalFields]:
    key = json.dumps({"map": cfg["map"], "radius": cfg["robot"]["radius"]}, sort_keys=True)
    if key not in _STATIC_CACHE:
        occ_map = load_map(cfg["map"])
        fields = plan_fields(occ_map, cfg["map"], float(cfg["robot"]["radius"]))
        while len(_STATIC_CACHE) >= _STATIC_CACHE_SIZE:
            _STATIC_CACHE.pop(next(iter(_STATIC_CACHE)))
        _STATIC_CACHE[key] = (occ_map, fields)
    return _STATIC_CACHE[key]


class NavGymEnv(gymnasium.Env):
    """A single PTDRL navigation env (a :class:`NavEnv` of batch size 1) as a Gymnasium env.

    Args:
        cfg: a resolved ``conf/nav.yaml`` mapping (plain dict or ``DictConfig``); None composes
            the repository's default (with ``overrides``, Hydra override strings).
        render_mode: None or ``"rgb_array"`` (:func:`ptdrl.envs.render.render_env`).
        overrides: Hydra overrides applied when ``cfg`` is None, e.g. ``["crowd.num_humans=4"]``.
        seed: the NavEnv's initial seed (default ``cfg['env']['seed']``); ``reset(seed=...)``
            re-seeds.
        render_zoom: half-width (m) of the local view rendered around the robot; None: the
            whole map (slower).
        share_static: share the map and geodesic fields with other envs of the same map.
        device: torch device of the simulation (default ``cfg['env']['device']``).
    """

    # Gymnasium's API: a class attribute (``render_fps`` is set per instance from ``dt``).
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        cfg: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        overrides: Sequence[str] | None = None,
        seed: int | None = None,
        render_zoom: float | None = 4.0,
        share_static: bool = True,
        device: torch.device | str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} not supported; use one of "
                f"{self.metadata['render_modes']} or None"
            )
        if cfg is None:
            cfg = default_nav_config(overrides)
        elif overrides:
            raise ValueError("overrides apply to the default config only (cfg=None)")
        elif not isinstance(cfg, dict):  # e.g. an OmegaConf DictConfig
            from omegaconf import DictConfig, OmegaConf

            if isinstance(cfg, DictConfig):
                cfg = OmegaConf.to_container(cfg, resolve=True)  # type: ignore[assignment]
        self.cfg: dict = dict(cfg)  # type: ignore[arg-type]
        occ_map, fields = _static_world(self.cfg) if share_static else (None, None)
        self.nav_env: NavEnv = make_nav_env(
            self.cfg, batch_size=1, seed=seed, device=device, occ_map=occ_map, fields=fields
        )
        self.render_mode = render_mode
        self.render_zoom = render_zoom
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.nav_env.episode_cfg.dt)}
        self.action_space = spaces.Discrete(len(self.nav_env.param_sets))
        self.observation_space = self._make_spaces()
        self._td: TensorDictBase | None = None
        self._view = None  # render()'s WorldView, built at its first call

    # --- spaces ----------------------------------------------------------------------------------

    def _make_spaces(self) -> spaces.Dict:
        """Boxes with the NavEnv's bounds: ``costmap`` uint8 0-100 (ROS's OccupancyGrid values,
        unknown as 0), the others float32; ``distance_to_goal`` is unbounded above and
        ``progress`` below (the robot can move away from its goal)."""
        env = self.nav_env
        size = env.episode_cfg.observation_size
        max_range = env.world.lidar_cfg.max_range
        table = env.param_sets.table.cpu()
        dwa = env.planner.cfg
        v_max = max(float(table[:, MAX_VEL_X].abs().max()), abs(dwa.min_vel_x))
        w_max = max(float(table[:, MAX_VEL_THETA].abs().max()), abs(dwa.recovery_rotate_vel))
        v_max, w_max = 1.01 * v_max, 1.01 * w_max  # float32 round-off margin
        radius = table[:, INFLATION_RADIUS]
        f32 = np.float32

        def box(low: Any, high: Any, shape: tuple[int, ...]) -> spaces.Box:
            return spaces.Box(low=low, high=high, shape=shape, dtype=f32)

        return spaces.Dict(
            {
                "costmap": spaces.Box(low=0, high=100, shape=(1, size, size), dtype=np.uint8),
                "scan": box(0.0, max_range, (env.world.lidar_cfg.num_beams,)),
                "velocity": spaces.Box(
                    low=np.array([-v_max, -w_max], dtype=f32),
                    high=np.array([v_max, w_max], dtype=f32),
                    dtype=f32,
                ),
                "inflation_radius": box(float(radius.min()), float(radius.max()), (1,)),
                "min_dist": box(0.0, max_range, (1,)),
                "distance_to_goal": box(0.0, np.inf, (1,)),
                "progress": box(-np.inf, 1.0, (1,)),
                "context": spaces.Discrete(len(CONTEXTS)),
            }
        )

    # --- conversion ------------------------------------------------------------------------------

    def _obs(self, td: TensorDictBase) -> dict[str, Any]:
        obs: dict[str, Any] = {
            key: td.get(key)[0].detach().cpu().numpy().astype(np.float32, copy=True)
            for key in BOX_KEYS
        }
        obs["costmap"] = td.get("costmap")[0].detach().cpu().numpy().astype(np.uint8, copy=True)
        obs["context"] = np.int64(td.get("context")[0])
        return obs

    def _info(self, td: TensorDictBase) -> dict[str, Any]:
        k = int(td.get("param_set")[0])
        return {
            "step_reward": float(td.get("step_reward")[0, 0]),
            "collision": bool(td.get("collision")[0, 0]),
            "success": bool(td.get("success")[0, 0]),
            "planner_failed": bool(td.get("planner_failed")[0, 0]),
            "context": CONTEXTS[int(td.get("context")[0])],
            "param_set": k,
            "param_set_name": self.nav_env.param_sets.names[k],
            "episode_step": int(td.get("episode_step")[0, 0]),
        }

    # --- gymnasium API ---------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """A new episode. ``seed`` re-seeds the simulation (same seed, same episode); without it
        the simulation's random stream goes on. ``options`` is accepted and ignored."""
        super().reset(seed=seed)
        if seed is not None:  # (Gymnasium takes any int >= 0; torch's generators 64 bits)
            self.nav_env.set_seed(int(seed) % 2**63)
        self._td = self.nav_env.reset()
        return self._obs(self._td), self._info(self._td)

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        if bool(self._td.get("done").any()):  # (a reset's td holds done = False too)
            raise RuntimeError("the episode has ended (terminated or truncated): call reset()")
        a = np.asarray(action)
        # An integer set index only: int() of a float (1.7) would drive another set silently.
        if (
            a.size != 1
            or not np.issubdtype(a.dtype, np.integer)
            or not self.action_space.contains(int(a.reshape(())))
        ):
            raise ValueError(
                f"action {action!r} is not in {self.action_space}: a parameter-set index, an "
                f"integer in 0..{self.action_space.n - 1}"
            )
        a = int(a.reshape(()))
        dev = self.nav_env.device
        td = TensorDict(
            {"action": torch.tensor([a], dtype=torch.long, device=dev)}, batch_size=[1], device=dev
        )
        nxt = self.nav_env.step(td).get("next")
        self._td = nxt
        return (
            self._obs(nxt),
            float(nxt.get("reward")[0, 0]),
            bool(nxt.get("terminated")[0, 0]),
            bool(nxt.get("truncated")[0, 0]),
            self._info(nxt),
        )

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; make the env with render_mode='rgb_array'"
            )
            return None
        from ptdrl.envs.render import WorldView, render_env

        if self._view is None:  # (kept between frames: a fresh figure per frame is slow)
            self._view = WorldView(self.render_zoom)
        return render_env(self.nav_env, 0, zoom=self.render_zoom, view=self._view)

    def close(self) -> None:
        self._td = None
        if self._view is not None:
            self._view.close()
            self._view = None


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point=f"{__name__}:NavGymEnv")
