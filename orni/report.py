"""Thesis-style figures and the campaign report, from plain numpy time-series dicts.

    from orni.report import plot_run
    plot_run(series, "run.png", title="PI, 50 % Cm_alpha error, ABC on")

``series`` is the dict a lane produces (``orni.lanes``) (and the MCAP reader reproduces): thesis units,
body FRD; keys ``t_s``, ``u_fts``, ``alpha_rad``, ``theta_rad``, ``q_radps``,
``q_model_radps``, ``tail_pitch_cmd_rad`` (or ``tail_pitch_rad``), ``adaptive_bias_radps2``
(optional: ``q_cmd_radps``).  The layout follows the thesis's Figs 40-75: u, alpha,
theta, q against q_model (2 x 2), then the tail input and the ABC ("ANN") output, over
10-30 s.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.dynamics import FlightDynamics

from orni.metrics import gaps_s, window_text
from orni.thesis_figures import thesis_figures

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


_BAND_KEY = {"u_fts": "u", "alpha_rad": "alpha", "theta_rad": "theta", "q_radps": "q",
             "tail_pitch_cmd_rad": "it", "adaptive_bias_radps2": "abc"}


def plot_run(series: dict, path: "str | Path", title: str = "", t_range=PLOT_WINDOW_S,
             note: str = "", dpi: int = 80, bands: "str | dict | None" = None) -> Path:
    """Write one PNG in the thesis layout; returns the path.

    ``bands``: a campaign run name (its thesis figure ranges from config/thesis_figures.yaml) or a
    ``{signal: (low, high)}`` mapping; each range is drawn as a shaded band behind the curve, so a
    reader sees where our numbers sit inside (or outside) the thesis's plot axes.  A series with
    gaps (a ``"recorded"`` mask: a recording with lost parts) has them hatched in every panel, and
    its lines break there (the samples are NaN).
    """
    plt = _mpl()
    if isinstance(bands, str):
        f = thesis_figures().get(bands)
        bands = f["ranges"] if f else None
        fig_label = f["figures"] if f else ""
    else:
        fig_label = "thesis"
    t = _get(series, "t_s")
    q = _get(series, "q_radps")
    if q is not None and np.any(np.isfinite(q)):
        t_last = float(t[np.where(np.isfinite(q))[0][-1]])
        if t_last < t_range[0] + 5.0:   # departed before (or early in) the thesis window: show 0 .. departure
            t_range = (0.0, max(1.0, float(np.ceil(t_last + 0.5))))
            note = (note + "  " if note else "") + f"(plotted 0-{t_range[1]:g} s: the run ended at {t_last:.2f} s)"
    sel = (t >= t_range[0] - 1e-9) & (t <= t_range[1] + 1e-9)
    ts = t[sel]
    gaps = [(t[0] if a is None else a, t[-1] if b is None else b) for a, b in gaps_s(series)]
    if gaps:
        spans = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in gaps[:3]) + (f" and {len(gaps) - 3} more" if len(gaps) > 3 else "")
        note = (note + "  " if note else "") + f"(hatched: no samples, lost from the recording: {spans})"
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
        band = (bands or {}).get(_BAND_KEY.get(lines[0][0], ""))
        if band:
            ax.axhspan(band[0], band[1], color="0.85", alpha=0.6, lw=0, zorder=0,
                       label=f"{fig_label} axis range")
        for i, (a, b) in enumerate(gaps):
            ax.axvspan(a, b, facecolor="#f4cccc", edgecolor="#cc0000", hatch="///", lw=0.5, alpha=0.8, zorder=0,
                       label="lost (no samples)" if i == 0 else None)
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
        if len(lines) > 1 or band or gaps:
            ax.legend(loc="upper right", fontsize=7)
    for ax in axes[2]:
        ax.set_xlabel("time (s)")
    head = title + (f"\n{note}" if note else "")
    fig.suptitle(head, fontsize=10)
    # fixed margins, not tight_layout: that draws the figure once more to measure it (0.6 of 1.2 s a figure)
    fig.subplots_adjust(left=0.08, right=0.985, bottom=0.065, top=0.955 - 0.022 * head.count("\n"),
                        hspace=0.08, wspace=0.27)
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
    ("inverse_guard_active_fraction", "tail authority low (frac)", 3),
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


def _yes(v) -> str:
    return "**yes**" if v else ("**NO**" if v is not None else "n/a")


def _rng(a, nd=2) -> str:
    if not a or a[0] is None or a[1] is None:
        return "-"
    return f"{fmt(a[0], nd)} .. {fmt(a[1], nd)}"


def op_point_text(op: dict) -> str:
    """One line describing an operating point (the trim) for people."""
    if not op:
        return ""
    return (f"trim mode `{op['trim_mode']}`: f {fmt(op.get('flap_freq_hz'), 2)} Hz, mean airspeed "
            f"{fmt(op.get('airspeed_mean_fts'), 2)} ft/s, theta {fmt(op.get('theta_mean_rad'), 3)} rad, alpha "
            f"{fmt(op.get('alpha_mean_rad'), 3)} rad, climb {fmt(op.get('climb_rate_fts'), 2)} ft/s, i_t "
            f"{fmt(op.get('it_rad'), 3)} rad; tail limits {_rng(op.get('tail_limits_rad'))} rad; wing loads at the "
            f"{op.get('load_application', 'hinge')}")


def _margin(c) -> str:
    """A claim's margin for people: '+34 %', '-5 % (marginal)', '-' when the rule has none."""
    v = c.get("verdict") or {}
    m = v.get("margin")
    if m is None:
        return "-"
    txt = f"{m:+.0%}" if abs(m) < 10 else f"{m:+.1f}x"
    return txt + (" *marginal*" if v.get("marginal") else "")


