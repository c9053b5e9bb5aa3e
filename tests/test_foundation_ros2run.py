"""`ros2 run` on the pip-only machine: executables resolve through the ament index
as ros2run does, nodes answer --ros-args, stop cleanly, and bad input is refused
with one clear line."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

EXECUTABLES = {"orni_sim": ["plant"], "orni_control": ["mrac", "pilot"]}


def _start(cmd, env, ready="resolved parameters", timeout_s=20.0):
    """Start a node; return (proc, output so far) once its log shows ``ready``."""
    proc = subprocess.Popen([str(c) for c in cmd], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env)
    out = ""
    deadline = time.monotonic() + timeout_s
    while ready not in out:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None or time.monotonic() > deadline:
                break
            continue
        out += line
    if ready in out:
        time.sleep(0.3)  # let the node reach its spin loop
    else:
        proc.kill()
        rest, _ = proc.communicate()
        raise AssertionError(f"{cmd} did not become ready (exit {proc.returncode}):\n{out}{rest}")
    return proc, out


def _stop(proc, sig):
    proc.send_signal(sig)
    rest, _ = proc.communicate(timeout=15)
    return proc.returncode, rest


def _run(cmd, env, timeout=30, **kw):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env, timeout=timeout, **kw)


def _nonblank(text):
    return [ln for ln in text.splitlines() if ln.strip()]


# -----------------------------------------------------------------------------
# resolution exactly as ros2run does it
# -----------------------------------------------------------------------------
@pytest.mark.parametrize("pkg,exe", [(p, e) for p, es in EXECUTABLES.items() for e in es])
def test_executables_resolve_through_ament_index(ros_env, venv_prefix, pkg, exe):
    from ament_index_python.packages import get_package_prefix, get_packages_with_prefixes

    prefix = Path(get_package_prefix(pkg))
    assert prefix.resolve() == venv_prefix.resolve()
    path = prefix / "lib" / pkg / exe
    assert path.is_file() and os.access(path, os.X_OK), path
    assert path.read_text().splitlines()[0] == f"#!{venv_prefix / 'bin' / 'python'}"
    pkgs = get_packages_with_prefixes()
    for name in ("orni", "orni_sim", "orni_control", "orni_msgs"):
        assert name in pkgs, f"{name} not registered in the ament index"
    assert (prefix / "share" / pkg / "package.xml").is_file()


def test_console_script_names_match_setup_py(repo_root, venv_prefix):
    """lib/<pkg>/ holds exactly the executables that <pkg>/setup.py declares (one-line additions)."""
    import ast

    for pkg, exes in {**EXECUTABLES, "orni": []}.items():
        tree = ast.parse(((repo_root / pkg) if pkg != "orni" else repo_root).joinpath("setup.py").read_text())
        declared = None
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "EXECUTABLES" for t in node.targets):
                declared = ast.literal_eval(node.value)
        assert declared is not None, f"{pkg}/setup.py has no EXECUTABLES dict"
        libdir = venv_prefix / "lib" / pkg
        installed = sorted(p.name for p in libdir.iterdir() if os.access(p, os.X_OK)) if libdir.is_dir() else []
        assert installed == sorted(declared)
        assert set(exes) <= set(declared)
    assert (venv_prefix / "bin" / "orni").is_file()  # the CLI stays on PATH
    assert not (venv_prefix / "bin" / "plant").exists()  # node executables live in lib/<pkg>/ only


# -----------------------------------------------------------------------------
# ros2 run: start, parameters, clean stop
# -----------------------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_plant_answers_ros_args_and_stops_cleanly(ros2_exe, ros_env, sig):
    proc, out = _start([ros2_exe, "run", "orni_sim", "plant", "--ros-args",
                        "-p", "physics_dt_s:=0.0025", "-p", "substeps:=2", "-p", "timing:=realtime"], ros_env)
    assert "physics_dt_s=0.0025" in out and "substeps=2" in out and "timing=realtime" in out
    assert "control_rate_hz=200.0" in out  # derived: 1 / (2 * 0.0025 s)
    time.sleep(0.2)
    rc, rest = _stop(proc, sig)
    assert rc == 128 + sig, f"exit {rc} after {sig.name}:\n{out}{rest}"     # stopped cleanly by signal N: 128+N
    assert "Traceback" not in out + rest


def test_repeated_sigterm_never_hangs(ros2_exe, ros_env):
    """rclpy 9.1.2's own SIGTERM handling lost the wake-up on 4 of 40 stops of a plain
    rclpy.spin() node here; orni nodes handle SIGTERM themselves.  Six stops in a row."""
    for _ in range(6):
        proc, out = _start([ros2_exe, "run", "orni_control", "mrac"], ros_env)
        time.sleep(0.2)
        t0 = time.monotonic()
        rc, rest = _stop(proc, signal.SIGTERM)
        assert rc == 128 + signal.SIGTERM and time.monotonic() - t0 < 5.0, out + rest


def test_plant_params_file(ros2_exe, ros_env, tmp_path):
    pf = tmp_path / "plant.yaml"
    pf.write_text("plant:\n  ros__parameters:\n    duration_s: 12.5\n    cm_alpha_scale: -0.5\n")
    proc, out = _start([ros2_exe, "run", "orni_sim", "plant", "--ros-args", "--params-file", pf], ros_env)
    rc, rest = _stop(proc, signal.SIGINT)
    assert rc == 130
    assert "duration_s=12.5" in out and "cm_alpha_scale=-0.5" in out


@pytest.mark.parametrize("mode", ["pi", "pd"])
def test_mrac_modes(ros2_exe, ros_env, mode):
    proc, out = _start([ros2_exe, "run", "orni_control", "mrac", "--ros-args", "-p", f"mode:={mode}",
                        "-p", "adaptation:=false"], ros_env)
    rc, rest = _stop(proc, signal.SIGTERM)
    assert rc == 143, out + rest
    assert f"mode={mode}" in out and "adaptation=false" in out


def test_pilot_starts_and_stops(ros2_exe, ros_env):
    proc, out = _start([ros2_exe, "run", "orni_control", "pilot", "--ros-args", "-p", "amplitude_radps:=0.2",
                        "-p", "rate_hz:=100"], ros_env)
    rc, rest = _stop(proc, signal.SIGINT)
    assert rc == 130
    assert "amplitude_radps=0.2" in out and "rate_hz=100.0" in out  # int accepted for a float parameter


def test_prefix_option(ros2_exe, ros_env):
    """--prefix goes before the executable, as in ros2run."""
    r = _run([ros2_exe, "run", "--prefix", "env ORNI_PREFIX_SEEN=1 printenv ORNI_PREFIX_SEEN", "orni_sim", "plant"],
             ros_env)
    # `printenv NAME path...` prints the value and ignores the rest -> proves the prefix ran first
    assert r.stdout.strip().splitlines()[0] == "1", r.stdout + r.stderr


# -----------------------------------------------------------------------------
# bad input: one clear line, non-zero exit
# -----------------------------------------------------------------------------
def test_unknown_executable(ros2_exe, ros_env):
    r = _run([ros2_exe, "run", "orni_sim", "nosuch"], ros_env)
    assert r.returncode != 0
    lines = _nonblank(r.stderr)
    assert len(lines) == 1 and "No executable found" in lines[0] and "nosuch" in lines[0], r.stderr


def test_unknown_package(ros2_exe, ros_env):
    r = _run([ros2_exe, "run", "nosuch_pkg", "plant"], ros_env)
    assert r.returncode != 0
    assert _nonblank(r.stderr) == ["ros2: Package 'nosuch_pkg' not found"]


def test_bad_mode_names_allowed_values(ros2_exe, ros_env):
    r = _run([ros2_exe, "run", "orni_control", "mrac", "--ros-args", "-p", "mode:=xyz"], ros_env)
    assert r.returncode != 0
    errs = [ln for ln in _nonblank(r.stderr) if "error" in ln]
    assert len(errs) == 1, r.stderr
    assert "'mode'" in errs[0] and "xyz" in errs[0] and "pi, pd" in errs[0]
    assert "Traceback" not in r.stderr + r.stdout


@pytest.mark.parametrize("args,needle", [
    (["orni_sim", "plant", "--ros-args", "-p", "substeps:=0"], "'substeps'"),
    (["orni_sim", "plant", "--ros-args", "-p", "physics_dt_s:=fast"], "'physics_dt_s'"),
    (["orni_sim", "plant", "--ros-args", "-p", "nosuch:=1"], "'nosuch': unknown parameter"),
    (["orni_control", "mrac", "--ros-args", "-p", "adaptation:=maybe"], "'adaptation'"),
    (["orni_control", "pilot", "--ros-args", "-p", "command:=csv"], "'csv_file'"),
    (["orni_control", "mrac", "stray"], "unexpected argument 'stray'"),
])
def test_bad_parameters(ros2_exe, ros_env, args, needle):
    r = _run([ros2_exe, "run", *args], ros_env)
    assert r.returncode == 2, r.stdout + r.stderr
    errs = [ln for ln in _nonblank(r.stderr) if ": error: " in ln]
    assert len(errs) == 1 and needle in errs[0], r.stderr
    assert "Traceback" not in r.stderr


def test_other_verbs_need_full_ros(ros2_exe, ros_env):
    r = _run([ros2_exe, "bag", "record", "-a"], ros_env)
    assert r.returncode != 0
    lines = _nonblank(r.stderr)
    assert len(lines) == 1 and "full ROS 2 install" in lines[0] and "ros2 topic" in lines[0]


_TALKER = """
import sys, time, rclpy
from std_msgs.msg import String
from orni_sim.ros.env import ensure_ros_env
ensure_ros_env()
rclpy.init()
n = rclpy.create_node("orni_test_talker")
p = n.create_publisher(String, "/orni_test/chatter", 10)
end = time.monotonic() + float(sys.argv[1])
k = 0
while time.monotonic() < end:
    m = String(); m.data = f"hello {k}"; p.publish(m); k += 1
    rclpy.spin_once(n, timeout_sec=0.02)
