"""Read an orni recording (MCAP, rosbag2 profile) into numpy time series.  No ROS needed.

Decoding uses ``mcap`` + ``mcap_ros2`` with the schemas embedded in the file, so it reads any
recording: ours, or one made by the real ``ros2 bag record`` of the orni topics (whose
``log_time`` is wall time -- therefore every series is timed by the message's own stamp,
``header.stamp`` or ``Clock.clock``, and falls back to ``log_time`` only for unstamped types).

:func:`read_recording` returns a :class:`Recording`:

* ``rec.topics[topic]`` -- a dict of 1-D numpy arrays, one per leaf field, keys flattened with
  dots (``"position_enu_m.x"``, ``"failures.cm_alpha_scale"``), plus ``"t_s"`` (sim time, s,
  from the stamp) and ``"log_time_ns"``; strings become object arrays;
* ``rec.metadata[name]`` -- every MCAP metadata record (``orni``: scenario and parameters;
  ``rosbag2``: serialized_metadata);
* ``rec.counts[topic]`` -- messages per topic.

Every failure is a :class:`RecordingError` with one line naming the file and what is wrong; a
damaged part (a chunk whose CRC fails, a damaged summary) is a :class:`DamagedRecording` naming the
chunk, its byte offset and log-time span (the checks live in :mod:`orni.recording.mcap_file`).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from orni.recording.mcap_file import DamagedRecording, McapFile  # noqa: F401 (DamagedRecording: for callers)
from orni.recording.mcap_writer import RecordingError
from orni_sim.ros.frames import STATUS_SERIES_KEYS, state_series, status_series
from orni_sim.ros.wire import field_getter as _getter


@dataclass
class Recording:
    path: Path
    topics: dict = field(default_factory=dict)      # topic -> {field: np.ndarray}
    types: dict = field(default_factory=dict)       # topic -> "pkg/msg/Type"
    counts: dict = field(default_factory=dict)      # topic -> int
    metadata: dict = field(default_factory=dict)    # record name -> {key: str}
    profile: str = ""

    def series(self, topic: str) -> dict:
        try:
            return self.topics[topic]
        except KeyError:
            raise RecordingError(
                f"{self.path}: topic {topic} missing (recorded: {', '.join(sorted(self.topics)) or 'none'})") from None

    def vec(self, topic: str, name: str, axes: str = "xyz") -> np.ndarray:
        """Stack ``name.x``, ``name.y``, ``name.z`` (or other ``axes``) into an (N, len(axes)) array."""
        s = self.series(topic)
        return np.stack([s[f"{name}.{a}"] for a in axes], axis=1)


def _flatten_fields(msg, prefix: str = ""):
    """Yield (dotted_name, getter-path) pairs for leaves of a decoded message (cached per type)."""
    out = []
    slots = getattr(msg, "__slots__", None)
    names = list(slots) if slots else [k for k in vars(msg) if not k.startswith("_")]
    for n in names:
        v = getattr(msg, n)
        key = f"{prefix}{n}"
        if hasattr(v, "__slots__") or (hasattr(v, "__dict__") and not isinstance(v, (int, float, str, bytes))):
            out.extend(_flatten_fields(v, key + "."))
        else:
            out.append(key)
    return out


def _stamp_ns(msg) -> "int | None":
    h = getattr(msg, "header", None)
    st = getattr(h, "stamp", None) if h is not None else getattr(msg, "clock", None)
    if st is None:
        return None
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def read_recording(path: "str | Path", topics: "Iterable[str] | None" = None,
                   require: Iterable[str] = ()) -> Recording:
    """Decode ``path`` into numpy series.  ``topics``: only these (default all); ``require``: must be present."""
    want = set(topics) if topics is not None else None
    rec = Recording(path=Path(path))
    rows: dict[str, list] = {}
    getters: dict[str, list] = {}
    stamps: dict[str, list] = {}
    logs: dict[str, list] = {}
    with McapFile(path) as m:          # every check (magic, footer, summary CRC, chunk CRCs) is in there
        rec.path = m.path
        rec.profile = m.header.profile
        for ch in m.summary.channels.values():
            sch = m.summary.schemas.get(ch.schema_id)
            if want is None or ch.topic in want:
                rec.types[ch.topic] = sch.name if sch else ""
                rec.counts[ch.topic] = 0
        for schema, channel, message, decoded in m.decoded_messages(None if want is None else sorted(want)):
            t = channel.topic
            if t not in getters:
                names = _flatten_fields(decoded)
                getters[t] = [(n, _getter(n)) for n in names]
                rows[t] = []
                stamps[t] = []
                logs[t] = []
            rows[t].append([g(decoded) for _, g in getters[t]])
            s = _stamp_ns(decoded)
            stamps[t].append(message.log_time if s is None else s)
            logs[t].append(message.log_time)
            rec.counts[t] = rec.counts.get(t, 0) + 1
        rec.metadata = m.metadata()
    p = rec.path
    for t, names_get in getters.items():
        cols = list(zip(*rows[t])) if rows[t] else [[] for _ in names_get]
        d = {}
        for (n, _), col in zip(names_get, cols):
            first = col[0] if len(col) else 0.0
            if isinstance(first, bool):
                d[n] = np.asarray(col, dtype=bool)
            elif isinstance(first, int):
                d[n] = np.asarray(col, dtype=np.int64) if all(abs(c) < 2**63 for c in col) else np.asarray(col, dtype=np.uint64)
            elif isinstance(first, float):
                d[n] = np.asarray(col, dtype=np.float64)
            else:
                d[n] = np.asarray(col, dtype=object)
        st = np.asarray(stamps[t], dtype=np.int64)
        d["stamp_ns"] = st
        d["t_s"] = st.astype(np.float64) * 1e-9
        d["log_time_ns"] = np.asarray(logs[t], dtype=np.int64)
        rec.topics[t] = d
    missing = [t for t in require if rec.counts.get(t, 0) == 0]
    if missing:
        have = ", ".join(f"{t}({n})" for t, n in sorted(rec.counts.items())) or "none"
        raise RecordingError(f"{p}: required topic {missing[0]} missing or empty (recorded: {have})")
    return rec


def orni_metadata(rec: Recording) -> dict:
    """The embedded ``orni`` record, with YAML values parsed where they parse (scenario, parameters)."""
    import yaml

    out = {}
    for k, v in rec.metadata.get("orni", {}).items():
        if k.endswith("_yaml"):
            try:
                out[k[:-5]] = yaml.safe_load(v)
                continue
            except yaml.YAMLError:
                pass
        out[k] = v
    return out


def file_size(path: "str | Path") -> int:
    return os.stat(path).st_size


# --------------------------------------------------------------------------------------------
# The orni.results series dict from a recording
# --------------------------------------------------------------------------------------------
STATE_TOPIC = "/orni/state"
STATUS_TOPIC = "/orni/controller_status"


def to_series(rec: Recording) -> dict:
    """The ``orni.results`` series dict (thesis units, body FRD, world NED; keys of
    ``orni.results.SERIES_UNITS``) from a recording, one sample per State step.

    Controller values come from the ControllerStatus with the same ``step`` as the State
    (NaN where none was recorded).  When steps are missing -- a chunk lost to damage (``orni mcap
    recover``), messages a recorder dropped, a recording started late -- the series is laid on the
    whole step grid 0 .. last step: every signal NaN at a missing step, ``t_s`` interpolated, and a
    boolean ``"recorded"`` series (False where the State or, when the file has any, the
    ControllerStatus of that step is missing), which :func:`orni.metrics.compute_metrics` and
    :func:`orni.report.plot_run` use to treat the gaps as gaps.  A complete recording has no
    ``"recorded"`` key.
    """
    s = rec.series(STATE_TOPIC)
    n = len(s["t_s"])
    out = state_series(s)
    for k in STATUS_SERIES_KEYS:
        out[k] = np.full(n, np.nan)
    steps = np.asarray(s["step"], dtype=np.int64)
    have = np.ones(n, dtype=bool)
    st = rec.topics.get(STATUS_TOPIC)
    if st is not None and len(st["t_s"]):
        conv = status_series(st)
        ssteps = np.asarray(st["step"], dtype=np.int64)
        order = np.argsort(ssteps, kind="stable")
        srt = ssteps[order]
        pos = np.searchsorted(srt, steps, side="right") - 1   # last status per step wins
        ok = (pos >= 0) & (srt[np.clip(pos, 0, None)] == steps)
        idx = order[np.clip(pos, 0, None)][ok]
        for k in STATUS_SERIES_KEYS:
            out[k][ok] = conv[k][idx]
        have = ok
    return _on_step_grid(out, steps, have)


def _on_step_grid(out: dict, steps: np.ndarray, have: np.ndarray) -> dict:
    """``out`` (one sample per recorded State, step numbers ``steps``) on the grid 0 .. last step,
    with the ``"recorded"`` mask, when steps are missing or ``have`` is not all True; else ``out``."""
    n = len(steps)
    if n == 0 or np.any(np.diff(steps) <= 0) or steps[0] < 0:
        return out                           # not a step sequence: nothing to lay on a grid
    if steps[0] == 0 and steps[-1] == n - 1 and have.all():
        return out
    grid = int(steps[-1]) + 1
    t = out["t_s"]
    per_step = np.diff(t) / np.diff(steps) if n > 1 else np.zeros(0)
    dt = float(np.median(per_step)) if len(per_step) else 0.0
    full_t = np.interp(np.arange(grid), steps, t)
    lead = np.arange(int(steps[0]))
    full_t[lead] = t[0] - (steps[0] - lead) * dt
    filled = {}
    for k, v in out.items():
        a = np.full(grid, np.nan)
        a[steps] = v
        filled[k] = a
    filled["t_s"] = full_t
    recorded = np.zeros(grid, dtype=bool)
    recorded[steps] = have
    filled["recorded"] = recorded
    return filled
