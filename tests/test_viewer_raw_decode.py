"""The viewer's batch CDR decoder gives bit-identical columns to decoding each message with rclpy,
and the live 3-D decimation keeps the first sample of every sim-time bin."""
from __future__ import annotations

import numpy as np

from orni_sim.ros.env import ensure_ros_env

ensure_ros_env()


def _msgs(topic, n):
    from orni.recording.synthetic import step_messages

    return [step_messages(k)[topic] for k in range(n)]


def test_raw_decoder_matches_rclpy_bit_for_bit():
    from rclpy.serialization import serialize_message

    from orni.nodes.viewer_node import STATE_FIELDS, STATUS_FIELDS, ColumnBuffer, RawColumnBuffer
    from orni_msgs.msg import ControllerStatus, State

    for typ, topic, fields in ((State, "/orni/state", STATE_FIELDS),
                               (ControllerStatus, "/orni/controller_status", STATUS_FIELDS)):
        raw = RawColumnBuffer(typ, fields)
        assert raw.self_check(), typ.__name__
        ref = ColumnBuffer(fields)
        msgs = _msgs(topic, 300)
        msgs[5].header.frame_id = "a_longer_frame_id"   # a batch with two layouts takes the slow path
        for m in msgs[:150]:
            ref.add(m, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
            raw.add(serialize_message(m))
        a, b = ref.drain(), raw.drain()
        assert set(a) == set(b)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{typ.__name__}.{k}")
        for m in msgs[150:]:                              # one layout: the strided fast path
            ref.add(m, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9)
            raw.add(serialize_message(m))
        a, b = ref.drain(), raw.drain()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{typ.__name__}.{k}")
        assert len(b["t_s"]) == 150 and b["t_s"][0] > 0.7
        assert raw.drain() is None


def test_pose_decimator_bins_across_batches():
    from orni.recording.rerun_views import PoseDecimator

    t = np.arange(400) * 0.005                          # 2 s at 200 Hz
    d = PoseDecimator(50.0)
    m = np.concatenate([d.mask(t[:123]), d.mask(t[123:])])
    np.testing.assert_array_equal(np.flatnonzero(m), np.arange(0, 400, 4))   # every 4th sample = 50 Hz
    assert PoseDecimator(0.0).mask(t) is None          # 0 = every sample
