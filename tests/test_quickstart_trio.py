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
