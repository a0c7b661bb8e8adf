"""The trained tuner as a ROS 1 node: it feeds the local cost-map, the odometry and the commanded
twist to :class:`~ptdrl.tuner.inference.Tuner` at the planner rate and applies the chosen
parameter set to move_base through dynamic_reconfigure (DWAPlannerROS and the local cost-map's
inflation layer) only when the set changes (and once at start).

    python -m ptdrl.ros.node _run:=outputs/pipeline/<date> [_trigger:=costmap ...]
    roslaunch ptdrl ptdrl_tuner.launch run:=outputs/pipeline/<date>      (ptdrl/ros/launch/)

Inputs: ``~costmap_topic`` (nav_msgs/OccupancyGrid, the training window: size, resolution and
optionally ``~costmap_frame``), ``~odom_topic`` (nav_msgs/Odometry, velocity = twist.twist.linear.x,
angular.z), ``~cmd_vel_topic`` (geometry_msgs/Twist: the tuner's ``cmd_vel`` is the last twist
received since the previous tick; when none was, the odometry velocity stands in for it).
Outputs: ``~chosen_set`` (std_msgs/String, the set's name, latched) and ``~context``
(std_msgs/String, JSON: set, index, q_values, reason, detail, reset, the inputs used, the
targets reconfigured at this tick). The fallback set (stale input, another cost-map geometry,
refused input), resampling and the reset after a gap: :mod:`ptdrl.ros.logic`. The ROS
parameters and their defaults: :data:`ptdrl.ros.logic.PARAMS`.

``~trigger``: ``timer`` (the default, for robots) ticks at ``~rate`` Hz on the latest inputs;
``costmap`` ticks once per received cost-map (replaying a recording deterministically), with a
``~rate`` watchdog that still falls back when cost-maps stop. With ``~sync_timeout`` > 0 s a
cost-map tick first waits up to that long for the odometry stamped at or after the cost-map and,
within a route, for a twist sent since the last tick (topics do not keep their order between
them).
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any

import torch

from ptdrl.ros import import_ros
from ptdrl.ros.logic import (
    DWA_NAMES,
    INFLATION_NAMES,
    PARAMS,
    Costmap,
    Geometry,
    Tick,
    TunerLoop,
    fallback_index,
    name_map,
    ros_config,
)
from ptdrl.tuner.inference import Tuner

ros = import_ros()

RETRY_S = 5.0  # s between attempts to reach an absent server (an attempt blocks the tick)


def read_params() -> dict[str, Any]:
    """The node's private ROS parameters, defaults from :data:`PARAMS`."""
    return {k: ros.rospy.get_param("~" + k, default) for k, (default, _) in PARAMS.items()}


class Reconfigurer:
    """One dynamic_reconfigure server (``names``: ours -> its). Through
    ``dynamic_reconfigure.client.Client``: the test's stand-in (tests/ros_standin.py) is a real
    ``dynamic_reconfigure.server.Server``, so the Client works against it as against move_base;
    it casts each value to the server's declared type and refuses a name the server lacks."""

    def __init__(self, server: str, names: dict[str, str], timeout: float) -> None:
        self.server, self.names, self.timeout = server, names, float(timeout)
        self.client = None
        self._retry_at = 0.0
        self._warned_at = -float("inf")

    def connect(self) -> None:
        """Wait (up to the timeout) for the server and its parameter descriptions (the Client
        waits for them without a limit at its first update otherwise)."""
        self._retry_at = time.monotonic() + RETRY_S
        client = ros.Client(self.server, timeout=self.timeout)
        if client.get_group_descriptions(self.timeout) is None:
            client.close()
            raise RuntimeError(f"no parameter_descriptions within {self.timeout:g} s")
        self.client = client

    def update(self, params: dict[str, float]) -> dict[str, Any]:
        """Send the set's values (mapped, ints as int); the server's changes (clamping) back."""
        if self.client is None:
            if time.monotonic() < self._retry_at:
                raise RuntimeError(f"not reachable (next attempt within {RETRY_S:g} s)")
            self.connect()
        config = ros_config(params, self.names)
        try:
            got = self.client.update_configuration(dict(config))
        except Exception:
            self.client = None  # connect again (a restarted move_base)
            raise
        return {k: got[k] for k, v in config.items() if k in got and got[k] != v}

    def warn(self, message: str) -> None:
        """``message``, at most every 10 s for this server."""
        if time.monotonic() - self._warned_at >= 10.0:
            self._warned_at = time.monotonic()
            ros.rospy.logwarn(message)


