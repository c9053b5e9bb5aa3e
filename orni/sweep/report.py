"""Figures and ``report.md`` of a sweep, from its result table.

    from orni.sweep.report import write_report, analyse
    rep = write_report(sweep, table, "out")        # {"report": "out/report.md", "figures": [...]}

Two kinds of sweep, told apart by their parameters:

* **a map**: exactly two numeric grid parameters (and no random one).  Figures:
  ``map_stability.png`` -- for each controller (columns PI, PD) and ABC off / on (rows), the
  cycle-averaged RMS tracking error on the grid, diverged cells in grey with the stability boundary drawn;
  ``map_abc_benefit.png`` -- cycle-averaged RMS without the ABC minus with it, per controller (blue: the ABC
  helps, red: it hurts; markers where it saves or breaks a run).  ``report.md`` reads the map:
  where each controller flies (the Cm_alpha interval at each tail effectiveness), where the ABC
  helps and hurts, the controllers against each other.  The controllers (columns) come from the data.
* **a Monte Carlo**: random parameters (uniform, normal, Latin hypercube).  Figures:
  ``mc_histograms.png`` (tracking error, cycle-averaged error, airspeed drop, ABC range) and
  ``mc_scatter.png`` (the tracking error against each random parameter, departures marked); a
  failure-probability table with 95 % Wilson intervals (departure; not tracking; either).

Any other sweep gets ``report.md`` with the per-configuration table only.  The verdict thresholds
are :mod:`orni.verdicts`' (the campaign's too): *tracks* = flies and the cycle-averaged RMS of
q - q_model below 20 % of the doublet amplitude; *the ABC helps / hurts* = the cycle-averaged RMS
lower / higher with it by at least 1 %.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
import pyarrow as pa

matplotlib.use("Agg")   # files only, never a window  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import LogNorm, SymLogNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from orni import verdicts as V
from orni.sweep.spec import Sweep
from orni_control.core.registry import names as controller_names
from orni.verdicts import ABC_REDUCES_MARGIN, RMS, RMS_AVG, TRACK_FRACTION

#: axis labels for people (parameter name -> label with unit)
LABELS = {
    "cm_alpha_scale": "Cm_α scale (plant / model; 1 = no modelling error)",
    "tail_effectiveness": "tail effectiveness (1 = intact)",
    "mass_scale": "mass scale (× nominal)",
    "inertia_scale": "inertia scale (× nominal)",
    "cg_aft_ft": "cg aft of the wing hinges (ft)",
    "learning_rate": "ABC learning rate η",
    "amplitude_radps": "doublet amplitude (rad/s)",
    "initial_airspeed_fts": "initial forward speed u₀ (ft/s)",
}
def mode_text(m: str) -> str:
    """A controller's name for people: ``PI``, ``PD``, ``INDI``; a ``package.module:Class`` by its class."""
    m = str(m)
    return m.rsplit(":", 1)[-1] if ":" in m else m.upper()


def modes_of(cols: dict) -> list:
    """The controllers the table holds (its ``controller_mode`` column), the shipped ones in the registry's
    order first: the report takes its modes from the data."""
    present = list(dict.fromkeys(str(m) for m in cols["controller_mode"]))
    order = {m: i for i, m in enumerate(controller_names())}
    return sorted(present, key=lambda m: (order.get(m, len(order)), m))


def label(name: str) -> str:
    return LABELS.get(name, name.replace("_", " "))


def columns(table: pa.Table) -> dict:
    """{column: numpy array} (numbers float64 with NaN for null, flags bool, text object)."""
    out = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_boolean(col.type):
            out[name] = np.array([bool(x) if x is not None else False for x in col.to_pylist()], dtype=bool)
        elif pa.types.is_integer(col.type) or pa.types.is_floating(col.type):
            out[name] = np.array([np.nan if x is None else x for x in col.to_pylist()], dtype=np.float64)
        else:
            out[name] = np.array(col.to_pylist(), dtype=object)
    return out


