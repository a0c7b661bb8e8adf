"""A TorchRL ``Collector``'s rollout in flight, saved and restored: a killed collection or
training continues its episodes bit for bit instead of starting new ones (issue 20, item 5).

What a collector carries between two batches is (1) the simulation (:meth:`NavEnv.runtime_state`:
robots, crowds, plans, the world's random generator), (2) its *carrier*, the tensordict of the
current step (observations, the world model's ``z``/``h``/``c``, ``StepCounter``'s and
``RewardSum``'s running values, trajectory ids), (3) its trajectory-id counter and (4) a policy's
own state where it has one (``RUNTIME_STATE``, e.g. the random switching of the collect stage).
TorchRL's ``Collector.state_dict`` keeps none of (1), (2) ("runtime environment state is not
generally serializable") and its ``load_state_dict`` starts fresh trajectories, so this reads
and writes the collector's ``_carrier`` and ``_traj_pool`` (TorchRL 0.15, pinned); a TorchRL
without them gives a clear error here rather than a silently different run.
"""

from __future__ import annotations

from typing import Any

from tensordict import TensorDictBase
from torchrl.collectors import Collector

from ptdrl.envs import runtime_state
from ptdrl.envs.runtime_state import RuntimeStateError

VERSION = 1


def _internals(collector: Collector) -> None:
    missing = [a for a in ("_carrier", "_traj_pool") if not hasattr(collector, a)]
    if missing:
        raise RuntimeError(
            f"this TorchRL Collector has no {missing}: ptdrl.collectors.resume needs TorchRL 0.15 "
            "(pyproject.toml pins it)"
        )


def _nav_env(collector: Collector) -> Any:
    """The simulation under the collector's transforms (the env itself when it has none)."""
    return getattr(collector.env, "base_env", collector.env)


def rollout_state(collector: Collector, policy: Any | None = None) -> dict[str, Any] | None:
    """A copy of ``collector``'s rollout in flight (between two batches), and of ``policy``'s
    state if it declares ``RUNTIME_STATE``: plain tensors and dicts, ``torch.save``-able. None
    for an env without :meth:`NavEnv.runtime_state` (e.g. a test's toy env): a resume then
    starts fresh episodes."""
    if not hasattr(_nav_env(collector), "runtime_state"):
        return None
    _internals(collector)
    carrier: TensorDictBase = collector._carrier
    state = {
        "version": VERSION,
        "env": _nav_env(collector).runtime_state(),
        "carrier": carrier.clone().to_dict(),
        "carrier_batch": list(carrier.batch_size),
        "traj_pool": collector._traj_pool.state_dict(),
    }
    if policy is not None and hasattr(policy, "RUNTIME_STATE"):
        state["policy"] = runtime_state.capture(policy)
    return state


def restore_rollout(collector: Collector, state: dict[str, Any], policy: Any | None = None) -> None:
    """Continue ``collector`` (freshly built from the same config, before its first batch) from
    :func:`rollout_state`'s copy. ``RuntimeStateError`` names what does not fit."""
    _internals(collector)
    if state.get("version") != VERSION:
        raise RuntimeStateError(f"rollout state version {state.get('version')}, not {VERSION}")
    _nav_env(collector).load_runtime_state(state["env"])
    carrier: TensorDictBase = collector._carrier
    if list(carrier.batch_size) != state["carrier_batch"]:
        raise RuntimeStateError(
            f"collector carrier: saved batch {state['carrier_batch']}, "
            f"this collector {list(carrier.batch_size)}"
        )
    saved = type(carrier).from_dict(state["carrier"], batch_size=carrier.batch_size)
    # (the saved carrier also holds the last step's action, which a fresh one has not yet)
    missing = set(carrier.keys(True, True)) - set(saved.keys(True, True))
    if missing:
        raise RuntimeStateError(f"collector carrier: saved without {sorted(map(str, missing))}")
    carrier.update(saved.to(carrier.device), inplace=True)
    collector._traj_pool.load_state_dict(state["traj_pool"])
    if "policy" in state:
        if policy is None or not hasattr(policy, "RUNTIME_STATE"):
            raise RuntimeStateError("the saved rollout has a policy state; this policy has none")
        runtime_state.restore(policy, state["policy"], "policy")
