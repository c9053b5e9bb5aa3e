"""The thesis's Chapter 6 claims at the default model (Table 13's masses as given, wing loads at the hinge,
the Cm_alpha error about the trim, the per-step ABC update, the PD derivative low-passed at 2 Hz), judged by the strict rules of orni/verdicts.py
on one shared campaign run (session fixture).

The default's verdicts are pinned claim by claim: a change of the model or of a rule that turns one shows
here by name.  Where a claim does NOT hold, the test asserts what we DO find (docs/model.md says why).
"""
import numpy as np
import pytest

from orni import campaign as C
from orni import verdicts as V
from orni.report import flight_path_lag_s
from orni.results import load_result

CMA = ("cma_half", "cma_zero", "cma_neg_half", "cma_neg_one")

#: the default's verdict on every claim (30 of 39); a claim missing here fails the count test
EXPECTED = {
    "pi_nominal_tracks": True, "pi_nominal_pre_doublet_in_axes": False,
    "pd_nominal_tracks": True, "pd_nominal_pre_doublet_in_axes": False,
    **{f"pi_{c}_{k}": True for c in CMA for k in ("visible", "abc_reduces", "abc_starts_near_zero")},
    **{f"pd_{c}_{k}": True for c in CMA[:2] for k in ("flies", "visible", "abc_reduces")},
    **{f"pd_{c}_{k}": False for c in CMA[2:] for k in ("flies", "visible", "abc_reduces")},
    **{f"pd_{c}_abc_starts_near_zero": True for c in CMA},
    "pi_tail_half_abc_tracks": True, "pi_tail_half_abc_reduces": True, "pi_tail_half_abc_early": True,
    "pd_tail_half_unstable": False, "pd_tail_half_abc_tracks": True, "pd_tail_half_abc_early": True,
    "open_loop_no_trim": True,
}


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


def test_every_verdict_of_the_default_is_pinned(camp):
    got = {c["id"]: c["reproduced"] for c in camp["claims"]}
    assert set(got) == set(EXPECTED), sorted(set(got) ^ set(EXPECTED))
    wrong = {k: got[k] for k in EXPECTED if got[k] != EXPECTED[k]}
    assert not wrong, wrong
    assert C.count(camp["claims"]) == (30, 1, 39)
    # every verdict carries its number, threshold and margin where the rule has one
    for c in camp["claims"]:
        v = c["verdict"]
        if v["margin"] is not None:
            assert v["marginal"] == (abs(v["margin"]) < V.MARGINAL_FRACTION), c


def test_operating_point_and_pre_doublet_flight(camp):
    """The level orbit at 3.24 Hz sits at the thesis's speed with theta and alpha near 0; before the doublet
    the PI flies u 15.65-15.75 ft/s: alpha and theta inside Fig 40's axes, u 0.2-0.3 ft/s above its top."""
    op = camp["operating_point"]
    assert 15.6 < op["airspeed_mean_fts"] < 15.75 and abs(op["theta_mean_rad"]) < 0.01 and abs(op["alpha_mean_rad"]) < 0.01
    m = camp["runs"]["pi_nominal"]["metrics"]
    assert 15.5 < m["u_min_pre_doublet_fts"] and m["u_max_pre_doublet_fts"] < 15.8
    assert -0.1 < m["alpha_min_pre_doublet_rad"] and m["alpha_max_pre_doublet_rad"] < 0.05
    assert -0.02 < m["theta_min_pre_doublet_rad"] <= m["theta_max_pre_doublet_rad"] < 0.0
    v = claim(camp, "pi_nominal_pre_doublet_in_axes")["verdict"]
    assert -0.5 < v["margin"] < -0.3            # u is (15.74 - 15.5) / 0.6 = 40 % of the axis span above it


def test_nominal_pi_and_pd_track_with_small_ripple(camp):
    for mode in ("pi", "pd"):
        r = camp["runs"][f"{mode}_nominal"]
        assert V.tracks(r).ok and V.tracks(r).margin > 0.9
        assert 0.0001 < M(camp, f"{mode}_nominal", "rms_tracking_error_radps") < 0.005
        # the tail input spans Fig 41's range (-0.4 .. 0.8 rad)
        assert -0.45 < M(camp, f"{mode}_nominal", "tail_pitch_min_window_rad") < -0.3
        assert 0.6 < M(camp, f"{mode}_nominal", "tail_pitch_max_window_rad") < 0.8


