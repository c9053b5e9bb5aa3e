"""The readings of the thesis that issue 22 decided (docs/model.md secs 2, 3, 9): Table 13's masses, where a
Cm_alpha error acts, and the ABC update -- checked on the model itself, without the campaign."""
import math

import numpy as np
import pytest

from orni_sim.model import _kernels as K
from orni_sim.model.aircraft import LBM_PER_SLUG, load_aircraft
from orni_sim.model.fastdyn import FastDynamics
from orni_sim.model.plant import Plant
from orni_sim.model.trim import periodic_trim

from orni_control.core.mrac import load_controller_config

AC = load_aircraft()
PHYS = AC.replace(**{"mass.reading": "physical"})


def test_mass_readings_keep_the_weight_and_change_the_inertial_mass():
    assert AC.mass.reading == "table13"
    assert (AC.mass.body_slug, AC.mass.wing_slug) == (0.75, 0.0912)        # Table 13's numbers, as given
    assert PHYS.mass.body_slug == 0.75 / LBM_PER_SLUG and PHYS.mass.wing_slug == 0.0912 / LBM_PER_SLUG
    for ac in (AC, PHYS):
        assert ac.weight_lbf == pytest.approx(0.9324, abs=1e-12)           # Appendix A's W, either way
    assert AC.weight_accel_fts2 == 1.0 and PHYS.weight_accel_fts2 == AC.air.gravity_fts2
    # Table 13 read as given is self-consistent: the body's radius of gyration about y is 0.35 ft, and the
    # wing's about x is inside its own 2-ft semi-span; read as pound-mass they are 1.97 ft and 2.8 ft
    ky = math.sqrt(AC.mass.body_inertia_slug_ft2[1][1] / AC.mass.body_slug)
    kx_w = math.sqrt(AC.mass.wing_inertia_slug_ft2[0][0] / AC.mass.wing_slug)
    assert 0.34 < ky < 0.36 and kx_w < AC.wing.semi_span_ft
    assert math.sqrt(PHYS.mass.body_inertia_slug_ft2[1][1] / PHYS.mass.body_slug) > 1.9
    assert math.sqrt(PHYS.mass.wing_inertia_slug_ft2[0][0] / PHYS.mass.wing_slug) > AC.wing.semi_span_ft
    # the override key is the YAML key, and the reading can be switched by an override alone
    assert AC.replace(**{"mass.body_lbm": 1.5}).mass.body_slug == 1.5
    assert AC.replace(**{"mass.body_lbm": 1.5, "mass.reading": "physical"}).mass.body_slug == 1.5 / LBM_PER_SLUG


@pytest.mark.parametrize("ac,expect", [(AC, 1.0), (PHYS, 32.174)])
def test_free_fall_accelerates_the_inertial_mass_with_the_weight(ac, expect):
    """Aero off, level, at rest: the system accelerates down at W / m (1 ft/s^2 under table13)."""
    dyn = FastDynamics(ac, aero=False, flapping=False)
    x = np.zeros(14)
    x[3] = 1.0
    xd, loads = dyn.deriv(x, (0.0, 0.0, 1.0, 1.0, 0.0))
    assert xd[9] == pytest.approx(expect, rel=1e-12) and abs(xd[7]) < 1e-15


def test_the_mass_reading_sets_the_operating_point():
    """table13: level at 3.24 Hz near 15.66 ft/s with the heave ripple of a 0.93-slug body (+-0.04 / +-0.11 ft/s);
    physical: level only at ~20 ft/s, nose down, with +-1.3 / +-3.0 ft/s of heave (docs/model.md sec 6)."""
    a = periodic_trim(AC, mode="level").cycle_means
    b = periodic_trim(PHYS, mode="level").cycle_means
    assert 15.6 < a["airspeed_mean_fts"] < 15.75 and abs(a["alpha_mean_rad"]) < 0.01
    assert 19.5 < b["airspeed_mean_fts"] < 21.0 and -0.09 < b["alpha_mean_rad"] < -0.05
    ripple = lambda m, k: (m[k][1] - m[k][0]) / 2   # noqa: E731
    assert ripple(a, "u_range_fts") < 0.06 and ripple(a, "w_range_fts") < 0.15
    assert ripple(b, "u_range_fts") > 1.0 and ripple(b, "w_range_fts") > 2.5


