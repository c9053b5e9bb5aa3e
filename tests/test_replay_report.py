"""Replay: republished onto ROS and re-recorded, a run gives the same report metrics as the original."""
from __future__ import annotations

import json
import signal
import subprocess
import sys

import numpy as np
import pytest

from orni.recording import ORNI_TOPICS
from proc_util import isolated_env, wait_for

DT = 0.02          # 50 Hz synthetic steps keep the test short
STEPS = 1301       # 0 .. 26 s: the doublet (20-23 s) and its settling window (to 25 s)


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    from synthetic_msgs import write_synthetic_recording

    d = tmp_path_factory.mktemp("replay")
    p = d / "orig.mcap"
    write_synthetic_recording(p, STEPS, dt_s=DT)
    return p


def _report(path, env, tmp):
    p = subprocess.run([sys.executable, "-m", "orni", "report", str(path), "-o", str(tmp), "--json"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_report_equals_metrics_computed_directly(original, tmp_path):
    from orni.metrics import compute_metrics
    from orni.recording.mcap_reader import read_recording, to_series

    env = isolated_env(tmp_path)
    rep = _report(original, env, tmp_path)
    direct = compute_metrics(to_series(read_recording(original)), doublet_window_s=(20.0, 23.0))
    # the window stated is the one the metrics use (the pilot's command 20-23 s + 2 s settling), one value
    assert rep["command_window_s"] == [20.0, 23.0] and rep["doublet_window_s"] == [20.0, 25.0]
    assert rep["doublet_window_s"] == [direct["doublet_window_start_s"], direct["doublet_window_end_s"]]
    assert rep["metrics"] == json.loads(json.dumps(direct))
    assert rep["metrics"]["rms_tracking_error_radps"] > 0.01  # a real number, not a placeholder
    assert (tmp_path / "orig.png").stat().st_size > 20_000
    p = subprocess.run([sys.executable, "-m", "orni", "report", str(original), "-o", str(tmp_path), "--no-plot"],
                       env=env, capture_output=True, text=True, timeout=120)
    head = p.stdout.splitlines()[0]                       # the results, with the window, on stdout
    assert "; doublet window 20-25 s (the pilot's command from 20 s to 23 s + 2 s settling);" in head, p.stdout
    assert "rms_tracking_error_radps" in p.stdout and "rms_tracking_error_radps" not in p.stderr


def test_campaign_report_states_the_metrics_window(tmp_path):
    from orni.campaign import run_campaign

    s = run_campaign(tmp_path / "c", names=["pi_nominal"], png=False, progress=False)
    m = s["runs"]["pi_nominal"]["metrics"]
    text = (tmp_path / "c" / "report.md").read_text()
    assert (m["doublet_window_start_s"], m["doublet_window_end_s"]) == (20.0, 25.0)
    assert "Metrics over the doublet window 20-25 s (the pilot's command from 20 s to 23 s + 2 s settling)." in text
    assert "20-23" not in text


def test_replay_into_recorder_gives_same_metrics(original, tmp_path):
    env = isolated_env(tmp_path)
    out = tmp_path / "replayed.mcap"
    ready = tmp_path / "ready"
    rec = subprocess.Popen([sys.executable, "-m", "orni.nodes.recorder_node", "-o", str(out), "--ready-file",
                            str(ready)], env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(ready.exists, 30)
        rp = subprocess.run([sys.executable, "-m", "orni", "replay", str(original), "--rate", "5",
                             "--wait-subscribers", "1", "--json"], env=env, capture_output=True, text=True,
                            timeout=180)
        assert rp.returncode == 0, rp.stderr
        stats = json.loads(rp.stdout)
    finally:
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=30)
    assert stats["per_topic"] == {t: STEPS for t in ORNI_TOPICS}
    assert stats["sim_span_s"] == pytest.approx((STEPS - 1) * DT)
    assert stats["wall_s"] == pytest.approx(stats["sim_span_s"] / 5, rel=0.15)  # --rate 5 is honoured

    from orni.recording.mcap_reader import read_recording

    rr = read_recording(out)
    assert rr.counts == {t: STEPS for t in ORNI_TOPICS}
    a, b = _report(original, env, tmp_path), _report(out, env, tmp_path)
    assert b["metrics"] == a["metrics"]
    assert b["samples"] == a["samples"] == STEPS


def test_bag_record_style_file_reports_same(original, tmp_path):
    """`ros2 bag record` writes receive (wall) time as log_time; the report uses the stamps instead."""
    from mcap.reader import make_reader

    from orni.recording.mcap_writer import RecordingWriter

    env = isolated_env(tmp_path)
    bag = tmp_path / "bag_0.mcap"
    wall0 = 1_797_000_000_000_000_000
    with open(original, "rb") as f, RecordingWriter(bag) as w:
        r = make_reader(f)
        for topic, typ in ORNI_TOPICS.items():
            w.add_topic(topic, typ)
        for i, (_s, ch, m) in enumerate(r.iter_messages()):
            w.write(ch.topic, m.data, wall0 + 3_000_000 * i + 17)   # jittery wall-clock receive times
    a, b = _report(original, env, tmp_path), _report(bag, env, tmp_path)
    assert b["metrics"] == a["metrics"]
    assert b["t_end_s"] == pytest.approx((STEPS - 1) * DT)


def test_batch_run_as_recording_reports_batch_metrics(tmp_path):
    """A batch run written as a recording (through orni_sim.ros.frames) gives the batch's own metrics."""
    import math

    import yaml

    from orni.lanes import run_scenario
    from orni.recording.from_batch import write_batch_recording
    from orni_sim.scenario import resolve_scenario_path

    env = isolated_env(tmp_path)
    res = run_scenario("default")
    out = tmp_path / "batch.mcap"
    write_batch_recording(res.series, out, metadata={"scenario_yaml": resolve_scenario_path("default").read_text()})
    rep = _report(out, env, tmp_path)
    assert rep["doublet_window_from"] == "embedded scenario"
    assert rep["samples"] == len(res.series["t_s"])
    for k, v in res.metrics.items():
        got = rep["metrics"].get(k)
        if isinstance(v, float) and math.isfinite(v):
            assert got == pytest.approx(v, rel=1e-9, abs=1e-12), k
        else:
            assert got == v, k


def test_replay_publish_backpressure(ros_env, monkeypatch):
    """A writer that refuses (history full: a lagging reliable subscriber) makes the replay wait and
    retry instead of crashing; after PUBLISH_RETRIES refusals the message is dropped and counted."""
    import rclpy._rclpy_pybind11 as _c

    from orni.recording import replay as R

    monkeypatch.setattr(R.time, "sleep", lambda s: None)

    class Pub:
        def __init__(self, refusals):
            self.refusals, self.sent = refusals, []

        def publish(self, data):
            if self.refusals > 0:
                self.refusals -= 1
                raise _c.RCLError("Failed to publish: cannot publish data")
            self.sent.append(data)

    p = Pub(3)
    assert R._publish_with_backpressure(p, b"abc", lambda: False) is True and p.sent == [b"abc"]
    p = Pub(R.PUBLISH_RETRIES)
    assert R._publish_with_backpressure(p, b"abc", lambda: False) is False and p.sent == []
    p = Pub(5)
    assert R._publish_with_backpressure(p, b"abc", lambda: True) is False      # Ctrl-C while waiting
