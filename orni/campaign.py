"""The thesis's experiment matrix (Chapter 6, MODEL_NOTES section 8), run in parallel processes.

    from orni.campaign import run_campaign
    summary = run_campaign("campaign_out", jobs=2)      # writes *.npz, *.png, report.md, campaign.json

For each of PI and PD: nominal, the four Cm_alpha errors (x0.5, 0, -0.5, -1) and 50 % tail
effectiveness, each without and with the ABC; plus the open loop (inverse only) and one
mid-flight failure beyond the thesis.  Each run is ``orni.batch.run_scenario`` on the
embedded scenario file; the claims are judged by :func:`judge` with the thresholds below.

Claim thresholds (stated once, used by the report and the tests):

* TRACKS: not diverged and the cycle-averaged RMS of q - q_model over the doublet window
  is below 20 % of the doublet amplitude (0.02 rad/s for 0.1 rad/s).  The cycle average
  removes the 3.24 Hz flapping ripple, which the thesis says is present and is not a
  tracking failure; 20 % of the amplitude is where the response would visibly leave the
  model curve at the thesis's plot scale (+-0.1 rad/s axis).
* VISIBLE ERROR (Cm_alpha cases without ABC): that cycle-averaged RMS exceeds the nominal
  run's of the same mode by at least 25 %.
* ABC REDUCES: the doublet-window RMS of q - q_model (raw, as the issue states it) is lower
  with the ABC than without, by at least 1 % (below that the difference is numerical
  noise of the flapping ripple).
* DIVERGES: the run left the envelope in ``orni_sim.scenario.DIVERGENCE_LIMITS``.
* ABC OUTPUT AWAY FROM ZERO EARLY: the mean |u_ad| in the second before the doublet is
  above 0.05 rad/s^2 (the thesis's Figs 73/75 start at about -0.4).
* NO TRIM (open loop): diverged, or the cycle-averaged theta drifts by more than 0.05 rad
  before the doublet.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

MODES = ("pi", "pd")
CASES = ("nominal", "cma_half", "cma_zero", "cma_neg_half", "cma_neg_one", "tail_half")
EXTRA = ("open_loop", "pi_tail_half_midflight_abc", "pi_cma_zero_abc_discrete", "pd_tail_half_abc_discrete")

TRACK_FRACTION = 0.20
VISIBLE_ERROR_RATIO = 1.25
ABC_REDUCES_MARGIN = 0.01
ABC_EARLY_RADPS2 = 0.05
NO_TRIM_THETA_DRIFT_RAD = 0.05


def campaign_scenarios() -> list[str]:
    names = [f"{m}_{c}{s}" for m in MODES for c in CASES for s in ("", "_abc")]
    return names + list(EXTRA)


def _worker(args):
    name, out_dir, png = args
    from orni.batch import run_scenario

    t0 = time.perf_counter()
    res = run_scenario(name)
    npz = res.save(Path(out_dir) / f"{name}.npz")
    png_path = None
    if png:
        from orni.report import plot_run

        note = ""
        if res.diverged:
            note = f"DIVERGED at t = {res.divergence_time_s:.2f} s ({res.divergence_reason})"
        png_path = str(plot_run(res.series, Path(out_dir) / f"{name}.png", title=f"{name}: {res.scenario['description']}",
                                note=note))
    return {"name": name, "scenario": res.scenario, "metrics": res.metrics, "diverged": res.diverged,
            "divergence_time_s": res.divergence_time_s, "divergence_reason": res.divergence_reason,
            "sim_time_s": res.sim_time_s, "run_wall_time_s": res.wall_time_s,
            "real_time_factor": res.real_time_factor, "task_wall_time_s": time.perf_counter() - t0,
            "result_file": str(npz), "png": png_path}


def _progress(done: int, total: int, t0: float, name: str, stream) -> None:
    width = 30
    fill = int(width * done / total)
    el = time.perf_counter() - t0
    stream.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total} {el:5.1f} s  {name[:32]:32s}")
    if done == total:
        stream.write("\n")
    stream.flush()


def run_campaign(out_dir: "str | Path" = "campaign", jobs: "int | None" = None, names=None, *,
                 png: bool = True, report: bool = True, progress: bool = True) -> dict:
    """Run the matrix; returns {"runs": {name: summary}, "rows": judged table, "wall_time_s": ...}."""
    from orni.batch import cached_plant

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(names) if names is not None else campaign_scenarios()
    jobs = jobs or min(len(names), os.cpu_count() or 1)
    t0 = time.perf_counter()
    # compute the periodic trim once in the parent: forked workers inherit it
    cached_plant()[1].trim
    runs: dict = {}
    stream = sys.stderr
    tasks = [(n, str(out), png) for n in names]
    if jobs <= 1:
        for i, tsk in enumerate(tasks):
            r = _worker(tsk)
            runs[r["name"]] = r
            if progress:
                _progress(i + 1, len(tasks), t0, r["name"], stream)
    else:
        ctx = mp.get_context("fork")
        with ctx.Pool(jobs) as pool:
            for i, r in enumerate(pool.imap_unordered(_worker, tasks)):
                runs[r["name"]] = r
                if progress:
                    _progress(i + 1, len(tasks), t0, r["name"], stream)
    wall = time.perf_counter() - t0
    rows = judge(runs)
    summary = {"wall_time_s": wall, "jobs": jobs, "runs": {n: runs[n] for n in names if n in runs}, "rows": rows}
    (out / "campaign.json").write_text(json.dumps(summary, indent=1, default=str))
    if report:
        from orni.report import discussion, write_report

        summary["report"] = str(write_report(summary, out, discussion(summary)))
    return summary


# ---------------------------------------------------------------------------------------------
def _m(runs, name, key):
    r = runs.get(name)
    return None if r is None else r["metrics"].get(key)


def tracks(r) -> "bool | None":
    if r is None:
        return None
    amp = abs(r["scenario"]["pilot"].get("amplitude_radps", 0.1)) or 0.1
    e = r["metrics"].get("rms_tracking_error_cycleavg_radps")
    return (not r["diverged"]) and e is not None and r["metrics"].get("doublet_window_complete", False) \
        and e < TRACK_FRACTION * amp


def judge(runs: dict) -> list[dict]:
    """One row per (mode, case): metrics without / with ABC, the thesis claim, our verdict."""
    rows = []
    for mode in MODES:
        nom = runs.get(f"{mode}_nominal")
        nom_cyc = nom["metrics"].get("rms_tracking_error_cycleavg_radps") if nom else None
        for case in CASES:
            a, b = runs.get(f"{mode}_{case}"), runs.get(f"{mode}_{case}_abc")
            if a is None and b is None:
                continue
            row = {"mode": mode, "case": case, "without": a["name"] if a else None, "with": b["name"] if b else None}
            claims, verdicts = [], []
            if case == "nominal":
                claims.append("tracks the doublet (oscillations at the flapping frequency)")
                verdicts.append(("nominal tracks", tracks(a)))
            elif case.startswith("cma"):
                claims.append("visible tracking error 20-25 s without ABC; the ABC reduces it")
                ea = a["metrics"].get("rms_tracking_error_cycleavg_radps") if a else None
                vis = None if (ea is None or nom_cyc is None) else (a["diverged"] or ea > VISIBLE_ERROR_RATIO * nom_cyc)
                verdicts.append(("visible error without ABC", vis))
                verdicts.append(("ABC reduces RMS error", abc_reduces(a, b)))
            elif case == "tail_half":
                if mode == "pd":
                    claims.append("without ABC: unstable after the doublet; with ABC: tracks, u_ad starts away from 0")
                    verdicts.append(("diverges without ABC", None if a is None else bool(a["diverged"])))
                else:
                    claims.append("without ABC: larger oscillations, error not removed; with ABC: tracks, "
                                  "u_ad starts away from 0")
                    verdicts.append(("ABC reduces RMS error", abc_reduces(a, b)))
                verdicts.append(("tracks with ABC", tracks(b)))
                early = None
                if b is not None:
                    pre = b["metrics"].get("adaptive_bias_pre_doublet_radps2")
                    early = pre is not None and abs(pre) > ABC_EARLY_RADPS2
                verdicts.append(("u_ad away from 0 before the doublet", early))
            row["claim"] = "; ".join(claims)
            row["verdicts"] = verdicts
            row["reproduced"] = all(v for _, v in verdicts if v is not None) if verdicts else None
            rows.append(row)
    ol = runs.get("open_loop")
    if ol is not None:
        drift = ol["metrics"].get("theta_drift_pre_doublet_rad")
        no_trim = bool(ol["diverged"]) or (drift is not None and drift > NO_TRIM_THETA_DRIFT_RAD)
        rows.append({"mode": "-", "case": "open_loop", "without": "open_loop", "with": None,
                     "claim": "inverse only: the aircraft cannot hold trim",
                     "verdicts": [("cannot hold trim", no_trim)], "reproduced": no_trim})
    return rows


def abc_reduces(a, b) -> "bool | None":
    if a is None or b is None:
        return None
    if b["diverged"]:
        return False
    if a["diverged"]:
        return True
    ea = a["metrics"].get("rms_tracking_error_radps")
    eb = b["metrics"].get("rms_tracking_error_radps")
    if ea is None or eb is None:
        return None
    return eb < (1.0 - ABC_REDUCES_MARGIN) * ea