def _tail_M(P, V, alpha, sA):
    return K.tail_pitch_moment(P, V, alpha, 0.0, 0.19, sA, 1.0)[0]


def test_cm_alpha_error_about_trim_leaves_the_trim_alone():
    """about_trim: M(alpha_0) is the nominal moment whatever s_A, and dM/dalpha is s_A x nominal; whole:
    the error is s_A - 1 times the alpha-moment itself, a bias wherever alpha_0 != 0."""
    assert AC.tail.cm_alpha_error == "about_trim"
    p = Plant(PHYS.replace(**{"tail.cm_alpha_error": "about_trim"}))
    p.reset()
    a0 = p.trim_alpha_rad
    assert a0 == p.trim.cycle_means["alpha_mean_rad"] and a0 < -0.05          # physical: alpha_0 = -0.07
    P = p.dyn.P
    assert P[K.I_CMA_ABOUT] == 1.0 and P[K.I_CMA_REF] == a0
    V = 20.0
    for sA in (0.5, 0.0, -0.5, -1.0):
        assert _tail_M(P, V, a0, sA) == pytest.approx(_tail_M(P, V, a0, 1.0), abs=1e-15)
        d = 1e-4
        slope = (_tail_M(P, V, a0 + d, sA) - _tail_M(P, V, a0, sA)) / d
        nominal = (_tail_M(P, V, a0 + d, 1.0) - _tail_M(P, V, a0, 1.0)) / d
        assert slope == pytest.approx(sA * nominal, rel=1e-6, abs=1e-9)
    Pw = Plant(PHYS.replace(**{"tail.cm_alpha_error": "whole"})).dyn.P
    assert Pw[K.I_CMA_ABOUT] == 0.0
    assert abs(_tail_M(Pw, V, a0, 0.0) - _tail_M(Pw, V, a0, 1.0)) > 0.01      # a trim bias of 0.03 lbf ft


def test_cm_alpha_error_about_trim_has_no_mean_moment_on_the_orbit():
    """Along one flap period of the physical reading's trim orbit (alpha_0 = -0.07, alpha ripple +-0.15), the
    tail moment a Cm_alpha error of 0 adds averages to almost nothing about the trim, and to the trim bias
    (s_A - 1) dM/dalpha alpha_0 when it scales the whole alpha-moment."""
    mean = {}
    for mode in ("about_trim", "whole"):
        p = Plant(PHYS.replace(**{"tail.cm_alpha_error": mode}))
        out = [p.reset()]
        n = int(round(1.0 / (p.flap_freq_hz * p.control_dt_s)))
        out += [p.step(p.trim.it_rad, 0.0) for _ in range(n - 1)]
        d = [p.dyn.tail_loads(o.vel_body_fts, o.alpha_rad, o.beta_rad, o.tail_pitch_rad, 0.0, 0.0, 1.0)[1][1]
             - p.dyn.tail_loads(o.vel_body_fts, o.alpha_rad, o.beta_rad, o.tail_pitch_rad, 0.0, 1.0, 1.0)[1][1]
             for o in out]
        mean[mode] = float(np.mean(d))
    assert abs(mean["whole"]) > 0.03                       # lbf ft: the bias the ABC had to ramp against
    assert abs(mean["about_trim"]) < 0.1 * abs(mean["whole"]), mean


def test_nominal_bits_do_not_depend_on_where_the_error_acts():
    """At s_A = 1 the two injections are the same model: identical bits over 400 steps."""
    outs = []
    for mode in ("about_trim", "whole"):
        p = Plant(AC.replace(**{"tail.cm_alpha_error": mode}))
        p.reset()
        outs.append([p.step(0.2 + 0.1 * math.sin(0.03 * k), 0.0).vel_body_fts for k in range(400)])
    assert outs[0] == outs[1]


def test_abc_updates_every_step_by_default():
    for mode in ("pi", "pd"):
        cfg = load_controller_config(mode)
        assert cfg.adaptive_bias.update == "discrete" and cfg.adaptive_bias.learning_rate == 0.02
