"""Tail (Appendix B): Table 10, slope sign, control derivative, failures, solve."""
import math

import pytest

from orni_sim.ros.env import ensure_ros_env
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.tail import cm_slope, solve_tail_pitch, tail_loads, tail_pitch_moment

ensure_ros_env()
AC = load_aircraft()
P = AC.tail


def test_table10_within_1pct():
    # Table 10 "approximately trim": V = 15.65 ft/s, alpha_t = alpha_body + i_t = 0.10 rad (here alpha_body = 0)
    F, M = tail_loads((15.65, 0.0, 0.0), 0.0, 0.0, 0.10, 0.0, P)
    assert abs(F[0] - (-0.0401)) / 0.0401 < 0.01, F
    assert abs(F[2] - 0.0385) / 0.0385 < 0.01, F
    assert abs(F[1]) < 1e-15
    assert abs(M[1] - (-0.4892)) / 0.4892 < 0.01, M


def test_changed_form_misses_table10():
    import dataclasses
    ch = dataclasses.replace(P, cm_form="changed")
    _, M = tail_loads((15.65, 0.0, 0.0), 0.0, 0.0, 0.10, 0.0, ch)
    assert abs(M[1] - (-0.4892)) / 0.4892 > 0.2     # ~ -0.37: 24 % off


def test_slope_and_control_derivative():
    assert cm_slope(15.65, P) == pytest.approx(3.3182 - 0.3053 * 15.65)
    assert cm_slope(15.65, P) < 0           # stabilising in FRD at cruise
    V0 = 3.3182 / 0.3053
    _, dM = tail_pitch_moment(V0, 0.0, 0.0, 0.1, P)
    assert abs(dM) < 1e-12 and abs(V0 - 10.87) < 0.01
    M1, dM1 = tail_pitch_moment(15.65, 0.02, 0.01, 0.1, P)
    M2, _ = tail_pitch_moment(15.65, 0.02, 0.01, 0.1 + 1e-6, P)
    assert abs((M2 - M1) / 1e-6 - dM1) < 1e-6
    _, Mfull = tail_loads((15.65 * math.cos(0.02), 15.65 * math.sin(0.01), 15.65 * math.sin(0.02)), 0.02, 0.01, 0.1, 0.0, P)


def test_failure_scales_split_A_and_B():
    V, a, it = 15.65, 0.05, 0.1
    M0, d0 = tail_pitch_moment(V, a, 0.0, it, P)
    # s_A scales only the body-alpha part
    Ma, da = tail_pitch_moment(V, a, 0.0, it, P, cm_alpha_scale=0.0)
    assert da == d0
    qSc5 = 5 * 0.5 * 0.00238 * V * V * 0.4306 * 0.656168
    assert Ma - M0 == pytest.approx(-qSc5 * cm_slope(V, P) * a, rel=1e-12)
    # s_B halves the control derivative
    _, db = tail_pitch_moment(V, a, 0.0, it, P, tail_effectiveness=0.5)
    assert db == pytest.approx(0.5 * d0, rel=1e-15)


def test_solve_inverts_and_matches_tail_loads():
    for (V, a, b, Mreq, sA, sB) in [(15.65, 0.0, 0.0, -0.5, 1, 1), (14.0, 0.08, 0.02, -0.3, 0.5, 1), (18.0, -0.05, 0.0, -0.7, 1, 0.5)]:
        it = solve_tail_pitch(Mreq, V, a, b, P, sA, sB)
        M, _ = tail_pitch_moment(V, a, b, it, P, sA, sB)
        assert abs(M - Mreq) < 1e-12
        vel = (V * math.cos(a) * math.cos(b), V * math.sin(b), V * math.sin(a) * math.cos(b))
        _, Mt = tail_loads(vel, a, b, it, 0.0, P, sA, sB)
        assert abs(Mt[1] - Mreq) < 1e-9
    assert math.isnan(solve_tail_pitch(-0.5, 3.3182 / 0.3053, 0.0, 0.0, P))


def test_roll_rotates_forces():
    F0, _ = tail_loads((15.65, 0, 0), 0.0, 0.0, 0.1, 0.0, P)
    F1, M1 = tail_loads((15.65, 0, 0), 0.0, 0.0, 0.1, 0.3, P)
    assert F1[1] == pytest.approx(math.sin(0.3) * F0[2])
    assert F1[2] == pytest.approx(math.cos(0.3) * F0[2])
    assert M1[2] == pytest.approx(2.0 * F1[1])


def test_orni_trim_table10_comparison_states_its_conditions():
    """orni trim's table10_comparison: Table 10's condition within 0.3 % (the model check) and our quasi-steady
    trim beside it -- a different condition (a larger tail angle), whose deviation is stated, not hidden."""
    from orni.cli.trim import table10_comparison
    from orni_sim.model.trim import periodic_trim

    qs = periodic_trim(AC).quasi_steady
    c = table10_comparison(AC, qs)
    at = c["at_table10_condition"]
    for q, ref in (("x", -0.0401), ("z", 0.0385), ("m", -0.4892)):
        key = f"tail_{q}_lbf" if q != "m" else "tail_m_lbf_ft"
        assert at[f"deviation_{q}_pct"] == pytest.approx(100.0 * (at[key] / ref - 1.0))
        assert abs(at[f"deviation_{q}_pct"]) < 0.35, at
    tr = c["at_quasi_steady_trim"]
    F, M = tail_loads((qs.u_fts, 0.0, qs.w_fts), qs.alpha_rad, 0.0, qs.it_rad, 0.0, P)
    assert (tr["tail_x_lbf"], tr["tail_z_lbf"], tr["tail_m_lbf_ft"]) == (F[0], F[2], M[1])
    assert 5.0 < abs(tr["deviation_m_pct"]) < 15.0 and 5.0 < abs(tr["deviation_z_pct"]) < 15.0, tr
    assert "quasi-steady trim" in tr["condition"] and "15.65 ft/s" in at["condition"]
