"""colcon (from PyPI, in the venv) sees every ROS package of the repository, and
a colcon build of the repository gives a working install (the path of people
with a full ROS 2 install)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

PACKAGES = {
    "orni": "ros.ament_python",
    "orni_msgs": "ros.ament_cmake",
    "orni_sim": "ros.ament_python",
    "orni_control": "ros.ament_python",
}


def _colcon(venv_prefix, args, cwd, env, timeout=120):
    cmd = [str(venv_prefix / "bin" / "colcon"), "--log-base", os.devnull, *map(str, args)]
    return subprocess.run(cmd, cwd=str(cwd), env=env, capture_output=True, text=True, timeout=timeout)


def _listed(stdout):
    out = {}
    for line in stdout.splitlines():
        parts = line.split("\t")
        if len(parts) == 3:
            out[parts[0]] = (parts[1], parts[2].strip("()"))
    return out


def test_plain_colcon_list_in_repo_root_shows_all_packages(venv_prefix, repo_root, ros_env):
    r = _colcon(venv_prefix, ["list"], repo_root, ros_env)
    assert r.returncode == 0, r.stderr
    got = _listed(r.stdout)
    assert {k: v[1] for k, v in got.items()} == PACKAGES, r.stdout
    assert got["orni"][0] == "." and got["orni_msgs"][0] == "orni_msgs"


def test_colcon_list_with_explicit_base_paths(venv_prefix, repo_root, ros_env, tmp_path):
    """From any directory (e.g. a workspace holding the clone in src/)."""
    r = _colcon(venv_prefix, ["list", "--base-paths", repo_root, repo_root / "orni_msgs",
                              repo_root / "orni_sim", repo_root / "orni_control"], tmp_path, ros_env)
    assert r.returncode == 0, r.stderr
    assert {k: v[1] for k, v in _listed(r.stdout).items()} == PACKAGES


def test_root_manifest_stops_the_crawl(venv_prefix, repo_root, ros_env, tmp_path):
    """Why colcon_defaults.yaml exists: crawling the root alone finds only `orni`."""
    r = _colcon(venv_prefix, ["list", "--base-paths", repo_root], tmp_path, ros_env)
    assert r.returncode == 0, r.stderr
    assert list(_listed(r.stdout)) == ["orni"]


def test_colcon_graph_dependencies(venv_prefix, repo_root, ros_env):
    r = _colcon(venv_prefix, ["list", "--topological-order", "--names-only"], repo_root, ros_env)
    order = r.stdout.split()
    assert order.index("orni_msgs") < order.index("orni_sim") < order.index("orni_control") < order.index("orni")


@pytest.fixture(scope="module")
def colcon_install(venv_prefix, repo_root, ros_env, tmp_path_factory):
    """`colcon build` of the whole repository into a temp workspace (about 20 s: rosidl + 3 python pkgs)."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    env = dict(ros_env)
    env["AMENT_PREFIX_PATH"] = str(venv_prefix)
    env["CMAKE_PREFIX_PATH"] = str(venv_prefix)
    t0 = time.monotonic()
    r = _colcon(venv_prefix, ["build", "--build-base", ws / "build", "--install-base", ws / "install",
                              "--cmake-args", f"-DPython3_EXECUTABLE={venv_prefix / 'bin' / 'python'}",
                              "-DBUILD_TESTING=OFF"], repo_root, env, timeout=400)
    dt = time.monotonic() - t0
    assert r.returncode == 0, f"colcon build failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    print(f"colcon build of the repository: {dt:.1f} s")
    return ws / "install"


