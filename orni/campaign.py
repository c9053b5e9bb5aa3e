"""The thesis's experiment matrix (Chapter 6, MODEL_NOTES section 8), run in parallel processes.

    from orni.campaign import run_campaign, run_sensitivity, variant_for_trim_mode
    summary = run_campaign("campaign_out", jobs=2)      # writes *.npz, *.png, report.md, campaign.json
    summary = run_campaign("out", variant=variant_for_trim_mode("frequency"))
    sens = run_sensitivity("out", jobs=2)               # every alternative of docs/model.md, one table

For each of PI and PD: nominal, the four Cm_alpha errors (x0.5, 0, -0.5, -1) and 50 % tail
effectiveness, each without and with the ABC; plus the open loop (inverse only) and extra runs
beyond the thesis.  Each run is ``orni.lanes.run_scenario`` on the embedded scenario file.

A :class:`Variant` changes the aircraft (dotted keys of ``config/slowhawk.yaml`` in its units, e.g. the
trim mode ``simulation.trim_mode`` or the actuator limits ``tail.actuator.pitch_max_rad``) and/or the controller (nested
overrides per mode) for every run of a campaign: that is how the operating point and the design
choices are compared on the whole matrix (:data:`SENSITIVITY`, ``orni campaign --sensitivity``).

The thesis's claims are judged by :func:`claims` (one row per claim, with our number, the verdict
and its margin) with the rules of :mod:`orni.verdicts` (stated once, shared with the sweep's report).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from orni import verdicts as V
from orni.executor import Progress, run_tasks
from orni.lanes import run_scenario
from orni.report import discussion, plot_run, sensitivity_markdown, write_report
from orni_sim.scenario import load_scenario
from orni.thesis_figures import thesis_figures
from orni_control.core import registry
from orni_control.core.specs import controller_mapping
from orni_sim.base.configio import deep_merge
from orni_sim.base.errors import ConfigError
from orni_sim.base.resources import config_file
from orni_sim.model.aircraft import CM_ALPHA_ERRORS, MASS_READINGS, Aircraft, load_aircraft, resolve_aircraft
from orni_sim.model.plant import Plant
from orni_sim.model.trim import TRIM_MODES

#: every shipped controller (the registry's names): each runs the cases of the matrix it has scenarios for
MODES = registry.names()
#: the thesis's controllers: its claims are about these two
THESIS_MODES = ("pi", "pd")
CASES = ("nominal", "cma_half", "cma_zero", "cma_neg_half", "cma_neg_one", "tail_half")
CMA_CASES = CASES[1:5]
EXTRA = ("open_loop", "pi_tail_half_midflight_abc", "pi_cma_zero_abc_continuous", "pd_tail_half_abc_continuous")

THRESHOLDS_TEXT = V.THRESHOLDS_TEXT

CASE_TEXT = {"nominal": "nominal", "cma_half": "Cm_alpha x 0.5", "cma_zero": "Cm_alpha = 0",
             "cma_neg_half": "Cm_alpha x -0.5", "cma_neg_one": "Cm_alpha x -1", "tail_half": "50 % tail effectiveness"}


def matrix_scenarios() -> list[str]:
    """The thesis's 24 closed-loop runs (PI/PD x 6 cases x ABC off/on), the open loop, and every other
    shipped controller (the registry) on each case it has a scenario for (``<mode>_<case>[_abc]``)."""
    out = [f"{m}_{c}{s}" for m in THESIS_MODES for c in CASES for s in ("", "_abc")] + ["open_loop"]
    for m in MODES:
        if m not in THESIS_MODES:
            out += [f"{m}_{c}{s}" for c in CASES for s in ("", "_abc") if scenario_exists(f"{m}_{c}{s}")]
    return out


def scenario_exists(name: str) -> bool:
    return config_file(f"scenarios/{name}.yaml").is_file()


def campaign_scenarios() -> list[str]:
    return matrix_scenarios() + [n for n in EXTRA if n != "open_loop"]


# ---------------------------------------------------------------------------------------------
# variants: one change of the aircraft and/or the controller applied to every run of a campaign
@dataclass(frozen=True)
class Variant:
    key: str                                   # short id, e.g. "trim=level"
    group: str = "default"                     # what is varied: "trim mode", "PD derivative", ...
    label: str = "the default"                 # for people
    aircraft: dict = field(default_factory=dict)     # aircraft YAML keys (resolve_aircraft's overrides)
    controller: dict = field(default_factory=dict)   # {"pi"|"pd"|"*": nested controller-config overrides}
    scenarios: "tuple | None" = None           # restrict the campaign to these (None = all)

    def build_aircraft(self) -> Aircraft:
        try:
            return resolve_aircraft("", self.aircraft)
        except ConfigError as exc:
            raise ConfigError(f"variant {self.key}: {exc}") from None

    def scenario(self, name: str):
        sc = load_scenario(name)
        over = self.controller.get("*", {})
        over = deep_merge(over, self.controller.get(sc.mode, {}))
        if not over:
            return sc
        return dataclasses.replace(sc, controller_overrides=deep_merge(sc.controller_overrides, over))

    def as_dict(self) -> dict:
        return {"key": self.key, "group": self.group, "label": self.label, "aircraft": dict(self.aircraft),
                "controller": self.controller, "scenarios": list(self.scenarios) if self.scenarios else None}


DEFAULT = Variant("default")


def variant_for_trim_mode(mode: "str | None") -> Variant:
    """The default with ``simulation.trim_mode`` replaced (None or the configured mode: the default)."""
    if mode is None or mode == load_aircraft().sim.trim_mode:
        return DEFAULT
    if mode not in TRIM_MODES:
        raise ConfigError(f"--trim-mode: {mode!r} is not one of {', '.join(TRIM_MODES)}")
    return Variant(f"trim={mode}", "trim mode", f"trim mode {mode}", aircraft={"simulation.trim_mode": mode})


_PD = tuple(n for n in matrix_scenarios() if n.startswith("pd_"))
_ABC = tuple(n for n in matrix_scenarios() if n.endswith("_abc"))
_PI = tuple(n for n in matrix_scenarios() if n.startswith("pi_"))
_CMA = tuple(n for n in matrix_scenarios() if "_cma_" in n or n.endswith("_nominal") or n.endswith("_nominal_abc"))
_INDI = tuple(n for n in matrix_scenarios() if n.startswith("indi_"))


def _pd(label, key, **pd):
    return Variant(f"pd={key}", "PD derivative", label, controller={"pd": {"pd": pd}}, scenarios=_PD)


def sensitivity_variants(base: Variant = DEFAULT) -> list[Variant]:
    """Every alternative docs/model.md compares against the default (the evidence tables), relative
    to ``base``'s aircraft (e.g. another trim mode)."""
    ac = base.build_aircraft()
    out = [DEFAULT]
    for m in TRIM_MODES:
        if m != ac.sim.trim_mode:
            out.append(Variant(f"trim={m}", "trim mode", f"trim mode {m}", aircraft={"simulation.trim_mode": m}))
    lim = (ac.tail.pitch_min_rad, ac.tail.pitch_max_rad)
    for lo, hi, why in ((-1.57, 1.57, "+-90 deg stop (the previous default)"),
                        (-0.8, 0.8, "+-0.8 rad (Fig 41's span, the tail's stall)"),
                        (-0.8, 1.4, "the envelope of the thesis's tail-input figures (Figs 41, 71)")):
        if (lo, hi) != lim:
            out.append(Variant(f"limits={lo:g}..{hi:g}", "tail limits", f"i_t limits {lo:g} .. {hi:g} rad: {why}",
                               aircraft={"tail.actuator.pitch_min_rad": lo, "tail.actuator.pitch_max_rad": hi}))
    for rate in (60.0, 1000.0):
        if rate != ac.tail.pitch_rate_max_radps:
            out.append(Variant(f"rate_limit={rate:g}", "tail limits", f"i_t rate limit {rate:g} rad/s",
                               aircraft={"tail.actuator.pitch_rate_max_radps": rate}))
    out.append(Variant("pi_anti_windup=" + ("off" if _cfg_bool("pi", "pi.anti_windup") else "on"), "PI anti-windup",
                       "PI integrator anti-windup " + ("off" if _cfg_bool("pi", "pi.anti_windup") else "on"),
                       controller={"pi": {"pi": {"anti_windup": not _cfg_bool("pi", "pi.anti_windup")}}},
                       scenarios=_PI))
    cur_src = _cfg("pd", "pd.derivative_source")
    cur_fc = _cfg("pd", "pd.derivative_cutoff_hz")
    for label, key, kw in (
            ("de/dt by differencing e = q_m - q, raw", "diff_raw", dict(derivative_source="difference", derivative_cutoff_hz=0.0)),
            ("de/dt by differencing, low-passed at 2 Hz", "diff_2hz", dict(derivative_source="difference", derivative_cutoff_hz=2.0)),
            ("de/dt by differencing, low-passed at 5 Hz", "diff_5hz", dict(derivative_source="difference", derivative_cutoff_hz=5.0)),
            ("de/dt by differencing, low-passed at 10 Hz", "diff_10hz", dict(derivative_source="difference", derivative_cutoff_hz=10.0)),
            ("de/dt by differencing, low-passed at 20 Hz", "diff_20hz", dict(derivative_source="difference", derivative_cutoff_hz=20.0)),
            ("dq_m/dt - measured dq/dt, raw", "meas_raw", dict(derivative_source="measured_accel", derivative_cutoff_hz=0.0)),
            ("dq_m/dt - measured dq/dt, low-passed at 2 Hz", "meas_2hz", dict(derivative_source="measured_accel", derivative_cutoff_hz=2.0)),
            ("dq_m/dt - measured dq/dt, low-passed at 5 Hz", "meas_5hz", dict(derivative_source="measured_accel", derivative_cutoff_hz=5.0)),
            ("derivative on the measurement only (-dq/dt), 2 Hz", "meas_only_2hz", dict(derivative_source="measurement", derivative_cutoff_hz=2.0)),
            ("ideal-inverse algebraic form u = Kp e / (1 + Kd)", "implicit", dict(derivative_source="implicit"))):
        if (kw["derivative_source"], kw.get("derivative_cutoff_hz", cur_fc)) != (cur_src, cur_fc):
            out.append(_pd(label, key, **kw))
    for kp, kd in ((20.0, 1.27), (40.0, 1.27), (10.0, 0.5)):
        out.append(_pd(f"retuned gains Kp {kp:g} /s, Kd {kd:g} (Table 16: 10, 1.27)", f"kp{kp:g}_kd{kd:g}",
                       kp_per_s=kp, kd=kd))
    fl = _cfg("pi", "inverse.effectiveness_floor_lbf_ft_per_rad")
    if fl != 0.05:
        out.append(Variant("floor=0.05", "tail authority guard", "inverse effectiveness floor 0.05 lbf ft/rad (previous)",
                           controller={"*": {"inverse": {"effectiveness_floor_lbf_ft_per_rad": 0.05}}}))
    upd = _cfg("pi", "adaptive_bias.update")
    other = "discrete" if upd == "continuous" else "continuous"
    out.append(Variant(f"abc_update={other}", "ABC update", f"ABC update {other} (eq 82's other reading)",
                       controller={"*": {"adaptive_bias": {"update": other}}}, scenarios=_ABC))
    em = _cfg("pi", "adaptive_bias.error_signal")
    other = "pseudo_control" if em == "desired" else "desired"
    out.append(Variant(f"e_m={other}", "ABC error signal", f"ABC modelling error e_m: {other}",
                       controller={"*": {"adaptive_bias": {"error_signal": other}}}, scenarios=_ABC))
    cur = (_cfg("indi", "indi.filter"), _cfg("indi", "indi.cutoff_hz"), _cfg("indi", "indi.notch_q"))
    for label, key, kw in (("no filter", "none", dict(filter="none")),
                           ("low-pass 1 Hz", "lp1", dict(filter="lowpass", cutoff_hz=1.0)),
                           ("low-pass 2 Hz", "lp2", dict(filter="lowpass", cutoff_hz=2.0)),
                           ("low-pass 4 Hz", "lp4", dict(filter="lowpass", cutoff_hz=4.0)),
                           ("low-pass 8 Hz", "lp8", dict(filter="lowpass", cutoff_hz=8.0)),
                           ("notch 3.24 Hz, Q 0.5", "notch_q0.5", dict(filter="notch", notch_hz=3.24, notch_q=0.5)),
                           ("notch 3.24 Hz, Q 1", "notch_q1", dict(filter="notch", notch_hz=3.24, notch_q=1.0)),
                           ("notch 3.24 Hz, Q 2", "notch_q2", dict(filter="notch", notch_hz=3.24, notch_q=2.0))):
        this = (kw["filter"], kw.get("cutoff_hz", cur[1]), kw.get("notch_q", cur[2]))
        if this != cur and _INDI:
            out.append(Variant(f"indi_filter={key}", "INDI filter", f"INDI: {label} on dq/dt and i_t",
                               controller={"indi": {"indi": kw}}, scenarios=_INDI))
    other = next(r for r in MASS_READINGS if r != ac.mass.reading)
    out.append(Variant(f"mass={other}", "mass reading", f"Table 13's masses read as {other} (docs/model.md sec 3)",
                       aircraft={"mass.reading": other}))
    other = next(r for r in CM_ALPHA_ERRORS if r != ac.tail.cm_alpha_error)
    out.append(Variant(f"cm_alpha_error={other}", "Cm_alpha error", f"the Cm_alpha error acts on {other.replace('_', ' ')}",
                       aircraft={"tail.cm_alpha_error": other}, scenarios=_CMA))
    app = ac.wing.load_application
    other = "hinge" if app == "strips" else "strips"
    out.append(Variant(f"wing_loads={other}", "wing loads", f"wing strip forces applied at the {other}",
                       aircraft={"wing.load_application": other}))
    return out