def claim_count_text(claims: list) -> str:
    """'**N of M claims reproduced** (K of them marginal).' -- the one sentence every report and doc uses."""
    ok = [c for c in claims if c["reproduced"]]
    k = sum(1 for c in ok if (c.get("verdict") or {}).get("marginal"))
    return f"**{len(ok)} of {len(claims)} claims reproduced**" + (f" ({k} of them marginal)." if k else ".")


def claims_table(claims: list) -> list:
    L = ["| thesis claim | thesis | ours | margin | reproduced? |", "|---|---|---|---|---|"]
    for c in claims:
        claim, figures, ours = (str(c[k]).replace("|", "\\|") for k in ("claim", "figures", "ours"))  # "max |u_ad|"
        L.append(f"| {claim} | {figures} | {ours} | {_margin(c)} | {_yes(c['reproduced'])} |")
    L += ["", claim_count_text(claims)]
    return L


def controllers_table(rows: list) -> list:
    """Every controller of the campaign on each case (cells: without ABC / with ABC): the cycle-averaged RMS
    of q - q_model (rad/s; *tracks* in bold) or the departure time."""
    modes = []
    for r in rows:
        for m in r["modes"]:
            if m not in modes:
                modes.append(m)
    if not modes:
        return []

    def cell(c):
        if c is None:
            return "-"
        if c["divergence_time_s"] is not None:
            return f"departs {c['divergence_time_s']:.1f} s"
        txt = fmt(c["rms_cycleavg_radps"])
        return f"**{txt}**" if c["tracks"] else txt

    L = ["| case | " + " | ".join(m.upper() for m in modes) + " |", "|---|" + "---|" * len(modes)]
    for r in rows:
        cells = []
        for m in modes:
            c = r["modes"].get(m, {})
            parts = [cell(c.get("no_abc"))] + ([cell(c.get("abc"))] if "abc" in c else [])
            cells.append(" / ".join(parts) if c else "-")
        L.append(f"| {r['text']} | " + " | ".join(cells) + " |")
    L += ["", "Cells: the cycle-averaged RMS of q - q_model over 20-25 s (rad/s), without / with the ABC where the "
          "controller ran both; **bold** = tracks (orni/verdicts.py); or the departure time."]
    return L


