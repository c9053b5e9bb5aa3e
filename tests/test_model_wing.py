"""Wing (Appendix A) validation: Table 9, Figs 26-28 ranges, C(k) limits, symmetry, and the kernels
(orni_sim/model/kernels/wing.py, through WingMST) against the independent oracle, the statement-by-statement
Appendix A transcription tests/oracles/appendix_a_plain.py (loads, sections, stall branch, cycle)."""
import math

import numpy as np

from orni_sim.ros.env import ensure_ros_env
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.wing_mst import WingMST, wing_body_loads

from oracles.appendix_a_plain import jones_scherer_ck, lift_wing_mov, slowhawk_args

ensure_ros_env()

AC = load_aircraft()
WING = WingMST(AC.wing, AC.air)
OM = 2 * math.pi * 3.24


def test_table9_mean_lift():
    cy = WING.cycle(15.65, 0.0, 3.24, n=720)
    mean = cy["lift_lbf"].mean()
    assert abs(mean - 0.97) / 0.97 < 0.03, mean
    # it actually holds up the aircraft weight (0.9324 lbf) within 5 %
    assert abs(mean - 0.9324) / 0.9324 < 0.05


def test_fig26_27_28_ranges():
    cy = WING.cycle(15.65, 0.0, 3.24, n=720)
    L, T, M = cy["lift_lbf"], cy["thrust_lbf"], cy["moment_lbf_ft"]
    assert -0.5 <= L.min() < 0.0 and 2.0 < L.max() <= 2.5 + 0.15, (L.min(), L.max())   # Fig 26 axis -0.5..2.5
    assert -1.5 <= T.min() < -1.0 and 1.0 < T.max() <= 1.5, (T.min(), T.max())          # Fig 27 axis +-1.5
    assert 0.0 <= M.min() < 0.4 and 0.6 < M.max() <= 0.9, (M.min(), M.max())            # Fig 28 axis 0..0.9
    assert 0.0 < T.mean() < 0.1


def test_matches_plain_transcription():
    worst = 0.0
    for t in np.linspace(0.0, 0.31, 23):
        for U, ab in ((15.65, 0.0), (12.0, 0.08), (20.0, -0.1), (15.65, 0.3)):
            dL, dT, dM, c1, c1d, gam, _ = lift_wing_mov(*slowhawk_args(t, U=U, alpha_b=ab))
            lift, side, thrust, mom = WING.loads(U, ab, OM * t, OM)
            worst = max(worst, abs(2 * lift - dL.sum()), abs(2 * thrust - dT.sum()), abs(mom - dM))
            g, gd, gdd = WING.flap_kinematics(OM * t, OM)
            assert abs(g - gam) < 1e-12 and abs(gd - c1) < 1e-12 and abs(gdd - c1d) < 1e-9
            assert abs(side - math.tan(gam) * lift) < 1e-12
    assert worst < 1e-12, worst


def test_stall_branch_matches_transcription():
    # high alpha drives some sections past the 13 deg criterion
    t = 0.0
    dL, dT, dM, *_ = lift_wing_mov(*slowhawk_args(t, U=15.65, alpha_b=0.2))
    assert not WING.attached_mask(15.65, 0.2, OM * t, OM).all()
    lift, side, thrust, mom = WING.loads(15.65, 0.2, OM * t, OM)
    assert abs(2 * lift - dL.sum()) < 1e-12 and abs(2 * thrust - dT.sum()) < 1e-12


def test_sections_and_stall_margin_match_transcription():
    """Section by section: lift, thrust, the stall criterion and the attached flags of the kernel equal the
    transcription's (attached and separated sections both present)."""
    worst, n_sep = 0.0, 0
    for t in np.linspace(0.0, 0.31, 31):
        for U, ab in ((15.65, 0.0), (12.0, 0.08), (20.0, -0.1), (15.65, 0.25)):
            o = lift_wing_mov(*slowhawk_args(t, U=U, alpha_b=ab), full=True)
            dL, dT, att = WING.strips(U, ab, OM * t, OM)
            margin = WING.stall_margin(U, ab, OM * t, OM)
            assert np.array_equal(att, o["Attached"]) and np.array_equal(att, margin <= 0.0)
            n_sep += int((~att).sum())
            worst = max(worst, np.abs(dL - o["dL"]).max(), np.abs(dT - o["dT"]).max(),
                        np.abs(margin - (o["Criterion"] - AC.wing.stall_angle_rad)).max())
    assert n_sep > 50
    assert worst < 1e-12, worst


def test_cycle_matches_transcription():
    """WingMST.cycle (the kernel wing_cycle: trim and ``orni aero``) = the transcription summed over the phases."""
    n = 90
    for U, ab in ((15.65, 0.0), (20.05, -0.07)):
        cy = WING.cycle(U, ab, 3.24, n=n)
        for j in range(n):
            t = cy["phase_rad"][j] / OM
            dL, dT, dM, c1, c1d, gam, _ = lift_wing_mov(*slowhawk_args(t, U=U, alpha_b=ab))
            assert abs(cy["phase_rad"][j] - 2 * math.pi * j / n) < 1e-15 and abs(cy["flap_angle_rad"][j] - gam) < 1e-12
            assert abs(cy["lift_lbf"][j] - dL.sum()) < 1e-12 and abs(cy["thrust_lbf"][j] - dT.sum()) < 1e-12
            assert abs(cy["moment_lbf_ft"][j] - 2 * dM) < 1e-12             # moment_wings = 2
            o = lift_wing_mov(*slowhawk_args(t, U=U, alpha_b=ab), full=True)
            assert cy["attached_fraction"][j] == o["Attached"].mean()


def test_ck_limits():
    F, G, c1, c2 = jones_scherer_ck(np.array([0.0, 1e-9]), 4.4)
    assert np.allclose(F, 1.0, atol=1e-9) and np.allclose(G, 0.0, atol=1e-8)
    _, _, c1i, c2i = jones_scherer_ck(0.5, 1e12)
    assert abs(c1i - 0.5) < 1e-9 and abs(c2i - 0.181) < 1e-9
    F, G, _, _ = jones_scherer_ck(np.array([0.3, 1.0, 10.0]), 4.4)
    assert np.all(F < 1.0) and np.all(G < 0.0)
    Finf, _, c1, _ = jones_scherer_ck(1e9, 4.4)
    assert abs(Finf - (1 - c1)) < 1e-9


def test_symmetric_flapping_cancels_side_force_roll_yaw():
    for ph in np.linspace(0, 2 * math.pi, 17):
        lift, side, thrust, mom = WING.loads(15.65, 0.03, ph, OM)
        Fp, Mp = wing_body_loads(lift, side, thrust, mom, 0.03, +1)
        Fs, Ms = wing_body_loads(lift, side, thrust, mom, 0.03, -1)
        rp, rs = np.array(AC.mass.hinge_port_ft), np.array(AC.mass.hinge_stbd_ft)
        Mtot = np.cross(rp, Fp) + np.array(Mp) + np.cross(rs, Fs) + np.array(Ms)
        assert abs(Fp[1] + Fs[1]) < 1e-15
        assert abs(Mtot[0]) < 1e-15 and abs(Mtot[2]) < 1e-15
        if abs(math.sin(WING.Gamma * math.cos(ph))) > 0.1:
            assert abs(Fp[1]) > 1e-3   # each wing does carry a side force