def _cfg(mode: str, key: str):
    node, _ = controller_mapping(mode)
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


def _cfg_bool(mode: str, key: str) -> bool:
    return bool(_cfg(mode, key))


# ---------------------------------------------------------------------------------------------
def _worker(args):
    name, out_dir, png, variant = args
    t0 = time.perf_counter()
    sc = variant.scenario(name)
    res = run_scenario(sc, aircraft_overrides=variant.aircraft)
    npz = res.save(Path(out_dir) / f"{name}.npz")
    png_path = None
    if png:
        note = ""
        if res.diverged:
            note = f"DIVERGED at t = {res.divergence_time_s:.2f} s ({res.divergence_reason})"
        png_path = str(plot_run(res.series, Path(out_dir) / f"{name}.png", title=f"{name}: {res.scenario['description']}",
                                note=note, bands=name))
    return {"name": name, "scenario": res.scenario, "metrics": res.metrics, "diverged": res.diverged,
            "divergence_time_s": res.divergence_time_s, "divergence_reason": res.divergence_reason,
            "sim_time_s": res.sim_time_s, "run_wall_time_s": res.wall_time_s,
            "real_time_factor": res.real_time_factor, "task_wall_time_s": time.perf_counter() - t0,
            "result_file": str(npz), "png": png_path}