def sensitivity_table(columns: list) -> list:
    """Claims (rows) x variants (columns): yes / NO per cell, the count at the bottom."""
    if not columns:
        return []
    ids = [c["id"] for c in columns[0]["claims"]]
    text = {c["id"]: c["claim"] for c in columns[0]["claims"]}
    head = ["thesis claim"] + [f"{c['variant']['label']}" for c in columns]
    L = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for cid in ids:
        cells = [text[cid]]
        for col in columns:
            m = {c["id"]: c for c in col["claims"]}
            c = m.get(cid)
            cells.append("-" if c is None else ("yes" if c["reproduced"] else ("NO" if c["reproduced"] is not None else "n/a")))
        L.append("| " + " | ".join(cells) + " |")
    L.append("| **claims reproduced** | " + " | ".join(
        f"**{sum(1 for c in col['claims'] if c['reproduced'])} / {len(col['claims'])}**" for col in columns) + " |")
    return L


def figure_table(rows: list) -> list:
    """Our numbers beside the thesis's figure axis ranges (pre-doublet state, excursion, i_t, ABC)."""
    L = ["| run | thesis | theta before doublet (rad; thesis ~0) | u before (ft/s) | alpha before (rad) | "
         "theta excursion (rad; thesis 0.15) | u 10-30 s (ft/s) | i_t 10-30 s (rad) | ABC output (rad/s^2) | "
         "i_t saturated |",
         "|" + "---|" * 10]
    for r in rows:
        th = r["thesis"]
        dv = f" (departs {r['divergence_time_s']:.1f} s)" if r["diverged"] else ""
        L.append(f"| {r['run']}{dv} | {r['figures']} | {fmt(r['theta_pre_rad'], 3)} | {fmt(r['u_pre_fts'], 2)} "
                 f"[{_rng(th.get('u'), 1)}] | {fmt(r['alpha_pre_rad'], 3)} [{_rng(th.get('alpha'))}] | "
                 f"{fmt(r['theta_excursion_rad'], 3)} | {_rng(r['u_range_fts'], 1)} | "
                 f"{_rng(r['it_range_rad'])} [{_rng(th.get('it'))}] | "
                 + (f"{_rng(r['abc_range_radps2'])} [{_rng(th.get('abc'))}]" if "abc" in r["run"] else "- (ABC off)")
                 + f" | {fmt(r['saturated_fraction'], 3)} |")
    L += ["", "Square brackets: the thesis figure's axis range (config/thesis_figures.yaml); the thesis's data lie "
          "inside it.  'before' = mean over the 5 s before the doublet."]
    return L


def sensitivity_markdown(res: dict) -> str:
    """The sensitivity study (orni campaign --sensitivity) as Markdown: operating points, the claim
    table over every variant, and per group the numbers that moved."""
    cols = res["columns"]
    L = ["# Sensitivity of the thesis verdicts to the operating point and the design choices", "",
         f"{len(cols)} variants, {res['jobs']} worker processes, wall time {res['wall_time_s']:.0f} s "
         "(`orni campaign --sensitivity`).  A variant that changes only the PD, the PI or the ABC runs only "
         "those scenarios; its other claims are the default's.", "", "## Variants", ""]
    for c in cols:
        v = c["variant"]
        L.append(f"- **{v['label']}** (`{v['key']}`, {v['group']}): {op_point_text(c['operating_point'])}")
    L += ["", "## Claims under each variant", ""]
    L += sensitivity_table(cols)
    L += ["", "## Numbers per variant (doublet-window RMS of q - q_model in rad/s, or the departure time)", ""]
    names = sorted({n for c in cols for n in c["runs"]})
    head = ["run"] + [c["variant"]["key"] for c in cols]
    L += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in names:
        cells = [n]
        for c in cols:
            r = c["runs"].get(n)
            if r is None:
                cells.append("-")
            elif r["diverged"]:
                cells.append(f"dep {r['divergence_time_s']:.1f} s")
            else:
                cells.append(fmt(r["metrics"].get("rms_tracking_error_radps"), 4))
        L.append("| " + " | ".join(cells) + " |")
    return "\n".join(L) + "\n"


