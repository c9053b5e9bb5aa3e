"""Foxglove opens orni's recordings: a lockstep `orni run` recording, and a file `orni mcap recover`
wrote, are read with Foxglove's own readers -- ``@mcap/core`` (zstd via ``@foxglove/wasm-zstd``),
``@foxglove/rosmsg`` in ros2 mode for every schema, ``@foxglove/rosmsg2-serialization`` for every
message -- through ``tests/foxglove/check_mcap.mjs`` (pinned by its package-lock.json, installed by
``make venv``).  What they decode is compared with the Python reader's view of the same file and
with the run's own data (the plant's and the controller's result files).

Also: ``docs/foxglove_layout.json`` is a well-formed layout whose every message path resolves in
the recorded schemas (without node), and decodes to a value in every message (with node).
"""
from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from orni.recording import ORNI_TOPICS
from sil_util import orni_run, write_scenario

REPO = Path(__file__).resolve().parents[1]
CHECKER = REPO / "tests" / "foxglove" / "check_mcap.mjs"
LAYOUT = REPO / "docs" / "foxglove_layout.json"
DURATION_S = 2.0
N_STATES = 401          # 2 s at 5 ms, steps 0..400

# values checked against the run's own data, beside every path the layout plots
EXTRA_FIELDS = ["/orni/state.step", "/orni/state.header.stamp.sec", "/orni/state.header.stamp.nanosec",
                "/orni/state.header.frame_id", "/orni/state.sim_time_s", "/orni/state.flap_angle_rad",
                "/orni/state.wrench_tail_flu.torque.y", "/orni/state.commands_rejected",
                "/orni/controller_status.step", "/orni/controller_status.pseudo_control_flu_radps2",
                "/orni/tail_cmd.step", "/orni/tail_cmd.tail_pitch_rad", "/orni/tail_cmd.tail_roll_rad",
                "/orni/pilot_cmd.step", "/orni/pilot_cmd.pitch_rate_cmd_flu_radps",
                "/clock.clock.sec", "/clock.clock.nanosec"]


# -------------------------------------------------------------------------------------------------
# the layout's message paths
# -------------------------------------------------------------------------------------------------
def _leaves(tree):
    if isinstance(tree, str):
        return [tree]
    assert set(tree) >= {"first", "second", "direction"}, tree
    assert tree["direction"] in ("row", "column") and 0 < tree.get("splitPercentage", 50) < 100, tree
    return _leaves(tree["first"]) + _leaves(tree["second"])


def layout_paths() -> "dict[str, set]":
    """{'plot' | 'state' | 'raw': {message paths}} from docs/foxglove_layout.json."""
    lay = json.loads(LAYOUT.read_text(encoding="utf-8"))
    out = {"plot": set(), "state": set(), "raw": set()}
    for pid, cfg in lay["configById"].items():
        kind = pid.split("!")[0]
        if kind == "Plot":
            out["plot"].update(p["value"] for p in cfg["paths"])
            if cfg.get("xAxisVal") == "custom":
                out["plot"].add(cfg["xAxisPath"]["value"])
        elif kind == "StateTransitions":
            out["state"].update(p["value"] for p in cfg["paths"])
        elif kind == "RawMessages":
            out["raw"].add(cfg["topicPath"])
    return out


# -------------------------------------------------------------------------------------------------
# fixtures: one short lockstep run, and a recovered copy of its cut-off recording
# -------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def lockstep(tmp_path_factory, venv_prefix, ros_env):
    tmp = tmp_path_factory.mktemp("foxglove")
    sc = write_scenario(tmp, duration_s=DURATION_S)
    run = tmp / "run"
    r = orni_run(venv_prefix, [sc, "-o", run, "--json", "--no-viewer", "--no-report"], ros_env)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["recording"]["states"] == N_STATES, info["recording"]
    # a recording cut in the middle (what a SIGKILL or a full disk leaves), then `orni mcap recover`
    data = (run / "run.mcap").read_bytes()
    cut = tmp / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])
    fixed = tmp / "recovered.mcap"
    p = subprocess.run([str(venv_prefix / "bin" / "orni"), "mcap", "recover", str(cut), "-o", str(fixed), "--json"],
                       capture_output=True, text=True, env=ros_env, timeout=120)
    assert p.returncode == 0, p.stderr
    return {"run": run, "info": info, "recovered": fixed, "recover": json.loads(p.stdout)}