def run_matrices(plan: list, jobs: int, progress: "Progress | None" = None) -> list:
    """Run every (variant, names, out_dir, png) of ``plan`` in ONE pool (``orni.executor.run_tasks``, the
    sweep's executor); returns one {name: run} per plan entry.  The trims are computed in the parent
    first, so the forked workers inherit them."""
    for variant, *_ in plan:
        Plant(variant.build_aircraft()).trim
    tasks = [(n, str(out_dir), png, variant) for variant, names, out_dir, png in plan for n in names]
    got: dict = {}
    for (name, out_dir, _png, variant), r in run_tasks(_worker, tasks, jobs):
        got[(variant.key, out_dir, name)] = r
        if progress:
            progress.step(1, r["sim_time_s"], name)
    return [{n: got[(v.key, str(o), n)] for n in names if (v.key, str(o), n) in got} for v, names, o, _p in plan]


def run_matrix(names, out_dir, jobs: int, png: bool, variant: Variant, progress: "Progress | None" = None) -> dict:
    """Run ``names`` under ``variant`` (:func:`run_matrices` with one entry)."""
    return run_matrices([(variant, list(names), out_dir, png)], jobs, progress)[0]


def operating_point(variant: Variant) -> dict:
    """The trim of a variant's aircraft (cycle means, thesis units)."""
    ac = variant.build_aircraft()
    tr = Plant(ac).trim
    cm = tr.cycle_means
    return {"trim_mode": ac.sim.trim_mode, "it_rad": tr.it_rad, "flap_freq_hz": cm.get("flap_freq_hz"),
            "airspeed_mean_fts": cm.get("airspeed_mean_fts"), "u_mean_fts": cm.get("u_mean_fts"),
            "theta_mean_rad": cm.get("theta_mean_rad"), "alpha_mean_rad": cm.get("alpha_mean_rad"),
            "climb_rate_fts": cm.get("climb_rate_fts"), "flight_path_angle_rad": cm.get("flight_path_angle_rad"),
            "load_application": ac.wing.load_application,
            "tail_limits_rad": [ac.tail.pitch_min_rad, ac.tail.pitch_max_rad]}