def test_colcon_build_installs_each_package_once(colcon_install):
    inst = colcon_install
    assert (inst / "orni_sim" / "lib" / "orni_sim" / "plant").is_file()
    assert (inst / "orni_control" / "lib" / "orni_control" / "mrac").is_file()
    assert (inst / "orni_control" / "lib" / "orni_control" / "pilot").is_file()
    assert (inst / "orni" / "bin" / "orni").is_file()  # the CLI on PATH after sourcing
    assert (inst / "orni" / "lib" / "orni" / "orni").is_file()
    site = "lib/python%d.%d/site-packages" % sys.version_info[:2]
    # the run configuration in orni's share/; the aircraft file is orni_sim's package data, once
    assert (inst / "orni" / "share" / "orni" / "config" / "scenarios" / "default.yaml").is_file()
    assert not (inst / "orni" / "share" / "orni" / "config" / "slowhawk.yaml").exists()
    ac = inst / "orni_sim" / site / "orni_sim" / "config" / "slowhawk.yaml"
    assert ac.is_file() and ac.read_bytes() == (Path(__file__).resolve().parents[1] / "config" /
                                                "slowhawk.yaml").read_bytes()
    assert (inst / "orni_msgs" / site / "orni_msgs" / "msg" / "__init__.py").is_file()
    # the loopback Fast DDS profile (orni_sim.ros.network): package data, and a copy in share/
    prof = inst / "orni_sim" / site / "orni_sim" / "config" / "fastdds_loopback.xml"
    assert prof.is_file() and (inst / "orni_sim" / "share" / "orni_sim" / "config" / "fastdds_loopback.xml").is_file()
    assert prof.read_bytes() == (Path(__file__).resolve().parents[1] / "orni_sim" / "orni_sim" / "config" /
                                 "fastdds_loopback.xml").read_bytes()
    # the root package `orni` ships only python package orni/: no second copy of the others
    root_site = inst / "orni" / site
    assert sorted(p.name for p in root_site.iterdir() if not p.name.endswith(".egg-info")) == ["orni"]
    for pkg in ("orni_sim", "orni_control"):
        others = [p for p in (inst / pkg / site).iterdir() if not p.name.endswith(".egg-info")]
        assert [p.name for p in others] == [pkg]


def test_ros2_run_from_the_colcon_install(colcon_install, ros2_exe, ros_env, venv_prefix):
    """As after `source install/setup.bash`: the executable comes from install/, not from the venv."""
    inst = colcon_install
    site = "lib/python%d.%d/site-packages" % sys.version_info[:2]
    from orni_sim.ros.network import DDS_VARIABLES

    env = {k: v for k, v in ros_env.items() if k not in DDS_VARIABLES}   # the installed orni_sim decides
    pkgs = ["orni_msgs", "orni_sim", "orni_control", "orni"]
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([*(str(inst / p) for p in pkgs), str(venv_prefix)])
    env["PYTHONPATH"] = os.pathsep.join(str(inst / p / site) for p in pkgs)
    from ament_index_python.packages import get_package_prefix

    old = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = env["AMENT_PREFIX_PATH"]
    try:
        assert Path(get_package_prefix("orni_sim")) == inst / "orni_sim"
    finally:
        os.environ["AMENT_PREFIX_PATH"] = old or ""
    proc = subprocess.Popen([str(ros2_exe), "run", "orni_sim", "plant", "--ros-args", "-p", "duration_s:=7.0"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    out = ""
    deadline = time.monotonic() + 20
    while "resolved parameters" not in out and time.monotonic() < deadline and proc.poll() is None:
        out += proc.stdout.readline()
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=15)
    assert proc.returncode == 130, out + rest          # stopped cleanly by SIGINT: 128 + 2
    assert "duration_s=7.0" in out
    # the installed copy closed itself (the shim applied the policy first) with the installed profile
    prof = inst / "orni_sim" / site / "orni_sim" / "config" / "fastdds_loopback.xml"
    line = next((ln for ln in out.splitlines() if ln.startswith("plant: DDS: ")), "")
    assert line.startswith("plant: DDS: loopback only (") and f"profile {prof} " in line, out
    # the node really ran the installed copy
    probe = subprocess.run([str(venv_prefix / "bin" / "python"), "-c",
                            "import orni_sim, orni_msgs; print(orni_sim.__file__); print(orni_msgs.__file__)"],
                           capture_output=True, text=True, env=env, cwd="/")
    files = probe.stdout.split()
    assert files[0].startswith(str(inst / "orni_sim")) and files[1].startswith(str(inst / "orni_msgs")), probe
