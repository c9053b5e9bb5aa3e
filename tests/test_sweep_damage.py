"""Damaged sweep files and bad Dask addresses (issue 21): one line, what can be saved is saved.

* a damaged or partial chunk file under DIR/chunks/ is named on --resume, set aside and its samples
  run again -- the table equals an undamaged run's, no sample counted twice;
* a damaged results.parquet is named and rebuilt from the chunk files;
* ``--dask ADDRESS`` pointing at a non-Dask listener on loopback (an HTTP server, a silent listener),
  a refused port, or a malformed address fails in one line within its timeout, no traceback;
* after Ctrl-C the hint repeats every option of the sweep, and running it literally completes it.
Only 127.0.0.1 is used."""
from __future__ import annotations

import http.server
import os
import random
import shlex
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from orni.sweep import store
from orni.sweep.run import run_sweep
from orni.sweep.spec import parse_sweep

FAIL0 = [{"t_s": 0.0, "cm_alpha_scale": 1.0, "tail_effectiveness": 1.0}]


def tiny_raw(duration_s: float = 2.0) -> dict:
    """24 samples of short runs."""
    return {"name": "tiny_map", "base": "default",
            "set": {"scenario.failures": FAIL0, "scenario.duration_s": duration_s,
                    "scenario.pilot.start_s": round(0.5 * duration_s, 3), "scenario.pilot.half_duration_s": 0.4},
            "parameters": {
                "cm_alpha_scale": {"path": "scenario.failures[0].cm_alpha_scale", "grid": {"min": -1.5, "max": 1.5, "n": 3}},
                "tail_effectiveness": {"path": "scenario.failures[0].tail_effectiveness", "grid": {"min": 0.2, "max": 1.0, "n": 2}},
                "mode": {"path": "scenario.controller.mode", "values": ["pi", "pd"]},
                "adaptation": {"path": "scenario.controller.adaptation", "values": [False, True]}}}