def other_trim_modes(variant: Variant = DEFAULT) -> list[Variant]:
    """The variants the claims-by-trim-mode table runs the matrix under: every trim mode but ``variant``'s."""
    cur = variant.build_aircraft().sim.trim_mode
    return [Variant(f"trim={m}", "trim mode", f"trim mode {m}", aircraft={**variant.aircraft, "simulation.trim_mode": m},
                    controller=variant.controller) for m in TRIM_MODES if m != cur]


def campaign_run_count(names=None, trim_sensitivity: bool = True, variant: Variant = DEFAULT) -> dict:
    """How many runs ``orni campaign`` makes: {"campaign": the scenarios, "trim_sensitivity": the matrix under
    the other trim modes, "total"} -- the progress bar's total, the summary's count and the help's."""
    n = len(list(names) if names is not None else campaign_scenarios())
    t = len(other_trim_modes(variant)) * len(matrix_scenarios()) if trim_sensitivity else 0
    return {"campaign": n, "trim_sensitivity": t, "total": n + t}


def sensitivity_plan(base: Variant = DEFAULT, variants=None) -> list:
    """(variant, its scenarios) of ``orni campaign --sensitivity``: every variant on its part of the matrix."""
    variants = [on_base(v, base) for v in (list(variants) if variants is not None else sensitivity_variants(base))]
    return [(v, list(v.scenarios or matrix_scenarios())) for v in variants]


