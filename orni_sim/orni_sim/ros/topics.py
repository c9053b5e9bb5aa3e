"""Topic and service names and the QoS of the SIL graph: their one definition (docs/nodes.md, "Topics and QoS").

docs/nodes.md is generated from it: after a change, run ``.venv/bin/python tools/gen_docs.py nodes``
(tests/test_docs_generated.py fails until then).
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

#: ``run_id`` -- the field of State, TailCommand, PilotCommand and ControllerStatus (right after
#: ``step``) and the parameter of every orni node that names the run a message belongs to.  ``orni
#: run`` draws one per run (:func:`new_run_id`); nodes started on their own keep 0.  A node takes
#: only its own run's messages: another run's are counted apart ("foreign") and dropped, so two
#: runs that share a ROS_DOMAIN_ID cannot steer each other.  ``/clock`` (rosgraph_msgs/Clock) has
#: no such field, so no orni node subscribes it: the pilot follows the plant on /orni/state, and
#: a recorder with a run_id writes its run's /clock from that run's States.
RUN_ID = "run_id"
RUN_ID_MAX = 2 ** 32 - 1


def new_run_id() -> int:
    """A random run id in 1..2**32-1 (0 is "nodes started on their own")."""
    import secrets

    return 1 + secrets.randbelow(RUN_ID_MAX)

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


