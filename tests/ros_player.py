"""Plays a recorded simulator episode to the tuner node for tests/test_ros_node.py and records
what the node publishes, one JSON line each: ``{"kind": "context", "t": wall s, "data": {...}}``,
``{"kind": "mark", "name": ..., "t": ...}`` between phases, ``{"kind": "done"}`` at the end.

    python tests/ros_player.py <episode.npz> <out.jsonl> lockstep|timed [node name]

The episode (``grids [T, S, S]`` OccupancyGrid values, ``velocity [T, 2]``, ``cmd_vel [T, 2]``:
the twist sent after step t, ``resolution``, ``frame``) goes out on /odom, /cmd_vel and
/move_base/local_costmap/costmap, step ``t`` stamped ``1000 + t`` s.

* ``lockstep`` (the node's ``~trigger: costmap``): each step's twist (the previous step's
  command), odometry and cost-map, then the node's context for that stamp is awaited; then a
  cost-map at twice the resolution (stamp 2000) and the first step again (stamp 3000).
* ``timed`` (``~trigger: timer``): steps at 10 Hz until the node has chosen with the tuner; a
  pause until it reports ``fallback:stale``; steps again until the tuner is back (reset).
"""

from __future__ import annotations

import json
import sys
import threading
import time

import numpy as np

WAIT_S = 120.0  # generous: a loaded 2-core machine is slow, never wrong


def main() -> None:
    episode, out_path, mode = sys.argv[1:4]
    node = sys.argv[4] if len(sys.argv) > 4 else "/ptdrl_tuner"
    from ptdrl.ros import import_ros

    ros = import_ros()
    rospy = ros.rospy
    ep = np.load(episode)
    grids, velocity, cmd_vel = ep["grids"], ep["velocity"], ep["cmd_vel"]
    resolution, frame = float(ep["resolution"]), str(ep["frame"])
    out = open(out_path, "w", buffering=1)
    contexts: list[tuple[float, dict]] = []
    lock = threading.Lock()
    finished = threading.Event()  # "done" written: the last line, whatever the node still sends

    def write(record: dict) -> None:
        with lock:
            if not finished.is_set():
                out.write(json.dumps(record) + "\n")
                if record["kind"] == "done":
                    finished.set()

    def on_context(msg) -> None:
        t, data = time.time(), json.loads(msg.data)
        with lock:
            contexts.append((t, data))
        write({"kind": "context", "t": t, "data": data})

    def mark(name: str) -> float:
        t = time.time()
        write({"kind": "mark", "name": name, "t": t})
        return t

    def wait_for(what: str, pred) -> dict:
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline and not rospy.is_shutdown():
            with lock:
                hit = next((d for t, d in contexts if pred(t, d)), None)
            if hit is not None:
                return hit
            time.sleep(0.005)
        write({"kind": "timeout", "waiting_for": what})
        raise SystemExit(f"ros_player: no {what} within {WAIT_S} s")

    rospy.init_node("ptdrl_player")
    pub_costmap = rospy.Publisher(
        "/move_base/local_costmap/costmap", ros.OccupancyGrid, queue_size=10
    )
    pub_odom = rospy.Publisher("/odom", ros.Odometry, queue_size=10)
    pub_twist = rospy.Publisher("/cmd_vel", ros.Twist, queue_size=10)
    sub = rospy.Subscriber(node + "/context", ros.String, on_context, queue_size=1000)
    deadline = time.monotonic() + WAIT_S
    pubs = (pub_costmap, pub_odom, pub_twist)
    while not all(p.get_num_connections() for p in pubs) or not sub.get_num_connections():
        if time.monotonic() > deadline:
            raise SystemExit("ros_player: the node did not connect")
        time.sleep(0.05)
    mark("connected")

    def publish(step: int, stamp: float, twist: int | None, res: float = resolution) -> None:
        if twist is not None:
            msg = ros.Twist()
            msg.linear.x, msg.angular.z = (float(v) for v in cmd_vel[twist])
            pub_twist.publish(msg)
        odom = ros.Odometry()
        odom.header.stamp = rospy.Time.from_sec(stamp)
        odom.header.frame_id, odom.child_frame_id = frame, "base_link"
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = (float(v) for v in velocity[step])
        pub_odom.publish(odom)
        grid = ros.OccupancyGrid()
        grid.header.stamp, grid.header.frame_id = rospy.Time.from_sec(stamp), frame
        s = grids.shape[-1]
        grid.info.width = grid.info.height = s
        grid.info.resolution = res
        grid.info.origin.position.x = grid.info.origin.position.y = -s * res / 2
        grid.data = grids[step].astype(np.int8).ravel().tolist()
        pub_costmap.publish(grid)

    def replied(stamp: float):
        return lambda t, d: d["costmap_stamp"] == stamp

    n = len(grids)
    if mode == "lockstep":
        for step in range(n):
            publish(step, 1000.0 + step, step - 1 if step else None)
            wait_for(f"context of step {step}", replied(1000.0 + step))
        publish(0, 2000.0, n - 1, res=2 * resolution)  # another resolution: the fallback
        wait_for("context of the other resolution", replied(2000.0))
        publish(0, 3000.0, None)  # the training geometry again: a new route
        wait_for("context after the other resolution", replied(3000.0))
    elif mode == "timed":
        step = 0

        def play_until(what: str, pred) -> None:
            nonlocal step
            deadline = time.monotonic() + WAIT_S
            while True:
                with lock:
                    done = any(pred(t, d) for t, d in contexts)
                if done and step >= 20:
                    return
                if time.monotonic() > deadline:
                    raise SystemExit(f"ros_player: no {what} within {WAIT_S} s")
                publish(step % n, 1000.0 + step, (step - 1) % n if step else None)
                step += 1
                time.sleep(0.1)

        play_until("tuner choice", lambda t, d: d["reason"] == "tuner")
        pause = mark("pause")
        wait_for("fallback:stale", lambda t, d: t > pause and d["reason"] == "fallback:stale")
        resume = mark("resume")
        play_until(
            "tuner after the pause",
            lambda t, d: t > resume and d["reason"] == "tuner" and d["reset"],
        )
    else:
        raise SystemExit(f"ros_player: unknown mode {mode!r}")
    write({"kind": "done"})
    rospy.signal_shutdown("done")


if __name__ == "__main__":
    main()