def run_campaign(out_dir: "str | Path" = "campaign", jobs: "int | None" = None, names=None, *,
                 png: bool = True, report: bool = True, progress: bool = True,
                 variant: Variant = DEFAULT, trim_sensitivity: bool = False) -> dict:
    """Run the matrix; returns {"runs": {name: summary}, "rows", "claims", "wall_time_s", ...}.

    ``trim_sensitivity``: also run the matrix (:func:`matrix_scenarios`) under every other trim mode (no
    figures) and put the claim-by-trim-mode table in the report.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(names) if names is not None else campaign_scenarios()
    jobs = jobs or min(len(names), os.cpu_count() or 1)
    t0 = time.perf_counter()
    others = other_trim_modes(variant) if trim_sensitivity else []
    plan = [(variant, names, out, png)]
    for v in others:
        sub = out / "sensitivity" / v.key.replace("=", "_")
        sub.mkdir(parents=True, exist_ok=True)
        plan.append((v, matrix_scenarios(), sub, False))
    bar = Progress(sum(len(p[1]) for p in plan), "campaign ", enabled=progress)
    results = run_matrices(plan, jobs, bar)
    runs = results[0]
    sens_cols = []
    if others:
        sens_cols.append(_column(variant if variant.key != "default" else
                                 Variant("trim=" + variant.build_aircraft().sim.trim_mode, "trim mode",
                                         "trim mode " + variant.build_aircraft().sim.trim_mode + " (default)"), runs))
        for v, r in zip(others, results[1:]):
            sens_cols.append(_column(v, r))
    wall = time.perf_counter() - t0
    summary = {"wall_time_s": wall, "jobs": jobs, "run_count": {"campaign": len(names), "trim_sensitivity":
                                                               bar.total - len(names), "total": bar.total},
               "variant": variant.as_dict(), "thresholds_text": THRESHOLDS_TEXT,
               "operating_point": operating_point(variant),
               "runs": runs, "rows": judge(runs), "claims": claims(runs),
               "controllers": controllers_side_by_side(runs),
               "figure_comparison": figure_comparison(runs)}
    if sens_cols:
        summary["sensitivity"] = {"columns": sens_cols}
    (out / "campaign.json").write_text(json.dumps(summary, indent=1, default=str))
    if report:
        summary["report"] = str(write_report(summary, out, discussion(summary)))
    return summary


def _column(v: Variant, runs: dict) -> dict:
    """One sensitivity column: the variant, its operating point, its claims and the figure numbers."""
    return {"variant": v.as_dict(), "operating_point": operating_point(v), "claims": claims(runs),
            "figure_comparison": figure_comparison(runs),
            "runs": {n: {"metrics": r["metrics"], "diverged": r["diverged"],
                         "divergence_time_s": r["divergence_time_s"]} for n, r in runs.items()}}


def on_base(v: Variant, base: Variant) -> Variant:
    """``v`` applied on top of ``base`` (base's aircraft and controller overrides, v's win)."""
    if base.key == "default":
        return v
    ctrl = {k: deep_merge(base.controller.get(k, {}), v.controller.get(k, {}))
            for k in set(base.controller) | set(v.controller)}
    key = base.key if v.key == "default" else f"{base.key}+{v.key}"
    return dataclasses.replace(v, key=key, aircraft={**base.aircraft, **v.aircraft}, controller=ctrl)


def run_sensitivity(out_dir: "str | Path", jobs: "int | None" = None, variants=None, *,
                    progress: bool = True, base: Variant = DEFAULT) -> dict:
    """Run every variant (default + alternatives) on its part of the matrix; write sensitivity.json/.md.

    A variant that only touches PD (or the ABC) runs only those scenarios; its other claims are
    taken from the default column (they cannot change).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = jobs or (os.cpu_count() or 1)
    t0 = time.perf_counter()
    plan = []
    for v, names in sensitivity_plan(base, variants):
        sub = out / v.key.replace("=", "_").replace("/", "_")
        sub.mkdir(parents=True, exist_ok=True)
        plan.append((v, names, sub, False))
    variants = [p[0] for p in plan]
    bar = Progress(sum(len(p[1]) for p in plan), "sensitivity ", enabled=progress)
    results = run_matrices(plan, jobs, bar)
    base_runs = results[0]
    cols = []
    for v, runs in zip(variants, results):
        if v.scenarios:
            runs = {**base_runs, **runs}
        cols.append(_column(v, runs))
    res = {"wall_time_s": time.perf_counter() - t0, "jobs": jobs, "runs": bar.total, "columns": cols}
    (out / "sensitivity.json").write_text(json.dumps(res, indent=1, default=str))
    (out / "sensitivity.md").write_text(sensitivity_markdown(res), encoding="utf-8")
    return res


