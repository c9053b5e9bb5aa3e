"""Every orni_msgs type crosses between two separate processes with its values intact.

A subscriber process (this file run as ``python test_foundation_msgs.py serve``)
subscribes to one topic per message type and serves ``SetFailure``; a publisher
process (``... client``) publishes one fully populated message of each type and
calls the service.  Both print what they saw as JSON; the test compares every
field, bit for bit (floats by their hex form, NaN and +-inf included).

The values are generated from each type's own field list, so a field added to
a .msg later is covered automatically; a few values are also asserted by name.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve()

#: topic -> message type name; reliable, keep-last 10 (as the SIL topics)
TOPICS = {
    "/orni_test/state": "State",
    "/orni_test/failure_state": "FailureState",
    "/orni_test/tail_cmd": "TailCommand",
    "/orni_test/pilot_cmd": "PilotCommand",
    "/orni_test/controller_status": "ControllerStatus",
}
SERVICE = "/orni_test/set_failure"

#: the message contract other engineers code against (a subset, by name)
EXPECTED_FIELDS = {
    "State": ["header", "step", "sim_time_s", "position_enu_m", "orientation_enu_flu", "euler_ned_frd_rad",
              "velocity_body_flu_mps", "angular_velocity_body_flu_radps", "angular_acceleration_body_flu_radps2",
              "airspeed_mps", "alpha_rad", "beta_rad", "flap_angle_rad", "flap_rate_radps", "flap_phase_rad",
              "wrench_port_wing_flu", "wrench_starboard_wing_flu", "wrench_tail_flu", "failures",
              "tail_pitch_applied_rad", "tail_roll_applied_rad"],
    "TailCommand": ["header", "step", "tail_pitch_rad", "tail_roll_rad"],
    "PilotCommand": ["header", "pitch_rate_cmd_flu_radps"],
    "ControllerStatus": ["header", "step", "mode", "adaptation_enabled", "pitch_rate_model_flu_radps",
                         "pitch_accel_model_flu_radps2", "pid_output_flu_radps2", "adaptive_bias_flu_radps2",
                         "tracking_error_flu_radps", "modelling_error_flu_radps2", "tail_pitch_saturated",
                         "tail_pitch_rate_limited", "tail_roll_saturated"],
    "FailureState": ["cm_alpha_scale", "tail_effectiveness"],
}

# float values that are easy to get wrong on the wire
_SPECIAL_FLOATS = [-0.0, 5e-324, 1.7976931348623157e308, -1e-300, float("inf"), float("-inf"), float("nan")]


# -----------------------------------------------------------------------------
# generic fill / dump (used by both child processes)
# -----------------------------------------------------------------------------
def _fill(msg, counter):
    """Give every leaf field of ``msg`` a distinct, deterministic value; returns msg."""
    import importlib

    for name, typ in msg.get_fields_and_field_types().items():
        counter[0] += 1
        k = counter[0]
        if typ in ("double", "float64"):
            val = _SPECIAL_FLOATS[k % len(_SPECIAL_FLOATS)] if k % 3 == 0 else (k * 1.0009765625 - 17.3) * (-1) ** k
        elif typ in ("float", "float32"):
            val = float(k) + 0.5
        elif typ == "uint64":
            val = 2 ** 64 - 1 - k
        elif typ == "uint32":
            val = 2 ** 32 - 1 - k
        elif typ in ("int32",):
            val = -(2 ** 31) + k if name != "sec" else 1_700_000_000 + k
        elif typ == "boolean":
            val = bool(k % 2)
        elif typ == "string":
            val = f"{name}-{k} \u00e9\u00fc"  # non-ASCII survives as UTF-8
        elif "/" in typ:
            pkg, t = typ.split("/")
            sub = getattr(importlib.import_module(f"{pkg}.msg"), t)()
            val = _fill(sub, counter)
        else:
            raise AssertionError(f"test does not know field type {typ} ({name})")
        if name == "nanosec":
            val = 123_456_789 + k  # must be < 1e9
        setattr(msg, name, val)
    return msg


def _dump(msg):
    """Nested dict of the message; floats as float.hex() so the comparison is bit-exact."""
    out = {}
    for name, typ in msg.get_fields_and_field_types().items():
        v = getattr(msg, name)
        if "/" in typ:
            out[name] = _dump(v)
        elif isinstance(v, float):
            out[name] = "nan" if math.isnan(v) else v.hex()
        else:
            out[name] = v
    return out


def _make_all():
    import orni_msgs.msg as m
    import orni_msgs.srv as s

    counter = [0]
    msgs = {topic: _fill(getattr(m, t)(), counter) for topic, t in TOPICS.items()}
    req = _fill(s.SetFailure.Request(), counter)
    req.cm_alpha_scale = 0.5
    req.tail_effectiveness = float("nan")  # NaN = leave unchanged, must survive
    return msgs, req


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy, DurabilityPolicy
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      durability=DurabilityPolicy.VOLATILE)


# -----------------------------------------------------------------------------
# child processes
# -----------------------------------------------------------------------------
def _serve(timeout_s: float) -> int:
    """Subscribe to every topic, serve SetFailure, print JSON of everything received."""
    import rclpy
    import orni_msgs.msg as m
    import orni_msgs.srv as s

    rclpy.init()
    node = rclpy.create_node("orni_test_sub")
    got, served = {}, {}

    def on_msg(topic):
        return lambda msg: got.setdefault(topic, _dump(msg))

    subs = [node.create_subscription(getattr(m, t), topic, on_msg(topic), _qos()) for topic, t in TOPICS.items()]

    def on_srv(req, resp):
        resp.success = True
        resp.message = f"applied cm_alpha_scale={req.cm_alpha_scale!r} (tail_effectiveness unchanged)"
        resp.active.cm_alpha_scale = req.cm_alpha_scale
        resp.active.tail_effectiveness = 1.0 if math.isnan(req.tail_effectiveness) else req.tail_effectiveness
        served["request"] = _dump(req)
        served["response"] = _dump(resp)
        return resp

    srv = node.create_service(s.SetFailure, SERVICE, on_srv)
    print("READY", flush=True)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and (len(got) < len(TOPICS) or not served):
        rclpy.spin_once(node, timeout_sec=0.05)
    for _ in range(10):  # let the response go out
        rclpy.spin_once(node, timeout_sec=0.02)
    print("RESULT " + json.dumps({"messages": got, "service": served}), flush=True)
    del subs, srv
    node.destroy_node()
    rclpy.shutdown()
    return 0 if len(got) == len(TOPICS) and served else 3


def _client(timeout_s: float) -> int:
    """Publish one message of each type until the subscriber has them; call the service."""
    import rclpy
    import orni_msgs.msg as m
    import orni_msgs.srv as s

    rclpy.init()
    node = rclpy.create_node("orni_test_pub")
    msgs, req = _make_all()
    pubs = {topic: node.create_publisher(getattr(m, t), topic, _qos()) for topic, t in TOPICS.items()}
    cli = node.create_client(s.SetFailure, SERVICE)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not (all(p.get_subscription_count() > 0 for p in pubs.values())
                                               and cli.service_is_ready()):
        rclpy.spin_once(node, timeout_sec=0.05)
    sent = {topic: _dump(msg) for topic, msg in msgs.items()}
    for topic, pub in pubs.items():
        pub.publish(msgs[topic])
    future = cli.call_async(req)
    while time.monotonic() < deadline and not future.done():
        rclpy.spin_once(node, timeout_sec=0.05)
        for topic, pub in pubs.items():  # republishing is harmless; the subscriber keeps the first
            pub.publish(msgs[topic])
    resp = future.result() if future.done() else None
    # keep publishing briefly so a slow subscriber still gets everything
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        for topic, pub in pubs.items():
            pub.publish(msgs[topic])
        rclpy.spin_once(node, timeout_sec=0.05)
    print("RESULT " + json.dumps({"sent": sent, "request": _dump(req),
                                  "response": _dump(resp) if resp is not None else None}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0 if resp is not None else 3


def _result(stdout: str) -> dict:
    for line in stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise AssertionError(f"child printed no RESULT line; output was:\n{stdout[-2000:]}")


# -----------------------------------------------------------------------------
# the tests
# -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def roundtrip(ros_env, venv_python):
    sub = subprocess.Popen([str(venv_python), str(HERE), "serve"], stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True, env=ros_env)
    try:
        line = sub.stdout.readline()
        assert line.strip() == "READY", f"subscriber did not start: {line!r}"
        pub = subprocess.run([str(venv_python), str(HERE), "client"], capture_output=True, text=True,
                             env=ros_env, timeout=60)
        sub_out, _ = sub.communicate(timeout=60)
    finally:
        if sub.poll() is None:
            sub.kill()
            sub.wait()
    assert pub.returncode == 0, f"publisher failed ({pub.returncode}):\n{pub.stdout[-1500:]}\n{pub.stderr[-1500:]}"
    assert sub.returncode == 0, f"subscriber failed ({sub.returncode}):\n{sub_out[-2000:]}"
    return _result(pub.stdout), _result(sub_out)


@pytest.mark.parametrize("topic", list(TOPICS))
def test_message_crosses_processes_intact(roundtrip, topic):
    sent, received = roundtrip[0]["sent"][topic], roundtrip[1]["messages"].get(topic)
    assert received is not None, f"{topic} ({TOPICS[topic]}) never arrived"
    assert received == sent


def test_state_values_by_name(roundtrip):
    """Spot-check named State fields so the generic comparison cannot be vacuous."""
    st = roundtrip[1]["messages"]["/orni_test/state"]
    sent = roundtrip[0]["sent"]["/orni_test/state"]
    assert st["step"] == sent["step"] and st["step"] > 2 ** 63  # uint64 kept whole
    assert st["header"]["frame_id"].endswith("\u00e9\u00fc")
    assert set(st["angular_acceleration_body_flu_radps2"]) == {"x", "y", "z"}
    assert set(st["wrench_tail_flu"]) == {"force", "torque"}
    floats = [v for v in _leaves(st) if isinstance(v, str) and (v.startswith(("0x", "-0x", "inf", "-inf")) or v == "nan")]
    assert "nan" in floats and "inf" in floats and "-inf" in floats and "-0x0.0p+0" in floats
    assert len(set(floats)) > 20  # the generator gave distinct values


def _leaves(d):
    for v in d.values():
        if isinstance(v, dict):
            yield from _leaves(v)
        else:
            yield v


def test_set_failure_service_crosses_processes(roundtrip):
    client, server = roundtrip
    assert server["service"]["request"] == client["request"]
    assert client["request"]["cm_alpha_scale"] == (0.5).hex()
    assert client["request"]["tail_effectiveness"] == "nan"
    assert client["response"] == server["service"]["response"]
    assert client["response"]["success"] is True
    assert client["response"]["active"] == {"cm_alpha_scale": (0.5).hex(), "tail_effectiveness": (1.0).hex()}
    assert "cm_alpha_scale=0.5" in client["response"]["message"]


@pytest.mark.parametrize("typ", list(EXPECTED_FIELDS))
def test_message_contract_fields(ros_env, typ):
    import orni_msgs.msg as m

    fields = getattr(m, typ).get_fields_and_field_types()
    missing = [f for f in EXPECTED_FIELDS[typ] if f not in fields]
    assert not missing, f"orni_msgs/{typ} lost fields {missing}"


def test_installed_interface_files(venv_prefix):
    """The .msg/.srv sources and type hashes are installed (the recorder builds schemas from them)."""
    share = venv_prefix / "share" / "orni_msgs"
    for t in list(EXPECTED_FIELDS):
        assert (share / "msg" / f"{t}.msg").is_file()
        h = json.loads((share / "msg" / f"{t}.json").read_text())
        assert h["type_hashes"][0]["hash_string"].startswith("RIHS01_")
    assert (share / "srv" / "SetFailure.srv").is_file()
    assert (venv_prefix / "share" / "ament_index" / "resource_index" / "packages" / "orni_msgs").is_file()


if __name__ == "__main__":
    from orni_sim.ros.env import ensure_ros_env

    ensure_ros_env()
    role = sys.argv[1]
    sys.exit(_serve(40.0) if role == "serve" else _client(40.0))