def write_spec(d: Path, raw: dict) -> Path:
    p = d / "spec.yaml"
    p.write_text(yaml.safe_dump(raw, sort_keys=False))
    return p


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A finished sweep in 6 chunk files of 4 samples, and its table."""
    d = tmp_path_factory.mktemp("sweep")
    sw = parse_sweep(tiny_raw(), "tiny.yaml")
    s = run_sweep(sw, d / "ref", jobs=1, chunk_size=4, report=False, progress=False)
    assert len(store.chunk_files(d / "ref")) == 6
    return {"dir": d, "sweep": sw, "ref": d / "ref", "table": pq.read_table(s["paths"]["table"])}


def copy_of(done, name: str) -> Path:
    import shutil

    dst = done["dir"] / name
    shutil.copytree(done["ref"], dst)
    return dst


def flip(path: Path, seed: int, n: int = 3) -> None:
    d = bytearray(path.read_bytes())
    r = random.Random(seed)
    for k in r.sample(range(4, len(d) - 8), n):
        d[k] ^= 0xFF
    path.write_bytes(bytes(d))


DAMAGE = {
    "flipped_seed1": lambda p: flip(p, 1),
    "flipped_seed2": lambda p: flip(p, 2),
    "partial": lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]),
    "empty": lambda p: p.write_bytes(b""),
    "wrong_samples": lambda p: p.write_bytes((p.parent / "part-000000000-000000003.parquet").read_bytes()),
}


@pytest.mark.parametrize("how", sorted(DAMAGE))
def test_a_damaged_chunk_file_is_named_set_aside_and_run_again(done, how, capsys):
    out = copy_of(done, f"d_{how}")
    bad = store.chunk_files(out)[2]                         # samples 8..11
    DAMAGE[how](bad)
    before = {f.name: f.stat().st_mtime_ns for f in store.chunk_files(out) if f != bad}
    s = run_sweep(done["sweep"], out, jobs=1, resume=True, report=False, progress=False)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1, err
    assert err[0].startswith(f"orni sweep: {bad}: damaged chunk file (") and "its samples run again" in err[0]
    assert s["damaged_chunk_files"] == [bad.name]
    assert s["samples_run"] == 4 and s["samples_resumed"] == 20             # nothing counted twice
    assert (out / store.CHUNKS / "damaged" / bad.name).is_file()           # kept aside, out of the merge
    t = pq.read_table(out / store.TABLE)
    assert t.column("sample").to_pylist() == list(range(24))
    assert t.equals(done["table"])
    assert all(f.stat().st_mtime_ns == before[f.name] for f in store.chunk_files(out) if f.name in before)


def test_without_resume_a_damaged_chunk_file_is_counted_in_the_refusal(done, tmp_path):
    out = copy_of(done, "d_noresume")
    flip(store.chunk_files(out)[0], 3)
    spec = write_spec(tmp_path, tiny_raw())
    r = subprocess.run([sys.executable, "-m", "orni", "sweep", str(spec), "-o", str(out), "--no-report"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert "already holds 20 of 24 samples of this sweep (and 1 damaged chunk file): add --resume" in r.stderr


def test_a_damaged_results_table_is_named_and_rebuilt(done, capsys):
    out = copy_of(done, "d_results")
    flip(out / store.TABLE, 4, n=1)
    with pytest.raises(store.ConfigError) as ei:
        store.read_results(out)
    msg = str(ei.value)
    assert msg.startswith(f"{out / store.TABLE}: damaged (") and "--resume' rebuilds it" in msg and "\n" not in msg
    s = run_sweep(done["sweep"], out, jobs=1, resume=True, report=False, progress=False)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert err == [f"orni sweep: {out / store.TABLE}: damaged ({msg.split('damaged (', 1)[1].split('); ')[0]}); "
                   f"rebuilt from the chunk files"]
    assert s["samples_run"] == 0 and store.read_results(out).equals(done["table"])


# ---------------------------------------------------------------------------------------------
# --dask ADDRESS: a bounded connect
# ---------------------------------------------------------------------------------------------
class _Http(http.server.BaseHTTPRequestHandler):
    def do_GET(self):  # noqa: N802
        self.send_response(200)
        self.end_headers()

    def log_message(self, *a):
        pass


def _listener(kind: str):
    """(port, stop) of a non-Dask server on 127.0.0.1: an HTTP server (it waits for a request line
    Dask never sends), a server that answers anything with an HTTP error at once (whose first 8
    bytes Dask's reader takes for a frame length: 'Unable to allocate 3.07 EiB' before), or a socket
    that accepts and never writes."""
    if kind == "http":
        srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Http)
        threading.Thread(target=srv.serve_forever, daemon=True).start()
        return srv.server_address[1], lambda: (srv.shutdown(), srv.server_close())
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(8)
    held = []
    stop = threading.Event()

    def accept():
        s.settimeout(0.2)
        while not stop.is_set():
            try:
                c = s.accept()[0]
                if kind == "junk":
                    c.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                held.append(c)                 # accepted, then silence
            except OSError:
                pass

    threading.Thread(target=accept, daemon=True).start()
    return s.getsockname()[1], lambda: (stop.set(), [c.close() for c in held], s.close())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


TIMEOUT_S = 3.0


@pytest.mark.parametrize("kind", ["http", "junk", "silent", "refused", "bad_port", "bad_scheme", "no_port"])
def test_dask_address_fails_in_one_line_within_its_timeout(kind, tmp_path):
    stop = None
    if kind in ("http", "junk", "silent"):
        port, stop = _listener(kind)
        addr = f"tcp://127.0.0.1:{port}"
    else:
        addr = {"refused": f"tcp://127.0.0.1:{_free_port()}", "bad_port": "tcp://127.0.0.1:99999",
                "bad_scheme": "http://127.0.0.1:8786", "no_port": "tcp://127.0.0.1"}[kind]
    spec = write_spec(tmp_path, tiny_raw())
    out = tmp_path / "out"
    t0 = time.monotonic()
    try:
        r = subprocess.run([sys.executable, "-m", "orni", "sweep", str(spec), "-o", str(out), "--dask", addr,
                            "--dask-timeout", str(TIMEOUT_S), "--no-report"],
                           capture_output=True, text=True, timeout=60)
    finally:
        if stop:
            stop()
    wall = time.monotonic() - t0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in r.stderr and len(lines) == 1, r.stderr
    assert lines[0].startswith("orni sweep: error: ") and addr in lines[0], lines[0]
    expect = {"http": (1, f"no Dask scheduler answered within {TIMEOUT_S:g} s"),
              "junk": (1, "not a Dask scheduler (its reply is not in Dask's protocol"),
              "silent": (1, f"no Dask scheduler answered within {TIMEOUT_S:g} s"),
              "refused": (1, "connection refused: nothing listens there"),
              "bad_port": (2, "port 99999 is out of range"),
              "bad_scheme": (2, "must be 'local' or a scheduler address"),
              "no_port": (2, "not a scheduler address such as tcp://HOST:8786")}[kind]
    assert r.returncode == expect[0] and expect[1] in lines[0], lines[0]
    assert wall < TIMEOUT_S + 30        # bounded (the interpreter's start-up is most of the margin)
    assert not out.exists()             # refused before anything was written


def test_dask_check_tells_a_worker_from_the_scheduler():
    from orni.sweep.dask_exec import DaskError, check_scheduler, local_cluster

    cluster = local_cluster(1)
    try:
        check_scheduler(cluster.scheduler_address, TIMEOUT_S)      # the scheduler passes
        worker = next(iter(cluster.scheduler_info["workers"]))
        assert worker.startswith("tcp://127.0.0.1:")
        with pytest.raises(DaskError, match="not a Dask scheduler \\(it answered as Worker\\)"):
            check_scheduler(worker, TIMEOUT_S)
    finally:
        cluster.close()


# ---------------------------------------------------------------------------------------------
# Ctrl-C: the hint names the command that completes the same sweep
# ---------------------------------------------------------------------------------------------
def test_interrupt_hint_repeats_every_option_and_completes_the_sweep(tmp_path, venv_python):
    spec = write_spec(tmp_path, tiny_raw(duration_s=6.0))
    out = tmp_path / "out dir"                                  # a space: the hint is shell-quoted
    cmd = [str(venv_python), "-m", "orni", "sweep", str(spec), "-o", str(out), "--jobs", "1", "--chunk-size", "1",
           "--csv", "--no-report", "--lanes-per-call", "8"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end and len(store.chunk_files(out)) < 3 and p.poll() is None:
            time.sleep(0.02)
        assert p.poll() is None, "the sweep ended before it could be interrupted"
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
    assert p.returncode == 130, err
    line = [ln for ln in err.replace("\r", "\n").splitlines() if "interrupted" in ln]
    assert len(line) == 1 and "Traceback" not in err, err
    hint = line[0].split(": ", 2)[2].rsplit(" completes it", 1)[0]
    words = shlex.split(hint)
    assert words[:3] == ["orni", "sweep", str(spec)]
    for opt in (["--output", str(out)], ["--jobs", "1"], ["--chunk-size", "1"], ["--lanes-per-call", "8"]):
        i = words.index(opt[0])
        assert words[i:i + 2] == opt, (opt, words)
    assert {"--csv", "--no-report", "--resume"} <= set(words)
    assert not (out / store.CSV).exists()
    # followed literally, the hint completes the sweep, with the CSV the first command asked for
    r = subprocess.run([str(venv_python), "-m", "orni", *words[1:]], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (out / store.CSV).is_file() and len((out / store.CSV).read_text().splitlines()) == 25
    assert pq.read_table(out / store.TABLE).column("sample").to_pylist() == list(range(24))


def test_command_line_is_built_from_the_parser():
    from orni.cli import build_parser, command_line

    argv = ["sweep", "grid.yaml", "-o", "x y", "--dask", "tcp://127.0.0.1:8786", "--dask-timeout", "2.5", "--csv"]
    args = build_parser("sweep").parse_args(argv)
    line = command_line(args._parser, args, resume=True)
    assert shlex.split(line) == ["orni", "sweep", "grid.yaml", "--output", "x y", "--dask", "tcp://127.0.0.1:8786",
                                 "--dask-timeout", "2.5", "--resume", "--csv"]
    again = build_parser("sweep").parse_args(shlex.split(line)[1:])
    assert {k: v for k, v in vars(again).items() if not k.startswith("_")} == \
        {**{k: v for k, v in vars(args).items() if not k.startswith("_")}, "resume": True}
