"""The verdict rules: *flies*, *tracks*, *the ABC helps*, ... stated once, with their margins.

The campaign's claims table (:mod:`orni.campaign`) and the sweep's maps and report
(:mod:`orni.sweep.report`) both judge runs with these rules, so a threshold lives here and nowhere
else.  A run is the campaign's summary dict (``{"metrics": ..., "diverged": ..., "divergence_time_s":
..., "scenario": ...}``); the ``*_mask`` forms take the sweep's columns (numpy arrays, one row a run).

Every rule returns a :class:`Verdict`: whether it holds, the number it was judged on, the threshold,
and the **margin**, the signed distance from the threshold as a fraction of it (positive = holds by
that much).  A verdict within :data:`MARGINAL_FRACTION` of its threshold is *marginal*: a small
change of the model could turn it.

The rules (strict: a departure never counts as the agreement a completed run would give):

* FLIES: the run completes its duration inside the divergence envelope
  (``orni_sim.scenario.DIVERGENCE_LIMITS``); margin = 1 - the largest fraction of the envelope used
  (|alpha|, |theta|, |q| against their limits, the airspeed against its bounds).
* TRACKS: flies, and the cycle-averaged RMS of q - q_model over the doublet window (20-25 s) is below
  :data:`TRACK_FRACTION` of the doublet amplitude (0.02 rad/s for 0.1 rad/s).  The cycle average
  removes the 3.24-Hz flapping ripple, which the thesis says is present and is not a tracking failure.
* VISIBLE ERROR (a Cm_alpha case without the ABC): the run completes, as the thesis's figure does, and
  its cycle-averaged RMS is at least :data:`VISIBLE_ERROR_RATIO` x the nominal run's.
* THE ABC REDUCES THE ERROR: both runs complete and the cycle-averaged RMS is lower with the ABC by at
  least :data:`ABC_REDUCES_MARGIN` (the raw RMS is printed beside it).  A run that departs without the
  ABC, where the thesis's completes, is *not comparable* and does not count.
* THE ABC OUTPUT STARTS AWAY FROM ZERO (half tail effectiveness): mean |u_ad| over the second before
  the doublet above :data:`ABC_EARLY_RADPS2`; STARTS NEAR ZERO (a Cm_alpha error, sec 11.3.1): the
  largest |u_ad| of the plotted pre-doublet flight (10-20 s) below it.
* DEPARTS AFTER THE DOUBLET (PD, half tail effectiveness, sec 11.3.2): it departs, at or after the
  doublet's start.
* INSIDE THE AXES: the pre-doublet flight (10-20 s, ripple included) of u, alpha and theta lies inside
  a thesis figure's axis ranges; margin = the smallest distance inside, as a fraction of the axis span.
* CANNOT HOLD TRIM (open loop): departs, or the cycle-averaged theta drifts by more than
  :data:`NO_TRIM_THETA_DRIFT_RAD` before the doublet.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from orni_sim.scenario import DIVERGENCE_LIMITS

TRACK_FRACTION = 0.20            #: tracks: cycle-averaged RMS < this x the doublet amplitude
VISIBLE_ERROR_RATIO = 1.25       #: visible error: cycle-averaged RMS >= this x the nominal run's
ABC_REDUCES_MARGIN = 0.01        #: the ABC reduces / helps (hurts): lower (higher) by at least this fraction
ABC_EARLY_RADPS2 = 0.05          #: |u_ad| (rad/s^2) above which the ABC output is "away from zero"
NO_TRIM_THETA_DRIFT_RAD = 0.05   #: open loop: cycle-averaged theta drift (rad) that means "cannot hold trim"
MARGINAL_FRACTION = 0.10         #: a verdict this close to its threshold (relative) is marginal

RMS = "rms_tracking_error_radps"
RMS_AVG = "rms_tracking_error_cycleavg_radps"

THRESHOLDS_TEXT = (
    f"Rules (orni/verdicts.py): *flies* = completes the run inside the divergence envelope; *tracks* = flies and "
    f"the cycle-averaged RMS of q - q_model < {TRACK_FRACTION:.0%} of the doublet amplitude; *visible error* = "
    f"completes and the cycle-averaged RMS >= {VISIBLE_ERROR_RATIO:.2f} x nominal; *the ABC reduces* = both runs "
    f"complete and the cycle-averaged RMS is lower with the ABC by >= {ABC_REDUCES_MARGIN:.0%}; *away from 0 early* "
    f"= mean |u_ad| in the second before the doublet > {ABC_EARLY_RADPS2} rad/s^2; *starts near 0* = max |u_ad| "
    f"over 10 s .. the doublet < {ABC_EARLY_RADPS2} rad/s^2; *inside the axes* = u, alpha, theta over 10 s .. the "
    f"doublet inside the figure's axis ranges; *cannot hold trim* = departs or the cycle-averaged theta drifts > "
    f"{NO_TRIM_THETA_DRIFT_RAD} rad before the doublet.  The margin is the signed distance from the threshold as a "
    f"fraction of it; within {MARGINAL_FRACTION:.0%} a verdict is *marginal*.")


@dataclass(frozen=True)
class Verdict:
    ok: "bool | None"            # None: not judged (a run missing, or not comparable)
    value: "float | None" = None
    threshold: "float | None" = None
    margin: "float | None" = None     # signed, as a fraction of the threshold (positive: holds by that much)
    note: str = ""

    @property
    def marginal(self) -> bool:
        return self.margin is not None and math.isfinite(self.margin) and abs(self.margin) < MARGINAL_FRACTION

    def as_dict(self) -> dict:
        d = asdict(self)
        d["marginal"] = self.marginal
        return d


NOT_JUDGED = Verdict(None, note="not run")


def _met(r, key):
    v = None if r is None else r["metrics"].get(key)
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def _below(value, threshold, note="") -> Verdict:
    """holds when value < threshold; margin (threshold - value) / |threshold|."""
    if value is None:
        return Verdict(None, None, threshold, None, note or "no value")
    margin = (threshold - value) / abs(threshold)
    return Verdict(value < threshold, value, threshold, margin, note)


def _above(value, threshold, note="") -> Verdict:
    """holds when value >= threshold; margin (value - threshold) / |threshold|."""
    if value is None:
        return Verdict(None, None, threshold, None, note or "no value")
    margin = (value - threshold) / abs(threshold)
    return Verdict(value >= threshold, value, threshold, margin, note)


def amplitude(r) -> float:
    """The doublet amplitude (rad/s) of a run's scenario (0.1 when it names none)."""
    amp = abs(r.get("scenario", {}).get("pilot", {}).get("amplitude_radps", 0.1) or 0.1) if r else 0.1
    return amp or 0.1


