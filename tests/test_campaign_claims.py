"""The thesis's Chapter 6 claims, judged on one shared campaign run (session fixture).

Thresholds are those of orni/campaign.py (documented there and in the report):
tracking = cycle-averaged RMS of q - q_model over 20-25 s below 20 % of the 0.1 rad/s doublet.
Where a claim does NOT hold in our model the test asserts what we DO find; the report
(orni campaign) says why.
"""
import math

import numpy as np
import pytest

from orni import campaign as C
from orni.batch import load_result

CMA = ("cma_half", "cma_zero", "cma_neg_half", "cma_neg_one")


@pytest.fixture(scope="session")
def camp(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    names = [f"{m}_{c}{s}" for m in C.MODES for c in C.CASES for s in ("", "_abc")] + ["open_loop"]
    s = C.run_campaign(out, jobs=2, names=names, png=False, report=True, progress=False)
    s["dir"] = out
    return s


def M(camp, name, key):
    return camp["runs"][name]["metrics"][key]


def test_nominal_pi_and_pd_track_the_doublet(camp):
    for mode in ("pi", "pd"):
        r = camp["runs"][f"{mode}_nominal"]
        assert not r["diverged"]
        assert C.tracks(r), (mode, M(camp, f"{mode}_nominal", "rms_tracking_error_cycleavg_radps"))
        # the flapping ripple is there (the thesis: "oscillations ... due to the flapping"), but small
        assert 0.001 < M(camp, f"{mode}_nominal", "rms_tracking_error_radps") < 0.05


def test_cma_errors_degrade_pi_tracking_monotonically(camp):
    """The PI survives every Cm_alpha error and its error grows with the size of the error (as the
    independent pitch-plane sketch found, MODEL_NOTES sec 9); all but the 50 % case are 'visible'."""
    e = [M(camp, "pi_nominal", "rms_tracking_error_cycleavg_radps")]
    for c in CMA:
        assert not camp["runs"][f"pi_{c}"]["diverged"]
        e.append(M(camp, f"pi_{c}", "rms_tracking_error_cycleavg_radps"))
    assert all(b > a for a, b in zip(e, e[1:])), e
    assert e[-1] > C.VISIBLE_ERROR_RATIO * e[0]


def test_abc_effect_in_cma_cases_what_we_find(camp):
    """Thesis: the ABC reduces the tracking error in every Cm_alpha case.  Ours, with the continuous
    integral at eta = 0.02 (the reading MODEL_NOTES sec 9 supports): for the PI the ABC output stays
    below 0.05 rad/s^2 and changes the doublet-window RMS by less than 2 % -- not a reduction.  For the
    PD the 50 % case is reduced (and the ABC keeps it from diverging); the larger errors make the PD
    diverge before the doublet with or without the ABC."""
    for c in CMA:
        a, b = camp["runs"][f"pi_{c}"], camp["runs"][f"pi_{c}_abc"]
        ea, eb = a["metrics"]["rms_tracking_error_radps"], b["metrics"]["rms_tracking_error_radps"]
        assert abs(eb - ea) / ea < 0.02, (c, ea, eb)
        assert max(abs(b["metrics"]["adaptive_bias_min_radps2"]), abs(b["metrics"]["adaptive_bias_max_radps2"])) < 0.05
        assert not C.abc_reduces(a, b)
    a, b = camp["runs"]["pd_cma_half"], camp["runs"]["pd_cma_half_abc"]
    assert C.abc_reduces(a, b) and not b["diverged"]
    for c in CMA[1:]:
        assert camp["runs"][f"pd_{c}"]["diverged"] and camp["runs"][f"pd_{c}_abc"]["diverged"]
        assert camp["runs"][f"pd_{c}"]["divergence_time_s"] < 20.0


def test_pd_tail_half_diverges_without_abc(camp):
    a = camp["runs"]["pd_tail_half"]
    assert a["diverged"]
    # Thesis: "with the ABC it tracks".  Ours: the continuous ABC (eta 0.02) cannot integrate the trim
    # error fast enough; the aircraft departs at almost the same time (within 0.5 s) with the ABC on.
    b = camp["runs"]["pd_tail_half_abc"]
    assert b["diverged"] and abs(b["divergence_time_s"] - a["divergence_time_s"]) < 0.5
    assert a["divergence_time_s"] < 10.0


def test_pi_tail_half_abc_helps(camp):
    """PI with 50 % tail effectiveness: without ABC it departs after the doublet; with the ABC it survives,
    the error is cut by more than half and u_ad is away from zero before the doublet (thesis Fig 73)."""
    a, b = camp["runs"]["pi_tail_half"], camp["runs"]["pi_tail_half_abc"]
    assert a["diverged"] and a["divergence_time_s"] > 20.0
    assert not b["diverged"]
    assert b["metrics"]["rms_tracking_error_radps"] < 0.5 * a["metrics"]["rms_tracking_error_radps"]
    assert abs(b["metrics"]["adaptive_bias_pre_doublet_radps2"]) > C.ABC_EARLY_RADPS2
    assert b["metrics"]["adaptive_bias_min_radps2"] < -0.2   # thesis Fig 73: -0.4 .. -1.6 (negative)


def test_open_loop_cannot_hold_trim(camp):
    r = camp["runs"]["open_loop"]
    assert r["diverged"] and r["divergence_time_s"] < 20.0


def test_report_and_result_files(camp):
    text = (camp["dir"] / "report.md").read_text()
    assert "| pi | nominal |" in text and "thesis claim" in text
    header, series = load_result(camp["runs"]["pi_nominal"]["result_file"])
    assert header["scenario"]["name"] == "pi_nominal"
    assert len(series["t_s"]) == 6001 and series["t_s"][-1] == pytest.approx(30.0)
    for k in ("u_fts", "alpha_rad", "theta_rad", "q_radps", "q_model_radps", "tail_pitch_cmd_rad",
              "adaptive_bias_radps2"):
        assert np.all(np.isfinite(series[k])), k
