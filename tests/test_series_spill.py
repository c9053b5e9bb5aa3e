"""The nodes' result-file series keep flat memory (issue 7 soak): rows spill to disk in blocks,
and read back bit for bit."""
import os

import numpy as np
import pytest

from orni_sim.ros.wire import SeriesLog, SpillRows, load_series, write_npz_stream


def test_spill_rows_round_trip_with_one_block_in_memory(tmp_path):
    r = SpillRows(3, tmp_path, block_rows=64)
    rng = np.random.default_rng(7)
    data = rng.standard_normal((1000, 3))
    data[5, 1] = np.nan
    data[6, 2] = 2.0 ** 53          # integers up to 2**53 are exact in float64
    for row in data:
        r.add(row)
    assert len(r) == 1000
    assert r.n_spilled_blocks == 1000 // 64 and r.mem_blocks == []   # only the current block in RAM
    assert r.block.shape == (64, 3)
    for j in range(3):
        np.testing.assert_array_equal(r.column(j), data[:, j])   # NaNs compare equal here
    assert np.isnan(r.column(1)[5])
    # adding after a read keeps appending at the end of the spill file
    r.add((1.0, 2.0, 3.0))
    assert len(r) == 1001 and r.column(2)[-1] == 3.0 and r.column(0)[:1000].tolist() == data[:, 0].tolist()
    # the spill file is anonymous: nothing is left in the directory
    assert [p for p in os.listdir(tmp_path)] == []
    r.close()


def test_spill_rows_in_memory_without_dir():
    r = SpillRows(1, None, block_rows=8)
    for k in range(20):
        r.add(float(k))
    assert r.n_spilled_blocks == 0 and len(r.mem_blocks) == 2
    assert r.column(0).tolist() == [float(k) for k in range(20)]


@pytest.mark.parametrize("spill", [True, False])
def test_series_log_save_matches_np_savez(tmp_path, ros_env, spill):
    from orni_msgs.msg import ControllerStatus

    log = SeriesLog(spill_dir=tmp_path / "spill" if spill else None)
    log.BLOCK_ROWS = 16
    ref = {}
    m = ControllerStatus()
    for k in range(100):
        m.header.stamp.sec, m.header.stamp.nanosec = k // 3, (k % 3) * 333_333_333
        m.step = k
        m.tail_pitch_cmd_rad = 0.01 * k + 1e-13
        m.tail_pitch_saturated = bool(k % 2)
        log.add(m)
        ref.setdefault("step", []).append(k)
        ref.setdefault("tail_pitch_cmd_rad", []).append(m.tail_pitch_cmd_rad)
        ref.setdefault("tail_pitch_saturated", []).append(m.tail_pitch_saturated)
    assert (log.rows.n_spilled_blocks, len(log.rows.mem_blocks)) == ((6, 0) if spill else (0, 6))
    path = log.save(tmp_path / "s.npz", {"answers": 100}, extra={"rt.x": np.arange(3.0)})
    log.close()
    meta, cols = load_series(path)
    assert meta == {"answers": 100}
    assert cols["step"].dtype == np.int64 and cols["step"].tolist() == ref["step"]
    assert cols["tail_pitch_cmd_rad"].tolist() == ref["tail_pitch_cmd_rad"]
    assert cols["tail_pitch_saturated"].dtype == bool
    assert cols["tail_pitch_saturated"].tolist() == ref["tail_pitch_saturated"]
    assert cols["t_s"][4] == pytest.approx(1.333333333, abs=1e-12)
    assert cols["rt.x"].tolist() == [0.0, 1.0, 2.0]
    # the same keys and values as np.savez of log.arrays() would give
    assert set(cols) == set(log.arrays()) | {"rt.x"}
    if spill:
        assert list((tmp_path / "spill").iterdir()) == []   # the spill file was anonymous


def test_write_npz_stream_is_atomic_and_loadable(tmp_path):
    p = write_npz_stream(tmp_path / "a.npz", {"k": 1}, iter([("x", np.arange(5)), ("y", np.ones(2, bool))]))
    assert not (tmp_path / "a.npz.tmp").exists()
    with np.load(p) as z:
        assert z["x"].tolist() == [0, 1, 2, 3, 4] and z["y"].dtype == bool
