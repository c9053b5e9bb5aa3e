"""A damaged recording (issue 21): every reader names the damaged part in one line and exits 2;
`orni mcap recover` keeps every intact chunk around it and says what was lost; `orni report` on the
recovered file gives metrics over the recorded samples only and hatches the gap.

The recording is a batch run of the default scenario written as a recording (30 s, 6001 steps,
~80 chunks; no ROS graph).  What each chunk holds is read with the mcap library's own
``StreamReader`` (not orni's reader), so the expectations do not come from the code under test.
Damage: bytes flipped inside one chunk (two seeds), 4 KiB zeroed a third of the way in, a chunk
whose stored CRC is wrong, 64 bytes flipped anywhere (two seeds), a damaged summary, a damaged
message index, a damaged metadata text, truncation at several offsets, an empty and a non-MCAP file.
"""
from __future__ import annotations

import json
import math
import random
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from proc_util import isolated_env

from orni.cli import main as orni_main
from orni.recording.mcap_file import DamagedRecording, McapFile
from orni.recording.mcap_reader import read_recording, to_series
from orni.recording.mcap_writer import RecordingError
from orni.recording.recover import recover

STEPS = 6001            # the default scenario: 30 s at 5 ms, steps 0..6000
TOPICS = 5              # messages per step in a batch recording
HINT = "'orni mcap recover "