@pytest.fixture(scope="module")
def own_data(lockstep):
    """The run's own data: the plant's State and the controller's status, as their nodes wrote them."""
    from orni_sim.ros.wire import load_series

    return load_series(lockstep["run"] / "state.npz")[1], load_series(lockstep["run"] / "status.npz")[1]


def foxglove(path: Path, fields) -> dict:
    """Run Foxglove's readers on ``path`` (skips the test, in one line, only when node is absent)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("node not on PATH: Foxglove's readers (tests/foxglove) cannot run")
    if not (REPO / "tests" / "foxglove" / "node_modules" / "@foxglove" / "rosmsg").is_dir():
        pytest.fail("Foxglove's readers are not installed in tests/foxglove/node_modules; run: make venv",
                    pytrace=False)
    cmd = [node, str(CHECKER), str(path)]
    for f in fields:
        cmd += ["--field", f]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def _arr(values):
    return np.array([float("nan") if v == "NaN" else (math.copysign(math.inf, 1 if v == "Infinity" else -1)
                     if v in ("Infinity", "-Infinity") else v) for v in values])


def _check_file_against_python_reader(fx: dict, path: Path, fields) -> None:
    """Every schema parses, every message decodes, and Foxglove's values are the Python reader's."""
    from orni.recording.mcap_reader import read_recording

    assert fx["profile"] == "ros2"
    assert {s["name"] for s in fx["schemas"]} == set(ORNI_TOPICS.values())
    for s in fx["schemas"]:
        assert s["encoding"] == "ros2msg" and s["parse_error"] is None, s
    rec = read_recording(path)
    assert set(fx["topics"]) == set(ORNI_TOPICS) == set(rec.counts)
    for topic, t in fx["topics"].items():
        assert t["schema"] == ORNI_TOPICS[topic] and t["message_encoding"] == "cdr", topic
        assert t["decode_errors"] == 0, (topic, t["first_decode_error"])
        assert t["count"] == t["summary_count"] == rec.counts[topic] > 0, (topic, t["count"], rec.counts[topic])
        s = rec.series(topic)
        assert t["log_time_ns"] == [int(s["log_time_ns"][0]), int(s["log_time_ns"][-1])], topic
    for f in fields:
        topic, key = f.split(".", 1)
        vals = fx["topics"][topic]["fields"][f]
        assert fx["topics"][topic]["missing"][f] == 0, f
        ref = rec.series(topic)[key]
        if ref.dtype == object:
            assert vals == list(ref), f
        else:
            np.testing.assert_array_equal(_arr(vals), ref.astype(np.float64), err_msg=f)


def _all_fields():
    lp = layout_paths()
    return sorted(lp["plot"] | lp["state"]) + EXTRA_FIELDS


# -------------------------------------------------------------------------------------------------
# the tests
# -------------------------------------------------------------------------------------------------
def test_foxglove_decodes_every_message_of_an_orni_run(lockstep, own_data):
    path = lockstep["run"] / "run.mcap"
    fields = _all_fields()
    fx = foxglove(path, fields)
    _check_file_against_python_reader(fx, path, fields)
    T = fx["topics"]
    st, cs = own_data
    # per-topic counts: the run's own
    assert T["/orni/state"]["count"] == N_STATES == len(st["step"])
    assert T["/clock"]["count"] == N_STATES
    assert T["/orni/tail_cmd"]["count"] == N_STATES and T["/orni/controller_status"]["count"] == len(cs["step"])
    assert T["/orni/pilot_cmd"]["count"] >= N_STATES           # the lockstep pilot runs ahead of the plant
    # decoded values: exactly the plant's and the controller's own numbers
    F = {f: _arr(T[f.split(".", 1)[0]]["fields"][f]) for f in fields if not f.endswith("frame_id")}
    np.testing.assert_array_equal(F["/orni/state.step"], np.arange(N_STATES))
    for f in fields:
        topic, key = f.split(".", 1)
        if topic == "/orni/state" and key in st and key != "header.frame_id":
            np.testing.assert_array_equal(F[f], st[key].astype(np.float64), err_msg=f)
        if topic == "/orni/controller_status" and key in cs:
            np.testing.assert_array_equal(F[f], cs[key].astype(np.float64), err_msg=f)
    assert set(T["/orni/state"]["fields"]["/orni/state.header.frame_id"]) == {"world"}
    assert set(T["/orni/controller_status"]["fields"]["/orni/controller_status.mode"]) == {"pi"}
    stamp = F["/orni/state.header.stamp.sec"] * 1e9 + F["/orni/state.header.stamp.nanosec"]
    np.testing.assert_array_equal(stamp, F["/clock.clock.sec"] * 1e9 + F["/clock.clock.nanosec"])
    assert T["/orni/state"]["log_time_ns"] == [0, int(stamp[-1])] and stamp[-1] == pytest.approx(2e9, abs=1e3)
    # the scenario's failure switch (tail effectiveness 0.8 from 1.5 s) as Foxglove shows it
    te = F["/orni/state.failures.tail_effectiveness"]
    assert te[299] == 1.0 and te[300] == 0.8 and set(F["/orni/state.failures.cm_alpha_scale"]) == {0.5}
    # the commands answer the states: TailCommand k carries the controller's i_t for state k
    np.testing.assert_array_equal(F["/orni/tail_cmd.step"], np.arange(N_STATES))
    np.testing.assert_array_equal(F["/orni/tail_cmd.tail_pitch_rad"], cs["tail_pitch_cmd_rad"])
    np.testing.assert_array_equal(F["/orni/tail_cmd.tail_roll_rad"], cs["tail_roll_cmd_rad"])
    steps = F["/orni/pilot_cmd.step"].astype(int)
    q_cmd = dict(zip(steps, F["/orni/pilot_cmd.pitch_rate_cmd_flu_radps"]))
    assert [q_cmd[k] for k in range(N_STATES)] == list(cs["pitch_rate_cmd_flu_radps"])
    assert np.max(np.abs(cs["pitch_rate_cmd_flu_radps"])) == pytest.approx(0.1)   # the doublet is in it
    # a whole decoded message, as Foxglove's Raw Messages panel would show it
    first = T["/orni/state"]["first_message"]
    assert first["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "world"} and first["step"] == 0
    assert first["failures"] == {"cm_alpha_scale": 0.5, "tail_effectiveness": 1.0}


def test_foxglove_decodes_every_message_of_a_recovered_file(lockstep, own_data):
    path = lockstep["recovered"]
    fields = _all_fields()
    fx = foxglove(path, fields)
    _check_file_against_python_reader(fx, path, fields)
    T = fx["topics"]
    assert {t: v["count"] for t, v in T.items()} == lockstep["recover"]["per_topic"]
    st, cs = own_data
    m = T["/orni/state"]["count"]
    assert 0 < m < N_STATES, m                  # half the file: some chunks kept, the tail lost
    print(f"recovered file: {sum(v['count'] for v in T.values())} messages in {lockstep['recover']['chunks']} chunks, "
          f"{m}/{N_STATES} States, all decoded by Foxglove's readers")
    for f in fields:
        topic, key = f.split(".", 1)
        vals = _arr(T[topic]["fields"][f]) if not key.endswith("frame_id") and key != "mode" else None
        if topic == "/orni/state" and key in st and vals is not None:
            np.testing.assert_array_equal(vals, st[key][:m].astype(np.float64), err_msg=f)   # a prefix, unchanged
        if topic == "/orni/controller_status" and key in cs and vals is not None:
            n = len(vals)
            np.testing.assert_array_equal(vals, cs[key][:n].astype(np.float64), err_msg=f)


def test_layout_is_well_formed_and_mirrors_the_rerun_blueprint():
    from orni.recording.rerun_views import PLOTS

    lay = json.loads(LAYOUT.read_text(encoding="utf-8"))
    assert set(lay) >= {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    ids = _leaves(lay["layout"])
    assert len(ids) == len(set(ids)) and set(ids) == set(lay["configById"]), "every panel once, none orphaned"
    assert {i.split("!")[0] for i in ids} <= {"Plot", "StateTransitions", "RawMessages"}
    for pid, cfg in lay["configById"].items():
        for p in cfg.get("paths", []):
            assert p["timestampMethod"] == "headerStamp", (pid, p)    # sim time, whatever the log_time is
    # each rerun plot has a Foxglove Plot panel with the same signals (wire units, FLU sign: see docs/recording.md, Foxglove)
    wire = {"u_fts": "/orni/state.velocity_body_flu_mps.x", "alpha_rad": "/orni/state.alpha_rad",
            "theta_rad": "/orni/state.euler_ned_frd_rad.y", "q_radps": "/orni/state.angular_velocity_body_flu_radps.y",
            "q_model_radps": "/orni/controller_status.pitch_rate_model_flu_radps",
            "q_cmd_radps": "/orni/controller_status.pitch_rate_cmd_flu_radps",
            "tail_pitch_rad": "/orni/state.tail_pitch_applied_rad",
            "tail_pitch_cmd_rad": "/orni/controller_status.tail_pitch_cmd_rad",
            "adaptive_bias_radps2": "/orni/controller_status.adaptive_bias_flu_radps2",
            "cm_alpha_scale": "/orni/state.failures.cm_alpha_scale",
            "tail_effectiveness": "/orni/state.failures.tail_effectiveness",
            "beta_rad": "/orni/state.beta_rad", "tail_roll_rad": "/orni/state.tail_roll_applied_rad"}
    panels = [{p["value"] for p in c["paths"]} for i, c in lay["configById"].items() if i.startswith("Plot!")]
    for ent, title, lines in PLOTS:
        want = {wire[src] for _n, _l, _c, src in lines}
        assert any(want <= got for got in panels), f"rerun plot {ent} ({title}): no Plot panel with {sorted(want)}"
    assert "/orni/state.failsafe_active" in layout_paths()["state"]


def test_layout_paths_resolve_in_the_recorded_schemas(lockstep):
    """Every /topic.field.subfield of the layout is a leaf of the recorded message definitions
    (Plot paths numeric or bool), as decoded from the file's own schemas -- node not needed."""
    from orni.recording.mcap_reader import read_recording

    rec = read_recording(lockstep["run"] / "run.mcap")
    lp = layout_paths()
    assert lp["plot"] and lp["state"] and lp["raw"]
    for kind in ("plot", "state"):
        for p in sorted(lp[kind]):
            topic, key = p.split(".", 1)
            assert topic in rec.topics, p
            s = rec.series(topic)
            assert key in s, f"{p}: no field {key} in {rec.types[topic]}"
            if kind == "plot":
                assert s[key].dtype.kind in "fiub", (p, s[key].dtype)
    for p in lp["raw"]:
        assert p.split(".", 1)[0] in rec.topics, p