def envelope_use(r, limits: "dict | None" = None) -> "float | None":
    """The largest fraction of the divergence envelope a run used (1 = on a limit)."""
    lim = DIVERGENCE_LIMITS if limits is None else limits
    m = r["metrics"]
    parts = []
    for key, lk in (("max_abs_alpha_rad", "abs_alpha_rad"), ("max_abs_theta_rad", "abs_theta_rad"),
                    ("max_abs_q_radps", "abs_q_radps")):
        if m.get(key) is not None:
            parts.append(m[key] / lim[lk])
    if m.get("airspeed_min_fts"):
        parts.append(lim["min_airspeed_fts"] / m["airspeed_min_fts"])
    if m.get("airspeed_max_fts") is not None:
        parts.append(m["airspeed_max_fts"] / lim["max_airspeed_fts"])
    return max(parts) if parts else None


# ---------------------------------------------------------------------------------------------
# rules on one run (the campaign's summary dicts)
def flies(r) -> Verdict:
    if r is None:
        return NOT_JUDGED
    if r["diverged"]:
        t = r.get("divergence_time_s")
        return Verdict(False, t, None, None, f"departs at {t:.1f} s" if t is not None else "departs")
    use = envelope_use(r)
    return Verdict(True, use, 1.0, None if use is None else 1.0 - use,
                   "" if use is None else f"uses {use:.0%} of the envelope")


def tracks(r) -> Verdict:
    if r is None:
        return NOT_JUDGED
    thr = TRACK_FRACTION * amplitude(r)
    if r["diverged"]:
        return Verdict(False, None, thr, None, flies(r).note)
    if not r["metrics"].get("doublet_window_complete", False):
        return Verdict(False, None, thr, None, "doublet window incomplete")
    return _below(_met(r, RMS_AVG), thr)


def visible_error(a, nom) -> Verdict:
    if a is None or nom is None:
        return NOT_JUDGED
    if a["diverged"]:
        return Verdict(False, None, VISIBLE_ERROR_RATIO, None,
                       f"{flies(a).note}, where the thesis's run completes")
    ea, en = _met(a, RMS_AVG), _met(nom, RMS_AVG)
    if ea is None or not en:
        return Verdict(None, None, VISIBLE_ERROR_RATIO, None, "no value")
    return _above(ea / en, VISIBLE_ERROR_RATIO)


def abc_reduces(a, b) -> Verdict:
    """Judged on the cycle-averaged RMS (value = with / without the ABC; holds below 1 - margin)."""
    if a is None or b is None:
        return NOT_JUDGED
    if b["diverged"]:
        return Verdict(False, None, 1.0 - ABC_REDUCES_MARGIN, None, f"with the ABC it {flies(b).note}")
    if a["diverged"]:
        return Verdict(False, None, 1.0 - ABC_REDUCES_MARGIN, None,
                       f"not comparable: without the ABC it {flies(a).note}")
    ea, eb = _met(a, RMS_AVG), _met(b, RMS_AVG)
    if ea is None or eb is None or not ea:
        return Verdict(None, None, 1.0 - ABC_REDUCES_MARGIN, None, "no value")
    return _below(eb / ea, 1.0 - ABC_REDUCES_MARGIN)