def _windows_text(runs: dict) -> str:
    """The doublet window(s) the runs' metrics used, in words (the thesis matrix shares one)."""
    texts = sorted({window_text(r["metrics"]) for r in runs.values() if r.get("metrics")})
    return "; ".join(texts) if texts else "doublet window (no run)"


def write_report(summary: dict, out_dir: "str | Path", discussion: "str | None" = None) -> Path:
    """Markdown report: the verdict table first (claim, our number, reproduced?), the claims under each
    trim mode, our numbers beside the thesis's figure ranges, the per-case metrics, the discussion,
    then one figure per run."""
    out = Path(out_dir)
    runs = summary["runs"]
    rows = summary["rows"]
    op = summary.get("operating_point", {})
    L = ["# Thesis campaign: our numbers beside Chapter 6", "",
         f"{len(runs)} closed-loop runs (model-in-the-loop, `orni campaign`), {summary['jobs']} worker processes, "
         f"wall time {summary['wall_time_s']:.1f} s.  Operating point: {op_point_text(op)}.  Metrics over the "
         f"{_windows_text(runs)}.  Thesis units (ft/s, rad, rad/s).", "",
         "## Verdicts at this operating point", ""]
    L += claims_table(summary.get("claims", []))
    L += ["", summary.get("thresholds_text", ""), ""]
    if summary.get("controllers"):
        L += ["## The controllers side by side", ""]
        L += controllers_table(summary["controllers"])
        L.append("")
    sens = summary.get("sensitivity")
    if sens:
        L += ["## The same claims under each trim mode", ""]
        for c in sens["columns"]:
            L.append(f"- {c['variant']['label']}: {op_point_text(c['operating_point'])}")
        L.append("")
        L += sensitivity_table(sens["columns"])
        L += ["", "The design choices (tail limits, PD derivative, ABC error signal, anti-windup, where the wing "
              "loads act) are compared the same way by `orni campaign --sensitivity`; the tables are in "
              "docs/model.md.", ""]
    if summary.get("figure_comparison"):
        L += ["## Our numbers beside the thesis's figures", ""]
        L += figure_table(summary["figure_comparison"])
        L.append("")
    L += ["## Per case (cells: without ABC / with ABC)", ""]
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
        cells.append("; ".join(f"{name}: {_yes(v)}" for name, v in row["verdicts"]))
        cells.append(_yes(row["reproduced"]))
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
    L += ["", "## Figures (thesis layout: u, alpha, theta, q vs q_model, tail input, ABC output; 10-30 s; "
          "grey band: the thesis figure's axis range)", ""]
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


def flight_path_lag_s(op: dict, aircraft=None) -> dict:
    """How fast the flight path follows theta at the trim: tau = m V / L_alpha (s), with L_alpha the
    cycle-mean lift slope of both wings (lbf/rad) and m the inertial mass of the configured reading.
    A doublet shorter than tau leaves alpha ~ theta (the flight path has not turned yet)."""
    ac = aircraft or load_aircraft()
    V, a = op["airspeed_mean_fts"], op["alpha_mean_rad"]
    wing = FlightDynamics(ac).wing
    f = op.get("flap_freq_hz") or ac.wing.flap_frequency_hz
    lift = [float(wing.cycle(V, a + d, f, n=180)["lift_lbf"].mean()) for d in (-0.01, 0.01)]
    L_alpha = (lift[1] - lift[0]) / 0.02
    return {"lift_slope_lbf_per_rad": L_alpha, "mass_slug": ac.mass.total_slug, "airspeed_fts": V,
            "tau_s": ac.mass.total_slug * V / L_alpha}


