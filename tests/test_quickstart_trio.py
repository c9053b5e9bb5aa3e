"""The quick start by hand: `ros2 run orni_sim plant`, `ros2 run orni_control mrac --ros-args -p mode:=pd`
and `ros2 run orni_control pilot`, three processes as in three terminals, with nothing but their defaults
(issue 20).  The plant flies its run and exits 0; the mrac and the pilot, ROS servers, keep running and say
in one line that the plant has ended; Ctrl-C stops them (exit 130)."""
from __future__ import annotations

from sil_util import start, stop, wait_log

NEEDLE = "the plant has ended (no publisher on /orni/state any more); this node keeps running until stopped"


def test_three_terminals_fly_and_say_when_the_plant_has_ended(tmp_path, ros_env):
    mrac = start("orni_control", "mrac", {"mode": "pd"}, ros_env, tmp_path / "mrac.log")
    pilot = start("orni_control", "pilot", {}, ros_env, tmp_path / "pilot.log")
    plant = start("orni_sim", "plant", {"duration_s": 2.0}, ros_env, tmp_path / "plant.log")
    try:
        assert plant.wait(timeout=180) == 0, (tmp_path / "plant.log").read_text()[-3000:]
        plant_log = (tmp_path / "plant.log").read_text()
        assert "controller matched: running" in plant_log, plant_log[-2000:]
        for name, proc in (("mrac", mrac), ("pilot", pilot)):
            text = wait_log(tmp_path / f"{name}.log", NEEDLE, proc, timeout_s=30)
            assert proc.poll() is None and text.count(NEEDLE) == 1, text[-2000:]
        mrac_log = (tmp_path / "mrac.log").read_text()
        assert "answered 0 states" not in mrac_log
    finally:
        rcs = [stop(p) for p in (mrac, pilot, plant)]
    assert rcs[:2] == [130, 130], rcs
    assert "answered 401 states" in (tmp_path / "mrac.log").read_text()


def test_mrac_makes_its_tail_command_publisher_again_when_no_subscriber_matches(tmp_path, ros_env):
    """Lockstep start-up: a plant that publishes /orni/state but whose /orni/tail_cmd subscription never matches
    (here: there is none, as when Fast DDS loses an endpoint announcement) gets a fresh TailCommand publisher
    from the mrac every CMD_REANNOUNCE_S (5 s), each said in one line; the waiting counts are logged every 10 s."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from orni_msgs.msg import PilotCommand, State

    from orni_sim.ros import topics as T

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("half_plant", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    node.create_publisher(State, T.TOPIC_STATE, T.qos_reliable())            # a plant without its subscription
    node.create_publisher(PilotCommand, T.TOPIC_PILOT_CMD, T.qos_reliable())  # and a pilot
    log = tmp_path / "mrac.log"
    mrac = start("orni_control", "mrac", {"mode": "pd"}, ros_env, log)
    try:
        t_end = __import__("time").monotonic() + 60
        needle = "/orni/tail_cmd: no subscriber matched in 5 s while the plant publishes /orni/state; creating"
        while __import__("time").monotonic() < t_end and log.read_text().count(needle) < 2 and mrac.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        text = log.read_text()
        assert text.count(needle) >= 2, text[-3000:]
        assert "start-up: waiting: /orni/state publishers 1, /orni/pilot_cmd publishers 1, /orni/tail_cmd subscribers 0" \
            in text, text[-3000:]
    finally:
        assert stop(mrac) == 130
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
