"""The thesis's Chapter 6 claims at the default operating point (level trim at 3.24 Hz, strip loads,
tail limits -0.8 .. 1.4 rad), judged on one shared campaign run (session fixture).

Thresholds are those of orni/campaign.py (documented there and in the report).  Where a claim does
NOT hold in our model the test asserts what we DO find, with the mechanism's numbers; the report
(orni campaign) and docs/model.md say why.
"""
import numpy as np
import pytest

from orni import campaign as C
from orni.results import load_result
from orni.report import pd_bias_prediction

CMA = ("cma_half", "cma_zero", "cma_neg_half", "cma_neg_one")
S_A = {"cma_half": 0.5, "cma_zero": 0.0, "cma_neg_half": -0.5, "cma_neg_one": -1.0}


@pytest.fixture(scope="session")
def camp(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    s = C.run_campaign(out, jobs=2, names=C.matrix_scenarios(), png=False, report=True, progress=False)
    s["dir"] = out
    return s


def M(camp, name, key):
    return camp["runs"][name]["metrics"][key]


def claim(camp, cid):
    return next(c for c in camp["claims"] if c["id"] == cid)


def test_nominal_pi_and_pd_track_the_doublet(camp):
    for mode in ("pi", "pd"):
        r = camp["runs"][f"{mode}_nominal"]
        assert not r["diverged"] and C.tracks(r), (mode, M(camp, f"{mode}_nominal", "rms_tracking_error_cycleavg_radps"))
        # the flapping ripple is there (the thesis: "oscillations ... due to the flapping"), but small
        assert 0.0003 < M(camp, f"{mode}_nominal", "rms_tracking_error_radps") < 0.02
        assert claim(camp, f"{mode}_nominal_tracks")["reproduced"]


def test_cma_errors_pi_visible_and_reduced_by_the_abc(camp):
    """PI: every Cm_alpha error leaves a visible error that grows with its size, and the ABC reduces it
    in every case; its output is positive (trim alpha < 0) and grows with the error, of the size of the
    thesis's Figs 46/49/52/55 (axes 0.7, 0.8, 0.8, 1.2 rad/s^2)."""
    e = [M(camp, "pi_nominal", "rms_tracking_error_cycleavg_radps")]
    peaks = []
    for c in CMA:
        a, b = camp["runs"][f"pi_{c}"], camp["runs"][f"pi_{c}_abc"]
        assert not a["diverged"] and not b["diverged"]
        e.append(M(camp, f"pi_{c}", "rms_tracking_error_cycleavg_radps"))
        assert C.abc_reduces(a, b), c
        assert claim(camp, f"pi_{c}_visible")["reproduced"] and claim(camp, f"pi_{c}_abc_reduces")["reproduced"]
        peaks.append(M(camp, f"pi_{c}_abc", "adaptive_bias_max_radps2"))
        assert M(camp, f"pi_{c}_abc", "adaptive_bias_min_radps2") > -0.01     # never goes the wrong way
    assert all(y > x for x, y in zip(e, e[1:])), e
    assert all(y > x for x, y in zip(peaks, peaks[1:])), peaks
    assert 0.15 < peaks[0] < 0.7 and 0.9 < peaks[-1] < 1.6, peaks


def test_cma_errors_pd_departs_by_the_trim_bias(camp):
    """PD: departs in every Cm_alpha case, with and without the ABC.  The mechanism: the trim alpha times
    the missing alpha-moment is a steady inversion error Delta; a PD's steady state is q = Delta / Kp,
    so theta ramps.  The measured early pitch rate has the predicted sign and size (within 30 %), and the
    departure comes in the order of the error's size."""
    pred = pd_bias_prediction(camp["operating_point"])
    times = []
    for c in CMA:
        a, b = camp["runs"][f"pd_{c}"], camp["runs"][f"pd_{c}_abc"]
        assert a["diverged"] and b["diverged"], c
        assert abs(b["divergence_time_s"] - a["divergence_time_s"]) < 0.5     # the slow ABC does not help
        assert not claim(camp, f"pd_{c}_flies")["reproduced"]
        p = pred["cases"][S_A[c]]
        q0 = M(camp, f"pd_{c}", "q_mean_early_radps")
        assert p["q_offset_radps"] < 0 and q0 < 0, (c, p, q0)
        assert abs(q0 - p["q_offset_radps"]) < 0.3 * abs(p["q_offset_radps"]), (c, q0, p)
        assert a["divergence_time_s"] < 10.0
        times.append(a["divergence_time_s"])
    assert all(y < x for x, y in zip(times, times[1:])), times      # larger error, earlier departure


def test_tail_half_pi_and_pd(camp):
    """PI with 50 % tail effectiveness flies with and without the ABC; the ABC output starts away from
    zero and drifts negative (thesis Fig 73).  PD: departs AFTER the doublet without the ABC (as the thesis
    says), flies with it (its error stays above the tracking threshold)."""
    a, b = camp["runs"]["pi_tail_half"], camp["runs"]["pi_tail_half_abc"]
    assert not a["diverged"] and not b["diverged"] and C.tracks(b)
    assert C.abc_early(b) and M(camp, "pi_tail_half_abc", "adaptive_bias_min_radps2") < -0.4
    a, b = camp["runs"]["pd_tail_half"], camp["runs"]["pd_tail_half_abc"]
    assert a["diverged"] and a["divergence_time_s"] > 23.0          # after the doublet (20-23 s)
    assert not b["diverged"] and not C.tracks(b)
    assert claim(camp, "pd_tail_half_unstable")["reproduced"]


def test_open_loop_cannot_hold_trim(camp):
    r = camp["runs"]["open_loop"]
    assert r["diverged"] and claim(camp, "open_loop_no_trim")["reproduced"]


def test_verdict_count_and_report(camp):
    n = sum(1 for c in camp["claims"] if c["reproduced"])
    assert len(camp["claims"]) == 29 and n == 19, [c["id"] for c in camp["claims"] if not c["reproduced"]]
    text = (camp["dir"] / "report.md").read_text()
    # the report leads with the verdict table; the figure comparison and the per-case table follow
    assert text.index("## Verdicts at this operating point") < text.index("## Our numbers beside the thesis's figures")
    assert "**19 of 29 claims reproduced.**" in text and "trim mode `level`" in text
    assert "| PD, Cm_alpha = 0: flies the 30 s run without and with the ABC | Figs 61-63 | departs at" in text
    header, series = load_result(camp["runs"]["pi_nominal"]["result_file"])
    assert header["scenario"]["name"] == "pi_nominal"
    assert len(series["t_s"]) == 6001 and series["t_s"][-1] == pytest.approx(30.0)
    for k in ("u_fts", "alpha_rad", "theta_rad", "q_radps", "q_model_radps", "tail_pitch_cmd_rad",
              "adaptive_bias_radps2"):
        assert np.all(np.isfinite(series[k])), k
