"""Bad recordings give one clear line on stderr and exit status 2 -- never a traceback."""
from __future__ import annotations

import subprocess
import sys

import pytest

from proc_util import isolated_env


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from orni.recording import ORNI_TOPICS
    from synthetic_msgs import step_messages, write_synthetic_recording
    from orni.recording.mcap_writer import RecordingWriter
    from rclpy.serialization import serialize_message

    d = tmp_path_factory.mktemp("bad")
    good = d / "good.mcap"
    write_synthetic_recording(good, 200)
    data = good.read_bytes()
    (d / "trunc.mcap").write_bytes(data[: len(data) * 2 // 3])
    (d / "junk.mcap").write_bytes(b"hello, I am not a recording\n" * 20)
    (d / "empty.mcap").write_bytes(b"")
    with RecordingWriter(d / "nostate.mcap") as w:   # a valid MCAP without /orni/state
        w.add_topic("/clock", ORNI_TOPICS["/clock"])
        for k in range(50):
            w.write("/clock", serialize_message(step_messages(k)["/clock"]), k * 5_000_000)
    return d


CASES = [
    ("junk.mcap", "not an MCAP file"),
    ("empty.mcap", "not an MCAP file"),
    ("trunc.mcap", "truncated or unfinished"),
    ("nostate.mcap", "required topic /orni/state missing"),
    ("missing.mcap", "file not found"),
]


# `mcap info` lists any valid file, so a file without /orni/state is no error there
PARAMS = [(cmd, name, needle) for cmd in (["report"], ["replay", "--to-rerun", "X.rrd"], ["mcap", "info"])
          for name, needle in CASES if not (cmd[0] == "mcap" and name == "nostate.mcap")]


@pytest.mark.parametrize("cmd,name,needle", PARAMS)
def test_one_line_error(files, tmp_path, cmd, name, needle):
    env = isolated_env(tmp_path)
    path = str(files / name)
    argv = [sys.executable, "-m", "orni", cmd[0]] + (cmd[1:] if cmd[0] == "mcap" else []) + [path] + \
        ([a.replace("X.rrd", str(tmp_path / "x.rrd")) for a in cmd[1:]] if cmd[0] != "mcap" else [])
    p = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, (argv, p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    assert needle in lines[0] and name in lines[0], lines[0]
    assert lines[0].startswith(f"orni {cmd[0]}: error: ")


def test_recover_refuses_non_mcap(files, tmp_path):
    env = isolated_env(tmp_path)
    p = subprocess.run([sys.executable, "-m", "orni", "mcap", "recover", str(files / "junk.mcap")], env=env,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert p.stderr.strip().count("\n") == 0 and "not an MCAP file" in p.stderr


def test_recover_truncated_keeps_complete_chunks(files, tmp_path):
    from orni.recording.mcap_reader import read_recording

    env = isolated_env(tmp_path)
    out = tmp_path / "fixed.mcap"
    p = subprocess.run([sys.executable, "-m", "orni", "mcap", "recover", str(files / "trunc.mcap"), "-o", str(out)],
                       env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    rec = read_recording(out)
    n = sum(rec.counts.values())
    assert 0 < n < 1000
    # what is kept is a prefix of the run: steps 0..m-1 of the state
    s = rec.series("/orni/state")
    assert list(s["step"]) == list(range(len(s["step"])))