def test_cma_errors_pi_visible_reduced_and_abc_starts_near_zero(camp):
    """PI: the error grows with the Cm_alpha error; the ABC halves it or better in every case (cycle-averaged);
    before the doublet the ABC output is near zero (the error leaves the trim alone, sec 11.3.1)."""
    e = [M(camp, "pi_nominal", V.RMS_AVG)]
    for c in CMA:
        a, b = camp["runs"][f"pi_{c}"], camp["runs"][f"pi_{c}_abc"]
        assert not a["diverged"] and not b["diverged"]
        e.append(M(camp, f"pi_{c}", V.RMS_AVG))
        assert M(camp, f"pi_{c}_abc", V.RMS_AVG) < 0.5 * e[-1], c
        assert M(camp, f"pi_{c}_abc", "adaptive_bias_max_abs_pre_doublet_radps2") < 0.03, c
    assert all(y > x for x, y in zip(e, e[1:])), e
    # PI x0.5: 0.0053 -> 0.0021 rad/s cycle-averaged (issue 22's measurement)
    assert 0.004 < e[1] < 0.007 and 0.0015 < M(camp, "pi_cma_half_abc", V.RMS_AVG) < 0.003


def test_cma_errors_pd_flies_with_the_abc_departs_without(camp):
    """PD: x0.5 and x0 fly without the ABC; x-0.5 and x-1 depart without it (later for the smaller error), and
    all four fly with the per-step ABC."""
    times = []
    for c in CMA:
        a, b = camp["runs"][f"pd_{c}"], camp["runs"][f"pd_{c}_abc"]
        assert not b["diverged"], c
        if c in ("cma_half", "cma_zero"):
            assert not a["diverged"]
        else:
            assert a["diverged"] and 10.0 < a["divergence_time_s"] < 30.0, (c, a["divergence_time_s"])
            times.append(a["divergence_time_s"])
            assert claim(camp, f"pd_{c}_abc_reduces")["verdict"]["note"].startswith("not comparable")
    assert all(y < x for x, y in zip(times, times[1:])), times      # larger error, earlier departure


def test_tail_half_pi_and_pd(camp):
    """Half the tail effectiveness: the ABC output starts away from zero (Fig 73: -1.6 .. -0.4); PI flies both
    ways; PD departs without the ABC -- before the doublet, where the thesis says after it -- and tracks with it."""
    b = camp["runs"]["pi_tail_half_abc"]
    assert not camp["runs"]["pi_tail_half"]["diverged"] and V.tracks(b).ok
    assert -1.6 < M(camp, "pi_tail_half_abc", "adaptive_bias_min_radps2") < -1.0
    assert M(camp, "pi_tail_half_abc", "adaptive_bias_pre_doublet_radps2") < -0.5
    a, b = camp["runs"]["pd_tail_half"], camp["runs"]["pd_tail_half_abc"]
    assert a["diverged"] and 15.0 < a["divergence_time_s"] < 20.0
    assert claim(camp, "pd_tail_half_unstable")["verdict"]["margin"] < 0
    assert not b["diverged"] and V.tracks(b).ok


def test_open_loop_cannot_hold_trim(camp):
    r = camp["runs"]["open_loop"]
    assert r["diverged"] and claim(camp, "open_loop_no_trim")["reproduced"]


def test_alpha_in_the_doublet_follows_theta(camp):
    """The misfit with Fig 40's alpha axis (top 0.05): the heavy reading's flight path lags theta by
    m V / L_alpha ~ 3.3 s, longer than the doublet, so alpha peaks near the theta excursion."""
    lag = flight_path_lag_s(camp["operating_point"])
    assert 2.5 < lag["tau_s"] < 4.5
    a = M(camp, "pi_nominal", "alpha_max_window_rad")
    th = M(camp, "pi_nominal", "theta_excursion_rad")
    assert 0.09 < a < 0.14 and 0.6 * th < a < th


def test_report_and_series(camp):
    text = (camp["dir"] / "report.md").read_text()
    assert text.index("## Verdicts at this operating point") < text.index("## Our numbers beside the thesis's figures")
    assert "**30 of 39 claims reproduced** (1 of them marginal)." in text
    assert "| margin | reproduced? |" in text and "*marginal*" in text
    assert "wing loads at the hinge" in text
    header, series = load_result(camp["runs"]["pi_nominal"]["result_file"])
    assert header["scenario"]["name"] == "pi_nominal"
    assert len(series["t_s"]) == 6001 and series["t_s"][-1] == pytest.approx(30.0)
    for k in ("u_fts", "alpha_rad", "theta_rad", "q_radps", "q_model_radps", "tail_pitch_cmd_rad",
              "adaptive_bias_radps2"):
        assert np.all(np.isfinite(series[k])), k


def test_docs_results_md_is_this_campaigns_table(camp):
    """docs/results.md's generated blocks are what this campaign gives (tools/gen_docs.py results)."""
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root / "tools"))
    import gen_docs

    text = (root / "docs" / "results.md").read_text(encoding="utf-8")
    for name, body in gen_docs.results_blocks(camp).items():
        assert gen_docs.block(text, name).strip() == body.strip(), \
            f"docs/results.md {name} is stale: run .venv/bin/python tools/gen_docs.py results"