# -------------------------------------------------------------------------------------------------
# the recording and an independent view of its chunks
# -------------------------------------------------------------------------------------------------
def library_chunks(path: Path) -> list:
    """[{offset, length, start, end, mi_offset, mi_length, steps / status_steps: [State / ControllerStatus
    steps], messages: n}] from
    the mcap library's summary and StreamReader (emit_chunks + breakup_chunk)."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk
    from rclpy.serialization import deserialize_message

    from orni_msgs.msg import ControllerStatus, State

    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    state_id = next(c.id for c in s.channels.values() if c.topic == "/orni/state")
    status_id = next(c.id for c in s.channels.values() if c.topic == "/orni/controller_status")
    idx = sorted(s.chunk_indexes, key=lambda c: c.chunk_start_offset)
    with open(path, "rb") as f:
        raw = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert len(raw) == len(idx)
    out = []
    for ci, ch in zip(idx, raw):
        msgs = [r for r in breakup_chunk(ch) if isinstance(r, Message)]
        steps = [deserialize_message(m.data, State).step for m in msgs if m.channel_id == state_id]
        status = [deserialize_message(m.data, ControllerStatus).step for m in msgs if m.channel_id == status_id]
        mi = min(ci.message_index_offsets.values())
        out.append({"offset": ci.chunk_start_offset, "length": ci.chunk_length, "start": ci.message_start_time,
                    "end": ci.message_end_time, "mi_offset": mi, "mi_length": ci.message_index_length,
                    "steps": steps, "status_steps": status, "messages": len(msgs)})
    return out


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    from orni.lanes import run_scenario
    from orni.recording.from_batch import write_batch_recording
    from orni_sim.scenario import resolve_scenario_path

    d = tmp_path_factory.mktemp("damage")
    res = run_scenario("default")
    good = d / "good.mcap"
    write_batch_recording(res.series, good, metadata={"scenario_yaml": resolve_scenario_path("default").read_text()})
    chunks = library_chunks(good)
    assert len(res.series["t_s"]) == STEPS and sum(c["messages"] for c in chunks) == STEPS * TOPICS
    data = good.read_bytes()
    summary_start = struct.unpack("<Q", data[-28:-20])[0]       # the footer's summary_start
    return {"dir": d, "good": good, "data": data, "chunks": chunks, "series": res.series,
            "summary_start": summary_start}


def write(batch, name: str, data: bytes) -> Path:
    p = batch["dir"] / name
    p.write_bytes(bytes(data))
    return p


def hit(chunks: list, a: int, b: int, field="offset", length="length") -> list:
    """Indices of the chunks whose [field, field + length) overlaps the bytes [a, b)."""
    return [i for i, c in enumerate(chunks) if c[field] < b and a < c[field] + c[length]]


def chunk_phrase(chunks: list, i: int) -> str:
    c = chunks[i]
    return (f"chunk {i + 1} of {len(chunks)} (byte offset {c['offset']}, log time {c['start'] * 1e-9:.3f}-"
            f"{c['end'] * 1e-9:.3f} s) is damaged")


def run_cli(argv: list, capsys) -> "tuple[int, list]":
    """The CLI in this process (no traceback can hide: an exception would fail the test)."""
    code = orni_main([str(a) for a in argv])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    return code, err


def readers(path: Path, tmp: Path) -> dict:
    return {"report": ["report", path, "-o", tmp / "rep", "--no-plot"],
            "replay": ["replay", path, "--to-rerun", tmp / "x.rrd"],
            "info": ["mcap", "info", path]}


def assert_one_line(code: int, err: list, cmd: str, *needles) -> str:
    assert code == 2, err
    assert len(err) == 1, err
    line = err[0]
    assert line.startswith(f"orni {cmd}: error: "), line
    for n in needles:
        assert n in line, (n, line)
    return line


# -------------------------------------------------------------------------------------------------
# damage inside chunks: every reader names the chunk; recover keeps the others
# -------------------------------------------------------------------------------------------------
def flip_in_chunk(batch, seed: int) -> "tuple[bytes, int]":
    r = random.Random(seed)
    i = r.randrange(1, len(batch["chunks"]) - 1)
    c = batch["chunks"][i]
    d = bytearray(batch["data"])
    data_at = c["offset"] + 9 + 8 + 8 + 8 + 4 + 4 + 4 + 8           # the compressed records of the chunk
    for k in r.sample(range(data_at, c["offset"] + c["length"]), 8):
        d[k] ^= 1 << r.randrange(8)
    return bytes(d), i


def zeroed(batch, frac: float) -> "tuple[bytes, int]":
    d = bytearray(batch["data"])
    a = int(len(d) * frac)
    # into a chunk's data: the file alternates chunks (~17 KB) and their message indexes (~6 KB), so where
    # a fraction of the file falls moves with the message sizes; a window in an index alone would not hit
    # the chunk this test is about (then: a quarter into the next chunk)
    nxt = next((c for c in batch["chunks"] if c["offset"] + c["length"] > a), None)
    if nxt is not None and a < nxt["offset"]:
        a = nxt["offset"] + nxt["length"] // 4
    d[a:a + 4096] = bytes(4096)
    return bytes(d), a


def bad_crc(batch) -> "tuple[bytes, int]":
    i = len(batch["chunks"]) // 2
    d = bytearray(batch["data"])
    at = batch["chunks"][i]["offset"] + 9 + 8 + 8 + 8               # the chunk's uncompressed_crc field
    d[at:at + 4] = struct.pack("<I", (struct.unpack_from("<I", d, at)[0] + 1) & 0xFFFFFFFF)
    return bytes(d), i


def case(batch, name: str) -> dict:
    """{path, chunk: first damaged chunk (file order), info: the phrase `mcap info` names, reason}."""
    chunks = batch["chunks"]
    if name.startswith("flip"):
        data, i = flip_in_chunk(batch, int(name[-1]))
        bad, info, reason = [i], chunk_phrase(chunks, i), None
    elif name.startswith("zero"):
        data, a = zeroed(batch, 1 / 3 if name == "zero_third" else 2 / 3)
        bad = hit(chunks, a, a + 4096)
        idx = hit(chunks, a, a + 4096, "mi_offset", "mi_length")
        first = min([(chunks[i]["offset"], "c", i) for i in bad] + [(chunks[i]["mi_offset"], "m", i) for i in idx])
        info = chunk_phrase(chunks, first[2]) if first[1] == "c" else f"the message index of chunk {first[2] + 1} of"
        reason = None
    else:
        data, i = bad_crc(batch)
        bad, info, reason = [i], chunk_phrase(chunks, i), "CRC mismatch: stored"
    assert bad, "the damage hit no chunk"
    return {"path": write(batch, f"{name}.mcap", data), "bad": bad, "info": info, "reason": reason}


CHUNK_CASES = ["flip_seed1", "flip_seed2", "zero_third", "badcrc"]


@pytest.mark.parametrize("name", CHUNK_CASES)
def test_every_reader_names_the_damaged_chunk_in_one_line(batch, name, tmp_path, capsys):
    c = case(batch, name)
    first = chunk_phrase(batch["chunks"], c["bad"][0])
    for cmd, argv in readers(c["path"], tmp_path).items():
        code, err = run_cli(argv, capsys)
        assert_one_line(code, err, argv[0], c["path"].name, c["info"] if cmd == "info" else first, HINT,
                        *([c["reason"]] if c["reason"] else []))
    assert not (tmp_path / "x.rrd").exists()                   # nothing half-written
    with pytest.raises(DamagedRecording) as ei:                 # the Python API: the same one line
        read_recording(c["path"])
    assert first in str(ei.value) and "\n" not in str(ei.value)


@pytest.mark.parametrize("name", CHUNK_CASES)
def test_recover_keeps_every_intact_chunk_around_the_damaged_one(batch, name, tmp_path):
    c = case(batch, name)
    chunks, s = batch["chunks"], batch["series"]
    out = tmp_path / "fixed.mcap"
    res = recover(c["path"], out)
    kept = [i for i in range(len(chunks)) if i not in c["bad"]]
    lost = [x for x in res.lost if x.kind == "chunk"]
    assert [x.offset for x in lost] == [chunks[i]["offset"] for i in c["bad"]]
    assert all(x.kind == "other" for x in res.lost if x.kind != "chunk")     # e.g. a message index
    for x, i in zip(lost, c["bad"]):                          # the lost spans are the chunks' own
        assert (x.start_ns, x.end_ns) == (chunks[i]["start"], chunks[i]["end"])
        assert set(x.topics) == {"/clock", "/orni/state", "/orni/controller_status", "/orni/pilot_cmd",
                                 "/orni/tail_cmd"}
    assert res.complete and res.stopped_at == "" and res.dropped_messages == 0
    assert res.messages == sum(chunks[i]["messages"] for i in kept) and res.chunks == len(kept)
    # what is kept: exactly the intact chunks' states, unchanged
    rec = read_recording(out)
    want = sorted(k for i in kept for k in chunks[i]["steps"])
    st = rec.series("/orni/state")
    assert list(st["step"]) == want
    np.testing.assert_array_equal(st["sim_time_s"], np.asarray(s["t_s"])[want])
    ser = to_series(rec)
    got = np.asarray(ser["q_radps"])[want]
    np.testing.assert_allclose(got, np.asarray(s["q_radps"])[want], rtol=0, atol=1e-12)
    both = set(want) & {k for i in kept for k in chunks[i]["status_steps"]}     # a step is recorded with both
    assert list(np.flatnonzero(~ser["recorded"])) == sorted(set(range(STEPS)) - both)
    # the file says what was lost, and opens in the other readers
    info = json.loads(_cli_json(["mcap", "info", out, "--json"]))
    assert [x["offset"] for x in info["recovered_from"]["lost"] if x["kind"] == "chunk"] == \
        [chunks[i]["offset"] for i in c["bad"]]
    assert_opens_in_rosbags_and_mcap_ros2(out, res.messages)


def _cli_json(argv) -> str:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert orni_main([str(a) for a in argv]) == 0
    return buf.getvalue()


def assert_opens_in_rosbags_and_mcap_ros2(path: Path, n: int) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as r:
        m = 0
        for conn, _t, raw in r.messages():
            r.deserialize(raw, conn.msgtype)
            m += 1
    assert m == n
    with open(path, "rb") as f:
        assert sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()) == n


def test_recover_cli_lists_what_was_lost(batch, tmp_path):
    c = case(batch, "zero_third")
    env = isolated_env(tmp_path)
    p = subprocess.run([sys.executable, "-m", "orni", "mcap", "recover", str(c["path"]), "-o", str(tmp_path / "f.mcap")],
                       env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    lines = p.stderr.splitlines()
    assert "damaged or incomplete parts lost" in lines[0]
    lost = [ln for ln in lines if ln.startswith("  lost bytes ") and "no messages (not a chunk)" not in ln]
    assert len(lost) == len(c["bad"])
    ch = batch["chunks"][c["bad"][0]]
    assert f"bytes {ch['offset']}-" in lost[0]
    assert f": log time {ch['start'] * 1e-9:.3f}-{ch['end'] * 1e-9:.3f} s on /clock, /orni/controller_status" in lost[0]


# -------------------------------------------------------------------------------------------------
# the real CLI in its own process, on the cases: one line, no traceback
# -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["zero_third", "flip_seed1"])
def test_cli_processes_print_one_line(batch, name, tmp_path):
    c = case(batch, name)
    env = isolated_env(tmp_path)
    first = chunk_phrase(batch["chunks"], c["bad"][0])
    for cmd, argv in readers(c["path"], tmp_path).items():
        p = subprocess.run([sys.executable, "-m", "orni", *map(str, argv)], env=env, capture_output=True, text=True,
                           timeout=120)
        err = [ln for ln in p.stderr.splitlines() if ln.strip()]
        assert "Traceback" not in p.stderr, p.stderr
        assert_one_line(p.returncode, err, argv[0], c["info"] if cmd == "info" else first, HINT)


def test_replay_to_ros_refuses_a_damaged_file_before_publishing(batch, tmp_path, ros_env):
    c = case(batch, "zero_third")
    p = subprocess.run([sys.executable, "-m", "orni", "replay", str(c["path"]), "--rate", "0"], env=ros_env,
                       capture_output=True, text=True, timeout=120)
    err = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in p.stderr, p.stderr
    assert_one_line(p.returncode, err, "replay", chunk_phrase(batch["chunks"], c["bad"][0]), HINT)


# -------------------------------------------------------------------------------------------------
# 64 bytes flipped anywhere in the file (the test), two seeds
# -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [1, 2])
def test_64_flips_anywhere(batch, seed, tmp_path, capsys):
    r = random.Random(seed)
    d = bytearray(batch["data"])
    at = sorted(r.sample(range(8, len(d) - 8), 64))
    for k in at:
        d[k] ^= 0xFF
    path = write(batch, f"flip64_{seed}.mcap", d)
    chunks = batch["chunks"]
    bad = sorted({i for k in at for i in hit(chunks, k, k + 1)})
    assert bad
    for cmd, argv in readers(path, tmp_path).items():
        code, err = run_cli(argv, capsys)
        assert_one_line(code, err, argv[0], path.name, "is damaged", HINT)
    if 0 in bad and any(batch["summary_start"] <= k < len(d) - 8 for k in at):
        # the first chunk held the only schema and channel records, and the summary's copy is damaged
        with pytest.raises(RecordingError, match="the schemas and channels were in a lost chunk and the summary "
                                                 "is damaged too: [0-9]+ intact messages cannot be typed"):
            recover(path, tmp_path / "fixed.mcap")
        assert not (tmp_path / "fixed.mcap").exists()
        return
    res = recover(path, tmp_path / "fixed.mcap")
    # every chunk without a flipped byte is kept, and nothing else (the CRCs decide): each hit chunk
    # lies in a lost part (several in a row are one part when the summary is damaged too), no other
    lost = [(x.offset, x.end_offset) for x in res.lost if x.kind != "other"]
    inside = {i for i, c in enumerate(chunks) if any(a <= c["offset"] < b for a, b in lost)}
    assert inside == set(bad)
    kept = [i for i in range(len(chunks)) if i not in bad]
    assert res.messages == sum(chunks[i]["messages"] for i in kept)
    st = read_recording(tmp_path / "fixed.mcap").series("/orni/state")
    assert list(st["step"]) == sorted(k for i in kept for k in chunks[i]["steps"])


# -------------------------------------------------------------------------------------------------
# damage outside the chunks
# -------------------------------------------------------------------------------------------------
def test_damaged_summary(batch, tmp_path, capsys):
    d = bytearray(batch["data"])
    d[batch["summary_start"] + 40] ^= 0x10
    path = write(batch, "summary.mcap", d)
    for cmd, argv in readers(path, tmp_path).items():
        code, err = run_cli(argv, capsys)
        assert_one_line(code, err, argv[0], f"the summary section (byte offset {batch['summary_start']}) is damaged "
                                            f"(CRC mismatch", HINT)
    res = recover(path, tmp_path / "fixed.mcap")       # the data section is intact: everything is kept
    assert res.lost == [] and res.complete and res.messages == STEPS * TOPICS


def test_damaged_message_index_only_matters_to_info(batch, tmp_path, capsys):
    c = batch["chunks"][5]
    d = bytearray(batch["data"])
    d[c["mi_offset"] + 20] ^= 0x01                      # an entry's timestamp in the message index
    path = write(batch, "index.mcap", d)
    code, err = run_cli(["mcap", "info", path], capsys)
    assert_one_line(code, err, "mcap", "the message index of chunk 6 of", "the messages are intact")
    code, err = run_cli(["report", path, "-o", tmp_path, "--no-plot", "--json"], capsys)
    assert code == 0, err                               # the messages themselves are intact
    res = recover(path, tmp_path / "fixed.mcap")
    assert res.lost == [] and res.messages == STEPS * TOPICS
    code, err = run_cli(["mcap", "info", tmp_path / "fixed.mcap"], capsys)
    assert code == 0, err


@pytest.mark.parametrize("summary", ["intact", "damaged"])
def test_a_damaged_length_field_does_not_jump_over_intact_chunks(batch, summary, tmp_path):
    """A message index record (read by nobody, skipped by its length) whose length now points into
    the middle of the next chunk: recover still keeps that chunk, and every other."""
    c = batch["chunks"][10]
    d = bytearray(batch["data"])
    (ln,) = struct.unpack_from("<Q", d, c["mi_offset"] + 1)
    struct.pack_into("<Q", d, c["mi_offset"] + 1, ln + 3000)
    if summary == "damaged":                            # no chunk offsets to fall back on: the CRC search
        d[batch["summary_start"] + 40] ^= 0x10
    path = write(batch, f"length_{summary}.mcap", d)
    res = recover(path, tmp_path / "fixed.mcap")
    assert res.messages == STEPS * TOPICS and res.chunks == len(batch["chunks"])
    assert [x.kind for x in res.lost] == ["other"] if summary == "intact" else ["unknown"]
    assert res.lost[0].offset == c["mi_offset"] and "length field" in res.lost[0].reason


def test_flipped_metadata_text_is_caught_by_the_data_section_crc(batch, tmp_path, capsys):
    with McapFile(batch["good"]) as m:
        mi = next(x for x in m.summary.metadata_indexes if x.name == "orni")
    d = bytearray(batch["data"])
    d[mi.offset + mi.length - 50] ^= 0x01               # a letter of the embedded scenario YAML
    path = write(batch, "meta.mcap", d)
    code, err = run_cli(["mcap", "info", path], capsys)
    assert_one_line(code, err, "mcap", "the data section is damaged (CRC mismatch", "a metadata or index record")


# -------------------------------------------------------------------------------------------------
# truncation, empty, not an MCAP file
# -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("where", ["magic", "header", "first_chunk", "quarter", "half", "summary", "last_byte"])
def test_truncated(batch, where, tmp_path, capsys):
    data, chunks = batch["data"], batch["chunks"]
    cut = {"magic": 8, "header": 12, "first_chunk": chunks[0]["offset"] + 100, "quarter": len(data) // 4,
           "half": len(data) // 2, "summary": batch["summary_start"] + 50, "last_byte": len(data) - 1}[where]
    path = write(batch, f"cut_{where}.mcap", data[:cut])
    for cmd, argv in readers(path, tmp_path).items():
        code, err = run_cli(argv, capsys)
        assert_one_line(code, err, argv[0], path.name, "truncated", HINT)
    kept = [c for c in chunks if c["offset"] + c["length"] <= cut]
    out = tmp_path / "fixed.mcap"
    if not kept:
        code, err = run_cli(["mcap", "recover", path, "-o", out], capsys)
        assert_one_line(code, err, "mcap", "nothing to recover")
        assert not out.exists()
        return
    res = recover(path, out)
    assert res.messages == sum(c["messages"] for c in kept)
    st = read_recording(out).series("/orni/state")
    assert list(st["step"]) == sorted(k for c in kept for k in c["steps"])
    if cut > batch["summary_start"]:                    # the data section was whole: nothing lost
        assert res.complete and res.lost == [] and res.messages == STEPS * TOPICS
    else:                                               # the tail is lost, after the last kept chunk
        assert not res.complete and "incomplete record" in res.stopped_at
        assert len(res.lost) == 1 and res.lost[0].end_offset == cut
        assert res.lost[0].start_ns in (kept[-1]["end"], chunks[len(kept)]["start"])


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 a zip file, not a recording\n" * 50])
def test_empty_and_non_mcap_files(batch, content, tmp_path, capsys):
    path = write(batch, "empty.mcap" if not content else "zip.mcap", content)
    for cmd, argv in {**readers(path, tmp_path), "recover": ["mcap", "recover", path]}.items():
        code, err = run_cli(argv, capsys)
        assert_one_line(code, err, argv[0], path.name, "not an MCAP file")


# -------------------------------------------------------------------------------------------------
# `orni report` on a recovered file: metrics over the recorded samples, the gap in the figure
# -------------------------------------------------------------------------------------------------
def _report(path: Path, tmp: Path, capsys) -> dict:
    code = orni_main(["report", str(path), "-o", str(tmp), "--json"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    return json.loads(cap.out)


def test_report_on_a_recovered_file(batch, tmp_path, capsys, monkeypatch):
    import matplotlib.axes

    s = batch["series"]
    full = _report(batch["good"], tmp_path / "full", capsys)
    assert full["gaps_s"] == [] and full["samples"] == STEPS
    t = np.asarray(s["t_s"])
    for frac in (1 / 3, 2 / 3):                           # a gap before the doublet, and one inside its window
        data, a = zeroed(batch, frac)
        name = f"gap{int(frac * 3)}"
        fixed = tmp_path / f"{name}.mcap"
        recover(write(batch, f"{name}_damaged.mcap", data), fixed)
        kept_rec = read_recording(fixed)
        lost = sorted(set(range(STEPS)) - (set(kept_rec.series("/orni/state")["step"].tolist())
                                           & set(kept_rec.series("/orni/controller_status")["step"].tolist())))
        assert lost and lost == list(range(lost[0], lost[-1] + 1))
        spans = []
        orig = matplotlib.axes.Axes.axvspan

        def axvspan(self, x0, x1, *args, **kw):
            spans.append((x0, x1))
            return orig(self, x0, x1, *args, **kw)

        monkeypatch.setattr(matplotlib.axes.Axes, "axvspan", axvspan)
        rep = _report(fixed, tmp_path / name, capsys)
        monkeypatch.undo()
        gap = (float(t[lost[0] - 1]), float(t[lost[-1] + 1]))
        assert rep["gaps_s"] == [pytest.approx(list(gap), abs=1e-9)]
        assert spans == [pytest.approx(gap, abs=1e-9)] * 6        # hatched in each of the six panels
        assert Path(rep["png"]).is_file()
        assert rep["samples"] == STEPS - len(lost) and rep["recovered_from"]["lost"]
        m, mf = rep["metrics"], full["metrics"]
        keep = np.ones(STEPS, dtype=bool)
        keep[lost] = False
        w0, w1 = m["doublet_window_start_s"], m["doublet_window_end_s"]
        win = (t >= w0) & (t <= w1)
        gap_in_window = bool(np.any(win & ~keep))
        assert m["doublet_window_complete"] is (not gap_in_window)
        assert gap_in_window is (frac > 0.5)
        err = (np.asarray(s["q_radps"]) - np.asarray(s["q_model_radps"]))[win & keep]
        assert m["rms_tracking_error_radps"] == pytest.approx(math.sqrt(np.mean(err ** 2)), rel=1e-12)
        assert m["diverged"] is False and m["divergence_time_s"] is None      # a gap is not a divergence
        # rates only between consecutive recorded samples: no jump across the gap
        it = np.asarray(s["tail_pitch_cmd_rad"])
        pairs = keep[1:] & keep[:-1]
        assert m["tail_pitch_rate_max_abs_radps"] == pytest.approx(
            np.max(np.abs(np.diff(it)[pairs])) / 0.005, rel=1e-9)
        if not gap_in_window:   # the window's metrics do not see a gap 10 s before it
            for k in ("rms_tracking_error_radps", "max_abs_tracking_error_radps", "rms_tracking_error_cycleavg_radps",
                      "airspeed_min_after_doublet_fts", "theta_excursion_rad"):
                assert m[k] == pytest.approx(mf[k], rel=1e-9, abs=1e-15), k
