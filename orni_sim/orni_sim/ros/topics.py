"""Topic and service names and the QoS of the SIL graph: their one definition (README "Topics").

Keep the README table in sync.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

TOPIC_STATE = "/orni/state"
TOPIC_TAIL_CMD = "/orni/tail_cmd"
TOPIC_PILOT_CMD = "/orni/pilot_cmd"
TOPIC_STATUS = "/orni/controller_status"
TOPIC_CLOCK = "/clock"
SRV_SET_FAILURE = "/orni/plant/set_failure"
#: header.frame_id of orni_msgs/State (the world frame its position and orientation are given in)
STATE_FRAME_ID = "world"

#: history depth of every orni publisher / subscription: one message per control step is in
#: flight in lockstep, but the recorder and viewer may lag behind by many steps; a reliable
#: writer keeps this many samples for them (10000 = 50 s of sim time at 200 Hz, longer than the
#: default 30-s scenario: a recorder that lags behind a lockstep run on a loaded 2-core machine
#: still receives every sample; with 1000 a loaded CI run lost ~2 % of the states)
QOS_DEPTH = 10000


def qos_reliable(depth: int = QOS_DEPTH):
    """Reliable, keep-last ``depth``, volatile: /orni/state, /orni/tail_cmd, /orni/pilot_cmd,
    /orni/controller_status and /clock (a best-effort /clock subscriber still matches)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def stamp_from_s(header_stamp, t_s: float) -> None:
    """Set a builtin_interfaces/Time from sim seconds (rounded to the nearest ns)."""
    ns = int(round(float(t_s) * 1e9))
    header_stamp.sec, header_stamp.nanosec = divmod(ns, 1_000_000_000)


