"""Lockstep SIL == `orni sim`: the plant's State stream and the controller's status are
bit-identical to the batch runner's numbers (converted by the same orni_sim.ros.frames functions),
two SIL runs are bit-identical, and the recorded MCAP gives the batch series within 1e-12."""
from __future__ import annotations

import json

import numpy as np
import pytest

from sil_util import assert_bit_identical_to_batch, assert_recording_complete, load_run, orni_run, write_scenario


@pytest.fixture(scope="module")
def runs(tmp_path_factory, venv_prefix, ros_env):
    tmp = tmp_path_factory.mktemp("sil_eq")
    sc = write_scenario(tmp)
    a = orni_run(venv_prefix, [sc, "-o", tmp / "a", "--json"], ros_env)            # recorder + viewer
    assert a.returncode == 0, a.stderr
    # run b: no recorder/viewer, and the pilot without look-ahead (answers State k with step k)
    b = orni_run(venv_prefix, [sc, "-o", tmp / "b", "--json", "--no-record", "--no-viewer",
                               "-p", "pilot:lookahead:=false"], ros_env)
    assert b.returncode == 0, b.stderr
    from orni.lanes import run_scenario

    return {"sc": sc, "a": tmp / "a", "b": tmp / "b", "a_json": json.loads(a.stdout),
            "b_json": json.loads(b.stdout), "batch": run_scenario(sc)}


def _cols(d):
    return load_run(d)


def test_state_stream_bit_identical_to_batch(runs):
    S = runs["batch"].series
    st, cs = _cols(runs["a"])
    n = len(S["t_s"])
    assert n == 601
    assert_bit_identical_to_batch(S, st, cs)
    # the scenario really exercised the loop: doublet tracked, failures switched at 1.5 s
    assert st["failures.tail_effectiveness"][299] == 1.0 and st["failures.tail_effectiveness"][300] == 0.8
    assert np.max(np.abs(cs["pitch_rate_cmd_flu_radps"])) == pytest.approx(0.1)


def test_two_sil_runs_bit_identical(runs):
    sa, ca = _cols(runs["a"])
    sb, cb = _cols(runs["b"])
    for d in (sa, sb):  # wall-clock measurements (latency, tick times) are not simulation output
        for k in [k for k in d if k.startswith("rt.")]:
            del d[k]
    # the run's identity is not simulation output either: one id per run, on every message
    for st, cs, j in ((sa, ca, runs["a_json"]), (sb, cb, runs["b_json"])):
        rid = j["run_id"]
        assert 1 <= rid < 2 ** 32 and np.all(st.pop("run_id") == rid) and np.all(cs.pop("run_id") == rid)
    assert runs["a_json"]["run_id"] != runs["b_json"]["run_id"]
    assert sorted(sa) == sorted(sb) and sorted(ca) == sorted(cb)
    for k in sa:
        assert np.array_equal(sa[k], sb[k]), k
    for k in ca:
        assert np.array_equal(ca[k], cb[k]), k
    assert runs["a_json"]["metrics"] == runs["b_json"]["metrics"]


def test_recording_and_metrics_match_batch(runs):
    """The MCAP recorded during run a rebuilds the batch series within 1e-12 (the m<->ft round trip
    of the recording's reader is the only difference), and orni run's metrics equal orni sim's."""
    from orni.recording.mcap_reader import read_recording, to_series

    j = runs["a_json"]
    assert j["metrics_source"] == "recording (run.mcap)"
    assert_recording_complete(runs["a"] / "run.mcap", 601, j["run_id"])
    assert j["recording"]["states"] == 601 and j["recording"]["controller_status"] >= 601
    rec = to_series(read_recording(runs["a"] / "run.mcap"))
    S = runs["batch"].series
    for k in ("u_fts", "w_fts", "q_radps", "theta_rad", "alpha_rad", "tail_pitch_rad", "q_model_radps",
              "adaptive_bias_radps2", "tail_pitch_cmd_rad", "x_ned_ft", "z_ned_ft"):
        a, b = np.asarray(S[k]), np.asarray(rec[k])
        assert a.shape == b.shape, k
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12), f"{k}: max |diff| {np.max(np.abs(a - b))}"
    mb, ms = runs["batch"].metrics, j["metrics"]
    assert set(mb) == set(ms)
    for k, v in mb.items():
        if isinstance(v, float):
            assert ms[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
        else:
            assert ms[k] == v, k
    assert (runs["a"] / "run.rrd").stat().st_size > 1000
    assert (runs["a"] / "report.md").is_file() and (runs["a"] / "run.png").stat().st_size > 1000
