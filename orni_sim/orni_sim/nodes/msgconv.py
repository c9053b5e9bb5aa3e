"""orni_msgs <-> the plain dicts of :mod:`orni_sim.frames` (no unit or axis conversion here).

``orni_sim.frames.plant_output_to_ros(out)`` returns a dict whose keys are exactly the
``orni_msgs/msg/State`` field names (SI, FLU/ENU); these helpers only copy that dict into a
message and back, field by field, as float64 -- so the numbers the mrac node hands to
``frames.ros_to_model()`` are bit-identical to the ones the batch runner hands it.

:class:`SeriesLog` keeps messages as flattened columns (``"position_enu_m.x"``, the key scheme of
``orni.recording.mcap_reader``) for the nodes' ``result_file`` / ``status_file`` (.npz).
"""
from __future__ import annotations

from pathlib import Path

_VEC3 = ("position_enu_m", "euler_ned_frd_rad", "velocity_body_flu_mps", "velocity_world_enu_mps",
         "angular_velocity_body_flu_radps", "angular_acceleration_body_flu_radps2")
_WRENCH = ("wrench_port_wing_flu", "wrench_starboard_wing_flu", "wrench_tail_flu")
_SCALARS = ("airspeed_mps", "alpha_rad", "beta_rad", "flap_angle_rad", "flap_rate_radps", "flap_phase_rad",
            "flap_frequency_hz", "tail_pitch_applied_rad", "tail_roll_applied_rad")


def _set3(v, xyz) -> None:
    v.x, v.y, v.z = float(xyz[0]), float(xyz[1]), float(xyz[2])


def fill_state_msg(msg, d: dict) -> None:
    """Copy a :func:`frames.plant_output_to_ros` dict into an ``orni_msgs/State`` (in place).

    Header stamp, failures and the health counters are the caller's (the plant node's)."""
    msg.step = int(d["step"])
    msg.sim_time_s = float(d["sim_time_s"])
    for k in _VEC3:
        _set3(getattr(msg, k), d[k])
    q = d["orientation_enu_flu"]
    o = msg.orientation_enu_flu
    o.x, o.y, o.z, o.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    for k in _WRENCH:
        f, t = d[k]
        w = getattr(msg, k)
        _set3(w.force, f)
        _set3(w.torque, t)
    for k in _SCALARS:
        setattr(msg, k, float(d[k]))


def state_msg_to_dict(msg) -> dict:
    """``orni_msgs/State`` -> the dict :func:`frames.ros_to_model` takes (inverse of :func:`fill_state_msg`)."""
    d = {"step": int(msg.step), "sim_time_s": float(msg.sim_time_s)}
    for k in _VEC3:
        v = getattr(msg, k)
        d[k] = (v.x, v.y, v.z)
    o = msg.orientation_enu_flu
    d["orientation_enu_flu"] = (o.x, o.y, o.z, o.w)
    for k in _WRENCH:
        w = getattr(msg, k)
        d[k] = ((w.force.x, w.force.y, w.force.z), (w.torque.x, w.torque.y, w.torque.z))
    for k in _SCALARS:
        d[k] = getattr(msg, k)
    d["failures"] = {"cm_alpha_scale": msg.failures.cm_alpha_scale,
                     "tail_effectiveness": msg.failures.tail_effectiveness}
    return d


def _leaves(msg, prefix=""):
    out = []
    names = msg.get_fields_and_field_types() if hasattr(msg, "get_fields_and_field_types") else {}
    for n in names:
        v = getattr(msg, n)
        key = f"{prefix}{n}"
        if hasattr(v, "get_fields_and_field_types"):
            out.extend(_leaves(v, key + "."))
        elif isinstance(v, (bool, int, float)):
            out.append(key)
    return out


def field_getter(path: str):
    """A function returning the (nested, dotted) field ``path`` of a message, e.g. "header.stamp.sec"."""
    parts = path.split(".")

    def get(m):
        for p in parts:
            m = getattr(m, p)
        return m
    return get


class SeriesLog:
    """Append messages of one type as rows of their numeric leaf fields; save as ``.npz``.

    Keys: flattened field names (``header.stamp.sec`` ...) plus ``t_s`` (the stamp in s), the
    same scheme as ``orni.recording.mcap_reader.read_recording``'s per-topic dicts.  Rows go into
    preallocated float64 blocks (integers up to 2**53 and bools round-trip exactly), so a long
    run creates no objects for the cyclic garbage collector to walk (a gen-2 collection over
    hundreds of thousands of row tuples took milliseconds: real-time jitter)."""

    BLOCK_ROWS = 4096

    def __init__(self):
        self.names = None
        self.getters = None
        self.kinds = None
        self.blocks = []
        self.block = None
        self.i = 0

    def add(self, msg) -> None:
        import numpy as np

        if self.names is None:
            self.names = _leaves(msg)
            self.getters = [field_getter(n) for n in self.names]
            self.kinds = [type(g(msg)) for g in self.getters]
        if self.block is None or self.i == self.BLOCK_ROWS:
            self.block = np.empty((self.BLOCK_ROWS, len(self.names)), dtype=np.float64)
            self.blocks.append(self.block)
            self.i = 0
        self.block[self.i] = [g(msg) for g in self.getters]
        self.i += 1

    def __len__(self) -> int:
        return 0 if not self.blocks else (len(self.blocks) - 1) * self.BLOCK_ROWS + self.i

    def arrays(self) -> dict:
        import numpy as np

        n = len(self)
        if not n:
            return {}
        data = np.concatenate(self.blocks, axis=0)[:n]
        out = {}
        for j, (name, kind) in enumerate(zip(self.names, self.kinds)):
            col = data[:, j]
            if kind is bool:
                out[name] = col != 0.0
            elif kind is int:
                out[name] = col.astype(np.int64)
            else:
                out[name] = col.copy()
        if "header.stamp.sec" in out:
            ns = out["header.stamp.sec"].astype(np.int64) * 1_000_000_000 + out["header.stamp.nanosec"]
            out["t_s"] = ns.astype(np.float64) * 1e-9
        return out

    def save(self, path: "str | Path", meta: "dict | None" = None) -> Path:
        """Write ``path`` (.npz; ``meta`` as a JSON string under ``meta_json``); atomic rename."""
        import io
        import json
        import os

        import numpy as np

        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.savez(buf, meta_json=np.array(json.dumps(meta or {})), **self.arrays())
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_bytes(buf.getvalue())
        os.replace(tmp, p)
        return p


def load_series(path: "str | Path") -> "tuple[dict, dict]":
    """(meta, columns) from a :meth:`SeriesLog.save` file."""
    import json

    import numpy as np

    with np.load(Path(path), allow_pickle=False) as z:
        meta = json.loads(str(z["meta_json"]))
        cols = {k: z[k] for k in z.files if k != "meta_json"}
    return meta, cols
