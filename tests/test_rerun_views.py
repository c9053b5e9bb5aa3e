"""rerun output: the saved .rrd verifies, and the values read back match the recording."""
from __future__ import annotations

import math
import signal
import subprocess
import sys

import numpy as np
import pytest

from proc_util import PUBTOOL, isolated_env, rerun_exe, wait_for

STEPS = 1200  # 6 s


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    from synthetic_msgs import write_synthetic_recording

    d = tmp_path_factory.mktemp("rr")
    mcap = d / "syn.mcap"
    write_synthetic_recording(mcap, STEPS)
    return d, mcap


def _verify(rrd, env):
    p = subprocess.run([rerun_exe(), "rrd", "verify", str(rrd)], env=env, capture_output=True, text=True, timeout=120)
    return p.returncode, p.stdout + p.stderr


def test_offline_rrd_verifies_and_matches_state(synth, tmp_path):
    from orni.recording.mcap_reader import read_recording, to_series
    from orni.recording.rerun_views import read_rrd_scalars, read_rrd_transforms

    d, mcap = synth
    env = isolated_env(tmp_path)
    rrd = tmp_path / "syn.rrd"
    p = subprocess.run([sys.executable, "-m", "orni", "replay", str(mcap), "--to-rerun", str(rrd)], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rc, out = _verify(rrd, env)
    assert rc == 0, out

    rec = read_recording(mcap)
    s = to_series(rec)
    st = rec.series("/orni/state")
    # every plotted series: same times, same values (thesis units)
    for ent, key in [("plots/u/u", "u_fts"), ("plots/alpha/alpha", "alpha_rad"), ("plots/theta/theta", "theta_rad"),
                     ("plots/q/q", "q_radps"), ("plots/q/q_model", "q_model_radps"),
                     ("plots/tail/applied", "tail_pitch_rad"), ("plots/abc/u_ad", "adaptive_bias_radps2"),
                     ("plots/failure/cm_alpha_scale", "cm_alpha_scale")]:
        t, v = read_rrd_scalars(rrd, ent)
        assert len(t) == STEPS, ent
        np.testing.assert_allclose(t, s["t_s"], atol=1e-9, rtol=0, err_msg=ent)
        np.testing.assert_array_equal(v, s[key], err_msg=ent)
    # the u plot is the State's forward speed in ft/s
    np.testing.assert_allclose(read_rrd_scalars(rrd, "plots/u/u")[1], st["velocity_body_flu_mps.x"] / 0.3048, rtol=1e-15)
    # 3-D (rerun stores transforms as float32): the port wing is rotated about body x by the
    # flapping angle, the body by the attitude
    t, qw = read_rrd_transforms(rrd, "world/follow/body/port_wing")
    assert len(t) == STEPS
    ang = 2 * np.arctan2(qw[:, 0], qw[:, 3])
    np.testing.assert_allclose(ang, st["flap_angle_rad"], atol=1e-6)
    assert np.ptp(ang) > 0.9  # it really flaps (+/-0.5 rad)
    t, qs = read_rrd_transforms(rrd, "world/follow/body/starboard_wing")
    np.testing.assert_allclose(2 * np.arctan2(qs[:, 0], qs[:, 3]), -st["flap_angle_rad"], atol=1e-6)
    t, qb = read_rrd_transforms(rrd, "world/follow/body")
    np.testing.assert_allclose(qb[:, 3], st["orientation_enu_flu.w"], atol=1e-7)
    np.testing.assert_allclose(qb[:, 1], st["orientation_enu_flu.y"], atol=1e-7)
    t, pos = read_rrd_transforms(rrd, "world/follow", "Transform3D:translation")
    np.testing.assert_allclose(pos[:, 0], st["position_enu_m.x"], rtol=1e-6)
    np.testing.assert_allclose(pos[:, 2], st["position_enu_m.z"], rtol=1e-6)
    # tail: roll about x then setting angle about -y; the total rotation angle checks both
    t, qt = read_rrd_transforms(rrd, "world/follow/body/tail_mount/tail")
    tot = 2 * np.arccos(np.clip(qt[:, 3], -1, 1))
    np.testing.assert_allclose(tot, np.hypot(st["tail_pitch_applied_rad"], st["tail_roll_applied_rad"]), atol=1e-3)


def test_rrd_verify_rejects_junk(tmp_path):
    env = isolated_env(tmp_path)
    bad = tmp_path / "junk.rrd"
    bad.write_bytes(b"not an rrd at all" * 10)
    rc, _ = _verify(bad, env)
    assert rc != 0


def _feed_live_viewer(rrd, ready, n, env, *viewer_args) -> str:
    """Run the viewer node saving ``rrd``, publish ``n`` synthetic steps to it (pubtool, 400 Hz),
    stop it with SIGINT; asserts the publisher exits 0 and the viewer 130 (128 + SIGINT, its file
    finished) and returns the viewer's stderr."""
    v = subprocess.Popen([sys.executable, "-m", "orni.nodes.viewer_node", "--no-connect", "--save", str(rrd),
                          *viewer_args, "--ready-file", str(ready)], env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(ready.exists, 30)
        pub = subprocess.run([sys.executable, str(PUBTOOL), "--steps", str(n), "--rate", "400",
                              "--wait-topics", "/orni/state", "/orni/controller_status", "--linger-s", "1.0"],
                             env=env, capture_output=True, text=True, timeout=120)
        assert pub.returncode == 0, pub.stderr
    finally:
        v.send_signal(signal.SIGINT)
        _, err = v.communicate(timeout=60)
    assert v.returncode == 130, err
    return err


def test_live_viewer_node_saves_rrd(tmp_path):
    """The viewer node, fed over ROS, writes an .rrd whose values equal the published state."""
    from orni.recording.rerun_views import read_rrd_scalars
    from synthetic_msgs import step_messages

    env = isolated_env(tmp_path)
    rrd = tmp_path / "live.rrd"
    n = 800
    _feed_live_viewer(rrd, tmp_path / "ready", n, env)
    rc, out = _verify(rrd, env)
    assert rc == 0, out
    t, alpha = read_rrd_scalars(rrd, "plots/alpha/alpha")
    ref = np.array([step_messages(k)["/orni/state"].alpha_rad for k in range(n)])
    assert len(t) == n
    np.testing.assert_allclose(t, np.arange(n) * 0.005, atol=1e-9)
    np.testing.assert_array_equal(alpha, ref)
    t, qm = read_rrd_scalars(rrd, "plots/q/q_model")
    ref = np.array([-step_messages(k)["/orni/controller_status"].pitch_rate_model_flu_radps for k in range(n)])
    np.testing.assert_array_equal(qm, ref)


def test_live_viewer_footer_modes(tmp_path):
    """--rrd-footer finalize (default) gives a verified file with a footer; 'none' leaves it out
    (verify rejects it) and finalize_rrd() -- `rerun rrd merge` -- repairs it, values intact.
    The viewer also reports its scheduling class (SCHED_IDLE by default)."""
    from orni.recording.rrd_sink import finalize_rrd
    from orni.recording.rerun_views import read_rrd_scalars

    env = isolated_env(tmp_path)
    n = 300
    out = {}
    for mode in ("finalize", "none"):
        rrd = tmp_path / f"{mode}.rrd"
        err = _feed_live_viewer(rrd, tmp_path / f"ready_{mode}", n, env, "--rrd-footer", mode)
        assert "sched=idle" in err
        out[mode] = (rrd, err)
    rc, txt = _verify(out["finalize"][0], env)
    assert rc == 0, txt
    assert "footer written" in out["finalize"][1]
    rc, txt = _verify(out["none"][0], env)
    assert rc != 0 and "footer" in txt.lower()
    assert finalize_rrd(out["none"][0]) is None
    rc, txt = _verify(out["none"][0], env)
    assert rc == 0, txt
    a = read_rrd_scalars(out["finalize"][0], "plots/alpha/alpha")
    b = read_rrd_scalars(out["none"][0], "plots/alpha/alpha")
    assert len(a[0]) == n and np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert finalize_rrd(tmp_path / "nosuch.rrd") is not None