"""


def test_topic_list_echo_hz_in_the_pip_venv(ros2_exe, ros_env, venv_python):
    """ros2 topic list / echo / hz (orni/cli/ros2_topic.py) see a publisher on the test's own domain."""
    talker = subprocess.Popen([str(venv_python), "-c", _TALKER, "25"], env=ros_env)
    try:
        r = _run([ros2_exe, "topic", "list", "-t"], ros_env)
        assert r.returncode == 0, r.stderr
        assert "/orni_test/chatter [std_msgs/msg/String]" in r.stdout.splitlines()
        r = _run([ros2_exe, "topic", "echo", "/orni_test/chatter", "--once"], ros_env)
        assert r.returncode == 0, r.stderr
        assert r.stdout.startswith("data: hello ") and r.stdout.rstrip().endswith("---")
        r = _run([ros2_exe, "topic", "hz", "/orni_test/chatter", "--count", "2"], ros_env)
        assert r.returncode == 0, r.stderr
        rates = [float(ln.split(":")[1]) for ln in r.stdout.splitlines() if ln.startswith("average rate:")]
        assert len(rates) == 2 and all(10.0 < x < 100.0 for x in rates), r.stdout     # ~50 Hz, a loaded machine
        r = _run([ros2_exe, "topic", "echo", "/no/such/topic", "--once"], ros_env)
        assert r.returncode != 0 and "no topic '/no/such/topic'" in r.stderr and "Traceback" not in r.stderr
    finally:
        talker.kill()
        talker.wait()


