"""``orni report FILE.mcap [-o DIR] [--json]``: thesis-style figures and metrics from a recording.

Works on any recording of the orni topics -- ours, or one made by the real ``ros2 bag record``
(series are timed by the messages' own stamps, not by the bag's receive times).  The series
are rebuilt in the orni.results format (:func:`orni.recording.mcap_reader.to_series`), then the
controller engineer's :func:`orni.metrics.compute_metrics` and :func:`orni.report.plot_run`
make the numbers and the PNG, so a recording and a batch run are judged by the same code.

Doublet window: from the scenario embedded in the recording when there is one, else from the
recorded pilot command (first..last non-zero ``q_cmd``), else the thesis's 20-23 s.
Writes ``DIR/<stem>.png`` and ``DIR/<stem>_metrics.json`` (DIR defaults to the file's folder).

A damaged recording is refused in one line naming the chunk (exit 2; ``orni mcap recover`` saves the
intact chunks).  On a recovered file (or any recording with missing steps) the metrics are over the
recorded samples only, never across a gap (:func:`orni.metrics.compute_metrics`); ``gaps_s`` lists
the gaps, and the figure hatches them.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from orni.metrics import THESIS_COMMAND_WINDOW_S, compute_metrics, gaps_s, window_text
from orni.recording.mcap_reader import STATE_TOPIC, STATUS_TOPIC, orni_metadata, read_recording, to_series
from orni.recording.mcap_writer import RecordingError
from orni.recording.recover import recovery_info
from orni.report import plot_run
from orni_control.core.pilot import make_pilot
from orni_sim.scenario import parse_scenario
from orni_sim.ros import frames


def add_arguments(p) -> None:
    p.add_argument("file", help="recording (.mcap, or a rosbag2 directory holding one)")
    p.add_argument("-o", "--output-dir", help="directory for the PNG and the metrics JSON (default: next to FILE)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON on stdout")
    p.add_argument("--no-plot", action="store_true", help="metrics only")


def doublet_window(rec, series) -> "tuple[tuple[float, float], str]":
    """(window, where it came from)."""
    meta = orni_metadata(rec)
    scen = meta.get("scenario")
    if isinstance(scen, dict):
        try:
            sc = parse_scenario(scen, source=f"{rec.path}: embedded scenario")
            return tuple(float(x) for x in make_pilot(sc.pilot, sc.source).window_s()), "embedded scenario"
        except Exception:  # noqa: BLE001 -- maybe Scenario.to_dict() form; else the recorded command
            try:
                if isinstance(scen.get("pilot"), dict):
                    pilot = make_pilot(scen["pilot"], source=f"{rec.path}: embedded scenario")
                    return tuple(float(x) for x in pilot.window_s()), "embedded scenario"
            except Exception:  # noqa: BLE001
                pass
    t = np.asarray(series["t_s"], dtype=float)
    qc = np.asarray(series.get("q_cmd_radps", np.full(len(t), np.nan)), dtype=float)
    if "/orni/pilot_cmd" in rec.topics and not np.isfinite(qc).any():
        pc = rec.topics["/orni/pilot_cmd"]
        t, qc = pc["t_s"], frames.pitch_rate_from_flu(np.asarray(pc["pitch_rate_cmd_flu_radps"], dtype=float))
    nz = np.flatnonzero(np.isfinite(qc) & (np.abs(qc) > 0))
    if nz.size:
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
        return (float(t[nz[0]]), float(t[nz[-1]] + dt)), "recorded pilot command"
    return THESIS_COMMAND_WINDOW_S, "thesis default"


def report(path, output_dir=None, plot=True) -> dict:
    rec = read_recording(path, require=[STATE_TOPIC])
    if rec.counts.get(STATUS_TOPIC, 0) == 0:
        raise RecordingError(f"{rec.path}: required topic {STATUS_TOPIC} missing or empty "
                             f"(recorded: {', '.join(f'{t}({n})' for t, n in sorted(rec.counts.items()))})")
    series = to_series(rec)
    win, src = doublet_window(rec, series)
    try:
        metrics = compute_metrics(series, doublet_window_s=win)
    except ValueError as exc:
        raise RecordingError(f"{rec.path}: {exc}") from None
    out_dir = Path(output_dir) if output_dir else rec.path.parent
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = rec.path.stem
    rec_mask = series.get("recorded")
    summary = {"file": str(rec.path), "counts": rec.counts,
               "samples": int(len(series["t_s"]) if rec_mask is None else np.count_nonzero(rec_mask)),
               "t_end_s": float(series["t_s"][-1]),
               # the window the metrics use (orni.metrics.tracking_window of the pilot's command window)
               "doublet_window_s": [metrics["doublet_window_start_s"], metrics["doublet_window_end_s"]],
               "command_window_s": list(win), "doublet_window_from": src,
               "gaps_s": [list(g) for g in gaps_s(series)], "metrics": metrics}
    recovered = recovery_info(rec.metadata)
    if recovered:
        summary["recovered_from"] = recovered
    if plot:
        png = plot_run(series, out_dir / f"{stem}.png", title=f"{stem} (from MCAP)")
        summary["png"] = str(png)
    mpath = out_dir / f"{stem}_metrics.json"
    mpath.write_text(json.dumps(summary, indent=2, default=float) + "\n")
    summary["metrics_json"] = str(mpath)
    return summary


def run(args) -> int:
    s = report(args.file, args.output_dir, plot=not args.no_plot)
    if args.json:
        print(json.dumps(s, indent=2, default=float))
    else:
        m = s["metrics"]
        print(f"{s['file']}: {s['samples']} samples to t = {s['t_end_s']:.3f} s; {window_text(s['metrics'])}; "
              f"command from the {s['doublet_window_from']}")
        for a, b in s["gaps_s"]:
            print(f"  gap: no samples between t = {'start' if a is None else f'{a:.3f} s'} and "
                  f"{'the end' if b is None else f'{b:.3f} s'} (lost from the recording; metrics over the "
                  f"recorded samples only, docs/recording.md)", file=sys.stderr)
        for k in sorted(m):
            print(f"  {k:44s} {m[k]}")
        if "png" in s:
            print(f"  figure: {s['png']}")
        print(f"  metrics: {s['metrics_json']}")
    return 0
