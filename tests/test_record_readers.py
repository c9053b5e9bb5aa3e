"""The recorder's files decode with two independent readers; counts and values match what was published."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from orni.recording import ORNI_TOPICS
from orni.recording.mcap_writer import schema_text, type_hash
from proc_util import PUBTOOL, flatten_ros_msg, isolated_env, wait_for

STEPS = 600


def _published(steps):
    """topic -> list of flattened published messages, in order."""
    from synthetic_msgs import step_messages

    out = {t: [] for t in ORNI_TOPICS}
    for k in range(steps):
        for t, m in step_messages(k).items():
            out[t].append(flatten_ros_msg(m))
    return out


def _record(tmp_path, steps, rate=200.0, stop=signal.SIGINT):
    env = isolated_env(tmp_path)
    out = tmp_path / "run.mcap"
    ready = tmp_path / "ready"
    rec = subprocess.Popen([sys.executable, "-m", "orni.nodes.recorder_node", "-o", str(out),
                            "--ready-file", str(ready)], env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(ready.exists, 30), "recorder did not start"
        pub = subprocess.run([sys.executable, str(PUBTOOL), "--steps", str(steps),
                              "--rate", str(rate), "--linger-s", "1.0"], env=env, capture_output=True,
                             text=True, timeout=120)
        assert pub.returncode == 0, pub.stderr
        info = json.loads(pub.stdout.strip().splitlines()[-1])
    finally:
        rec.send_signal(stop)
        _, err = rec.communicate(timeout=30)
    return out, info, rec.returncode, err


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rec")
    out, info, rc, err = _record(tmp, STEPS)
    assert rc == 130, err       # stopped by SIGINT (128 + 2), the file finished
    return out, info


def test_mcap_reader_decodes_every_message(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, info = recorded
    pub = _published(STEPS)
    got = {t: [] for t in ORNI_TOPICS}
    with open(out, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == "ros2"
        for schema, channel, message, dec in r.iter_decoded_messages():
            got[channel.topic].append((message.log_time, dec))
    for t in ORNI_TOPICS:
        assert len(got[t]) == info["per_topic"][t] == STEPS, t
    # values: every field of every message equals the published one
    for t, msgs in got.items():
        for k, (log_ns, dec) in enumerate(msgs):
            ref = pub[t][k]
            for key, val in ref.items():
                v = dec
                for part in key.split("."):
                    v = getattr(v, part)
                assert v == val, (t, k, key, v, val)
            # log_time is the sim time of the step
            assert log_ns == k * 5_000_000, (t, k, log_ns)


def test_rosbags_reader_decodes_every_message(recorded):
    from rosbags.highlevel import AnyReader

    out, _ = recorded
    pub = _published(STEPS)
    n = {t: 0 for t in ORNI_TOPICS}
    with AnyReader([Path(out)]) as ar:
        assert {c.topic: c.msgtype for c in ar.connections} == ORNI_TOPICS
        for conn, ts, raw in ar.messages():
            m = ar.deserialize(raw, conn.msgtype)
            k = n[conn.topic]
            ref = pub[conn.topic][k]
            for key, val in ref.items():
                v = m
                for part in key.split("."):
                    v = getattr(v, part)
                assert v == val, (conn.topic, k, key, v, val)
            assert ts == k * 5_000_000
            n[conn.topic] += 1
    assert n == {t: STEPS for t in ORNI_TOPICS}


def test_orni_reader_series_match_published(recorded):
    from orni.recording.mcap_reader import read_recording

    out, _ = recorded
    pub = _published(STEPS)
    rec = read_recording(out, require=ORNI_TOPICS)
    assert rec.counts == {t: STEPS for t in ORNI_TOPICS}
    s = rec.series("/orni/state")
    np.testing.assert_array_equal(s["step"], np.arange(STEPS))
    np.testing.assert_allclose(s["t_s"], np.arange(STEPS) * 0.005, rtol=0, atol=1e-12)
    for key in ("alpha_rad", "flap_angle_rad", "position_enu_m.x", "wrench_tail_flu.torque.y",
                "failures.cm_alpha_scale", "commands_rejected"):
        np.testing.assert_array_equal(s[key], np.array([m[key] for m in pub["/orni/state"]]), err_msg=key)
    st = rec.series("/orni/controller_status")
    assert list(st["mode"][:4]) == ["pi", "pd", "pi", "pd"]
    np.testing.assert_array_equal(st["adaptive_bias_flu_radps2"],
                                  [m["adaptive_bias_flu_radps2"] for m in pub["/orni/controller_status"]])


def test_rosbag2_profile_records(recorded):
    from mcap.reader import make_reader

    out, _ = recorded
    with open(out, "rb") as f:
        r = make_reader(f)
        s = r.get_summary()
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    names = {sch.name: sch for sch in s.schemas.values()}
    assert set(names) == set(ORNI_TOPICS.values())
    for name, sch in names.items():
        assert sch.encoding == "ros2msg"
        assert sch.data.decode() == schema_text(name)
    st = names["orni_msgs/msg/State"].data.decode()
    deps = [line for line in st.splitlines() if line.startswith("MSG: ")]
    assert len(deps) == len(set(deps)) == 7  # Point, Quaternion, Vector3, Wrench, FailureState, Header, Time
    assert "MSG: builtin_interfaces/Time" in deps and "MSG: std_msgs/Header" in deps  # named as the fields write them
    assert st.count("=" * 80) == 7
    for ch in s.channels.values():
        assert ch.message_encoding == "cdr"
        qos = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        # the publisher's offer as discovered over DDS (history/depth are not propagated: rosbag2
        # records exactly this too)
        assert len(qos) == 1 and qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile", qos
        assert qos[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}, qos
        h = ch.metadata["topic_type_hash"]
        assert h.startswith("RIHS01_") and len(h) == 7 + 64
        assert h == type_hash(ORNI_TOPICS[ch.topic])
    bag = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
    assert bag["storage_identifier"] == "mcap" and bag["version"] == 9
    assert bag["message_count"] == STEPS * len(ORNI_TOPICS)
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in bag["topics_with_message_count"]} == \
        {t: STEPS for t in ORNI_TOPICS}
    assert bag["duration"]["nanoseconds"] == (STEPS - 1) * 5_000_000
    assert "recorded_by" in meta["orni"]


def test_embedded_scenario_and_parameters(tmp_path):
    """A recording describes itself: scenario and parameter files end up in the 'orni' record."""
    from orni.recording.mcap_reader import orni_metadata, read_recording
    from synthetic_msgs import write_synthetic_recording

    scen = tmp_path / "scen.yaml"
    scen.write_text("name: doublet\nduration_s: 30.0\n")
    out = tmp_path / "s.mcap"
    meta = {"scenario_yaml": scen.read_text(), "parameters_yaml": yaml.safe_dump({"mrac": {"kp": 10.38}})}
    stats = write_synthetic_recording(out, 50, metadata=meta)
    assert stats.messages == 250
    md = orni_metadata(read_recording(out))
    assert md["scenario"] == {"name": "doublet", "duration_s": 30.0}
    assert md["parameters"] == {"mrac": {"kp": 10.38}}


def test_writer_is_deterministic(tmp_path):
    """Same bytes in, bit-identical file out (chunk boundaries depend on data and sim time only).

    The input is serialized once: rclpy's serialize_message leaves CDR padding bytes
    uninitialized, so two serializations of one message can differ in padding (not in value).
    """
    from rclpy.serialization import serialize_message

    from orni.recording.mcap_writer import RecordingWriter
    from synthetic_msgs import step_messages

    data = [(t, serialize_message(m), k * 5_000_000) for k in range(400) for t, m in step_messages(k).items()]
    outs = []
    for d in ("1", "2"):
        (tmp_path / d).mkdir()
        p = tmp_path / d / "run.mcap"   # same file name: it is part of the rosbag2 record
        with RecordingWriter(p, metadata={"scenario_yaml": "x: 1"}) as w:
            for topic, typ in ORNI_TOPICS.items():
                w.add_topic(topic, typ)
            for topic, b, t in data:
                w.write(topic, b, t)
        outs.append(p.read_bytes())
    assert outs[0] == outs[1]
    assert w.stats.chunks >= 4  # 2 s of 200 Hz steps: several 64 KiB chunks, so boundaries are exercised


def test_mcap_chunk_index_hook_is_pinned(tmp_path):
    """The writer swaps mcap's private chunk-index list for a compact one (no public API exists): the
    installed mcap is the pinned version the hook was checked against, the attribute is there and taken,
    and the file's summary lists every chunk with the offsets and times the library's reader sees."""
    import io
    import re
    from importlib.metadata import version

    from mcap.reader import make_reader
    from mcap.writer import Writer

    from orni.recording import mcap_writer as MW
    from synthetic_msgs import write_synthetic_recording

    req = (Path(__file__).resolve().parents[1] / "tools" / "requirements.in").read_text()
    pinned = re.search(r"^mcap==(\S+)$", req, re.M).group(1)
    assert version("mcap") == pinned == MW.MCAP_CHUNK_INDICES_VERSION
    w = Writer(io.BytesIO())
    assert getattr(w, MW.MCAP_CHUNK_INDICES_ATTR) == [] and MW._compact_chunk_indices(w)
    assert isinstance(getattr(w, MW.MCAP_CHUNK_INDICES_ATTR), MW._CompactChunkIndices)
    path = tmp_path / "x.mcap"
    stats = write_synthetic_recording(path, 400, chunk_size_bytes=4096)
    assert stats.chunks >= 5
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
        idx = summary.chunk_indexes
        assert len(idx) == stats.chunks
        assert [c.chunk_start_offset for c in idx] == sorted(c.chunk_start_offset for c in idx)
        assert all(c.message_start_time <= c.message_end_time and c.message_index_offsets for c in idx)
        assert idx[0].message_start_time == 0 and idx[-1].message_end_time == summary.statistics.message_end_time
        assert sum(1 for _ in make_reader(fh).iter_messages()) == summary.statistics.message_count
