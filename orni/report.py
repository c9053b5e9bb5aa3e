"""Thesis-style figures and the campaign report, from plain numpy time-series dicts.

    from orni.report import plot_run
    plot_run(series, "run.png", title="PI, 50 % Cm_alpha error, ABC on")

``series`` is the dict orni.batch produces (and the MCAP reader reproduces): thesis units,
body FRD; keys ``t_s``, ``u_fts``, ``alpha_rad``, ``theta_rad``, ``q_radps``,
``q_model_radps``, ``tail_pitch_cmd_rad`` (or ``tail_pitch_rad``), ``adaptive_bias_radps2``
(optional: ``q_cmd_radps``).  The layout follows the thesis's Figs 40-75: u, alpha,
theta, q against q_model (2 x 2), then the tail input and the ABC ("ANN") output, over
10-30 s.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

PLOT_WINDOW_S = (10.0, 30.0)


def _mpl():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _get(series, *names):
    for n in names:
        if n in series:
            return np.asarray(series[n], dtype=float)
    return None


def plot_run(series: dict, path: "str | Path", title: str = "", t_range=PLOT_WINDOW_S,
             note: str = "", dpi: int = 80) -> Path:
    """Write one PNG in the thesis layout; returns the path."""
    plt = _mpl()
    t = _get(series, "t_s")
    q = _get(series, "q_radps")
    if q is not None and np.any(np.isfinite(q)):
        t_last = float(t[np.where(np.isfinite(q))[0][-1]])
        if t_last < t_range[0] + 5.0:   # departed before (or early in) the thesis window: show 0 .. departure
            t_range = (0.0, max(1.0, float(np.ceil(t_last + 0.5))))
            note = (note + "  " if note else "") + f"(plotted 0-{t_range[1]:g} s: the run ended at {t_last:.2f} s)"
    sel = (t >= t_range[0] - 1e-9) & (t <= t_range[1] + 1e-9)
    ts = t[sel]
    fig, axes = plt.subplots(3, 2, figsize=(10, 8.2), sharex=True)
    panels = [
        (axes[0, 0], [("u_fts", "u", "C0")], "forward velocity u (ft/s)"),
        (axes[0, 1], [("alpha_rad", "alpha", "C0")], "alpha (rad)"),
        (axes[1, 0], [("theta_rad", "theta", "C0")], "theta (rad)"),
        (axes[1, 1], [("q_radps", "actual", "C0"), ("q_model_radps", "model", "C3"),
                      ("q_cmd_radps", "command", "0.6")], "q (rad/s)"),
        (axes[2, 0], [("tail_pitch_cmd_rad", "i_t command", "C2")], "tail input i_t (rad)"),
        (axes[2, 1], [("adaptive_bias_radps2", "u_ad", "C4")], "ABC output u_ad (rad/s^2)"),
    ]
    for ax, lines, ylabel in panels:
        for key, label, color in lines:
            y = _get(series, key)
            if y is None and key == "tail_pitch_cmd_rad":
                y = _get(series, "tail_pitch_rad")
            if y is None:
                continue
            ls = "--" if key == "q_cmd_radps" else "-"
            lw = 0.8 if key in ("q_radps", "u_fts", "alpha_rad", "tail_pitch_cmd_rad") else 1.3
            ax.plot(ts, y[sel], ls, color=color, lw=lw, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.3)
        ax.set_xlim(*t_range)
        if len(lines) > 1:
            ax.legend(loc="upper right", fontsize=8)
    for ax in axes[2]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title + (f"\n{note}" if note else ""), fontsize=10)
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    return p


def fmt(x, nd=4) -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if not np.isfinite(x):
            return "-"
        return f"{x:.{nd}f}"
    return str(x)


# ---------------------------------------------------------------------------------------------
# campaign report
_TABLE_METRICS = [
    ("rms_tracking_error_radps", "RMS q-q_m (rad/s)", 4),
    ("rms_tracking_error_cycleavg_radps", "cycle-avg RMS (rad/s)", 4),
    ("max_abs_tracking_error_radps", "max abs q-q_m (rad/s)", 3),
    ("max_abs_alpha_rad", "max abs alpha (rad)", 3),
    ("airspeed_drop_fts", "V drop (ft/s)", 2),
    ("tail_pitch_range_rad", "i_t range (rad)", 2),
    ("tail_pitch_rate_max_abs_radps", "max i_t rate (rad/s)", 1),
    ("tail_pitch_saturated_fraction", "i_t saturated (frac)", 3),
]


def _cell_pair(runs, a, b, key, nd):
    ma = runs[a]["metrics"].get(key) if a in runs else None
    mb = runs[b]["metrics"].get(key) if b and b in runs else None
    return f"{fmt(ma, nd)} / {fmt(mb, nd)}"


def _div(runs, n):
    if not n or n not in runs:
        return "-"
    r = runs[n]
    return f"t = {r['divergence_time_s']:.2f} s" if r["diverged"] else "no"


def _abc_range(runs, n):
    if not n or n not in runs:
        return "-"
    m = runs[n]["metrics"]
    return f"{fmt(m.get('adaptive_bias_min_radps2'), 2)} .. {fmt(m.get('adaptive_bias_max_radps2'), 2)}"


def write_report(summary: dict, out_dir: "str | Path", discussion: "str | None" = None) -> Path:
    """Markdown report: the judged table (case x without/with ABC x metrics), then one figure per run."""
    from orni import campaign as C

    out = Path(out_dir)
    runs = summary["runs"]
    rows = summary["rows"]
    L = ["# Thesis campaign: our numbers beside Chapter 6", "",
         f"{len(runs)} closed-loop runs (model-in-the-loop, `orni campaign`), {summary['jobs']} worker processes, "
         f"wall time {summary['wall_time_s']:.1f} s.  Doublet window for the metrics: "
         "doublet start to end + 2 s (20-25 s).  Thesis units (ft/s, rad, rad/s).  Cells are "
         "**without ABC / with ABC**.", "",
         "Thresholds (orni/campaign.py): *tracks* = not diverged and cycle-averaged RMS of q - q_model "
         f"< {C.TRACK_FRACTION:.0%} of the doublet amplitude; *visible error* = cycle-averaged RMS "
         f">= {C.VISIBLE_ERROR_RATIO:.2f} x nominal; *ABC reduces* = raw RMS lower with ABC by >= "
         f"{C.ABC_REDUCES_MARGIN:.0%}; *u_ad away from 0 early* = mean |u_ad| in the second before the doublet "
         f"> {C.ABC_EARLY_RADPS2} rad/s^2; *no trim* = diverged or cycle-averaged theta drift > "
         f"{C.NO_TRIM_THETA_DRIFT_RAD} rad before the doublet.", ""]
    head = ["mode", "case"] + [h for _, h, _ in _TABLE_METRICS] + ["ABC output range (rad/s^2)", "diverged",
                                                                    "thesis claim", "our finding", "reproduced?"]
    L.append("| " + " | ".join(head) + " |")
    L.append("|" + "---|" * len(head))
    for row in rows:
        a, b = row["without"], row["with"]
        cells = [row["mode"], row["case"]]
        cells += [_cell_pair(runs, a, b, k, nd) for k, _, nd in _TABLE_METRICS]
        cells.append(f"- / {_abc_range(runs, b)}" if b else "-")
        cells.append(f"{_div(runs, a)} / {_div(runs, b)}")
        cells.append(row["claim"])
        cells.append("; ".join(f"{name}: {fmt(v) if v is not None else 'n/a'}" for name, v in row["verdicts"]))
        rep = row["reproduced"]
        cells.append("**yes**" if rep else ("**NO**" if rep is not None else "n/a"))
        L.append("| " + " | ".join(cells) + " |")
    L.append("")
    extra = [n for n in runs if n not in {r["without"] for r in rows} | {r["with"] for r in rows}]
    if extra:
        L += ["Runs beyond the thesis matrix:", ""]
        for n in extra:
            m = runs[n]["metrics"]
            L.append(f"- `{n}` ({runs[n]['scenario']['description']}): RMS q-q_m "
                     f"{fmt(m.get('rms_tracking_error_radps'))} rad/s, cycle-avg {fmt(m.get('rms_tracking_error_cycleavg_radps'))}"
                     f", ABC {_abc_range(runs, n)}, diverged {_div(runs, n)}")
        L.append("")
    if discussion:
        L += [discussion.strip(), ""]
    L += ["## Performance", "", "| run | wall time (s) | real-time factor |", "|---|---|---|"]
    for n, r in runs.items():
        L.append(f"| {n} | {r['run_wall_time_s']:.2f} | {r['real_time_factor']:.1f} |")
    L += ["", "## Figures (thesis layout: u, alpha, theta, q vs q_model, tail input, ABC output; 10-30 s)", ""]
    for n, r in runs.items():
        if r.get("png"):
            L += [f"### {n}", "", f"{r['scenario']['description']}.  Thesis: {r['scenario'].get('thesis', {}).get('figures', '-')}.", "",
                  f"![{n}]({Path(r['png']).name})", ""]
    p = out / "report.md"
    p.write_text("\n".join(L) + "\n", encoding="utf-8")
    return p


def _g(runs, n, k):
    r = runs.get(n)
    return None if r is None else r["metrics"].get(k)


def _trim_numbers():
    """(i_t trim rad, dM/di_t lbf ft/rad, V trim ft/s, I_yy slug ft^2, 50 % tail-loss inversion error rad/s^2)."""
    from orni_sim.model import tail

    from orni.batch import cached_plant
    from orni_control.core.dynamic_inverse import DynamicInverse, InverseConfig

    ac, plant = cached_plant()
    tr = plant.trim
    _, dM = tail.tail_pitch_moment(tr.airspeed_fts, tr.alpha_rad, 0.0, 0.0, ac.tail)
    Iyy, _ = DynamicInverse(ac, InverseConfig(), plant.control_dt_s).pitch_inertia_terms(0.0, 0.0, 0.0, 0.0, 0.0)
    return tr.it_rad, dM, tr.airspeed_fts, Iyy, 0.5 * abs(tr.it_rad * dM) / Iyy


def _pd_cma_text(runs) -> str:
    parts = []
    for c, lab in (("cma_zero", "0"), ("cma_neg_half", "-0.5"), ("cma_neg_one", "-1")):
        r = runs.get(f"pd_{c}")
        if r is None:
            continue
        if r["diverged"]:
            th = r["metrics"].get("theta_final_rad")
            V = r["metrics"].get("airspeed_final_fts")
            way = "" if th is None else (" nose-down" if th < 0 else " nose-up")
            vtxt = f" (V {fmt(V, 1)} ft/s at the end)" if V is not None else ""
            parts.append(f"Cm_alpha = {lab}: departs{way} at t = {r['divergence_time_s']:.1f} s{vtxt}")
        else:
            parts.append(f"Cm_alpha = {lab}: survives")
    txt = "; ".join(parts) + ".  "
    txt += ("Without an integral the PD opposes the inversion error left by the wrong alpha-slope only "
            "proportionally; that error scales with qSc and with the slope's V term, so once q drifts and the "
            "airspeed changes it grows, and the ABC (continuous, eta 0.02) is far too slow to follow.")
    return txt


def discussion(summary: dict) -> str:
    """Where and why our numbers differ from the thesis (numbers filled in from this campaign)."""
    runs = summary["runs"]
    L = ["## Where we differ from the thesis, and why", ""]
    pi_n = _g(runs, "pi_nominal", "rms_tracking_error_radps")
    pd_n = _g(runs, "pd_nominal", "rms_tracking_error_radps")
    drop = _g(runs, "pi_nominal", "airspeed_drop_fts")
    itr = (_g(runs, "pi_nominal", "tail_pitch_min_rad"), _g(runs, "pi_nominal", "tail_pitch_max_rad"))
    L.append(f"* **Nominal tracking is reproduced** (PI RMS {fmt(pi_n)} rad/s, PD {fmt(pd_n)} rad/s over 20-25 s, "
             "with the flapping ripple on q).  The inverse cancels the wing-moment ripple with the tail, so the tail "
             f"input swings at 3.24 Hz over {fmt(itr[0], 2)} .. {fmt(itr[1], 2)} rad (thesis Fig 41: about -0.4 .. 0.8).  "
             f"Our airspeed drops by {fmt(drop, 2)} ft/s in the doublet (thesis: about 0.5 ft/s, 15.5 -> 15): our "
             "flight model loses speed faster when theta rises, and as V falls towards 10.9 ft/s dM/di_t = 5 qSc "
             "(3.3182 - 0.3053 V) shrinks, so the tail saturates briefly at its +-1.57 rad stop during the doublet.")
    ab = [(_g(runs, f"pi_{c}_abc", "adaptive_bias_min_radps2"), _g(runs, f"pi_{c}_abc", "adaptive_bias_max_radps2"))
          for c in ("cma_half", "cma_zero", "cma_neg_half", "cma_neg_one")]
    abmax = max((max(abs(a or 0), abs(b or 0)) for a, b in ab), default=0.0)
    _it, dM, Vt, Iyy, _e = _trim_numbers()   # with k = 1, dM/dalpha_body = dM/di_t
    am = _g(runs, "pi_nominal", "alpha_mean_pre_doublet_rad") or 0.0
    rels = []
    for c in ("cma_half", "cma_zero", "cma_neg_half", "cma_neg_one"):
        x, y = _g(runs, f"pi_{c}", "rms_tracking_error_radps"), _g(runs, f"pi_{c}_abc", "rms_tracking_error_radps")
        if x and y is not None:
            rels.append(abs(y - x) / x)
    rel = max(rels, default=0.0)
    L.append("* **Cm_alpha errors, PI: the error grows with the size of the error, but the ABC does not reduce it.**  "
             "With the continuous reading of eq 82 (du_ad/dt = eta e_m, eta = 0.02; MODEL_NOTES sec 9) the ABC output "
             f"stays within +-{abmax:.3f} rad/s^2 in every Cm_alpha case -- the thesis's Figs 46/49/52/55 reach "
             "0.7-1.2.  In our model the cycle-mean body alpha before the doublet is "
             f"{fmt(_g(runs, 'pi_nominal', 'alpha_mean_pre_doublet_rad'), 3)} rad (it swings about +-0.15 rad with the "
             "flapping), so an error in the tail's alpha-slope gives only a small mean inversion error "
             f"(|dM/dalpha| alpha (1 - s_A) / I_yy = {abs(dM):.3f} x {abs(am):.3f} x 0.5 / {Iyy:.3f} = "
             f"{abs(dM * am) * 0.5 / Iyy:.3f} rad/s^2 for s_A = 0.5 at the trim V {Vt:.2f} ft/s) "
             f"plus a zero-mean ripple; 0.02 x that x 20 s = {0.02 * abs(dM * am) * 0.5 / Iyy * 20:.4f} rad/s^2.  The PI's own integral removes the steady "
             f"part.  The ABC changes the window RMS by at most {100 * rel:.1f} %: not a reduction.")
    dz, dza = _g(runs, "pi_cma_zero", "rms_tracking_error_radps"), _g(runs, "pi_cma_zero_abc_discrete", "rms_tracking_error_radps")
    dmn, dmx = _g(runs, "pi_cma_zero_abc_discrete", "adaptive_bias_min_radps2"), _g(runs, "pi_cma_zero_abc_discrete", "adaptive_bias_max_radps2")
    if dza is not None:
        L.append(f"* *Sensitivity (not the thesis reading):* with the **discrete** update u_ad += eta e_m every 5 ms "
                 f"(200x stronger), PI + Cm_alpha = 0 improves from {fmt(dz)} to {fmt(dza)} rad/s, but the ABC output "
                 f"then spans {fmt(dmn, 2)} .. {fmt(dmx, 2)} rad/s^2, outside the thesis's figure ranges.")
    pdh = runs.get("pd_cma_half"), runs.get("pd_cma_half_abc")
    if all(pdh):
        L.append(f"* **Cm_alpha errors, PD:** at 50 % the PD without ABC "
                 f"{'departs at t = %.1f s' % pdh[0]['divergence_time_s'] if pdh[0]['diverged'] else 'survives'}"
                 f" and with the ABC {'survives' if not pdh[1]['diverged'] else 'departs'} "
                 f"(RMS {fmt(_g(runs, 'pd_cma_half', 'rms_tracking_error_radps'))} -> "
                 f"{fmt(_g(runs, 'pd_cma_half_abc', 'rms_tracking_error_radps'))}): the claim holds there.  "
                 + _pd_cma_text(runs) +
                 " The thesis's PD did not depart; its flight model (Chapter 3 is unreadable and was re-derived here) "
                 "evidently had a much weaker speed-attitude coupling.")
    a, b = runs.get("pd_tail_half"), runs.get("pd_tail_half_abc")
    if a and b:
        it, dM, Vt, Iyy, err = _trim_numbers()
        L.append(f"* **PD, 50 % tail effectiveness:** diverges without the ABC (t = {fmt(a['divergence_time_s'], 2)} s) -- "
                 f"as the thesis says, though before the doublet rather than after -- and also with it "
                 f"(t = {fmt(b['divergence_time_s'], 2)} s).  Halving the tail's i_t effect at t = 0 removes half of "
                 f"the i_t part of the trim tail moment at once: 0.5 x i_t,trim ({it:.3f} rad) x |dM/di_t| ({abs(dM):.3f} lbf ft/rad at the "
                 f"trim V = {Vt:.2f} ft/s) / I_yy ({Iyy:.3f} slug ft^2) = {err:.2f} rad/s^2 of inversion error, which the "
                 f"continuous ABC integrates at 0.02 of that per second ({0.02 * err:.3f} rad/s^2 per second).")
        d = runs.get("pd_tail_half_abc_discrete")
        if d:
            L.append(f"  With the discrete update the PD + ABC survives (RMS {fmt(d['metrics']['rms_tracking_error_radps'])} rad/s), "
                     f"u_ad reaching {fmt(d['metrics']['adaptive_bias_min_radps2'], 2)} rad/s^2 -- the thesis's claim, at an "
                     f"ABC amplitude {abs(d['metrics']['adaptive_bias_min_radps2'] or 0) / 1.6:.1f} x the -1.6 of its Fig 73 (PI).  "
                     "Neither reading of eq 82 reproduces both the claim and the figure's amplitude.")
    a, b = runs.get("pi_tail_half"), runs.get("pi_tail_half_abc")
    if a and b:
        L.append(f"* **PI, 50 % tail effectiveness:** the ABC output starts away from zero and drifts negative "
                 f"(pre-doublet mean {fmt(b['metrics']['adaptive_bias_pre_doublet_radps2'], 2)}, minimum "
                 f"{fmt(b['metrics']['adaptive_bias_min_radps2'], 2)} rad/s^2; thesis Fig 73: -0.4 -> -1.6), as the thesis "
                 f"describes.  Without the ABC the PI {'departs at t = %.1f s' % a['divergence_time_s'] if a['diverged'] else 'survives'}; "
                 f"with it the run completes (RMS {fmt(_g(runs, 'pi_tail_half', 'rms_tracking_error_radps'))} -> "
                 f"{fmt(_g(runs, 'pi_tail_half_abc', 'rms_tracking_error_radps'))} rad/s) but the larger flapping ripple "
                 "on q keeps it above our tracking threshold.")
    ol = runs.get("open_loop")
    if ol:
        L.append(f"* **Open loop (inverse only):** cannot hold trim (departs at t = {fmt(ol['divergence_time_s'], 2)} s), "
                 "as the thesis says.  Without feedback the inverse only enforces dq/dt = dq_m/dt (= 0 before the "
                 f"doublet), so q stays at the trim orbit's instantaneous pitch rate at t = 0 "
                 f"({fmt(ol['metrics'].get('q_initial_radps'), 3)} rad/s), theta ramps, the airspeed decays and the tail "
                 "loses its authority; any inversion error also integrates straight into q.")
    L.append("* Controller design choices that matter here (each documented in orni_control/core/): the inverse is "
             "evaluated at the mid-step state (ZOH-held tail; without it the PD nominal run departed at 22.8 s); the "
             "PD derivative is dq_m/dt minus the measured pitch acceleration, low-passed at 2 Hz (raw, the loop is "
             "unstable for Kd > 1; at 10 Hz the nominal PD RMS was 0.026 rad/s, at 5 Hz 0.017, at 2 Hz 0.003); the ABC "
             "adapts on e_m = (dq_m/dt + u_pid) - dq/dt.")
    return "\n".join(L)
