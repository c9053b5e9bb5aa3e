"""Lateral loop on the real plant: the tuned tail-roll PI (+ yaw-rate damping) holds sideslip.

Our airframe is directionally unstable (tail cn_beta < 0, Appendix B): a 0.5 ft/s side-velocity
perturbation from trim departs within 10 s with the lateral loop off.  With the gains in
config/control_pi.yaml (kp -5, ki -0.5 /s, kr -2 s) |beta| must stay below 0.05 rad over 20 s and
end below 0.005 rad (measured 0.028 max, 2e-4 at 20 s when tuned at the level trim)."""
import numpy as np

from orni.lanes import run_scenario
from orni_sim.scenario import parse_scenario


def _run(enabled):
    raw = {"controller": {"mode": "pi", "adaptation": False,
                          "overrides": {"lateral": {"enabled": enabled}}},
           "duration_s": 20.0, "initial_condition": {"type": "explicit", "v_fts": 0.5},
           "pilot": {"type": "none"}}
    return run_scenario(parse_scenario(raw, "lateral.yaml", "lateral"))


def test_open_lateral_loop_departs():
    r = _run(False)
    assert r.diverged and r.divergence_time_s < 10.0


def test_lateral_pi_holds_sideslip():
    r = _run(True)
    assert not r.diverged
    beta = r.series["beta_rad"]
    assert np.max(np.abs(beta)) < 0.05
    assert abs(beta[-1]) < 0.005
    roll = r.series["tail_roll_cmd_rad"]
    assert np.max(np.abs(roll)) <= 0.5 + 1e-12 and np.max(np.abs(roll)) > 0.05  # the loop acts, within its limit
