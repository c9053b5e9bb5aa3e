"""The viewer's batch CDR decoder gives bit-identical columns to decoding each message with rclpy,
and the live 3-D decimation keeps the first sample of every sim-time bin."""
from __future__ import annotations

import numpy as np

from orni_sim.ros.env import ensure_ros_env

ensure_ros_env()


def _msgs(topic, n):
    from synthetic_msgs import step_messages

    return [step_messages(k)[topic] for k in range(n)]


def _reference(msgs, fields):
    """Test oracle: each message object read field by field (no codec), as float64 columns."""
    def get(m, path):
        for p in path.split("."):
            m = getattr(m, p)
        return m

    out = {f: np.asarray([get(m, f) for m in msgs], dtype=np.float64) for f in fields}
    out["t_s"] = np.asarray([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])
    return out


def test_batch_reader_matches_rclpy_bit_for_bit():
    """The viewer's batch decode is the nodes' codec (orni_sim.ros.cdr.FixedCodec), bit-identical to
    decoding each message with rclpy; a batch with another layout takes the deserialize path."""
    from rclpy.serialization import serialize_message

    from orni.nodes.viewer_node import STATE_FIELDS, STATUS_FIELDS
    from orni_msgs.msg import ControllerStatus, State
    from orni_sim.ros.wire import BatchReader

    for typ, topic, fields, strings in ((State, "/orni/state", STATE_FIELDS, {"header.frame_id": "world"}),
                                        (ControllerStatus, "/orni/controller_status", STATUS_FIELDS, {"mode": "pi"})):
        raw = BatchReader(typ, fields, strings)
        assert raw.fast, typ.__name__
        msgs = _msgs(topic, 300)
        msgs[5].header.frame_id = "a_longer_frame_id"   # a batch with two layouts: one message the slow way
        for m in msgs[:150]:
            raw.add(serialize_message(m))
        a, b = _reference(msgs[:150], fields), raw.drain()
        assert set(a) == set(b) and raw.slow_reads == 1
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{typ.__name__}.{k}")
        for m in msgs[150:]:                              # one layout: the strided fast path only
            raw.add(serialize_message(m))
        a, b = _reference(msgs[150:], fields), raw.drain()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{typ.__name__}.{k}")
        assert raw.slow_reads == 1 and len(b["t_s"]) == 150 and b["t_s"][0] > 0.7
        assert raw.drain() is None
    import pytest

    with pytest.raises(KeyError, match="no numeric field 'nosuch'"):
        BatchReader(State, ["nosuch"])


def test_pose_decimator_bins_across_batches():
    from orni.recording.rerun_views import PoseDecimator

    t = np.arange(400) * 0.005                          # 2 s at 200 Hz
    d = PoseDecimator(50.0)
    m = np.concatenate([d.mask(t[:123]), d.mask(t[123:])])
    np.testing.assert_array_equal(np.flatnonzero(m), np.arange(0, 400, 4))   # every 4th sample = 50 Hz
    assert PoseDecimator(0.0).mask(t) is None          # 0 = every sample