# -----------------------------------------------------------------------------
# never shadow a real ros2; environment defaults
# -----------------------------------------------------------------------------
def test_real_ros2_on_path_wins(ros2_exe, ros_env, tmp_path):
    fake = tmp_path / "realros" / "ros2"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\necho REAL-ROS2 \"$@\"\n")
    fake.chmod(0o755)
    env = dict(ros_env)
    env["PATH"] = os.pathsep.join([str(ros2_exe.parent), str(fake.parent), env["PATH"]])  # shim first
    r = _run([ros2_exe, "run", "orni_sim", "plant"], env)
    assert r.returncode == 0 and r.stdout.strip() == "REAL-ROS2 run orni_sim plant"


def test_shim_is_not_mistaken_for_a_real_ros2(ros2_exe, ros_env, repo_root):
    """Both the source shim and the installed copy on PATH: neither execs the other."""
    env = dict(ros_env)
    env["PATH"] = os.pathsep.join([str(repo_root / "tools"), str(ros2_exe.parent), env["PATH"]])
    r = _run([repo_root / "tools" / "ros2", "run", "orni_sim", "nosuch"], env)
    assert r.returncode != 0 and "No executable found" in r.stderr


def test_shim_sets_loopback_dds(ros2_exe, ros_env):
    """The shim applies orni_sim.ros.network: the loopback profile by default, a user's choice kept."""
    from orni_sim.ros.network import DDS_VARIABLES, profile_path

    env = {k: v for k, v in ros_env.items() if k not in (*DDS_VARIABLES, "AMENT_PREFIX_PATH")}
    show = "printenv FASTDDS_DEFAULT_PROFILES_FILE ROS_AUTOMATIC_DISCOVERY_RANGE AMENT_PREFIX_PATH"
    r = _run([ros2_exe, "run", "--prefix", show, "orni_sim", "plant"], env)
    out = r.stdout.split()
    assert len(out) == 3, r.stdout + r.stderr
    assert Path(out[0]).samefile(profile_path()) and out[1] == "SYSTEM_DEFAULT", r.stdout
    assert str(ros2_exe.parent.parent) in out[2].split(os.pathsep), r.stdout
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"  # a user's choice is kept, and no profile is added
    r = _run([ros2_exe, "run", "--prefix", "printenv ROS_AUTOMATIC_DISCOVERY_RANGE FASTDDS_DEFAULT_PROFILES_FILE",
              "orni_sim", "plant"], env)
    assert r.stdout.split() == ["SUBNET"], r.stdout + r.stderr
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "NEARBY"  # bad input: one line naming the variable, exit 2
    r = _run([ros2_exe, "run", "orni_sim", "plant"], env)
    assert r.returncode == 2 and _nonblank(r.stderr) == [
        "ros2: error: ROS_AUTOMATIC_DISCOVERY_RANGE: 'NEARBY' is not one of OFF, LOCALHOST, SUBNET, SYSTEM_DEFAULT"], r.stderr