def abc_rescues(a, b) -> Verdict:
    """Departs without the ABC and completes with it (the half-tail PD, sec 11.3.2)."""
    if a is None or b is None:
        return NOT_JUDGED
    fa, fb = flies(a), flies(b)
    return Verdict(bool(a["diverged"]) and not b["diverged"], None, None, None, f"{fa.note or 'flies'} / {fb.note or 'flies'}")


def _departs_early(r) -> "Verdict | None":
    """A False verdict when ``r`` departs before its doublet (its pre-doublet flight is not the thesis's)."""
    if r["diverged"] and (r.get("divergence_time_s") or 0.0) < r["metrics"].get("doublet_window_start_s", 20.0):
        return Verdict(False, None, None, None, flies(r).note)
    return None


def abc_away_from_zero(b) -> Verdict:
    if b is None:
        return NOT_JUDGED
    early = _departs_early(b)
    if early is not None:
        return early
    pre = _met(b, "adaptive_bias_pre_doublet_radps2")
    return _above(None if pre is None else abs(pre), ABC_EARLY_RADPS2)


def abc_near_zero(b) -> Verdict:
    if b is None:
        return NOT_JUDGED
    early = _departs_early(b)
    if early is not None:
        return early
    return _below(_met(b, "adaptive_bias_max_abs_pre_doublet_radps2"), ABC_EARLY_RADPS2)


def departs_after(r, t_s: float) -> Verdict:
    """Departs at or after ``t_s`` (value = departure time; margin (t - t_s) / t_s)."""
    if r is None:
        return NOT_JUDGED
    if not r["diverged"]:
        return Verdict(False, None, t_s, None, "flies")
    t = r.get("divergence_time_s")
    v = _above(t, t_s, f"departs at {t:.1f} s" if t is not None else "departs")
    return v


def inside_axes(r, axes: dict) -> Verdict:
    """u, alpha, theta over 10 s .. the doublet inside ``axes`` ({"u": [lo, hi], "alpha": ..., "theta": ...})."""
    if r is None:
        return NOT_JUDGED
    early = _departs_early(r)
    if early is not None:
        return early
    worst, parts = None, []
    for key, unit in (("u", "fts"), ("alpha", "rad"), ("theta", "rad")):
        if key not in axes:
            continue
        lo, hi = axes[key]
        a, b = _met(r, f"{key}_min_pre_doublet_{unit}"), _met(r, f"{key}_max_pre_doublet_{unit}")
        if a is None or b is None:
            return Verdict(None, None, 0.0, None, f"no {key} range")
        inside = min(a - lo, hi - b) / (hi - lo)
        nd = 2 if key == "u" else 3
        parts.append(f"{key} {a:.{nd}f} .. {b:.{nd}f} in [{lo:g}, {hi:g}]")
        worst = inside if worst is None else min(worst, inside)
    if worst is None:
        return Verdict(None, None, 0.0, None, "no axes")
    return Verdict(worst >= 0.0, worst, 0.0, worst, "; ".join(parts))


def cannot_hold_trim(r) -> Verdict:
    if r is None:
        return NOT_JUDGED
    if r["diverged"]:
        return Verdict(True, None, NO_TRIM_THETA_DRIFT_RAD, None, flies(r).note)
    return _above(_met(r, "theta_drift_pre_doublet_rad"), NO_TRIM_THETA_DRIFT_RAD)


# ---------------------------------------------------------------------------------------------
# the same rules on a sweep's columns (numpy arrays, one row a run)
def tracks_mask(diverged: np.ndarray, rms_avg: np.ndarray, amplitude_radps: np.ndarray) -> np.ndarray:
    return (~diverged) & np.isfinite(rms_avg) & (rms_avg < TRACK_FRACTION * amplitude_radps)


def helps_mask(rms_without: np.ndarray, rms_with: np.ndarray) -> np.ndarray:
    """The ABC lowers the cycle-averaged RMS by at least ABC_REDUCES_MARGIN (both runs completed: finite)."""
    both = np.isfinite(rms_without) & np.isfinite(rms_with)
    return both & (rms_with < rms_without * (1.0 - ABC_REDUCES_MARGIN))


def hurts_mask(rms_without: np.ndarray, rms_with: np.ndarray) -> np.ndarray:
    both = np.isfinite(rms_without) & np.isfinite(rms_with)
    return both & (rms_with > rms_without * (1.0 + ABC_REDUCES_MARGIN))
