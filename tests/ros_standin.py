"""A stand-in for move_base in tests/test_ros_node.py: real dynamic_reconfigure servers for
DWAPlannerROS and the local cost-map's inflation layer (ROS Noetic's parameter names and types,
a subset), recording every set_parameters request as a JSON line (server, wall time, the values
by type as they came: ints, doubles, bools, strs). The first line, ``{"ready": true}``, is
written once both serve.

    python tests/ros_standin.py <calls.jsonl> [dwa server] [inflation server]
"""

from __future__ import annotations

import json
import sys
import time
from types import SimpleNamespace

# (name, type, default, min, max) as in dwa_local_planner/cfg/DWAPlanner.cfg and
# costmap_2d/cfg/InflationPlugin.cfg (ROS Noetic).
DWA = [
    ("max_vel_x", "double", 0.55, 0.0, 20.0),
    ("max_vel_theta", "double", 1.0, 0.0, 20.0),
    ("vx_samples", "int", 3, 1, 300),
    ("vth_samples", "int", 20, 1, 300),
    ("occdist_scale", "double", 0.01, 0.0, 5.0),
    ("path_distance_bias", "double", 32.0, 0.0, 100.0),
    ("goal_distance_bias", "double", 24.0, 0.0, 100.0),
    ("sim_time", "double", 1.7, 0.0, 60.0),
]
INFLATION = [
    ("enabled", "bool", True, False, True),
    ("cost_scaling_factor", "double", 10.0, 0.0, 100.0),
    ("inflation_radius", "double", 0.55, 0.0, 50.0),
    ("inflate_unknown", "bool", False, False, True),
]


TYPES = ("ints", "doubles", "bools", "strs")  # the fields of dynamic_reconfigure/Config


def config_type(params: list[tuple]) -> SimpleNamespace:
    """What dynamic_reconfigure's Server reads of a generated ``<Name>Config`` module."""
    description = {
        "name": "Default",
        "type": "",
        "state": True,
        "cstate": "true",
        "id": 0,
        "parent": 0,
        "groups": [],
        "parameters": [
            {"name": n, "type": t, "level": 0, "description": n, "edit_method": ""}
            for n, t, *_ in params
        ],
    }
    return SimpleNamespace(
        config_description=description,
        defaults={n: d for n, _, d, _, _ in params},
        min={n: lo for n, _, _, lo, _ in params},
        max={n: hi for n, _, _, _, hi in params},
    )


def main() -> None:
    out_path = sys.argv[1]
    dwa = sys.argv[2] if len(sys.argv) > 2 else "/move_base/DWAPlannerROS"
    inflation = sys.argv[3] if len(sys.argv) > 3 else "/move_base/local_costmap/inflation_layer"
    from ptdrl.ros import import_ros

    rospy = import_ros().rospy
    from dynamic_reconfigure.server import Server

    out = open(out_path, "a", buffering=1)

    class RecordingServer(Server):
        def _set_callback(self, req):
            c = req.config
            record = {
                "server": self.ns.rstrip("/"),
                "time": time.time(),
                **{k: {p.name: p.value for p in getattr(c, k)} for k in TYPES},
            }
            out.write(json.dumps(record) + "\n")
            return super()._set_callback(req)

    rospy.init_node("move_base_standin")
    servers = [
        RecordingServer(config_type(DWA), lambda config, level: config, dwa),
        RecordingServer(config_type(INFLATION), lambda config, level: config, inflation),
    ]
    out.write(json.dumps({"ready": True, "servers": [s.ns for s in servers]}) + "\n")
    rospy.spin()


if __name__ == "__main__":
    main()