# -----------------------------------------------------------------------------
# missing / broken venv: the message names the repairing command
# -----------------------------------------------------------------------------
def _fake_checkout(tmp_path, repo_root):
    root = tmp_path / "checkout"
    (root / "tools").mkdir(parents=True)
    shutil.copy2(repo_root / "tools" / "ros2", root / "tools" / "ros2")
    return root


def _plain_env(ros_env):
    """The environment of a shell outside the venv: no venv on PATH, system python3."""
    env = {k: v for k, v in ros_env.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "ORNI_VENV")}
    env["PATH"] = os.pathsep.join(p for p in env["PATH"].split(os.pathsep) if ".venv" not in p)
    return env


def test_missing_venv_says_how_to_create_it(tmp_path, repo_root, ros_env):
    root = _fake_checkout(tmp_path, repo_root)
    r = _run(["python3", root / "tools" / "ros2", "run", "orni_sim", "plant"], _plain_env(ros_env))
    assert r.returncode != 0
    lines = _nonblank(r.stderr)
    assert len(lines) == 1 and "missing" in lines[0] and "make venv" in lines[0], r.stderr


def test_broken_venv_says_how_to_repair_it(tmp_path, repo_root, ros_env):
    root = _fake_checkout(tmp_path, repo_root)
    (root / ".venv" / "bin").mkdir(parents=True)
    (root / ".venv" / "bin" / "python").symlink_to(tmp_path / "gone" / "python3.11")  # dangling
    r = _run(["python3", root / "tools" / "ros2", "run", "orni_sim", "plant"], _plain_env(ros_env))
    assert r.returncode != 0
    lines = _nonblank(r.stderr)
    assert len(lines) == 1 and "broken" in lines[0] and "make venv" in lines[0], r.stderr


def test_bootstrap_check_reports_missing_and_broken(tmp_path, repo_root, ros_env):
    env = _plain_env(ros_env)
    env["ORNI_VENV"] = str(tmp_path / "novenv")
    r = _run(["python3", repo_root / "tools" / "bootstrap.py", "--check"], env)
    assert r.returncode == 1
    assert "missing" in r.stderr and "make venv" in r.stderr
    broken = tmp_path / "broken"
    (broken / "bin").mkdir(parents=True)
    (broken / "bin" / "python").symlink_to("/nonexistent/python3.11")
    env["ORNI_VENV"] = str(broken)
    r = _run(["python3", repo_root / "tools" / "bootstrap.py", "--check"], env)
    assert r.returncode == 1 and "broken" in r.stderr and "make venv" in r.stderr, r.stderr


def test_bootstrap_check_passes_on_the_real_venv(repo_root, venv_prefix, ros_env):
    env = _plain_env(ros_env)
    env["ORNI_VENV"] = str(venv_prefix)
    r = _run(["python3", repo_root / "tools" / "bootstrap.py", "--check"], env, timeout=120)
    assert r.returncode == 0, r.stderr
