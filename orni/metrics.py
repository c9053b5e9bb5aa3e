"""Run metrics from plain numpy time-series dicts (the orni.results / MCAP-reader format).

    m = compute_metrics(series, doublet_window_s=(20.0, 23.0))   # the pilot's command window (start, end)
    m = compute_metrics(series, doublet_window_s=None)   # window inferred from q_cmd_radps
    m["doublet_window_start_s"], m["doublet_window_end_s"]         # the window the metrics use: 20, 25

``series`` needs at least ``t_s``, ``q_radps``, ``q_model_radps``, ``alpha_rad``,
``airspeed_fts`` (or ``u_fts``), ``tail_pitch_cmd_rad`` (or ``tail_pitch_rad``); uses
``adaptive_bias_radps2`` and the saturation flags when present.  Thesis units, FRD.
NaN samples (after a divergence) are ignored.  A recording with lost parts (a ``"recorded"`` mask,
see :func:`orni.recording.mcap_reader.to_series`) is never treated as continuous across a gap:
moving means and rates stay within each recorded range, windowed values use the recorded samples
only (``doublet_window_complete`` is False when a gap overlaps the window), a gap is not a
divergence, and the initial values are None when the start was lost (docs/recording.md lists each
metric's rule).

Windows
* doublet (tracking) window: from the doublet start to its end + ``settle_s`` (:data:`SETTLE_S`),
  i.e. 20-25 s for the thesis doublet (:data:`THESIS_COMMAND_WINDOW_S` + 2 s) -- the interval the thesis
  discusses ("tracking error between 20 and 25 s").  ``doublet_window_s`` is the pilot's COMMAND window
  (``Pilot.window_s()``); the window the metrics use is :func:`tracking_window` of it, returned as
  ``doublet_window_start_s`` / ``doublet_window_end_s``: every report states that one.
* the pre-doublet reference for the airspeed drop: the ``ref_s`` (1 s = 3.24 flap cycles)
  just before the doublet.

Keys carry their units.  ``rms_tracking_error_radps`` is the RMS of q - q_model over the
doublet window, flapping ripple included; ``rms_tracking_error_cycleavg_radps`` first
averages q - q_model over one flapping period (moving mean), which removes the 3.24 Hz
ripple and leaves the tracking bias the thesis's Cm_alpha discussion is about.
"""
from __future__ import annotations

import math

import numpy as np

from orni_control.core.pilot import Doublet

DEFAULT_FLAP_HZ = 3.24
#: settling time after the pilot's command ends that the doublet (tracking) window includes (s)
SETTLE_S = 2.0
#: the thesis doublet's command window (s): the pilot's Doublet defaults (start 20 s, 2 x 1.5 s)
THESIS_COMMAND_WINDOW_S = Doublet().window_s()


def tracking_window(command_window_s, settle_s: float = SETTLE_S) -> tuple:
    """(start, end) of the window the tracking metrics use: the pilot's command window + ``settle_s``
    (a command without an end -- a step, a ramp -- gives start + ``settle_s``)."""
    t0, t1 = float(command_window_s[0]), float(command_window_s[1])
    if not math.isfinite(t1):
        t1 = t0
    return t0, t1 + settle_s

#: every series :func:`compute_metrics` reads when the doublet window is given (``orni.lanes``'
#: metrics-only mode records just these; tests/test_lanes.py checks the metrics are the same)
METRIC_SERIES = ("t_s", "q_radps", "q_model_radps", "alpha_rad", "airspeed_fts", "u_fts", "tail_pitch_cmd_rad",
                 "adaptive_bias_radps2", "theta_rad", "tail_pitch_saturated", "tail_pitch_rate_limited",
                 "inverse_guard_active")


def _arr(series, *names):
    for n in names:
        if n in series:
            return np.asarray(series[n], dtype=float)
    return None