# ---------------------------------------------------------------------------------------------
# judging: the rules and their margins are orni.verdicts'
def _fmt(x, nd=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{nd}f}"


def _rms_txt(r, key=V.RMS_AVG):
    if r is None:
        return "-"
    if r["diverged"]:
        return f"departs at {r['divergence_time_s']:.1f} s"
    return f"{_fmt(r['metrics'].get(key))}"


def _pair_txt(a, b):
    """'cycle-avg A -> B (raw A -> B)' of a without / with ABC pair."""
    return (f"cycle-avg {_rms_txt(a)} -> {_rms_txt(b)} rad/s (raw {_rms_txt(a, V.RMS)} -> {_rms_txt(b, V.RMS)})")


def _reduce_txt(v, a, b) -> str:
    if v.note:
        return f"{v.note}; with it: cycle-avg {_rms_txt(b)} rad/s"
    return _pair_txt(a, b)


CMA_FIGS = {"pi": ("Figs 42-46", "Figs 47-49", "Figs 50-52", "Figs 53-55"),
            "pd": ("Figs 58-60", "Figs 61-63", "Figs 64-66", "Figs 67-69")}
NOMINAL_FIGS = {"pi": "Figs 40-41", "pd": "Figs 56-57"}


def claims(runs: dict) -> list[dict]:
    """One row per thesis claim: {id, claim, figures, ours (our number, text), reproduced (bool|None),
    verdict (orni.verdicts.Verdict as a dict: value, threshold, margin, marginal, note)}.

    Computed from the run data only (tests feed it synthetic runs with known outcomes).  Strict: a
    departure never counts as agreement with a figure whose run completes (orni/verdicts.py).
    """
    g = runs.get
    rows = []
    figs_axes = thesis_figures()

    def add(cid, claim, figs, ours, v: V.Verdict):
        rows.append({"id": cid, "claim": claim, "figures": figs, "ours": ours,
                     "reproduced": None if v.ok is None else bool(v.ok), "verdict": v.as_dict()})

    for mode in THESIS_MODES:
        r = g(f"{mode}_nominal")
        if r is not None:
            v = V.tracks(r)
            add(f"{mode}_nominal_tracks", f"{mode.upper()} nominal tracks the doublet", NOMINAL_FIGS[mode],
                f"cycle-avg RMS {_rms_txt(r)} rad/s", v)
            ax = figs_axes.get(f"{mode}_nominal", {}).get("ranges", {})
            fig = figs_axes.get(f"{mode}_nominal", {}).get("figures", NOMINAL_FIGS[mode]).split("-")[0].replace("Figs", "Fig")
            v = V.inside_axes(r, {k: ax[k] for k in ("u", "alpha", "theta") if k in ax})
            add(f"{mode}_nominal_pre_doublet_in_axes",
                f"{mode.upper()} nominal: the flight before the doublet lies inside {fig}'s u, alpha, theta axes",
                fig, v.note, v)
    for mode in THESIS_MODES:
        nom = g(f"{mode}_nominal")
        for case, figs in zip(CMA_CASES, CMA_FIGS[mode]):
            a, b = g(f"{mode}_{case}"), g(f"{mode}_{case}_abc")
            if a is None and b is None:
                continue
            ct = CASE_TEXT[case]
            if mode == "pd":
                # the thesis's PD flies every Cm_alpha case (Figs 58-69), with and without the ABC
                fa, fb = V.flies(a), V.flies(b)
                both = V.Verdict(None if fa.ok is None or fb.ok is None else (fa.ok and fb.ok), None, None,
                                 None if fa.margin is None or fb.margin is None else min(fa.margin, fb.margin))
                add(f"pd_{case}_flies", f"PD, {ct}: completes the run without and with the ABC", figs,
                    f"{fa.note or 'flies'} / {fb.note or 'flies'}", both)
            v = V.visible_error(a, nom)
            ours = v.note or (f"cycle-avg RMS {_rms_txt(a)} = {_fmt(v.value, 2)} x nominal {_rms_txt(nom)}")
            add(f"{mode}_{case}_visible", f"{mode.upper()}, {ct}: visible tracking error without the ABC", figs,
                ours, v)
            v = V.abc_reduces(a, b)
            add(f"{mode}_{case}_abc_reduces", f"{mode.upper()}, {ct}: the ABC reduces the tracking error", figs,
                _reduce_txt(v, a, b), v)
            v = V.abc_near_zero(b)
            add(f"{mode}_{case}_abc_starts_near_zero",
                f"{mode.upper()}, {ct}: the ABC output starts near zero before the doublet (sec 11.3.1)", figs,
                f"max |u_ad| over 10 s .. the doublet {_fmt(v.value, 3)} rad/s^2", v)
    a, b = g("pi_tail_half"), g("pi_tail_half_abc")
    if a is not None or b is not None:
        v = V.tracks(b)
        add("pi_tail_half_abc_tracks", "PI, 50 % tail effectiveness: tracks with the ABC", "Figs 72-73",
            v.note or f"cycle-avg RMS {_rms_txt(b)} rad/s", v)
        v = V.abc_reduces(a, b)
        add("pi_tail_half_abc_reduces", "PI, 50 % tail effectiveness: the ABC reduces the error", "Figs 70-73",
            _reduce_txt(v, a, b), v)
        v = V.abc_away_from_zero(b)
        add("pi_tail_half_abc_early", "PI, 50 % tail effectiveness: the ABC output starts away from zero",
            "Fig 73", f"u_ad before the doublet {_fmt(_met(b, 'adaptive_bias_pre_doublet_radps2'), 3)} rad/s^2", v)
    a, b = g("pd_tail_half"), g("pd_tail_half_abc")
    if a is not None or b is not None:
        t0 = _window_start(a or b)
        v = V.departs_after(a, t0)
        add("pd_tail_half_unstable", "PD, 50 % tail effectiveness: unstable after the doublet without the ABC",
            "sec 11.3.2", v.note, v)
        v = V.tracks(b)
        add("pd_tail_half_abc_tracks", "PD, 50 % tail effectiveness: tracks with the ABC", "Figs 74-75",
            v.note or f"cycle-avg RMS {_rms_txt(b)} rad/s", v)
        v = V.abc_away_from_zero(b)
        add("pd_tail_half_abc_early", "PD, 50 % tail effectiveness: the ABC output starts away from zero",
            "Fig 75", f"u_ad before the doublet {_fmt(_met(b, 'adaptive_bias_pre_doublet_radps2'), 3)} rad/s^2", v)
    ol = g("open_loop")
    if ol is not None:
        v = V.cannot_hold_trim(ol)
        add("open_loop_no_trim", "Open loop (inverse only): the aircraft cannot hold trim", "sec 12.3",
            v.note or f"theta drift {_fmt(v.value, 3)} rad", v)
    return rows