def test_checker_bad_input_one_line(tmp_path):
    node = shutil.which("node")
    if node is None:
        pytest.skip("node not on PATH: Foxglove's readers (tests/foxglove) cannot run")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    for args, needle in (([str(tmp_path / "missing.mcap")], "file not found"),
                         ([str(junk)], "cannot open it"),
                         ([str(junk), "--field", "nodot"], "expected /topic.field")):
        p = subprocess.run([node, str(CHECKER), *args], capture_output=True, text=True, timeout=60)
        lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
        assert p.returncode == 2 and len(lines) == 1 and needle in lines[0], (args, p.stderr)
        assert lines[0].startswith("check_mcap: error: ")


# -------------------------------------------------------------------------------------------------
# a recording damaged in the middle (issue 21): recovered around the damaged chunk, opened by
# Foxglove's, rosbags' and mcap_ros2's readers; `orni run`'s metrics path names the damage
# -------------------------------------------------------------------------------------------------
def _zero_third(src: Path, dst: Path) -> Path:
    """A copy of ``src`` with 4 KiB zeroed inside the first chunk that starts a third of the way in
    (chunk offsets from the mcap library's summary: an index record alone could hold 4 KiB)."""
    from mcap.reader import make_reader

    data = bytearray(src.read_bytes())
    with open(src, "rb") as f:
        cis = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    ci = next(c for c in cis if c.chunk_start_offset >= len(data) // 3 and c.chunk_length > 4096 + 100)
    a = ci.chunk_start_offset + 100
    data[a:a + 4096] = bytes(4096)
    dst.write_bytes(bytes(data))
    return dst


@pytest.fixture(scope="module")
def mid_damaged(lockstep, tmp_path_factory, venv_prefix, ros_env):
    tmp = tmp_path_factory.mktemp("mid")
    bad = _zero_third(lockstep["run"] / "run.mcap", tmp / "damaged.mcap")
    fixed = tmp / "recovered.mcap"
    p = subprocess.run([str(venv_prefix / "bin" / "orni"), "mcap", "recover", str(bad), "-o", str(fixed), "--json"],
                       capture_output=True, text=True, env=ros_env, timeout=120)
    assert p.returncode == 0, p.stderr
    return {"damaged": bad, "recovered": fixed, "recover": json.loads(p.stdout)}


def test_foxglove_decodes_every_message_of_a_file_recovered_around_a_damaged_chunk(mid_damaged, own_data):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    path, res = mid_damaged["recovered"], mid_damaged["recover"]
    lost = [x for x in res["lost"] if x["kind"] == "chunk"]
    assert len(lost) >= 1 and res["input_was_complete"] and res["stopped_at"] == ""
    fields = _all_fields()
    fx = foxglove(path, fields)
    _check_file_against_python_reader(fx, path, fields)
    T = fx["topics"]
    assert {t: v["count"] for t, v in T.items()} == res["per_topic"]
    st, cs = own_data
    steps = _arr(T["/orni/state"]["fields"]["/orni/state.step"]).astype(int)
    assert 0 < len(steps) < N_STATES and steps[0] == 0 and steps[-1] == N_STATES - 1   # kept on both sides
    missing = sorted(set(range(N_STATES)) - set(steps.tolist()))
    assert missing == list(range(missing[0], missing[-1] + 1))                        # one block: the lost chunk
    lo, hi = min(x["start_s"] for x in lost), max(x["end_s"] for x in lost)
    assert lo - 1e-9 <= st["sim_time_s"][missing[0]] and st["sim_time_s"][missing[-1]] <= hi + 1e-9
    for f in fields:                                                                  # the kept states, unchanged
        topic, key = f.split(".", 1)
        if topic == "/orni/state" and key in st and key != "header.frame_id":
            np.testing.assert_array_equal(_arr(T[topic]["fields"][f]), st[key][steps].astype(np.float64), err_msg=f)
    n = sum(res["per_topic"].values())
    with AnyReader([path]) as r:
        assert sum(1 for c, _t, raw in r.messages() if r.deserialize(raw, c.msgtype) is not None) == n
    with open(path, "rb") as f:
        assert sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()) == n