class TunerNode:
    """The node (see the module): subscribes, ticks, reconfigures, publishes."""

    def __init__(self, cfg: dict[str, Any]) -> None:
        rospy = ros.rospy
        self.trigger, self.rate = str(cfg["trigger"]), float(cfg["rate"])
        self.sync_timeout = float(cfg["sync_timeout"])
        if self.trigger not in ("timer", "costmap"):
            raise ValueError(f"~trigger must be 'timer' or 'costmap', got {self.trigger!r}")
        if self.rate <= 0 or float(cfg["stale_after"]) <= 0:
            raise ValueError("~rate and ~stale_after must be positive")
        torch.set_num_threads(max(1, int(cfg["threads"])))
        files = {k: str(cfg[k]) or None for k in ("vae", "mdnrnn", "ddqn")}
        ensemble = [p.strip() for p in str(cfg["ensemble"]).split(",") if p.strip()]
        self.tuner = Tuner.load(
            str(cfg["run"]) or None, device=str(cfg["device"]), ensemble=ensemble, **files
        )
        g = self.tuner.costmap_geometry
        geometry = Geometry(
            int(g["size_cells"]),
            float(g["resolution"]),
            str(cfg["costmap_frame"]),
            float(cfg["resolution_tolerance"]),
        )
        self.reconfigurers = {
            target: Reconfigurer(str(server), name_map(names, default), cfg["reconfigure_timeout"])
            for target, server, names, default in (
                ("dwa", cfg["dwa_server"], cfg["dwa_names"], DWA_NAMES),
                ("inflation", cfg["inflation_server"], cfg["inflation_names"], INFLATION_NAMES),
            )
            if server
        }
        fallback = fallback_index(self.tuner.names, self.tuner.table, str(cfg["fallback_set"]))
        self.loop = TunerLoop(
            self.tuner,
            geometry,
            fallback,
            float(cfg["stale_after"]),
            bool(cfg["resample"]),
            tuple(self.reconfigurers),
            str(cfg["costmap_topic"]),
            str(cfg["odom_topic"]),
        )
        for r in self.reconfigurers.values():
            try:
                r.connect()
            except Exception as err:
                rospy.logwarn(f"ptdrl tuner: {r.server} not available yet ({err}): will retry")
        self._cond = threading.Condition()  # guards the latest inputs
        self._tick_lock = threading.Lock()  # one tick at a time (timer, cost-map, watchdog)
        self._costmap: Costmap | None = None
        self._costmap_time: float | None = None  # time.monotonic() of receipt
        self._velocity: tuple[float, float] | None = None
        self._odom_time: float | None = None
        self._odom_stamp = -float("inf")  # header stamp (s)
        self._twist: tuple[float, float] | None = None  # the last since the previous tick
        self.chosen_pub = rospy.Publisher("~chosen_set", ros.String, queue_size=10, latch=True)
        self.context_pub = rospy.Publisher("~context", ros.String, queue_size=100)
        # Subscribers last: a connected subscriber means a ready node.
        rospy.Subscriber(
            str(cfg["costmap_topic"]),
            ros.numpy_msg(ros.OccupancyGrid),  # data as an int8 array, no per-cell Python
            self._on_costmap,
            queue_size=1,
            buff_size=2**24,
        )
        rospy.Subscriber(str(cfg["odom_topic"]), ros.Odometry, self._on_odom, queue_size=10)
        rospy.Subscriber(str(cfg["cmd_vel_topic"]), ros.Twist, self._on_twist, queue_size=10)
        period = rospy.Duration(1.0 / self.rate)
        self.timer = rospy.Timer(period, self._on_timer)
        names = self.tuner.names
        rospy.loginfo(
            f"ptdrl tuner: sets {list(names)}, fallback '{names[fallback]}', trigger "
            f"{self.trigger} at {self.rate:g} Hz, cost-map {geometry.size_cells} cells at "
            f"{geometry.resolution:g} m, reconfiguring {[r.server for r in self.reconfigurers.values()]}"
        )

    def _on_costmap(self, msg: Any) -> None:
        cm = Costmap(
            msg.data,
            int(msg.info.width),
            int(msg.info.height),
            float(msg.info.resolution),
            str(msg.header.frame_id),
            msg.header.stamp.to_sec(),
        )
        with self._cond:
            self._costmap, self._costmap_time = cm, time.monotonic()
            if self.trigger == "costmap" and self.sync_timeout > 0:
                self._cond.wait_for(
                    lambda: (
                        self._odom_stamp >= cm.stamp
                        and (self._twist is not None or not self.loop.running)
                    ),
                    self.sync_timeout,
                )
        if self.trigger == "costmap":
            self.tick()

    def _on_odom(self, msg: Any) -> None:
        with self._cond:
            self._velocity = (msg.twist.twist.linear.x, msg.twist.twist.angular.z)
            self._odom_time, self._odom_stamp = time.monotonic(), msg.header.stamp.to_sec()
            self._cond.notify_all()

    def _on_twist(self, msg: Any) -> None:
        with self._cond:
            self._twist = (msg.linear.x, msg.angular.z)
            self._cond.notify_all()

    def _on_timer(self, _event: Any) -> None:
        if self.trigger == "costmap":  # the watchdog: cost-map ticks cover stale odometry
            with self._cond:
                last = self._costmap_time
            now = time.monotonic()
            if not self.loop.stale(now, last, now):
                return
        self.tick()

    def tick(self) -> Tick:
        """Decide, reconfigure the targets whose set differs, publish."""
        rospy = ros.rospy
        with self._tick_lock:
            with self._cond:
                inputs = (self._costmap, self._costmap_time, self._velocity, self._odom_time)
                twist, self._twist = self._twist, None
            tick = self.loop.tick(time.monotonic(), *inputs, cmd_vel=twist)
            if tick.log is not None:
                level, message = tick.log
                (rospy.logwarn if level == "warn" else rospy.loginfo)(f"ptdrl tuner: {message}")
            done = [t for t in tick.apply if self._reconfigure(t, tick)]
            self.chosen_pub.publish(ros.String(data=tick.name))
            record = {"stamp": rospy.get_time(), **tick.context(), "reconfigured": done}
            self.context_pub.publish(ros.String(data=json.dumps(record)))
            return tick

    def _reconfigure(self, target: str, tick: Tick) -> bool:
        r = self.reconfigurers[target]
        try:
            changed = r.update(tick.params)
        except Exception as err:  # a robot's node keeps running; the next tick retries
            r.warn(f"ptdrl tuner: could not set '{tick.name}' on {r.server}: {err!r} (retrying)")
            return False
        if changed:
            ros.rospy.logwarn(f"ptdrl tuner: {r.server} changed set '{tick.name}': {changed}")
        self.loop.mark_applied(target, tick.index)
        return True


def main() -> None:
    """``python -m ptdrl.ros.node [_param:=value ...]``."""
    rospy = ros.rospy
    rospy.init_node("ptdrl_tuner")
    try:
        TunerNode(read_params())
    except (ValueError, OSError, RuntimeError) as err:  # CheckpointError is a RuntimeError
        rospy.logfatal(f"ptdrl tuner: {err}")
        raise SystemExit(1) from err
    rospy.spin()


if __name__ == "__main__":
    main()