def _met(r, key):
    return None if r is None else r["metrics"].get(key)


def _window_start(r) -> float:
    """The doublet's start (s) of a run (its metrics), 20 s by default."""
    return float((r or {}).get("metrics", {}).get("doublet_window_start_s", 20.0))


def count(claims_: list) -> tuple:
    """(reproduced, marginal among them, total) of a claims table."""
    ok = [c for c in claims_ if c["reproduced"]]
    return len(ok), sum(1 for c in ok if c["verdict"]["marginal"]), len(claims_)


def controllers_side_by_side(runs: dict) -> list[dict]:
    """One row per case: for every controller of the campaign (the registry's modes) its runs without /
    with the ABC -- flies, tracks, the cycle-averaged RMS (rad/s) or the departure time, the tail's range."""
    rows = []
    for case in CASES:
        row = {"case": case, "text": CASE_TEXT[case], "modes": {}}
        for mode in MODES:
            cells = {}
            for suffix in ("", "_abc"):
                r = runs.get(f"{mode}_{case}{suffix}")
                if r is None:
                    continue
                f, t = V.flies(r), V.tracks(r)
                cells["abc" if suffix else "no_abc"] = {
                    "run": f"{mode}_{case}{suffix}", "flies": f.ok, "tracks": t.ok,
                    "rms_cycleavg_radps": _met(r, V.RMS_AVG), "rms_radps": _met(r, V.RMS),
                    "divergence_time_s": r["divergence_time_s"] if r["diverged"] else None,
                    "tail_pitch_range_rad": [_met(r, "tail_pitch_min_window_rad"), _met(r, "tail_pitch_max_window_rad")]}
            if cells:
                row["modes"][mode] = cells
        rows.append(row)
    return rows


