"""rerun views of an orni run: thesis-style plots and a 3-D flapping ornithopter, logged in batches.

Entities (timeline ``sim_time``, a duration in s):

* ``plots/u/u``                        body forward speed u (ft/s)               -- thesis Fig "u"
* ``plots/alpha/alpha``                angle of attack alpha (rad)
* ``plots/theta/theta``                pitch attitude theta (rad)
* ``plots/q/{q,q_model,q_cmd}``        pitch rate against the reference model (rad/s, thesis FRD sign)
* ``plots/tail/{applied,commanded}``   tail setting angle i_t (rad)              -- "tail input"
* ``plots/abc/u_ad``                   adaptive-bias (ABC) output (rad/s^2)      -- "ANN input"
* ``plots/failure/{cm_alpha_scale,tail_effectiveness}``  failure state (1 = nominal)
* ``plots/lateral/{beta,tail_roll}``   sideslip and tail roll angle (rad), the lateral loop
* ``world/follow``                     translation = cg position (ENU, m)
* ``world/follow/body``                rotation = body FLU -> ENU; children ``fuselage``, ``port_wing``,
  ``starboard_wing`` (rotated about body x by the flapping angle, tip up positive) and ``tail``
  (tail roll about x, then setting angle i_t about body -y: positive i_t raises the leading edge)
* ``world/path``                       the flight path so far (ENU, m)

Everything goes through ``rr.send_columns`` (one call per entity per batch), never a per-sample
``rr.log`` loop.  The same functions serve the offline converter (a whole recording in batches)
and the live viewer node (a buffer of recent messages every ~0.1 s).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from orni.recording.mcap_reader import STATE_TOPIC, STATUS_TOPIC, read_recording
from orni_sim.base.resources import aircraft_file
from orni_sim.ros.frames import FT_TO_M as FT_M
from orni_sim.ros.frames import state_series, status_series

TIMELINE = "sim_time"
#: rows per send_columns call in the offline converter
BATCH_ROWS = 4000
#: flight-path samples per second of sim time (the path is re-logged whole each time it grows)
PATH_HZ = 10.0

_C = {
    "u": (31, 119, 180), "alpha": (255, 127, 14), "theta": (44, 160, 44), "q": (31, 119, 180),
    "q_model": (214, 39, 40), "q_cmd": (120, 120, 120), "applied": (148, 103, 189), "commanded": (140, 86, 75),
    "u_ad": (227, 119, 194), "beta": (23, 190, 207), "tail_roll": (188, 189, 34), "cm_alpha_scale": (214, 39, 40), "tail_effectiveness": (31, 119, 180),
}

PLOTS = [
    # (entity, title, [(series name, label, colour key, source key)])
    ("plots/u", "u (ft/s)", [("u", "u", "u", "u_fts")]),
    ("plots/alpha", "α (rad)", [("alpha", "α", "alpha", "alpha_rad")]),
    ("plots/theta", "θ (rad)", [("theta", "θ", "theta", "theta_rad")]),
    ("plots/q", "q vs q_model (rad/s)", [("q", "q", "q", "q_radps"), ("q_model", "q_model", "q_model", "q_model_radps"),
                                         ("q_cmd", "q_cmd", "q_cmd", "q_cmd_radps")]),
    ("plots/tail", "tail input i_t (rad)", [("applied", "i_t applied", "applied", "tail_pitch_rad"),
                                            ("commanded", "i_t commanded", "commanded", "tail_pitch_cmd_rad")]),
    ("plots/abc", "ABC output u_ad (rad/s²)", [("u_ad", "u_ad", "u_ad", "adaptive_bias_radps2")]),
    ("plots/failure", "failure state (1 = nominal)", [("cm_alpha_scale", "Cm_α scale s_A", "cm_alpha_scale", "cm_alpha_scale"),
                                                      ("tail_effectiveness", "tail effectiveness s_B",
                                                       "tail_effectiveness", "tail_effectiveness")]),
    ("plots/lateral", "lateral: β and tail roll (rad)", [("beta", "β", "beta", "beta_rad"),
                                                          ("tail_roll", "tail roll", "tail_roll", "tail_roll_rad")]),
]
STATE_KEYS = {"u_fts", "alpha_rad", "theta_rad", "q_radps", "tail_pitch_rad", "cm_alpha_scale", "tail_effectiveness",
              "beta_rad", "tail_roll_rad"}


# --------------------------------------------------------------------------------------------
# Geometry (SI, body FLU), from config/slowhawk.yaml where it is there
# --------------------------------------------------------------------------------------------
def geometry() -> dict:
    """Planform for drawing: semi-span, chords (m), hinge offset, tail size."""
    g = {"semi_span_m": 2.001 * FT_M, "chords_m": [c * FT_M for c in
                                                    (1.18, 1.14, 1.11, 1.082, 1.049, 1.01, 0.984, 0.95, 0.91, 0.88, 0.78, 0.49)],
         "hinge_y_m": 0.1 * FT_M, "tail_x_m": -0.45, "tail_chord_m": 0.656168 * FT_M, "tail_span_m": 0.4306 / 0.656168 * FT_M}
    try:
        import yaml

        cfg = yaml.safe_load(aircraft_file().read_text())
        w = cfg.get("wing", {})
        if "semi_span_ft" in w:
            g["semi_span_m"] = float(w["semi_span_ft"]) * FT_M
        if "chords_ft" in w:
            g["chords_m"] = [float(c) * FT_M for c in w["chords_ft"]]
    except Exception:  # noqa: BLE001 -- drawing falls back to the thesis numbers above
        pass
    return g


def _wing_mesh(g: dict, side: float):
    """Tapered flat wing in body FLU, hinge at the origin, extending along +y (side=+1, port) or -y."""
    chords = g["chords_m"]
    n = len(chords)
    ys = np.linspace(0.0, g["semi_span_m"], n + 1)
    c = np.concatenate([[chords[0]], chords])
    le = 0.25 * c[0] - 0.0 * ys          # straight leading edge a quarter root chord ahead of the hinge
    verts = []
    for y, ci, x0 in zip(ys, c, le):
        verts.append((x0, side * y, 0.0))
        verts.append((x0 - ci, side * y, 0.0))
    tris = []
    for i in range(n):
        a, b, cc, d = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3
        tris += [(a, b, cc), (b, d, cc)]
    return np.asarray(verts, dtype=np.float32), np.asarray(tris, dtype=np.uint32)


def _tail_mesh(g: dict):
    """Tail plate: leading edge on the pivot (origin), extending aft; a fin marks its top."""
    c, b = g["tail_chord_m"], g["tail_span_m"]
    v = [(0.0, 0.25 * b, 0.0), (0.0, -0.25 * b, 0.0), (-c, 0.5 * b, 0.0), (-c, -0.5 * b, 0.0),
         (-0.2 * c, 0.0, 0.0), (-c, 0.0, 0.0), (-c, 0.0, 0.35 * c)]
    t = [(0, 1, 2), (1, 3, 2), (4, 5, 6)]
    return np.asarray(v, dtype=np.float32), np.asarray(t, dtype=np.uint32)


def log_static(stream=None) -> None:
    """Series styles, the airframe meshes and the view coordinates (logged once, static)."""
    import rerun as rr

    kw = {"recording": stream} if stream is not None else {}
    rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, **kw)  # ENU
    for ent, _title, lines in PLOTS:
        for name, label, ck, _src in lines:
            rr.log(f"{ent}/{name}", rr.SeriesLines(colors=[_C[ck]], names=[label], widths=[1.5]), static=True, **kw)
    g = geometry()
    body = "world/follow/body"
    L = 0.55
    rr.log(f"{body}/fuselage", rr.Ellipsoids3D(half_sizes=[[L / 2, 0.045, 0.05]], centers=[[-0.05, 0.0, 0.0]],
                                               colors=[(90, 90, 100)], fill_mode="solid"), static=True, **kw)
    rr.log("world/follow/marker", rr.Points3D([[0.0, 0.0, 0.0]], radii=[1.2], colors=[(230, 120, 20)]),
           static=True, **kw)
    rr.log(f"{body}/axes", rr.Arrows3D(vectors=[[0.35, 0, 0], [0, 0.2, 0], [0, 0, 0.2]],
                                       colors=[(220, 40, 40), (40, 180, 40), (40, 80, 220)]), static=True, **kw)
    for side, name, col in ((1.0, "port_wing", (200, 60, 60)), (-1.0, "starboard_wing", (60, 160, 60))):
        v, t = _wing_mesh(g, side)
        rr.log(f"{body}/{name}", rr.Transform3D(translation=[0.0, side * g["hinge_y_m"], 0.0]), static=True, **kw)
        rr.log(f"{body}/{name}/surface", rr.Mesh3D(vertex_positions=v, triangle_indices=t, albedo_factor=col + (230,), face_rendering="DoubleSided"),
               static=True, **kw)
    rr.log(f"{body}/tail_mount", rr.Transform3D(translation=[g["tail_x_m"], 0.0, 0.0]), static=True, **kw)
    v, t = _tail_mesh(g)
    rr.log(f"{body}/tail_mount/tail/surface", rr.Mesh3D(vertex_positions=v, triangle_indices=t,
                                                        albedo_factor=(230, 160, 30, 240), face_rendering="DoubleSided"),
           static=True, **kw)


def plot_ranges(series: dict, pad: float = 0.08) -> dict:
    """Y range per plot entity from thesis-unit series (for an offline file, where the data is known)."""
    out = {}
    for ent, _title, lines in PLOTS:
        vals = [np.asarray(series[src], dtype=float) for _n, _l, _c, src in lines if src in series]
        vals = [v[np.isfinite(v)] for v in vals]
        vals = [v for v in vals if v.size]
        if not vals:
            continue
        lo = min(float(v.min()) for v in vals)
        hi = max(float(v.max()) for v in vals)
        span = hi - lo
        if span < 1e-9:
            span = max(abs(hi), 1.0) * 0.2
        out[ent] = (lo - pad * span, hi + pad * span)
    return out


def blueprint(ranges: "dict | None" = None):
    """The thesis plots (left) and two 3-D views (right): one following the aircraft, one of the path.

    ``ranges``: optional {plot entity: (y_min, y_max)}; without it the plots autoscale (live).
    """
    import rerun.blueprint as rrb

    ranges = ranges or {}
    plots = []
    for ent, title, lines in PLOTS:
        kw = {}
        if ent in ranges:
            kw["axis_y"] = rrb.ScalarAxis(range=ranges[ent], zoom_lock=False)
        plots.append(rrb.TimeSeriesView(origin=ent, name=title,
                                        plot_legend=rrb.PlotLegend(corner="LeftTop", visible=len(lines) > 1), **kw))
    follow = rrb.Spatial3DView(
        origin="world/follow", contents=["/world/follow/**", "- /world/follow/marker"],
        name="ornithopter (ENU, follows the cg)",
        eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=[-1.05, -0.45, 0.5],
                                       look_target=[0.0, -0.12, 0.0], eye_up=[0, 0, 1]),
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.25), background=(245, 245, 248))
    path = rrb.Spatial3DView(origin="world", contents=["/world/path/**", "/world/follow/marker"],
                             name="flight path (ENU, m)", background=(245, 245, 248),
                             line_grid=rrb.LineGrid3D(visible=True, spacing=10.0))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Grid(*plots, grid_columns=2),
            rrb.Vertical(path, follow, row_shares=[2, 3]),
            column_shares=[3, 2]),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="following"),
        rrb.SelectionPanel(state="collapsed"), rrb.BlueprintPanel(state="collapsed"),
        collapse_panels=True)


# --------------------------------------------------------------------------------------------
# Batch logging
# --------------------------------------------------------------------------------------------
def _quat_x(a):
    """Quaternions (x, y, z, w) for rotations by angles a (rad) about +x."""
    a = np.asarray(a, dtype=np.float64)
    return np.stack([np.sin(a / 2), np.zeros_like(a), np.zeros_like(a), np.cos(a / 2)], axis=1)


def _qmul(a, b):
    """Hamilton product of (x, y, z, w) quaternion arrays."""
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=1)


def _send_scalars(ent, t, y, stream, rows=BATCH_ROWS):
    import rerun as rr

    kw = {"recording": stream} if stream is not None else {}
    for i in range(0, len(t), rows):
        rr.send_columns(ent, indexes=[rr.TimeColumn(TIMELINE, duration=t[i:i + rows])],
                        columns=rr.Scalars.columns(scalars=np.asarray(y[i:i + rows], dtype=np.float64)), **kw)


def send_state(s: dict, stream=None, rows: int = BATCH_ROWS, pose_mask=None) -> int:
    """Log a batch of State samples (a dict of flattened State fields, as mcap_reader gives); returns rows.

    Every sample goes to the plots.  ``pose_mask`` (bool array, one per sample; None = all, as the
    offline converter logs) picks the samples that also move the 3-D model (cg, body, wings, tail):
    the live viewer decimates those (:class:`PoseDecimator`).
    """
    import rerun as rr

    kw = {"recording": stream} if stream is not None else {}
    n = len(s["sim_time_s"]) if "sim_time_s" in s else len(s["t_s"])
    if n == 0:
        return 0
    th = state_series(s)
    t = th["t_s"]
    for ent, _title, lines in PLOTS:
        for name, _label, _ck, src in lines:
            if src in STATE_KEYS:
                _send_scalars(f"{ent}/{name}", t, th[src], stream, rows)
    pos = np.stack([s["position_enu_m.x"], s["position_enu_m.y"], s["position_enu_m.z"]], axis=1).astype(np.float64)
    quat = np.stack([s["orientation_enu_flu.x"], s["orientation_enu_flu.y"], s["orientation_enu_flu.z"],
                     s["orientation_enu_flu.w"]], axis=1).astype(np.float64)
    flap = np.asarray(s["flap_angle_rad"], dtype=np.float64)
    it = np.asarray(s["tail_pitch_applied_rad"], dtype=np.float64)
    roll = np.asarray(s["tail_roll_applied_rad"], dtype=np.float64)
    # tail: roll about body x, then the setting angle about body -y (leading edge up for i_t > 0)
    if pose_mask is not None:
        pose_mask = np.asarray(pose_mask, dtype=bool)
        if not pose_mask.any():
            return n
        t, pos, quat, flap, it, roll = (x[pose_mask] for x in (np.asarray(t), pos, quat, flap, it, roll))
    m = len(t)
    q_it = np.stack([np.zeros_like(it), -np.sin(it / 2), np.zeros_like(it), np.cos(it / 2)], axis=1)
    q_tail = _qmul(_quat_x(roll), q_it)
    for i in range(0, m, rows):
        sl = slice(i, i + rows)
        idx = [rr.TimeColumn(TIMELINE, duration=t[sl])]
        rr.send_columns("world/follow", indexes=idx, columns=rr.Transform3D.columns(translation=pos[sl]), **kw)
        rr.send_columns("world/follow/body", indexes=idx, columns=rr.Transform3D.columns(quaternion=quat[sl]), **kw)
        rr.send_columns("world/follow/body/port_wing", indexes=idx,
                        columns=rr.Transform3D.columns(quaternion=_quat_x(flap[sl])), **kw)
        rr.send_columns("world/follow/body/starboard_wing", indexes=idx,
                        columns=rr.Transform3D.columns(quaternion=_quat_x(-flap[sl])), **kw)
        rr.send_columns("world/follow/body/tail_mount/tail", indexes=idx,
                        columns=rr.Transform3D.columns(quaternion=q_tail[sl]), **kw)
    return n


def send_status(st: dict, stream=None, rows: int = BATCH_ROWS) -> int:
    """Log a batch of ControllerStatus samples (flattened fields + ``t_s``); returns rows."""
    n = len(st["t_s"])
    if n == 0:
        return 0
    th = status_series(st)
    for ent, _title, lines in PLOTS:
        for name, _label, _ck, src in lines:
            if src in th and src not in STATE_KEYS:
                _send_scalars(f"{ent}/{name}", th["t_s"], th[src], stream, rows)
    return n


class PoseDecimator:
    """Live 3-D decimation: keeps the first sample of every 1/``hz`` s bin of sim time, across batches
    (``hz`` <= 0: every sample).  Deterministic: depends on the stamps only, not on wall time."""

    def __init__(self, hz: float = 50.0):
        self.hz = float(hz)
        self.last_bin = None

    def mask(self, t_s) -> "np.ndarray | None":
        if self.hz <= 0:
            return None
        t = np.asarray(t_s, dtype=np.float64)
        if t.size == 0:
            return np.zeros(0, dtype=bool)
        b = np.floor(t * self.hz + 1e-6).astype(np.int64)
        prev = np.empty_like(b)
        prev[0] = b[0] - 1 if self.last_bin is None else self.last_bin
        prev[1:] = b[:-1]
        self.last_bin = int(b[-1])
        return b != prev


class PathLogger:
    """Grows the flight path (ENU, m), downsampled to PATH_HZ, re-logged whole at each new point
    (a few hundred points for a 30-s run).

    ``strip_points`` (live viewer; None = unbounded, as the offline converter logs): the path is
    cut into strips of at most this many points.  The first strip is ``world/path`` (as offline),
    then ``world/path/1``, ``world/path/2``, ... (each starting at the last point of the one
    before, so the line stays joined); only the current strip is re-logged, so the data per log and
    the points kept in memory stay bounded however long the run is (without it, a 10-min live run
    at 10 Hz re-logs up to 6000 points ten times a second: quadratic file growth).
    """

    def __init__(self, hz: float = PATH_HZ, strip_points: "int | None" = None):
        if strip_points is not None and strip_points < 2:
            raise ValueError("strip_points must be >= 2 (points per path strip)")
        self.dt = 1.0 / hz
        self.t_next = -math.inf
        self.pts: list = []
        self.strip_points = strip_points
        self.strip = 0

    def entity(self) -> str:
        return "world/path" if self.strip == 0 else f"world/path/{self.strip}"

    def update(self, t, pos, stream=None):
        import rerun as rr

        kw = {"recording": stream} if stream is not None else {}
        for ti, p in zip(t, pos):
            if ti + 1e-9 >= self.t_next:
                if self.strip_points is not None and len(self.pts) >= self.strip_points:
                    self.pts = self.pts[-1:]          # next strip starts where this one ended
                    self.strip += 1
                self.pts.append([float(p[0]), float(p[1]), float(p[2])])
                self.t_next = ti + self.dt
                if len(self.pts) >= 2:
                    rr.set_time(TIMELINE, duration=float(ti), **kw)
                    rr.log(self.entity(), rr.LineStrips3D([self.pts], colors=[(30, 90, 200)], radii=[0.25]), **kw)


def recording_to_rrd(mcap_path: "str | Path", rrd_path: "str | Path", application_id: str = "orni") -> dict:
    """Offline conversion: read ``mcap_path`` and write the views to ``rrd_path``; returns counts."""
    import rerun as rr

    rec = read_recording(mcap_path, topics=[STATE_TOPIC, STATUS_TOPIC], require=[STATE_TOPIC])
    stream = rr.RecordingStream(application_id, recording_id=f"orni-{Path(mcap_path).stem}")
    s = rec.series(STATE_TOPIC)
    th = state_series(s)
    if STATUS_TOPIC in rec.topics:
        th.update({k: v for k, v in status_series(rec.topics[STATUS_TOPIC]).items() if k != "t_s"})
    stream.save(str(rrd_path), default_blueprint=blueprint(plot_ranges(th)))
    log_static(stream)
    n_state = send_state(s, stream)
    n_status = send_status(rec.topics[STATUS_TOPIC], stream) if STATUS_TOPIC in rec.topics else 0
    pos = np.stack([s["position_enu_m.x"], s["position_enu_m.y"], s["position_enu_m.z"]], axis=1)
    PathLogger().update(s["t_s"], pos, stream)
    stream.flush()
    stream.disconnect()
    return {"state_rows": n_state, "status_rows": n_status, "rrd": str(rrd_path)}


def read_rrd_scalars(rrd_path: "str | Path", entity: str) -> "tuple[np.ndarray, np.ndarray]":
    """(sim_time s, values) of a Scalars entity in an .rrd, via ``rerun.chunk.RrdReader`` (sorted by time)."""
    from rerun.chunk import RrdReader

    ent = "/" + entity.lstrip("/")
    ts, vs = [], []
    for c in RrdReader(str(rrd_path)).stream().to_chunks():
        if str(c.entity_path) != ent or c.is_static:
            continue
        rb = c.to_record_batch()
        if "Scalars:scalars" not in rb.schema.names:
            continue
        t = rb.column(TIMELINE).cast("int64").to_numpy()
        v = np.asarray([x[0] for x in rb.column("Scalars:scalars").to_pylist()], dtype=np.float64)
        ts.append(t)
        vs.append(v)
    if not ts:
        return np.zeros(0), np.zeros(0)
    t = np.concatenate(ts)
    v = np.concatenate(vs)
    o = np.argsort(t, kind="stable")
    return t[o] * 1e-9, v[o]


def read_rrd_transforms(rrd_path: "str | Path", entity: str, component: str = "Transform3D:quaternion"):
    """(sim_time s, (N, k) array) of a time-varying Transform3D component of ``entity``."""
    from rerun.chunk import RrdReader

    ent = "/" + entity.lstrip("/")
    ts, vs = [], []
    for c in RrdReader(str(rrd_path)).stream().to_chunks():
        if str(c.entity_path) != ent or c.is_static:
            continue
        rb = c.to_record_batch()
        if component not in rb.schema.names:
            continue
        ts.append(rb.column(TIMELINE).cast("int64").to_numpy())
        vs.append(np.asarray([x[0] for x in rb.column(component).to_pylist()], dtype=np.float64))
    if not ts:
        return np.zeros(0), np.zeros((0, 4))
    t = np.concatenate(ts)
    v = np.concatenate(vs)
    o = np.argsort(t, kind="stable")
    return t[o] * 1e-9, v[o]
