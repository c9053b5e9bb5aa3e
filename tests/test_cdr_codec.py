"""The serialized-message hot path (orni_sim.ros.cdr / msgconv Wire*) gives exactly the
messages rclpy's own serializer gives, and reads them back to the same values."""
import math

import numpy as np
import pytest


@pytest.fixture(scope="module")
def msgs(ros_env):
    from rosgraph_msgs.msg import Clock

    from orni_msgs.msg import ControllerStatus, PilotCommand, State, TailCommand

    return {"State": State, "TailCommand": TailCommand, "ControllerStatus": ControllerStatus,
            "PilotCommand": PilotCommand, "Clock": Clock}


def _random_message(T, rng, strings):
    from orni_sim.ros.cdr import leaves

    m = T()
    for name, typ in leaves(T):
        parts = name.split(".")
        obj = m
        for p in parts[:-1]:
            obj = getattr(obj, p)
        if typ == "string":
            v = strings.get(name, "")
        elif typ == "boolean":
            v = bool(rng.integers(2))
        elif typ == "double":
            v = float(rng.standard_normal() * 10.0 ** int(rng.integers(-8, 8)))
        elif typ in ("uint32", "int32"):
            v = int(rng.integers(0, 2 ** 31))
        elif typ == "uint64":
            v = int(rng.integers(0, 2 ** 62))
        else:
            v = int(rng.integers(0, 100))
        setattr(obj, parts[-1], v)
    return m


CASES = [("State", {"header.frame_id": "world"}), ("TailCommand", {}), ("ControllerStatus", {"mode": "pi"}),
         ("ControllerStatus", {"mode": "pd"}), ("PilotCommand", {}), ("Clock", {})]


@pytest.mark.parametrize("name,strings", CASES)
def test_codec_matches_rclpy_serializer(msgs, name, strings):
    from rclpy.serialization import deserialize_message, serialize_message

    from orni_sim.ros.cdr import FixedCodec

    T = msgs[name]
    c = FixedCodec(T, strings)
    assert c.self_check() is True
    rng = np.random.default_rng(11)
    for _ in range(200):
        m = _random_message(T, rng, strings)
        ref = bytearray(serialize_message(m))
        for i in c.padding:          # rclpy leaves the alignment padding uninitialized
            ref[i] = 0
        vals = c.values_of(m)
        assert c.encode(vals) == bytes(ref)
        assert list(c.decode(bytes(ref))) == vals
        back = deserialize_message(c.encode(vals), T)
        assert c.values_of(back) == vals


def test_codec_refuses_other_layouts(msgs):
    from rclpy.serialization import serialize_message

    from orni_sim.ros.cdr import FixedCodec
    from orni_sim.ros.wire import WireReader

    State = msgs["State"]
    c = FixedCodec(State, {"header.frame_id": "world"})
    m = State()
    m.header.frame_id = "earth"        # same length, other text: the numbers are still read right
    m.step = 42
    assert c.decode(serialize_message(m))[c.index["step"]] == 42
    m.header.frame_id = "odom_long"    # another length: not this layout
    data = serialize_message(m)
    assert c.decode(data) is None
    assert c.decode(data[:-1]) is None
    r = WireReader(State, {"header.frame_id": "world"})
    assert r.read(data)[r.index["step"]] == 42 and r.slow_reads == 1   # deserialize_message fallback


def test_state_values_round_trip_a_real_trajectory(msgs):
    """Plant -> bytes -> mrac: the dict the mrac hands frames.ros_to_model is the one the
    message-object path gives (state_msg_to_dict), bit for bit, on 300 steps of the default run."""
    from rclpy.serialization import deserialize_message

    from orni_sim.ros import frames
    from orni_sim.model.aircraft import load_aircraft
    from orni_sim.model.plant import Plant
    from orni_sim.ros.wire import (StateValues, WirePublisher, WireReader, fill_state_msg,
                                        state_msg_to_dict, stamp_ns)
    from orni_sim.scenario import initial_state, load_scenario

    State = msgs["State"]
    sent = []

    class _Pub:
        def publish(self, data):
            sent.append(data)

    wp = WirePublisher(_Pub(), State, {"header.frame_id": "world"})
    assert wp.fast
    sv = StateValues(wp.names)
    rd = WireReader(State, {"header.frame_id": "world"})
    ac = load_aircraft(None)
    pl = Plant(ac, physics_dt_s=ac.sim.physics_dt_s, substeps=ac.sim.substeps)
    out = pl.reset(initial_state(pl, load_scenario("default")))
    for k in range(300):
        d = frames.plant_output_to_ros(out)
        stamp = stamp_ns(out.t_s)
        vals = sv.values(d, stamp, pl.failures, k % 7 == 0, k, 2 * k, 3)
        wp.publish(vals)
        m = State()
        fill_state_msg(m, d)
        m.header.frame_id = "world"
        m.header.stamp.sec, m.header.stamp.nanosec = stamp
        m.failures.cm_alpha_scale = pl.failures["cm_alpha_scale"]
        m.failures.tail_effectiveness = pl.failures["tail_effectiveness"]
        m.failsafe_active, m.commands_rejected, m.commands_late, m.step_overruns = k % 7 == 0, k, 2 * k, 3
        got = deserialize_message(sent[-1], State)
        assert wp.codec.values_of(got) == wp.codec.values_of(m)
        a, b = sv.to_dict(rd.read(sent[-1])), state_msg_to_dict(m)
        assert a == b
        assert sv.stamp(rd.read(sent[-1])) == stamp
        out = pl.step(float(out.tail_pitch_rad) + 0.001 * math.sin(k), 0.0)
    assert rd.slow_reads == 0


def test_wire_publisher_fallback_builds_the_same_message(msgs):
    from orni_sim.ros.wire import WirePublisher

    T = msgs["ControllerStatus"]
    sent = []

    class _Pub:
        def publish(self, m):
            sent.append(m)

    wp = WirePublisher(_Pub(), T, {"mode": "pd"})
    vals = list(range(len(wp.names)))
    wp.fast = False
    wp.publish(vals)
    m = sent[-1]
    assert isinstance(m, T) and m.mode == "pd" and m.step == wp.index["step"]
    assert wp.codec.values_of(m) == [k(v) for k, v in zip(wp.kinds, vals)]