def judge(runs: dict) -> list[dict]:
    """One row per (mode, case): the claims of that case (from :func:`claims`), all must hold."""
    by_case: dict = {}
    for c in claims(runs):
        cid = c["id"]
        if cid == "open_loop_no_trim":
            key = ("-", "open_loop")
        else:
            mode, rest = cid.split("_", 1)
            case = next((k for k in CASES if rest.startswith(k + "_")), None)
            if case is None:
                continue
            key = (mode, case)
        by_case.setdefault(key, []).append(c)
    rows = []
    for (mode, case), cs in by_case.items():
        verdicts = [(c["claim"].split(": ", 1)[-1], c["reproduced"]) for c in cs]
        rows.append({"mode": mode, "case": case,
                     "without": f"{mode}_{case}" if case != "open_loop" else "open_loop",
                     "with": f"{mode}_{case}_abc" if case != "open_loop" else None,
                     "claim": "; ".join(v for v, _ in verdicts), "verdicts": verdicts,
                     "reproduced": all(v for _, v in verdicts if v is not None) if verdicts else None})
    return rows


# ---------------------------------------------------------------------------------------------
# our numbers beside the thesis's figure ranges
def figure_comparison(runs: dict) -> list[dict]:
    """Per run with a thesis figure: pre-doublet theta/u/alpha, theta excursion, i_t and ABC ranges,
    each beside the figure's axis range (config/thesis_figures.yaml)."""
    figs = thesis_figures()
    rows = []
    for name, f in figs.items():
        r = runs.get(name)
        if r is None:
            continue
        m = r["metrics"]
        rows.append({"run": name, "figures": f["figures"], "diverged": r["diverged"],
                     "divergence_time_s": r["divergence_time_s"],
                     "theta_pre_rad": m.get("theta_mean_pre_doublet_rad"), "u_pre_fts": m.get("u_mean_pre_doublet_fts"),
                     "alpha_pre_rad": m.get("alpha_mean_pre_doublet_rad"),
                     "theta_excursion_rad": m.get("theta_excursion_rad"),
                     "u_range_fts": [m.get("u_min_window_fts"), m.get("u_max_window_fts")],
                     "alpha_range_rad": [m.get("alpha_min_window_rad"), m.get("alpha_max_window_rad")],
                     "it_range_rad": [m.get("tail_pitch_min_window_rad"), m.get("tail_pitch_max_window_rad")],
                     "abc_range_radps2": [m.get("adaptive_bias_min_radps2"), m.get("adaptive_bias_max_radps2")],
                     "saturated_fraction": m.get("tail_pitch_saturated_fraction"),
                     "thesis": f["ranges"]})
    return rows
