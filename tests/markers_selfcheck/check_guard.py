"""Run only by tests/test_markers.py (not collected by `make test`: the name is not test_*.py): a `unit`
test that starts ROS must fail with the line naming tests/conftest.py; one that does not, passes."""
import subprocess
import sys


def test_unit_that_calls_rclpy_init():
    import rclpy

    rclpy.init()


def test_unit_that_starts_orni_run():
    subprocess.run([sys.executable, "-m", "orni", "run", "no_such_scenario"], capture_output=True, timeout=60)


def test_unit_that_starts_a_node_executable():
    subprocess.run(["/nonexistent/lib/orni_sim/plant", "--ros-args"], capture_output=True)


def test_unit_that_runs_orni_sim_help():
    r = subprocess.run([sys.executable, "-m", "orni", "sim", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "scenario" in r.stdout


def test_ros_by_its_fixture(ros_env):
    assert ros_env["ROS_DOMAIN_ID"]
