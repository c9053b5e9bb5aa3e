"""Crash safety: SIGTERM finishes the file; after SIGKILL `orni mcap recover` keeps every complete chunk."""
from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest

from orni.recording import ORNI_TOPICS
from orni.recording.mcap_writer import DEFAULT_CHUNK_PERIOD_S, DEFAULT_CHUNK_SIZE_BYTES
from proc_util import PUBTOOL, flatten_ros_msg, isolated_env, wait_for

STEPS = 1000  # 5 s of sim time at 200 Hz


def _run_recorder(tmp_path, sig):
    env = isolated_env(tmp_path)
    out = tmp_path / "k.mcap"
    ready = tmp_path / "ready"
    rec = subprocess.Popen([sys.executable, "-m", "orni.nodes.recorder_node", "-o", str(out),
                            "--ready-file", str(ready)], env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(ready.exists, 30), "recorder did not start"
        pub = subprocess.run([sys.executable, str(PUBTOOL), "--steps", str(STEPS),
                              "--rate", "400", "--linger-s", "1.0"], env=env, capture_output=True, text=True,
                             timeout=120)
        assert pub.returncode == 0, pub.stderr
    finally:
        rec.send_signal(sig)
        rec.communicate(timeout=30)
    return out, env, rec.returncode


def _footer_ok(path) -> bool:
    data = path.read_bytes()
    return data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_sigterm_leaves_valid_complete_file(tmp_path, sig):
    from orni.recording.mcap_reader import read_recording

    out, _, rc = _run_recorder(tmp_path, sig)
    assert rc == 128 + sig      # stopped by the signal (SIGTERM 143, SIGHUP 129), the file finished
    assert _footer_ok(out)
    rec = read_recording(out, require=ORNI_TOPICS)
    assert rec.counts == {t: STEPS for t in ORNI_TOPICS}
    assert "rosbag2" in rec.metadata


def test_sigkill_then_recover_loses_at_most_one_chunk(tmp_path):
    from orni.recording.mcap_reader import read_recording
    from synthetic_msgs import step_messages
    from rclpy.serialization import serialize_message

    out, env, rc = _run_recorder(tmp_path, signal.SIGKILL)
    assert rc == -signal.SIGKILL
    assert not _footer_ok(out)
    with pytest.raises(Exception) as ei:  # an unfinished file is refused with a clear message
        read_recording(out)
    assert "recover" in str(ei.value)

    fixed = tmp_path / "fixed.mcap"
    p = subprocess.run([sys.executable, "-m", "orni", "mcap", "recover", str(out), "-o", str(fixed), "--json"],
                       env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert _footer_ok(fixed)
    rec = read_recording(fixed)
    assert rec.counts == res["per_topic"]
    assert "orni" in rec.metadata  # embedded metadata survives a crash

    # what was lost is the tail of the stream, and it fits in one open chunk
    sizes = {t: len(serialize_message(m)) for t, m in step_messages(0).items()}
    lost_bytes = 0
    lost_span_s = 0.0
    for t in ORNI_TOPICS:
        n = rec.counts.get(t, 0)
        assert n <= STEPS
        lost_bytes += (STEPS - n) * (sizes[t] + 31)
        if n < STEPS:
            lost_span_s = max(lost_span_s, (STEPS - 1 - n) * 0.005)
        s = rec.series(t) if n else None
        if s is not None:  # the kept messages are the first n, unchanged
            assert list(s["t_s"][:3]) == [0.0, 0.005, 0.01]
            ref = [flatten_ros_msg(step_messages(k)[t]) for k in (0, n - 1)]
            key = next(iter(k for k in ref[0] if not k.startswith("header")), None)
            if key is not None:
                assert s[key][0] == ref[0][key] and s[key][-1] == ref[1][key]
    max_msg = max(sizes.values()) + 31
    assert lost_bytes <= DEFAULT_CHUNK_SIZE_BYTES + max_msg, lost_bytes
    assert lost_span_s <= DEFAULT_CHUNK_PERIOD_S + 0.005
    total = sum(rec.counts.values())
    print(f"SIGKILL: kept {total}/{STEPS * len(ORNI_TOPICS)} messages, lost {lost_bytes} B "
          f"({lost_span_s:.3f} s of sim time)")
    assert total >= STEPS * len(ORNI_TOPICS) * 0.8  # 5 s recorded, an open chunk is < 0.4 s of it