def wilson(k: int, n: int, z: float = 1.959964) -> tuple:
    """The 95 % Wilson score interval of a proportion k / n."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (0.0 if k == 0 else max(0.0, c - h), 1.0 if k == n else min(1.0, c + h))


def groups(cols: dict) -> list:
    """[((mode, abc), mask)] in the order PI off, PI on, PD off, PD on, ... (those present)."""
    out = []
    for m in modes_of(cols):
        for a in (False, True):
            mask = (cols["controller_mode"] == m) & (cols["abc"] == a)
            if mask.any():
                out.append(((m, a), mask))
    return out


def gname(key) -> str:
    m, a = key
    return f"{mode_text(m)}, ABC {'on' if a else 'off'}"


def amplitude(sw: Sweep, cols: dict) -> np.ndarray:
    """The doublet amplitude of each row (rad/s): a parameter's column, else the base's."""
    n = len(cols["sample"])
    for p in sw.parameters:
        if any(t == "scenario.pilot.amplitude_radps" for _, _, t in p.paths) and p.op == "set":
            return np.abs(cols[p.name].astype(float))
    for _, _, t, v in sw.fixed:
        if t == "scenario.pilot.amplitude_radps":
            return np.full(n, abs(float(v)))
    amp = (sw.scenario_raw.get("pilot") or {}).get("amplitude_radps", 0.1)
    return np.full(n, abs(float(amp)))


def tracks(sw: Sweep, cols: dict) -> np.ndarray:
    return V.tracks_mask(cols["diverged"], cols[RMS_AVG], amplitude(sw, cols))


def map_axes(sw: Sweep) -> "tuple | None":
    num = [p for p in sw.grid_parameters if p.kind == "grid" and p.args["n"] >= 2]
    if len(num) == 2 and not sw.random_parameters:
        return num[0], num[1]
    return None


# ---------------------------------------------------------------------------------------------
def analyse(sw: Sweep, table: pa.Table) -> dict:
    """The numbers the report states (also used by the tests)."""
    cols = columns(table)
    tr = tracks(sw, cols)
    out: dict = {"samples": len(cols["sample"]), "groups": []}
    for key, mask in groups(cols):
        n = int(mask.sum())
        dv = int((cols["diverged"] & mask).sum())
        nt = int((~tr & mask).sum())
        rms = cols[RMS][mask & ~cols["diverged"]]
        out["groups"].append({"mode": key[0], "abc": key[1], "label": gname(key), "n": n, "diverged": dv,
                              "not_tracking": nt, "p_diverged": dv / n, "p_diverged_ci95": wilson(dv, n),
                              "p_not_tracking": nt / n, "p_not_tracking_ci95": wilson(nt, n),
                              "fails": nt, "p_fails": nt / n, "p_fails_ci95": wilson(nt, n),
                              "rms_median_radps": float(np.median(rms)) if len(rms) else None,
                              "rms_p95_radps": float(np.percentile(rms, 95)) if len(rms) else None})
    axes = map_axes(sw)
    if axes is not None:
        out["map"] = _analyse_map(sw, cols, axes)
    fly = ~cols["diverged"] & np.isfinite(cols[RMS])
    sens = []
    for p in sw.random_parameters:
        x = cols[p.name].astype(float)
        if fly.sum() > 10 and np.std(x[fly]) > 0:
            lo, hi = np.percentile(x[fly], [10, 90])
            sens.append({"parameter": p.name, "r": float(np.corrcoef(x[fly], cols[RMS][fly])[0, 1]),
                         "rms_low_decile_radps": float(np.median(cols[RMS][fly & (x <= lo)])),
                         "rms_high_decile_radps": float(np.median(cols[RMS][fly & (x >= hi)]))})
    out["sensitivity"] = sorted(sens, key=lambda d: -abs(d["r"]))
    return out


def _grid(cols: dict, mask: np.ndarray, px, py, key: str) -> np.ndarray:
    xs, ys = px.points(), py.points()
    Z = np.full((len(ys), len(xs)), np.nan)
    xi = np.searchsorted(xs, cols[px.name][mask])
    yi = np.searchsorted(ys, cols[py.name][mask])
    Z[yi, xi] = cols[key][mask].astype(float)
    return Z


def _intervals(xs, ok) -> str:
    """'a .. b, c .. d' of the runs of True in ok along xs ('none' / 'all')."""
    if not ok.any():
        return "none"
    if ok.all():
        return f"all ({xs[0]:.2f} .. {xs[-1]:.2f})"
    runs, start = [], None
    for i, v in enumerate(ok):
        if v and start is None:
            start = i
        if (not v or i == len(ok) - 1) and start is not None:
            end = i if v else i - 1
            runs.append(f"{xs[start]:.2f} .. {xs[end]:.2f}" if end > start else f"{xs[start]:.2f}")
            start = None
    return ", ".join(runs)


def _span(vals) -> str:
    vals = np.asarray(vals, dtype=float)
    return f"{vals.min():.2f} .. {vals.max():.2f}" if len(vals) else "-"


def _analyse_map(sw: Sweep, cols: dict, axes) -> dict:
    px, py = axes
    xs, ys = np.array(px.points()), np.array(py.points())
    res: dict = {"x": px.name, "y": py.name, "xs": xs.tolist(), "ys": ys.tolist(), "fly": {}, "abc": {}, "versus": {}}
    grids = {}
    cols = dict(cols, _tracks=tracks(sw, cols))
    tr_grid = {key: _grid(cols, mask, px, py, "_tracks") for key, mask in groups(cols)}
    for key, mask in groups(cols):
        fly = _grid(cols, mask, px, py, "diverged") == 0
        rms = _grid(cols, mask, px, py, RMS_AVG)
        grids[key] = (fly, rms)
        res["fly"][gname(key)] = {
            "flies": int(fly.sum()), "of": int(fly.size),
            "by_y": [{"y": float(y), "x_flies": _intervals(xs, fly[j]), "x_tracks": _intervals(xs, tr_grid[key][j] > 0.5)}
                     for j, y in enumerate(ys)],
            "tracks": int((tr_grid[key] > 0.5).sum())}
    modes = modes_of(cols)
    for m in modes:
        if (m, False) in grids and (m, True) in grids:
            f0, r0 = grids[(m, False)]
            f1, r1 = grids[(m, True)]
            both = f0 & f1
            d = r0 - r1
            helps = both & V.helps_mask(r0, r1)
            hurts = both & V.hurts_mask(r0, r1)
            saves = ~f0 & f1
            breaks = f0 & ~f1
            X, Y = np.meshgrid(xs, ys)
            best = np.unravel_index(np.nanargmax(np.where(both, d, -np.inf)), d.shape) if both.any() else None
            worst = np.unravel_index(np.nanargmin(np.where(both, d, np.inf)), d.shape) if both.any() else None
            res["abc"][mode_text(m)] = {
                "both_fly": int(both.sum()), "helps": int(helps.sum()), "hurts": int(hurts.sum()),
                "neutral": int((both & ~helps & ~hurts).sum()), "saves": int(saves.sum()), "breaks": int(breaks.sum()),
                "median_benefit_radps": float(np.median(d[both])) if both.any() else None,
                "median_relative_benefit": float(np.median((d / r0)[both])) if both.any() else None,
                "helps_x": _span(X[helps]), "helps_y": _span(Y[helps]),
                "hurts_x": _span(X[hurts]), "hurts_y": _span(Y[hurts]),
                "saves_x": _span(X[saves]), "saves_y": _span(Y[saves]),
                "breaks_x": _span(X[breaks]), "breaks_y": _span(Y[breaks]),
                "best": None if best is None else {"x": float(xs[best[1]]), "y": float(ys[best[0]]),
                                                   "benefit_radps": float(d[best]), "off_radps": float(r0[best]),
                                                   "on_radps": float(r1[best])},
                "worst": None if worst is None else {"x": float(xs[worst[1]]), "y": float(ys[worst[0]]),
                                                     "benefit_radps": float(d[worst]), "off_radps": float(r0[worst]),
                                                     "on_radps": float(r1[worst])},
            }
    for i, ma in enumerate(modes):
        for mb in modes[i + 1:]:
            for a in (False, True):
                if (ma, a) in grids and (mb, a) in grids:
                    fa, ra = grids[(ma, a)]
                    fb, rb = grids[(mb, a)]
                    both = fa & fb
                    res["versus"][f"{mode_text(ma)} against {mode_text(mb)}, ABC {'on' if a else 'off'}"] = {
                        "a": mode_text(ma), "b": mode_text(mb),
                        "only_a_flies": int((fa & ~fb).sum()), "only_b_flies": int((fb & ~fa).sum()),
                        "both_fly": int(both.sum()), "a_lower_rms": int((both & (ra < rb)).sum()),
                        "b_lower_rms": int((both & (rb < ra)).sum())}
    return res


# ---------------------------------------------------------------------------------------------
def plot_maps(sw: Sweep, table: pa.Table, out: Path, dpi: int = 90) -> list:
    cols = columns(table)
    px, py = map_axes(sw)
    xs, ys = np.array(px.points()), np.array(py.points())
    dx, dy = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
    extent = (xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy)
    gs = dict(groups(cols))
    modes = [m for m in modes_of(cols) if any(k[0] == m for k in gs)]
    abcs = [a for a in (False, True) if any(k[1] == a for k in gs)]
    figs = []

    # -- stability / RMS map ------------------------------------------------------------------
    fly_rms = cols[RMS_AVG][~cols["diverged"] & np.isfinite(cols[RMS_AVG])]
    vmin = max(float(np.min(fly_rms)), 1e-4) if len(fly_rms) else 1e-3
    vmax = max(float(np.max(fly_rms)), vmin * 10) if len(fly_rms) else 1.0
    norm = LogNorm(vmin=vmin, vmax=vmax)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.55")
    fig, axs = plt.subplots(len(abcs), len(modes), figsize=(5.2 * len(modes) + 1.2, 4.3 * len(abcs)),
                            squeeze=False, sharex=True, sharey=True)
    im = None
    for i, a in enumerate(abcs):
        for j, m in enumerate(modes):
            ax = axs[i, j]
            mask = gs.get((m, a))
            if mask is None:
                ax.set_visible(False)
                continue
            div = _grid(cols, mask, px, py, "diverged") > 0.5
            rms = np.ma.masked_where(div | ~np.isfinite(_grid(cols, mask, px, py, RMS_AVG)),
                                     _grid(cols, mask, px, py, RMS_AVG))
            im = ax.imshow(rms, origin="lower", extent=extent, aspect="auto", cmap=cmap, norm=norm,
                           interpolation="nearest")
            _boundary(ax, xs, ys, div, color="white", lw=1.8)
            ax.axvline(1.0, color="w", ls=":", lw=0.8)
            nf = int((~div).sum())
            ax.set_title(f"{mode_text(m)}, ABC {'on' if a else 'off'}: flies at {nf} of {div.size}", fontsize=10)
            if i == len(abcs) - 1:
                ax.set_xlabel(label(px.name))
            if j == 0:
                ax.set_ylabel(label(py.name))
    fig.subplots_adjust(left=0.08, right=0.86, bottom=0.14, top=0.9, wspace=0.08, hspace=0.22)
    cb = fig.colorbar(im, cax=fig.add_axes((0.88, 0.14, 0.018, 0.76)))
    cb.set_label("cycle-averaged RMS of q − q_model over the doublet window (rad/s, log scale)")
    handles = [Patch(color="0.55", label="diverged (left the envelope)"),
               Line2D([], [], color="white", lw=1.6, label="stability boundary"),
               Line2D([], [], color="white", ls=":", lw=0.8, label="Cm_α scale 1 (no modelling error)")]
    leg = fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=True, facecolor="0.35",
                     labelcolor="white")
    leg.get_frame().set_edgecolor("0.35")
    fig.suptitle(f"{sw.name}: where each controller flies, and how well it tracks the doublet", fontsize=12)
    p = out / "map_stability.png"
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    figs.append(str(p))

    # -- ABC benefit ------------------------------------------------------------------------
    if len(abcs) == 2:
        ds = {}
        for m in modes:
            if (m, False) in gs and (m, True) in gs:
                r0 = _grid(cols, gs[(m, False)], px, py, RMS_AVG)
                r1 = _grid(cols, gs[(m, True)], px, py, RMS_AVG)
                f0 = _grid(cols, gs[(m, False)], px, py, "diverged") < 0.5
                f1 = _grid(cols, gs[(m, True)], px, py, "diverged") < 0.5
                ds[m] = (r0 - r1, f0, f1, r0)
        if ds:
            both_vals = np.concatenate([d[f0 & f1] for d, f0, f1, _ in ds.values()])
            lim = float(np.nanmax(np.abs(both_vals))) if len(both_vals) else 1e-3
            lim = max(lim, 1e-5)
            # symmetric log: the few large benefits do not wash out the many small ones (or the harm)
            lin = min(1e-3, lim / 10)
            bn = SymLogNorm(linthresh=lin, linscale=0.6, vmin=-lim, vmax=lim, base=10)
            bcmap = plt.get_cmap("RdBu").with_extremes(bad="0.55")
            fig, axs = plt.subplots(1, len(ds), figsize=(5.2 * len(ds) + 1.2, 5.0), squeeze=False, sharey=True)
            X, Y = np.meshgrid(xs, ys)
            for j, (m, (d, f0, f1, r0)) in enumerate(ds.items()):
                ax = axs[0, j]
                im = ax.imshow(np.ma.masked_where(~(f0 & f1), d), origin="lower", extent=extent, aspect="auto",
                               cmap=bcmap, norm=bn, interpolation="nearest")
                sv, br = ~f0 & f1, f0 & ~f1
                if sv.any():
                    ax.plot(X[sv], Y[sv], "P", ms=6, mfc="#1b7837", mec="white", mew=0.6, ls="none")
                if br.any():
                    ax.plot(X[br], Y[br], "X", ms=6, mfc="#b2182b", mec="white", mew=0.6, ls="none")
                ax.axvline(1.0, color="k", ls=":", lw=0.8)
                both = f0 & f1
                helps = int((both & V.helps_mask(r0, r0 - d)).sum())
                ax.set_title(f"{mode_text(m)}: ABC benefit (cycle-avg RMS off − on)\nhelps at {helps}, saves {int(sv.sum())}, "
                             f"breaks {int(br.sum())} of {d.size} points", fontsize=10)
                ax.set_xlabel(label(px.name))
                if j == 0:
                    ax.set_ylabel(label(py.name))
            fig.subplots_adjust(left=0.08, right=0.85, bottom=0.22, top=0.84, wspace=0.08)
            cb = fig.colorbar(im, cax=fig.add_axes((0.87, 0.22, 0.018, 0.62)))
            cb.set_label(f"cycle-avg RMS without − with ABC (rad/s), symlog (linear within ±{lin:g})", fontsize=9)
            handles = [Patch(color="0.55", label="diverged with and without"),
                       Line2D([], [], marker="P", color="#1b7837", ls="none", label="ABC saves: diverges without, flies with"),
                       Line2D([], [], marker="X", color="#b2182b", ls="none", label="ABC breaks: flies without, diverges with")]
            fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8)
            fig.suptitle(f"{sw.name}: where the Adaptive Bias Corrector helps (blue) and hurts (red), by controller",
                         fontsize=12)
            p = out / "map_abc_benefit.png"
            fig.savefig(p, dpi=dpi)
            plt.close(fig)
            figs.append(str(p))
    return figs


def _boundary(ax, xs, ys, bad: np.ndarray, **kw) -> None:
    """Draw the cell edges between True and False cells of ``bad`` (rows: ys, columns: xs)."""
    xe = np.concatenate([[xs[0] - (xs[1] - xs[0]) / 2], (xs[1:] + xs[:-1]) / 2, [xs[-1] + (xs[-1] - xs[-2]) / 2]])
    ye = np.concatenate([[ys[0] - (ys[1] - ys[0]) / 2], (ys[1:] + ys[:-1]) / 2, [ys[-1] + (ys[-1] - ys[-2]) / 2]])
    segs = []
    for j in range(bad.shape[0]):
        for i in range(bad.shape[1] - 1):
            if bad[j, i] != bad[j, i + 1]:
                segs.append(((xe[i + 1], ye[j]), (xe[i + 1], ye[j + 1])))
    for j in range(bad.shape[0] - 1):
        for i in range(bad.shape[1]):
            if bad[j, i] != bad[j + 1, i]:
                segs.append(((xe[i], ye[j + 1]), (xe[i + 1], ye[j + 1])))
    if segs:
        ax.add_collection(LineCollection(segs, colors=kw.get("color", "w"), linewidths=kw.get("lw", 1.5)))


def plot_mc(sw: Sweep, table: pa.Table, out: Path, dpi: int = 90) -> list:
    cols = columns(table)
    gl = groups(cols)
    figs = []
    fly = ~cols["diverged"]
    panels = [(RMS, "RMS of q − q_model, doublet window (rad/s)"),
              (RMS_AVG, "cycle-averaged RMS of q − q_model (rad/s)"),
              ("airspeed_drop_fts", "airspeed drop after the doublet (ft/s)")]
    if "adaptive_bias_max_radps2" in cols and np.isfinite(cols["adaptive_bias_max_radps2"]).any():
        cols["_abc_range"] = cols["adaptive_bias_max_radps2"] - cols["adaptive_bias_min_radps2"]
        panels.append(("_abc_range", "ABC output range max − min (rad/s²)"))
    ncol = 2
    nrow = math.ceil(len(panels) / ncol)
    fig, axs = plt.subplots(nrow, ncol, figsize=(11, 3.6 * nrow), squeeze=False)
    for ax, (key, text) in zip(axs.ravel(), panels):
        for gkey, mask in gl:
            v = cols[key][mask & fly]
            v = v[np.isfinite(v)]
            if len(v):
                ax.hist(v, bins=40, histtype="step", lw=1.4, label=f"{gname(gkey)} (n = {len(v)})")
        if key == RMS_AVG:
            thr = TRACK_FRACTION * float(np.median(amplitude(sw, cols)))
            top = np.nanmax(cols[key][fly]) if fly.any() else thr
            if thr <= 1.3 * top:
                ax.axvline(thr, color="k", ls="--", lw=1, label=f"tracks below {thr:g} rad/s")
            else:
                ax.text(0.98, 0.95, f"all below the tracking limit\n{thr:g} rad/s ({TRACK_FRACTION:.0%} of the doublet)",
                        transform=ax.transAxes, ha="right", va="top", fontsize=8)
        ax.set_xlabel(text)
        ax.set_ylabel("samples")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    for ax in axs.ravel()[len(panels):]:
        ax.set_visible(False)
    ndiv = int(cols["diverged"].sum())
    fig.suptitle(f"{sw.name}: {len(cols['sample'])} samples, {ndiv} diverged (histograms of the runs that fly)",
                 fontsize=12)
    fig.tight_layout()
    p = out / "mc_histograms.png"
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    figs.append(str(p))

    rp = sw.random_parameters
    if rp:
        ncol = min(len(rp), 2)
        nrow = math.ceil(len(rp) / ncol)
        fig, axs = plt.subplots(nrow, ncol, figsize=(5.5 * ncol, 3.8 * nrow), squeeze=False, sharey=True)
        for ax, prm in zip(axs.ravel(), rp):
            x = cols[prm.name].astype(float)
            for gkey, mask in gl:
                sel = mask & fly & np.isfinite(cols[RMS])
                ax.plot(x[sel], cols[RMS][sel], ".", ms=3, alpha=0.6, label=gname(gkey))
            dv = cols["diverged"]
            if dv.any():
                ax.plot(x[dv], np.full(int(dv.sum()), np.nanmax(cols[RMS][fly]) if fly.any() else 1.0), "x",
                        color="C3", label="diverged (drawn at the top)")
            sel = fly & np.isfinite(cols[RMS])
            r = float(np.corrcoef(x[sel], cols[RMS][sel])[0, 1]) if sel.sum() > 2 and np.std(x[sel]) > 0 else float("nan")
            ax.set_title(f"{prm.name}: correlation with the RMS r = {r:+.2f}", fontsize=10)
            ax.set_xlabel(label(prm.name))
            ax.set_ylabel("RMS of q − q_model (rad/s)")
            ax.grid(True, lw=0.3)
        axs.ravel()[0].legend(fontsize=7)
        for ax in axs.ravel()[len(rp):]:
            ax.set_visible(False)
        fig.suptitle(f"{sw.name}: the tracking error against each sampled parameter", fontsize=12)
        fig.tight_layout()
        p = out / "mc_scatter.png"
        fig.savefig(p, dpi=dpi)
        plt.close(fig)
        figs.append(str(p))
    return figs


# ---------------------------------------------------------------------------------------------
def _pct(p) -> str:
    return f"{100 * p:.1f} %"


def _ci(ci) -> str:
    return f"{100 * ci[0]:.1f} – {100 * ci[1]:.1f} %"


def report_markdown(sw: Sweep, a: dict, figures: list, summary: "dict | None" = None) -> str:
    L = [f"# Sweep `{sw.name}`", ""]
    if sw.description:
        L += [sw.description, ""]
    L += [f"Spec `{sw.source}` (fingerprint `{sw.fingerprint}`), base scenario `{sw.base_name}`, "
          f"{a['samples']} samples" + (f", seed {sw.seed}" if sw.random_parameters else "") + ".", ""]
    L += ["| parameter | values |", "|---|---|"]
    for p in sw.parameters:
        L.append(f"| `{p.name}` | {p.describe()} |")
    for _, _, t, v in sw.fixed:
        L.append(f"| (every sample) | `{t}` = `{v}` |")
    L += ["", f"Verdicts: *flies* = the run completes without leaving the divergence envelope; *tracks* = flies "
              f"and the cycle-averaged RMS of q − q_model is below {TRACK_FRACTION:.0%} of the doublet amplitude; "
              f"the ABC *helps* / *hurts* = the cycle-averaged RMS of q − q_model is lower / higher with it by at "
              f"least {ABC_REDUCES_MARGIN:.0%} (orni/verdicts.py).", ""]
    for f in figures:
        L += [f"![{Path(f).stem}]({Path(f).name})", ""]
    if "map" in a:
        L += _map_text(a["map"])
    mc = bool(sw.random_parameters)
    L += ["## Failure probability" if mc else "## Per configuration", "",
          "| configuration | samples | departs | P(departs), 95 % CI | fails (departs or does not track) | "
          "P(fails), 95 % CI | median RMS of the runs that fly (rad/s) | 95th percentile |",
          "|---|---|---|---|---|---|---|---|"]
    for g in a["groups"]:
        L.append(f"| {g['label']} | {g['n']} | {g['diverged']} | {_pct(g['p_diverged'])} ({_ci(g['p_diverged_ci95'])}) | "
                 f"{g['fails']} | {_pct(g['p_fails'])} ({_ci(g['p_fails_ci95'])}) | "
                 f"{_f4(g['rms_median_radps'])} | {_f4(g['rms_p95_radps'])} |")
    L += ["", "Intervals: Wilson score, 95 % (with no failure in n samples the upper bound is about 3.8 / n). "
          + ("For a grid these are fractions of the grid, not probabilities." if "map" in a else "")]
    if a.get("sensitivity"):
        L += ["", "## What matters", "",
              "The tracking error against each sampled parameter (runs that fly): correlation, and the median RMS "
              "of the samples in the parameter's lowest and highest tenth.", "",
              "| parameter | r | median RMS, lowest 10 % (rad/s) | highest 10 % (rad/s) |", "|---|---|---|---|"]
        for d in a["sensitivity"]:
            L.append(f"| `{d['parameter']}` | {d['r']:+.2f} | {d['rms_low_decile_radps']:.4f} | "
                     f"{d['rms_high_decile_radps']:.4f} |")
    if summary:
        L += ["", f"Ran {summary.get('samples_run')} samples on {summary.get('executor')} ({summary.get('jobs')} jobs), "
                  f"lane engine: {summary.get('lane_engine')}."]
    return "\n".join(L) + "\n"


def _f4(x) -> str:
    return "-" if x is None else f"{x:.4f}"


def _map_text(m: dict) -> list:
    L = ["## Where each controller flies", ""]
    names = list(m["fly"])
    L += ["| " + label(m["y"]) + " | " + " | ".join(f"{n}: {label(m['x']).split(' (')[0]} where it flies" for n in names) + " |",
          "|---|" + "---|" * len(names)]
    for j, y in enumerate(m["ys"]):
        L.append(f"| {y:.3f} | " + " | ".join(m["fly"][n]["by_y"][j]["x_flies"] for n in names) + " |")
    L += ["", "Flies at: " + "; ".join(f"{n} {m['fly'][n]['flies']} of {m['fly'][n]['of']} points" for n in names) + ".", ""]
    L += ["## Where each controller tracks", "",
          f"Tracks = flies and the cycle-averaged RMS of q − q_model is below {TRACK_FRACTION:.0%} of the doublet amplitude.", "",
          "| " + label(m["y"]) + " | " + " | ".join(f"{n}: tracks at" for n in names) + " |",
          "|---|" + "---|" * len(names)]
    for j, y in enumerate(m["ys"]):
        L.append(f"| {y:.3f} | " + " | ".join(m["fly"][n]["by_y"][j]["x_tracks"] for n in names) + " |")
    L += ["", "Tracks at: " + "; ".join(f"{n} {m['fly'][n]['tracks']} of {m['fly'][n]['of']} points" for n in names) + ".", ""]
    if m["abc"]:
        L += ["## Where the ABC helps", ""]
        for mode, s in m["abc"].items():
            txt = (f"- **{mode}**: both fly at {s['both_fly']} points. The ABC lowers the RMS at {s['helps']} "
                   f"({label(m['x']).split(' (')[0]} {s['helps_x']}, {label(m['y']).split(' (')[0]} {s['helps_y']}), "
                   f"raises it at {s['hurts']}" + (f" ({s['hurts_x']}, {s['hurts_y']})" if s["hurts"] else "")
                   + f", changes it by less than {ABC_REDUCES_MARGIN:.0%} at {s['neutral']}.")
            if s["median_benefit_radps"] is not None:
                txt += (f" Median benefit {s['median_benefit_radps']:+.4f} rad/s "
                        f"({100 * s['median_relative_benefit']:+.0f} % of the RMS without it).")
            if s["best"]:
                b = s["best"]
                txt += (f" Largest at {m['x']} {b['x']:.2f}, {m['y']} {b['y']:.2f}: {b['off_radps']:.4f} → "
                        f"{b['on_radps']:.4f} rad/s.")
            if s["worst"] and s["worst"]["benefit_radps"] < 0:
                w = s["worst"]
                txt += (f" Worst at {m['x']} {w['x']:.2f}, {m['y']} {w['y']:.2f}: {w['off_radps']:.4f} → "
                        f"{w['on_radps']:.4f} rad/s.")
            txt += (f" It saves {s['saves']} run{'s' if s['saves'] != 1 else ''} that diverge{'s' if s['saves'] == 1 else ''} without it"
                    + (f" ({s['saves_x']}, {s['saves_y']})" if s["saves"] else "")
                    + f" and breaks {s['breaks']} that fl{'ies' if s['breaks'] == 1 else 'y'} without it"
                    + (f" ({s['breaks_x']}, {s['breaks_y']})" if s["breaks"] else "") + ".")
            L.append(txt)
        L.append("")
    if m["versus"]:
        L += ["## The controllers against each other", ""]
        for k, s in m["versus"].items():
            L.append(f"- {k}: only {s['a']} flies at {s['only_a_flies']} points, only {s['b']} at {s['only_b_flies']}; "
                     f"where both fly ({s['both_fly']}), {s['a']} has the lower RMS at {s['a_lower_rms']} and "
                     f"{s['b']} at {s['b_lower_rms']}.")
        L.append("")
    return L


def write_report(sw: Sweep, table: pa.Table, out: "str | Path", summary: "dict | None" = None) -> dict:
    out = Path(out)
    figures = []
    if map_axes(sw) is not None:
        figures += plot_maps(sw, table, out)
    if sw.random_parameters:
        figures += plot_mc(sw, table, out)
    a = analyse(sw, table)
    p = out / "report.md"
    p.write_text(report_markdown(sw, a, figures, summary), encoding="utf-8")
    return {"report": str(p), "figures": figures, "analysis": a}
