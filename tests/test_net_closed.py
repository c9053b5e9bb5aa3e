"""Closed to the network (issue 15): no host but this one can reach the stack.

* The DDS policy (orni_sim.ros.network): pure decisions on environments, bad values, the profile.
* ``orni run`` with the DDS environment unset: every socket of every process it starts
  (recorder, viewer, pilot, mrac, plant) is bound to 127.0.0.1 -- read from /proc and from ``ss``;
  ``orni run --dds open`` (in a namespace of its own) reaches every node.
* Two hosts: network namespaces A and B on a veth pair.  A runs plant, mrac and pilot with the
  user's DDS environment unset (the nodes apply the policy themselves); B, with its own /dev/shm,
  runs a plain rclpy participant with ``ROS_STATIC_PEERS=<A>`` on the same domain.  Closed: B
  discovers no orni topic, the TailCommands it publishes never reach the plant, A holds no socket
  off loopback, and the data between A's nodes goes through shared memory.  With the documented
  switch ``ORNI_DDS=open`` the same test shows B getting in (so the test can fail).

Run as ``python tests/test_net_closed.py peer ...`` this file is B's participant.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from net_util import TwoHosts, children, netns_capability, sockets_of, ss_sockets  # noqa: E402

ORNI_TOPICS = ("/orni/state", "/orni/tail_cmd", "/orni/pilot_cmd", "/orni/controller_status", "/clock")
#: what the user may have set: removed for "the user's DDS environment unset"
USER_DDS = ("ORNI_DDS", "FASTDDS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS",
            "ROS_DISCOVERY_SERVER", "RMW_IMPLEMENTATION", "ORNI_DDS_DECIDED")


# =============================================================================================
# 1. the policy, on plain dicts
# =============================================================================================
def _decide(**env):
    from orni_sim.ros.network import apply_dds_policy

    e = dict(env)
    cfg = apply_dds_policy(e)
    return cfg, e


def test_default_is_the_loopback_profile():
    from orni_sim.ros.network import profile_path

    cfg, env = _decide()
    assert cfg.mode == "loopback" and cfg.closed and cfg.reason == "default"
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(profile_path())
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    # a child process inherits this environment: it decides the same
    cfg2, env2 = _decide(**env)
    assert cfg2.mode == "loopback" and env2 == env


def test_localhost_and_off_are_carried_out_by_the_profile():
    cfg, env = _decide(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    assert cfg.mode == "loopback" and "LOCALHOST" in cfg.reason and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert "LOCALHOST" in cfg.describe() and "SYSTEM_DEFAULT" in cfg.describe()
    cfg, env = _decide(ROS_AUTOMATIC_DISCOVERY_RANGE="OFF")
    assert cfg.mode == "loopback" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "OFF"
    assert "FASTDDS_DEFAULT_PROFILES_FILE" in env


@pytest.mark.parametrize("env,reason", [
    ({"ORNI_DDS": "open"}, "ORNI_DDS=open"),
    ({"ORNI_DDS": "OPEN", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, "ORNI_DDS=open"),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, "SUBNET"),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "system_default"}, "SYSTEM_DEFAULT"),
    ({"ROS_STATIC_PEERS": "192.168.7.2"}, "ROS_STATIC_PEERS=192.168.7.2"),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "10.0.0.9"}, "ROS_STATIC_PEERS"),
    ({"ROS_DISCOVERY_SERVER": "10.0.0.1:11811"}, "ROS_DISCOVERY_SERVER"),
])
def test_a_users_open_choice_is_kept_untouched(env, reason):
    cfg, out = _decide(**env)
    assert cfg.mode == "open" and not cfg.closed and reason in cfg.reason
    assert out == env                                   # nothing set, nothing overridden
    assert cfg.describe().startswith("OPEN (")


def test_open_drops_an_inherited_orni_profile_and_names_a_users(tmp_path):
    _, closed = _decide()                                # what an orni parent passes on
    cfg, out = _decide(**closed, ORNI_DDS="open")        # e.g. `orni run --dds open` from that shell
    assert cfg.mode == "open" and "FASTDDS_DEFAULT_PROFILES_FILE" not in out and cfg.profile is None
    prof = tmp_path / "mine.xml"
    prof.write_text("<dds/>")
    cfg, out = _decide(ORNI_DDS="open", FASTDDS_DEFAULT_PROFILES_FILE=str(prof))
    assert out["FASTDDS_DEFAULT_PROFILES_FILE"] == str(prof) and str(prof) in cfg.describe()


def test_a_users_profile_is_used_as_it_is(tmp_path):
    prof = tmp_path / "mine.xml"
    prof.write_text("<dds/>")
    env = {"FASTDDS_DEFAULT_PROFILES_FILE": str(prof)}
    cfg, out = _decide(**env)
    assert cfg.mode == "profile" and cfg.profile == str(prof) and out == env
    env2 = {"FASTDDS_DEFAULT_PROFILES_FILE": str(prof), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    cfg, out = _decide(**env2)
    assert cfg.mode == "profile" and out == env2        # not even the discovery range is touched
    # ORNI_DDS=loopback forces ours, and says what it overrides
    cfg, out = _decide(ORNI_DDS="loopback", **env2)
    assert cfg.mode == "loopback" and str(prof) in cfg.reason and out["FASTDDS_DEFAULT_PROFILES_FILE"] != str(prof)


def test_a_child_says_why_its_parent_chose_loopback(tmp_path):
    """A node started by an orni process (orni run, the shim) names the parent's reason -- 'default' when the
    user set nothing -- not an inherited profile; the shipped profile exported by hand is said to be the user's."""
    from orni_sim.ros.network import DECIDED_VAR, main, profile_path

    _, parent = _decide()
    cfg, out = _decide(**parent)
    assert cfg.reason == "default; applied by the orni process that started this one" and out == parent
    assert cfg.describe().startswith("loopback only (default; applied by the orni process that started this one)")
    cfg, out = _decide(**_decide(ROS_AUTOMATIC_DISCOVERY_RANGE="OFF")[1])        # a grandchild: the same words
    cfg, out = _decide(**out)
    assert cfg.reason == "your ROS_AUTOMATIC_DISCOVERY_RANGE=OFF; applied by the orni process that started this one"
    cfg, out = _decide(FASTDDS_DEFAULT_PROFILES_FILE=str(profile_path()))
    assert cfg.reason == "orni's profile in your FASTDDS_DEFAULT_PROFILES_FILE" and "parent" not in cfg.describe()
    cfg, out = _decide(**parent, ORNI_DDS="open")        # another decision: the parent's reason goes
    assert cfg.mode == "open" and DECIDED_VAR not in out


