"""Trim: quasi-steady and periodic trim, Table 10 at trim, open-loop behaviour at the trim tail angle."""
import math

import numpy as np

from orni_sim.ros.env import ensure_ros_env
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.plant import Plant, open_loop_run
from orni_sim.model.tail import tail_loads
from orni_sim.model.trim import monodromy_eigenvalues, periodic_trim, quasi_steady_trim

ensure_ros_env()
AC = load_aircraft()


def test_quasi_steady_trim_balances_and_is_near_table9():
    tr = quasi_steady_trim(AC)
    assert max(abs(r) for r in tr.residual) < 1e-10
    assert abs(tr.airspeed_fts - 15.65) < 0.3          # Table 9 speed
    assert abs(tr.alpha_rad) < 0.02
    assert 0.1 < tr.it_rad < 0.3
    m = tr.cycle_means
    assert abs(m["tail_moment_lbf_ft"][1] + m["wing_moment_mean_lbf_ft"]) < 1e-10   # tail balances 2 x dM_t
    # tail X and Z at this trim within 1.1 % / 10 % of Table 10; M is the wing-moment balance (-0.538 vs -0.4892)
    assert abs(m["tail_force_lbf"][0] + 0.0401) / 0.0401 < 0.011
    assert abs(m["tail_moment_lbf_ft"][1] + 0.4892) / 0.4892 < 0.12


def test_periodic_trim_is_a_limit_cycle():
    ac = AC.replace(**{"sim.trim_mode": "airspeed"})
    tr = periodic_trim(ac)
    assert tr.kind == "periodic" and max(abs(r) for r in tr.residual) < 1e-9
    m = tr.cycle_means
    assert abs(m["airspeed_mean_fts"] - 15.65) < 1e-9 and m["flap_freq_hz"] == 3.24
    assert abs(m["q_mean_radps"]) < 1e-6
    assert 0.05 < tr.it_rad < 0.25
    # flapping-induced q oscillation of order 0.1 rad/s (Fig 40)
    assert 0.05 < m["q_range_radps"][1] < 0.3
    # reset() lands on the orbit of the configured (default) mode
    p = Plant(AC)
    o0 = p.reset()
    assert abs(o0.tail_pitch_rad - p.trim.it_rad) < 1e-15
    t1 = periodic_trim(ac)
    assert t1.it_rad == tr.it_rad          # deterministic


def test_level_trim_modes():
    lv = periodic_trim(AC, mode="level")
    assert abs(lv.cycle_means["climb_rate_fts"]) < 1e-8
    assert 15.6 < lv.cycle_means["airspeed_mean_fts"] < 15.75    # level at 3.24 Hz: the thesis's speed
    fq = periodic_trim(AC, mode="frequency")
    assert abs(fq.cycle_means["airspeed_mean_fts"] - 15.65) < 1e-8 and abs(fq.cycle_means["climb_rate_fts"]) < 1e-8
    assert 3.23 < fq.cycle_means["flap_freq_hz"] < 3.245                   # Table 9: 3.24 Hz at 15.65 ft/s
    # the physical mass reading: level at 3.24 Hz only near 20 ft/s; level at 15.65 ft/s needs ~2.7 Hz
    ph = AC.replace(**{"mass.reading": "physical"})
    assert periodic_trim(ph, mode="level").cycle_means["airspeed_mean_fts"] > 18.0
    assert 2.4 < periodic_trim(ph, mode="frequency").cycle_means["flap_freq_hz"] < 2.9


def test_floquet_multipliers_of_the_orbits(tmp_path):
    """Tail held at the trim angle (no controller).  Under the physical mass reading the climbing orbit with
    the hinge loads is unstable (1.26 per cycle); the default orbit (table13, hinge, level) is weakly unstable
    (1.017 per cycle, a real mode): from the trim itself it holds for 30 s.  The thesis's "cannot trim" is
    the inverse-only open loop (campaign run ``open_loop``), which departs."""
    climbing = AC.replace(**{"mass.reading": "physical", "sim.trim_mode": "airspeed", "wing.load_application": "hinge"})
    ev = monodromy_eigenvalues(climbing)
    assert np.max(np.abs(ev)) > 1.2
    ev = monodromy_eigenvalues(AC)
    assert 1.0 < np.max(np.abs(ev)) < 1.05
    png = tmp_path / "open_loop.png"
    s, a = open_loop_run(AC, 30.0, png=str(png))
    assert png.stat().st_size > 10000
    assert s["max_theta_departure_rad"] < 0.05, s      # the weak mode has not grown from round-off in 30 s
    assert abs(s["theta_first_cycle_mean_rad"] - periodic_trim(AC).cycle_means["theta_mean_rad"]) < 1e-3
    s, a = open_loop_run(climbing, 30.0)
    assert s["max_theta_departure_rad"] > 0.5, s      # the unstable one departs (about 1.3 rad at 30 s)