def _dep(r) -> str:
    return f"departs at {r['divergence_time_s']:.1f} s" if r["diverged"] else "flies"


def discussion(summary: dict) -> str:
    """Where and why our numbers differ from the thesis, each cause with a number from this campaign."""
    runs = summary["runs"]
    op = summary.get("operating_point") or {}
    L = ["## Where we differ from the thesis, and why", ""]
    pin = runs.get("pi_nominal")
    if op and pin:
        m = pin["metrics"]
        L.append(f"* **Operating point.** {op_point_text(op)}.  The thesis flies Table 9's 3.24 Hz at about 15.3 ft/s "
                 "with theta near 0 (Figs 40-75).  Before the doublet our PI nominal run flies u "
                 f"{fmt(m.get('u_min_pre_doublet_fts'), 2)} .. {fmt(m.get('u_max_pre_doublet_fts'), 2)} ft/s (Fig 40's axis: "
                 f"14.9 .. 15.5), theta {fmt(m.get('theta_mean_pre_doublet_rad'), 3)} rad (axis from 0), alpha "
                 f"{fmt(m.get('alpha_min_pre_doublet_rad'), 3)} .. {fmt(m.get('alpha_max_pre_doublet_rad'), 3)} rad.  The "
                 "operating point follows from the mass reading (docs/model.md sec 3).")
    if op and pin:
        lag = flight_path_lag_s(op)
        L.append(f"* **Alpha in the doublet** peaks at {fmt(pin['metrics'].get('alpha_max_window_rad'), 3)} rad (Fig 40's "
                 f"axis top: 0.05).  The flight path follows theta with a time constant m V / L_alpha = "
                 f"{lag['mass_slug']:.4f} slug x {lag['airspeed_fts']:.2f} ft/s / {lag['lift_slope_lbf_per_rad']:.2f} lbf/rad "
                 f"= {lag['tau_s']:.2f} s, longer than the 3-s doublet, so alpha rises with theta "
                 f"(theta excursion {fmt(pin['metrics'].get('theta_excursion_rad'), 3)} rad).  The airspeed drops "
                 f"{fmt(pin['metrics'].get('airspeed_drop_fts'), 2)} ft/s (thesis about 0.5).")
    ab = [(c, runs.get(f"pi_{c}_abc")) for c in ("cma_half", "cma_zero", "cma_neg_half", "cma_neg_one")]
    if all(r is not None for _, r in ab):
        L.append("* **Cm_alpha errors, PI.** The error acts about the trim alpha (sec 11.3.1): the ABC output stays near "
                 "zero until the doublet and then spans " + ", ".join(
                     f"{fmt(r['metrics'].get('adaptive_bias_min_radps2'), 2)} .. {fmt(r['metrics'].get('adaptive_bias_max_radps2'), 2)}"
                     for _, r in ab) + " rad/s^2 (x0.5, 0, -0.5, -1; the thesis's axes: 0 .. 0.7, 0 .. 0.8, -0.4 .. 0.8, "
                 "-0.4 .. 1.2).  Ours swings negative first: the doublet raises alpha, the plant then has "
                 "(1 - s_A) dM/dalpha (alpha - alpha_0) more nose-up moment than the inverse's model, and the ABC "
                 "cancels it with u_ad < 0.  The thesis's \"ANN input\" may be plotted with the other sign, or be the "
                 "network's input e_m; the extraction does not say.")
    rows = []
    for case in ("cma_half", "cma_zero", "cma_neg_half", "cma_neg_one"):
        a, b = runs.get(f"pd_{case}"), runs.get(f"pd_{case}_abc")
        if a is not None and b is not None:
            rows.append(f"{CASE_NAMES[case]}: {_dep(a)} without, {_dep(b)} with")
    if rows:
        L.append("* **Cm_alpha errors, PD:** " + "; ".join(rows) + ".  The thesis's PD completes every Cm_alpha run "
                 "(Figs 58-69 span 10-30 s).  In ours, without the ABC, a Cm_alpha error below 1 removes part of the "
                 "airframe's alpha stiffness that the inverse still counts on; the PD has no integral, so the "
                 "alpha-dependent inversion error becomes a slow pitch divergence, earlier for larger errors.  The "
                 "per-step ABC (eq 82) acts like that missing integral and every PD run with it completes.")
    a, b = runs.get("pi_tail_half"), runs.get("pi_tail_half_abc")
    if a and b:
        L.append(f"* **PI, 50 % tail effectiveness:** {_dep(a)} without and {_dep(b)} with the ABC; cycle-averaged RMS "
                 f"{fmt(_g(runs, 'pi_tail_half', 'rms_tracking_error_cycleavg_radps'))} / "
                 f"{fmt(_g(runs, 'pi_tail_half_abc', 'rms_tracking_error_cycleavg_radps'))} rad/s.  The ABC output starts "
                 f"away from zero ({fmt(_g(runs, 'pi_tail_half_abc', 'adaptive_bias_pre_doublet_radps2'), 2)} rad/s^2 before "
                 f"the doublet; range {fmt(_g(runs, 'pi_tail_half_abc', 'adaptive_bias_min_radps2'), 2)} .. "
                 f"{fmt(_g(runs, 'pi_tail_half_abc', 'adaptive_bias_max_radps2'), 2)}; Fig 73's axis: -1.6 .. -0.4).")
    a, b = runs.get("pd_tail_half"), runs.get("pd_tail_half_abc")
    if a and b:
        L.append(f"* **PD, 50 % tail effectiveness:** without the ABC it {_dep(a)} (the thesis: unstable *after* the "
                 f"doublet at 20 s), with it it {_dep(b)}.  Half the tail's i_t effect leaves a trim error "
                 "0.5 i_t,trim dM/di_t / I_yy that the PD only opposes proportionally; the ABC holds it "
                 f"(u_ad {fmt(_g(runs, 'pd_tail_half_abc', 'adaptive_bias_pre_doublet_radps2'), 2)} rad/s^2 before the "
                 "doublet; Fig 75's axis: -1.4 .. -0.4).")
    ol = runs.get("open_loop")
    if ol:
        L.append(f"* **Open loop (inverse only):** cannot hold trim ({_dep(ol)}), as the thesis says: without feedback "
                 "the inverse enforces dq/dt = dq_m/dt = 0, so the orbit's pitch rate at t = 0 "
                 f"({fmt(ol['metrics'].get('q_initial_radps'), 3)} rad/s) and every inversion error integrate straight "
                 "into theta.")
    for n, what in (("pi_cma_zero_abc_continuous", "PI, Cm_alpha = 0"), ("pd_tail_half_abc_continuous", "PD, half tail")):
        d = runs.get(n)
        if d:
            L.append(f"* *The continuous reading of eq 82* (du_ad/dt = eta e_m, a 50-s integrator), {what}, ABC on: "
                     f"{_dep(d)}; u_ad {_abc_range(runs, n)} rad/s^2.  docs/model.md sec 9 compares both readings on "
                     "the whole matrix.")
    L.append("* Design choices behind these numbers (each compared on the whole matrix in docs/model.md, and by "
             "`orni campaign --sensitivity`): the mass reading, where the Cm_alpha error acts, the ABC update, "
             "where the wing loads act, the trim mode, the tail limits, the PD derivative form, the ABC's error "
             "signal, the PI anti-windup, the inverse's authority guard.")
    return "\n".join(L)


CASE_NAMES = {"cma_half": "x0.5", "cma_zero": "x0", "cma_neg_half": "x-0.5", "cma_neg_one": "x-1"}