def moving_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving mean over n samples (edges shrink); NaN-safe only where x is finite."""
    if n <= 1:
        return x.copy()
    c = np.cumsum(np.concatenate([[0.0], x]))
    h = n // 2
    N = len(x)
    i = np.arange(N)
    a = np.clip(i - h, 0, N)
    b = np.clip(i - h + n, 0, N)
    return (c[b] - c[a]) / (b - a)


def _finite(x):
    return x[np.isfinite(x)]


def recorded_runs(series: dict) -> list:
    """``[(first, end)]`` index ranges of the samples a recording holds: one range, the whole series,
    unless the series has a ``"recorded"`` mask (a recording with lost parts, see
    :func:`orni.recording.mcap_reader.to_series`); the gaps are between the ranges."""
    n = len(series["t_s"])
    rec = series.get("recorded")
    if rec is None:
        return [(0, n)] if n else []
    r = np.concatenate([[False], np.asarray(rec, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(r.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def gaps_s(series: dict) -> list:
    """``[(t_before, t_after)]``: for each gap of a recording, the times of the recorded samples on
    either side (None for a gap at the start or the end)."""
    t = np.asarray(series["t_s"], dtype=float)
    runs = recorded_runs(series)
    if not runs:
        return []
    out = [(None, float(t[runs[0][0]]))] if runs[0][0] > 0 else []
    out += [(float(t[a[1] - 1]), float(t[b[0]])) for a, b in zip(runs, runs[1:])]
    if runs[-1][1] < len(t):
        out.append((float(t[runs[-1][1] - 1]), None))
    return out


def _cycle_avg_error(e: np.ndarray, ncyc: int) -> np.ndarray:
    """q - q_model averaged over one flapping period (moving mean), up to the last finite sample."""
    out = np.full_like(e, np.nan)
    valid = np.isfinite(e)
    if valid.any():
        last = np.where(valid)[0][-1] + 1
        out[:last] = moving_mean(np.where(valid[:last], e[:last], 0.0), ncyc)
    return out


def _per_run(x: np.ndarray, runs: list, sel: np.ndarray, fn) -> np.ndarray:
    """``fn`` applied to each recorded range of ``x`` (restricted to ``sel``), concatenated: moving
    means never reach across a gap."""
    out = []
    for a, b in runs:
        piece = x[a:b][sel[a:b]]
        if len(piece):
            out.append(fn(piece))
    return np.concatenate(out) if out else np.zeros(0)


def _f(x) -> "float | None":
    return None if x is None or not math.isfinite(x) else float(x)


def window_text(m: dict, settle_s: float = SETTLE_S) -> str:
    """The doublet window of metrics ``m`` in words, as every report states it (one value, the metrics')."""
    a, b = m["doublet_window_start_s"], m["doublet_window_end_s"]
    return f"doublet window {a:g}-{b:g} s (the pilot's command from {a:g} s to {b - settle_s:g} s + {settle_s:g} s settling)"


def infer_command_window(series: dict, default=THESIS_COMMAND_WINDOW_S) -> tuple:
    """(first, last) time the pilot command ``q_cmd_radps`` is non-zero; ``default`` if it never is
    (for recordings whose scenario metadata is not at hand)."""
    t = _arr(series, "t_s")
    c = _arr(series, "q_cmd_radps")
    if t is None or c is None:
        return default
    nz = np.where(np.isfinite(c) & (np.abs(c) > 0.0))[0]
    if len(nz) == 0:
        return default
    last = nz[-1] + 1 if nz[-1] + 1 < len(t) else nz[-1]
    return (float(t[nz[0]]), float(t[last]))


def compute_metrics(series: dict, doublet_window_s=THESIS_COMMAND_WINDOW_S, *, settle_s: float = SETTLE_S,
                    ref_s: float = 1.0, flap_freq_hz: float = DEFAULT_FLAP_HZ, plot_window_s=(10.0, 30.0),
                    diverged: "bool | None" = None, divergence_time_s: "float | None" = None) -> dict:
    t = _arr(series, "t_s")
    if t is None or len(t) < 2:
        raise ValueError("series: needs 't_s' with at least 2 samples")
    if doublet_window_s is None:
        doublet_window_s = infer_command_window(series)
    ok = np.isfinite(t)
    q = _arr(series, "q_radps")
    qm = _arr(series, "q_model_radps")
    alpha = _arr(series, "alpha_rad")
    V = _arr(series, "airspeed_fts", "u_fts")
    u = _arr(series, "u_fts")
    it = _arr(series, "tail_pitch_cmd_rad", "tail_pitch_rad")
    uad = _arr(series, "adaptive_bias_radps2")
    th = _arr(series, "theta_rad")
    dt = float(np.median(np.diff(t[ok])))
    t0, w_end = tracking_window(doublet_window_s, settle_s)
    m: dict = {"doublet_window_start_s": t0, "doublet_window_end_s": w_end}

    err = q - qm
    ncyc = max(1, int(round(1.0 / (flap_freq_hz * dt))))
    runs = recorded_runs(series)            # one range unless the recording lost parts
    recorded = np.zeros(len(t), dtype=bool)
    for a, b in runs:
        recorded[a:b] = True
    err_avg = np.full_like(err, np.nan)
    for a, b in runs:
        err_avg[a:b] = _cycle_avg_error(err[a:b], ncyc)
    win = (t >= t0) & (t <= w_end)
    ew = err[win]
    ewf = _finite(ew)
    complete = len(ewf) == len(ew) and len(ew) > 0
    m["rms_tracking_error_radps"] = _f(math.sqrt(float(np.mean(ewf ** 2)))) if len(ewf) else None
    m["max_abs_tracking_error_radps"] = _f(float(np.max(np.abs(ewf)))) if len(ewf) else None
    ea = _finite(err_avg[win])
    m["rms_tracking_error_cycleavg_radps"] = _f(math.sqrt(float(np.mean(ea ** 2)))) if len(ea) else None
    m["max_abs_tracking_error_cycleavg_radps"] = _f(float(np.max(np.abs(ea)))) if len(ea) else None
    m["doublet_window_complete"] = bool(complete)
    pre = (t >= t0 - 5.0) & (t < t0)
    ep = _finite(err[pre])
    m["rms_tracking_error_pre_doublet_radps"] = _f(math.sqrt(float(np.mean(ep ** 2)))) if len(ep) else None

    if th is not None:
        pre_all = (t < t0) & np.isfinite(th)
        if pre_all.sum() > 2 * ncyc:
            tha = _per_run(th, runs, pre_all, lambda x: moving_mean(x, ncyc))
            base = float(np.mean(th[pre_all][:ncyc]))
            m["theta_drift_pre_doublet_rad"] = float(np.max(np.abs(tha[ncyc:] - base)))
        else:
            m["theta_drift_pre_doublet_rad"] = None
        thf = _finite(th)
        m["theta_final_rad"] = float(thf[-1]) if len(thf) else None
    if V is not None:
        vf = _finite(V)
        m["airspeed_final_fts"] = float(vf[-1]) if len(vf) else None
    if q is not None and len(q) and not recorded[0]:      # the start was not recorded
        m["q_initial_radps"] = m["q_mean_early_radps"] = None
    elif q is not None and len(q) and math.isfinite(q[0]):
        m["q_initial_radps"] = float(q[0])
        # cycle mean over the third flap period (0.62-0.93 s at 3.24 Hz): a PD loop's steady rate error
        # (time constant (1 + Kd) / Kp = 0.23 s) has settled, a departure has not yet begun
        sel = (t >= 2.0 / flap_freq_hz) & (t < 3.0 / flap_freq_hz) & np.isfinite(q)
        m["q_mean_early_radps"] = float(np.mean(q[sel])) if sel.sum() >= ncyc - 1 else None
    pre5 = (t >= t0 - 5.0) & (t < t0)
    if alpha is not None:
        ap = _finite(alpha[pre5])
        m["alpha_mean_pre_doublet_rad"] = float(np.mean(ap)) if len(ap) else None
    if th is not None:
        tp = _finite(th[pre5])
        m["theta_mean_pre_doublet_rad"] = float(np.mean(tp)) if len(tp) else None
        tw = _finite(th[win])
        m["theta_excursion_rad"] = (float(np.max(tw)) - m["theta_mean_pre_doublet_rad"]) \
            if len(tw) and m["theta_mean_pre_doublet_rad"] is not None else None
    if u is not None:
        up = _finite(u[pre5])
        m["u_mean_pre_doublet_fts"] = float(np.mean(up)) if len(up) else None
    # ranges over the plotted part before the doublet (10 s .. doublet start): the pre-doublet flight
    # against the thesis's figure axes (orni.verdicts.inside_axes)
    pp = (t >= plot_window_s[0]) & (t < t0)
    for key, arr, unit in (("u", u, "fts"), ("alpha", alpha, "rad"), ("theta", th, "rad")):
        if arr is not None:
            a_ = _finite(arr[pp])
            m[f"{key}_min_pre_doublet_{unit}"] = float(np.min(a_)) if len(a_) else None
            m[f"{key}_max_pre_doublet_{unit}"] = float(np.max(a_)) if len(a_) else None
    # ranges over the thesis's plot window (10-30 s), for the figure comparison
    pw = (t >= plot_window_s[0]) & (t <= plot_window_s[1])
    for key, arr in (("u", u), ("alpha", alpha), ("tail_pitch", it)):
        unit = {"u": "fts", "alpha": "rad", "tail_pitch": "rad"}[key]
        if arr is not None:
            a_ = _finite(arr[pw])
            m[f"{key}_min_window_{unit}"] = float(np.min(a_)) if len(a_) else None
            m[f"{key}_max_window_{unit}"] = float(np.max(a_)) if len(a_) else None
    af = _finite(alpha)
    m["max_abs_alpha_rad"] = _f(float(np.max(np.abs(af)))) if len(af) else None
    # the whole run's extremes, against the divergence envelope (orni.verdicts.flies' margin)
    for key, arr in (("theta_rad", th), ("q_radps", q)):
        if arr is not None:
            a_ = _finite(arr)
            m[f"max_abs_{key}"] = _f(float(np.max(np.abs(a_)))) if len(a_) else None
    if V is not None:
        vf = _finite(V)
        m["airspeed_min_fts"] = _f(float(np.min(vf))) if len(vf) else None
        m["airspeed_max_fts"] = _f(float(np.max(vf))) if len(vf) else None
    if V is not None:
        ref = _finite(V[(t >= t0 - ref_s) & (t < t0)])
        after_sel = t >= t0
        after = V[after_sel]
        after_avg = _finite(_per_run(V, runs, after_sel,
                                     lambda x: moving_mean(np.where(np.isfinite(x), x, np.nan), ncyc))) \
            if len(after) else after
        if len(ref) and len(after_avg):
            m["airspeed_ref_fts"] = float(np.mean(ref))
            m["airspeed_min_after_doublet_fts"] = float(np.min(after_avg))
            m["airspeed_drop_fts"] = float(np.mean(ref) - np.min(after_avg))
        else:
            m["airspeed_ref_fts"] = m["airspeed_min_after_doublet_fts"] = m["airspeed_drop_fts"] = None
    if u is not None:
        uf = _finite(u)
        m["u_min_fts"] = _f(float(np.min(uf))) if len(uf) else None
        m["u_max_fts"] = _f(float(np.max(uf))) if len(uf) else None
    if it is not None:
        itf = _finite(it)
        m["tail_pitch_min_rad"] = _f(float(np.min(itf))) if len(itf) else None
        m["tail_pitch_max_rad"] = _f(float(np.max(itf))) if len(itf) else None
        m["tail_pitch_range_rad"] = (m["tail_pitch_max_rad"] - m["tail_pitch_min_rad"]) if len(itf) else None
        rate = _finite(np.diff(it) / dt)
        m["tail_pitch_rate_max_abs_radps"] = _f(float(np.max(np.abs(rate)))) if len(rate) else None
        m["tail_pitch_rate_rms_radps"] = _f(math.sqrt(float(np.mean(rate ** 2)))) if len(rate) else None
    for flag in ("tail_pitch_saturated", "tail_pitch_rate_limited", "inverse_guard_active"):
        a = _arr(series, flag)
        if a is not None:
            af_ = _finite(a)
            m[f"{flag}_fraction"] = float(np.mean(af_ > 0.5)) if len(af_) else None
    if uad is not None:
        uf = _finite(uad)
        m["adaptive_bias_min_radps2"] = _f(float(np.min(uf))) if len(uf) else None
        m["adaptive_bias_max_radps2"] = _f(float(np.max(uf))) if len(uf) else None
        m["adaptive_bias_final_radps2"] = _f(float(uf[-1])) if len(uf) else None
        pre_u = _finite(uad[(t >= t0 - ref_s) & (t < t0)])
        m["adaptive_bias_pre_doublet_radps2"] = _f(float(np.mean(pre_u))) if len(pre_u) else None
        pre_p = _finite(uad[pp])
        m["adaptive_bias_max_abs_pre_doublet_radps2"] = _f(float(np.max(np.abs(pre_p)))) if len(pre_p) else None
    if diverged is None:                     # a gap is not a divergence: only recorded samples count
        diverged = not bool(np.all(np.isfinite(q[recorded])))
        if diverged and divergence_time_s is None:
            bad = np.where(~np.isfinite(q) & recorded)[0]
            divergence_time_s = float(t[bad[0] - 1]) if len(bad) and bad[0] > 0 else None
    m["diverged"] = bool(diverged)
    m["divergence_time_s"] = _f(divergence_time_s) if divergence_time_s is not None else None
    return m


def format_metric(v) -> str:
    """A metric value for people: floats to 4 significant digits (JSON output keeps full precision)."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