def test_orni_run_metrics_path_names_a_damaged_recording(lockstep, tmp_path, capsys):
    """`orni run`'s own metrics path (orni.cli.run.summarize) on the run's files with run.mcap damaged:
    one line naming the chunk, exit status 2, the metrics from the nodes' result files -- the run's."""
    import shutil

    from orni.cli import build_parser
    from orni.cli import run as run_cli

    run = lockstep["run"]
    assert lockstep["info"]["metrics_source"] == "recording (run.mcap)"
    args = build_parser("run").parse_args(["run", str(run / "scenario.yaml"), "-o", str(tmp_path / "run"),
                                           "--no-viewer", "--no-report"])
    plan = run_cli.prepare(args)
    assert plan.record, "no recorder executable: the metrics path from a recording cannot be taken"
    for name in ("state.npz", "status.npz"):
        shutil.copy(run / name, plan.out / name)
    _zero_third(run / "run.mcap", plan.files["mcap"])
    capsys.readouterr()
    summary = run_cli.summarize(plan, args, 0, "", {}, 1.0)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("orni run: error: ") and "Traceback" not in err[0], err
    assert re.search(r"run\.mcap: chunk \d+ of \d+ \(byte offset \d+, log time [\d.]+-[\d.]+ s\) is damaged \(", err[0])
    assert "'orni mcap recover " in err[0] and err[0].endswith("; metrics from the nodes' result files")
    assert summary["exit_status"] == 2 and summary["recording"]["damaged"] in err[0]
    assert summary["metrics_source"] == "result files (state.npz, status.npz)"
    assert summary["metrics"] == lockstep["info"]["metrics"]
    assert json.loads((plan.out / "metrics.json").read_text())["exit_status"] == 2