def test_a_copy_of_the_orni_profile_counts_as_ours(tmp_path):
    """e.g. inherited from another orni checkout: the loopback rules apply (the range is fixed too)."""
    from orni_sim.ros.network import profile_path

    cp = tmp_path / "copy.xml"
    cp.write_bytes(profile_path().read_bytes())
    cfg, out = _decide(FASTDDS_DEFAULT_PROFILES_FILE=str(cp), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    assert cfg.mode == "loopback" and out["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    cp.write_text(cp.read_text().replace("127.0.0.1", "0.0.0.0"))      # edited: then it is the user's own
    cfg, out = _decide(FASTDDS_DEFAULT_PROFILES_FILE=str(cp))
    assert cfg.mode == "profile" and "ROS_AUTOMATIC_DISCOVERY_RANGE" not in out


def test_other_rmw_keeps_localhost_discovery():
    cfg, out = _decide(RMW_IMPLEMENTATION="rmw_cyclonedds_cpp")
    assert cfg.mode == "other-rmw" and not cfg.closed and out["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "FASTDDS_DEFAULT_PROFILES_FILE" not in out


@pytest.mark.parametrize("env,needle", [
    ({"ORNI_DDS": "closed"}, "ORNI_DDS: 'closed' is not one of auto, loopback, open"),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LAN"}, "ROS_AUTOMATIC_DISCOVERY_RANGE: 'LAN' is not one of OFF, LOCALHOST"),
    ({"FASTDDS_DEFAULT_PROFILES_FILE": "/nonexistent/p.xml"}, "FASTDDS_DEFAULT_PROFILES_FILE: /nonexistent/p.xml"),
])
def test_bad_values_one_line_naming_the_variable(env, needle):
    from orni_sim.base.errors import ConfigError

    with pytest.raises(ConfigError) as ei:
        _decide(**env)
    assert needle in str(ei.value) and "\n" not in str(ei.value)


def test_bad_value_at_a_node_and_the_cli_one_line_exit_2(ros_env, venv_prefix):
    from sil_util import exe

    env = {k: v for k, v in ros_env.items() if k not in USER_DDS}
    env["ORNI_DDS"] = "shut"
    for cmd, prog in (([exe("orni_sim", "plant")], "plant"), ([exe("orni_control", "mrac")], "mrac"),
                      ([str(venv_prefix / "bin" / "orni"), "run"], "orni"),
                      ([sys.executable, "-m", "orni.nodes.recorder_node", "-o", "/tmp/never.mcap"], "recorder")):
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and lines == [f"{prog}: error: ORNI_DDS: 'shut' is not one of auto, loopback, open"], \
            (cmd, r.stderr)


def test_the_profile_restricts_udp_to_loopback():
    """The shipped XML: UDPv4 whitelisted to 127.0.0.1, shared memory, no builtin transports, unicast
    discovery on 127.0.0.1 with the initial peer 127.0.0.1 (no multicast locator)."""
    import xml.etree.ElementTree as ET

    from orni_sim.ros.network import profile_path

    ns = {"d": "http://www.eprosima.com"}
    root = ET.parse(profile_path()).getroot()
    tds = {t.findtext("d:transport_id", namespaces=ns): t for t in root.iterfind(".//d:transport_descriptor", ns)}
    types = {tid: t.findtext("d:type", namespaces=ns) for tid, t in tds.items()}
    assert sorted(types.values()) == ["SHM", "UDPv4"]
    udp = next(t for tid, t in tds.items() if types[tid] == "UDPv4")
    assert [a.text for a in udp.iterfind("d:interfaceWhiteList/d:address", ns)] == ["127.0.0.1"]
    part = root.find(".//d:participant", ns)
    assert part.get("is_default_profile") == "true"
    rtps = part.find("d:rtps", ns)
    assert rtps.findtext("d:useBuiltinTransports", namespaces=ns) == "false"
    assert sorted(t.text for t in rtps.iterfind("d:userTransports/d:transport_id", ns)) == sorted(tds)
    b = rtps.find("d:builtin", ns)
    assert [a.text for a in b.iterfind("d:metatrafficUnicastLocatorList//d:address", ns)] == ["127.0.0.1"]
    assert [a.text for a in b.iterfind("d:initialPeersList//d:address", ns)] == ["127.0.0.1"]
    assert b.find("d:metatrafficMulticastLocatorList", ns) is None


def test_loopback_helpers_for_servers():
    from orni_sim.ros.network import LOOPBACK_HOST, dask_local_cluster_kwargs, loopback_address

    assert LOOPBACK_HOST == "127.0.0.1" and loopback_address(8787) == "127.0.0.1:8787"
    assert dask_local_cluster_kwargs() == {"host": "127.0.0.1", "dashboard_address": None}
    assert dask_local_cluster_kwargs(dashboard=True)["dashboard_address"] == "127.0.0.1:0"
    from orni.nodes.viewer_node import DEFAULT_URL

    assert DEFAULT_URL.startswith(f"rerun+http://{LOOPBACK_HOST}:")


@pytest.fixture(scope="module")
def netns_ok():
    why = netns_capability()
    if why:
        pytest.skip(f"needs network namespaces: {why}")


# =============================================================================================
# 2. `orni run`: every socket of every process on 127.0.0.1
# =============================================================================================
def _sample_tree(pid: int, seen: dict, ss_seen: dict, netns: "str | None" = None):
    tree = children(pid)
    for p in tree:
        for s in sockets_of(p):
            seen.setdefault((s.comm, s.proto, s.local, s.port), s)
    ss = ss_sockets(netns)
    for p in tree:
        ss_seen.setdefault(p, set()).update(ss.get(p, ()))


def test_orni_run_binds_only_loopback(tmp_path, venv_prefix, ros_env):
    """`orni run` (recorder and viewer on) with the DDS environment unset: sampled every 0.1 s while
    it runs, from /proc and from ss."""
    from sil_util import write_scenario

    sc = write_scenario(tmp_path, duration_s=3.0)
    env = {k: v for k, v in ros_env.items() if k not in USER_DDS}
    p = subprocess.Popen([str(venv_prefix / "bin" / "orni"), "run", str(sc), "-o", str(tmp_path / "run"),
                          "--no-report", "--json"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen, ss_seen = {}, {}
    while p.poll() is None:
        _sample_tree(p.pid, seen, ss_seen)
        time.sleep(0.1)
    out, err = p.communicate()
    assert p.returncode == 0, err[-2000:]
    summary = json.loads(out)
    assert summary["dds"].startswith("loopback only (default)"), summary["dds"]
    assert sum(1 for ln in err.splitlines() if "orni run: DDS: loopback only" in ln) == 1, err
    comms = {k[0] for k in seen}
    assert {"recorder", "viewer", "pilot", "mrac", "plant"} <= comms, sorted(seen)
    socks = list(seen.values())
    assert socks and all(s.proto == "udp" for s in socks), [str(s) for s in socks]   # no TCP, no IPv6
    off = [str(s) for s in socks if not s.loopback]
    assert off == [], off
    # per node: the discovery and user-data unicast ports of its participant, on 127.0.0.1
    dom = int(env["ROS_DOMAIN_ID"])
    base = 7400 + 250 * dom
    for comm in ("recorder", "viewer", "pilot", "mrac", "plant"):
        ports = sorted(s.port for s in socks if s.comm == comm)
        meta = [q for q in ports if base + 10 <= q < base + 10 + 2 * 32 and (q - base - 10) % 2 == 0]
        assert len(meta) == 1 and meta[0] + 1 in ports, (comm, ports)
    ss_addrs = {a for addrs in ss_seen.values() for a, _ in addrs}
    assert ss_addrs == {"127.0.0.1"}, ss_addrs
    # every node's log names the configuration in force, once
    for comm in ("recorder", "viewer", "pilot", "mrac", "plant"):
        log = (tmp_path / "run" / "logs" / f"{comm}.log").read_text()
        assert sum(1 for ln in log.splitlines() if ln.startswith(f"{comm}: DDS: loopback only")) == 1, (comm, log)


def test_orni_run_dds_flag(tmp_path, venv_prefix, ros_env, netns_ok):
    """`orni run --dds open` reaches every node (in a namespace of its own: an open run must not
    multicast out of this machine); `--dds` with another value is refused in one line."""
    from sil_util import write_scenario

    sc = write_scenario(tmp_path, duration_s=1.0)
    env = {k: v for k, v in ros_env.items() if k not in USER_DDS}
    orni = str(venv_prefix / "bin" / "orni")
    r = subprocess.run([orni, "run", str(sc), "--dds", "shut"], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and [ln for ln in r.stderr.splitlines() if ln.strip()][-1].startswith(
        "orni run: error: argument --dds: invalid choice: 'shut'"), r.stderr
    with TwoHosts("f") as hosts:
        r = subprocess.run([*hosts.exec_prefix(hosts.a), orni, "run", str(sc), "--dds", "open", "-o", str(tmp_path / "run"),
                            "--no-report", "--no-viewer", "--json"], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout)["dds"].startswith("OPEN (ORNI_DDS=open)")
    for comm in ("recorder", "pilot", "mrac", "plant"):
        log = (tmp_path / "run" / "logs" / f"{comm}.log").read_text()
        assert f"{comm}: DDS: OPEN (ORNI_DDS=open)" in log, (comm, log)


# =============================================================================================
# 3. two hosts
# =============================================================================================
def _peer_main(argv) -> int:
    """Host B: a plain rclpy participant (no orni code, no orni DDS policy).  Watches the graph for
    ``window`` s, subscribes to /orni/state and publishes bogus TailCommands (a step far ahead,
    NaN pitch: the plant rejects and counts any it receives).  Prints one JSON line."""
    import math

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from orni_msgs.msg import State, TailCommand

    window, stop_when_in = float(argv[0]), argv[1] == "1"
    rclpy.init()
    node = rclpy.create_node("host_b_intruder")
    got = {"states": 0}
    node.create_subscription(State, "/orni/state", lambda m: got.__setitem__("states", got["states"] + 1),
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    pub = node.create_publisher(TailCommand, "/orni/tail_cmd", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    cmd = TailCommand()
    cmd.step = 2 ** 62
    cmd.tail_pitch_rad = math.nan
    topics, sent_matched, max_matched = set(), 0, 0
    t0 = time.monotonic()
    t_in = None
    while time.monotonic() - t0 < window:
        rclpy.spin_once(node, timeout_sec=0.02)
        pub.publish(cmd)
        n = pub.get_subscription_count()
        max_matched = max(max_matched, n)
        if n:
            sent_matched += 1
        for t in ORNI_TOPICS:       # endpoints of other nodes (B's own publisher / subscription excluded)
            eps = node.get_publishers_info_by_topic(t) + node.get_subscriptions_info_by_topic(t)
            if any(e.node_name != "host_b_intruder" for e in eps):
                topics.add(t)
        if t_in is None and topics and got["states"] and sent_matched:
            t_in = time.monotonic() - t0
        if stop_when_in and t_in is not None and sent_matched >= 100 and set(ORNI_TOPICS) <= topics:
            break           # in: and every node of A seen (they are discovered one participant at a time)
    print("PEER " + json.dumps({"topics": sorted(topics), "states": got["states"], "tail_cmd_matched": max_matched,
                                "sent_while_matched": sent_matched, "in_after_s": t_in,
                                "window_s": time.monotonic() - t0}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


def _wait_for(pred, timeout_s, period_s=0.05):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if pred():
            return True
        time.sleep(period_s)
    return pred()


@pytest.mark.parametrize("mode", ["closed", "open"])
def test_second_host_cannot_reach_the_stack(mode, netns_ok, tmp_path, ros_env, venv_prefix):
    """closed: the DDS environment unset (the default).  open: ORNI_DDS=open on host A -- the
    documented multi-host switch -- and the same checks must see B get in."""
    from orni_sim.ros.wire import load_series
    from sil_util import exe, ros_args, write_scenario

    sc = write_scenario(tmp_path, duration_s=600.0)   # real time; stopped by the test
    env_a = {k: v for k, v in ros_env.items() if k not in USER_DDS}
    if mode == "open":
        env_a["ORNI_DDS"] = "open"
    env_b = {k: v for k, v in ros_env.items() if k not in USER_DDS}
    rt = {"scenario": str(sc), "timing": "realtime"}
    procs, logs = {}, {}
    with TwoHosts(mode) as hosts:
        env_b.update(ROS_STATIC_PEERS=hosts.ip_a, ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET")
        try:
            for name, pkg, params in (("pilot", "orni_control", rt), ("mrac", "orni_control", rt),
                                      ("plant", "orni_sim", {**rt, "result_file": str(tmp_path / "state.npz"),
                                                             "command_timeout_s": 5.0,
                                                             "failsafe_action": "continue"})):
                logs[name] = tmp_path / f"{name}.log"
                fh = open(logs[name], "w")
                procs[name] = subprocess.Popen([*hosts.exec_prefix(hosts.a), exe(pkg, name), *ros_args(params)],
                                               stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                               env=env_a, start_new_session=True)
                fh.close()
            assert _wait_for(lambda: "controller matched: running" in logs["plant"].read_text()
                             or procs["plant"].poll() is not None, 90), logs["plant"].read_text()
            assert procs["plant"].poll() is None, logs["plant"].read_text()
            t_run = time.monotonic()
            udp0 = hosts.udp_datagrams(hosts.a)
            # host B, for 8 s (closed) or until it is in (open)
            peer = subprocess.run([*hosts.exec_prefix(hosts.b, private_shm=True), sys.executable, __file__, "peer",
                                   "8" if mode == "closed" else "30", "1" if mode == "open" else "0"],
                                  env=env_b, capture_output=True, text=True, timeout=120)
            assert peer.returncode == 0, peer.stderr[-2000:]
            res = json.loads(next(ln for ln in peer.stdout.splitlines() if ln.startswith("PEER "))[5:])
            # A's sockets while it runs (after B's attempt), from /proc and from ss in A's namespace
            socks = [s for p in procs.values() for s in sockets_of(p.pid)]
            ss = ss_sockets(hosts.a)
            ss_addrs = {a for p in procs.values() for a, _ in ss.get(p.pid, ())}
            udp1 = hosts.udp_datagrams(hosts.a)
            # B may get in within a second (open): let A run >= 3 s, so "A really ran" below is a fact
            time.sleep(max(0.0, 3.0 - (time.monotonic() - t_run)))
        finally:
            for p in procs.values():
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)
            for p in procs.values():
                try:
                    p.wait(20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
    plant_log = logs["plant"].read_text()
    assert procs["plant"].returncode == 130, plant_log      # stopped by the SIGINT above: 128 + 2
    meta, st = load_series(tmp_path / "state.npz")
    steps = len(st["step"])
    assert steps > 400, plant_log                        # A really ran: > 2 s at 200 Hz
    off = [str(s) for s in socks if not s.loopback]
    udp_in = udp1[0] - udp0[0]
    print(f"{mode}: host B {res}; host A: {len(socks)} sockets, {len(off)} off loopback; "
          f"{meta['commands_rejected']} tail commands rejected; UDP datagrams received in A during B's attempt: "
          f"{udp_in}; {steps} steps")
    if mode == "closed":
        assert "plant: DDS: loopback only (default)" in plant_log
        assert res["topics"] == [] and res["states"] == 0 and res["tail_cmd_matched"] == 0, res
        assert meta["commands_rejected"] == 0, meta    # no TailCommand of B reached the plant
        assert len(socks) == 12 and off == [], [str(s) for s in socks]      # 4 per node, all on 127.0.0.1
        assert ss_addrs == {"127.0.0.1"}, ss_addrs
        # shared memory carries the data between A's nodes: each step is a State, a /clock, a
        # ControllerStatus and a TailCommand (+ the pilot's commands); over UDP that would be more
        # than 4 datagrams per step, but A's UDP (loopback: discovery only) saw far fewer -- about
        # 0.15 a step since the profile announces every 0.5 s (61-77 in 8 s with 3 s, 305-372 now)
        assert udp_in < steps, (udp_in, steps)
    else:
        assert "plant: DDS: OPEN (ORNI_DDS=open)" in plant_log
        assert set(ORNI_TOPICS) <= set(res["topics"]) and res["states"] > 0 and res["tail_cmd_matched"] >= 1, res
        assert meta["commands_rejected"] > 0, meta     # B's TailCommands reached the plant
        assert off and any(s.local == "0.0.0.0" for s in socks), [str(s) for s in socks]
        assert hosts.ip_a in {s.local for s in socks} or "0.0.0.0" in ss_addrs, ss_addrs


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] == "peer":
    sys.exit(_peer_main(sys.argv[2:]))
