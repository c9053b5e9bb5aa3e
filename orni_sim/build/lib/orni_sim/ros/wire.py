"""orni_msgs <-> the plain dicts of :mod:`orni_sim.ros.frames` (no unit or axis conversion here).

``orni_sim.ros.frames.plant_output_to_ros(out)`` returns a dict whose keys are exactly the
``orni_msgs/msg/State`` field names (SI, FLU/ENU); these helpers only copy that dict into a
message and back, field by field, as float64 -- so the numbers the mrac node hands to
``frames.ros_to_model()`` are bit-identical to the ones the batch runner hands it.

:class:`SeriesLog` keeps messages as flattened columns (``"position_enu_m.x"``, the key scheme of
``orni.recording.mcap_reader``) for the nodes' ``result_file`` / ``status_file`` (.npz).
"""
from __future__ import annotations

from pathlib import Path

from orni_sim.ros.cdr import FixedCodec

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


class SpillRows:
    """Rows of ``ncols`` float64 values with flat memory: one ``block_rows`` block lives in memory,
    every full block goes to an anonymous temporary file (``spill_dir``; deleted by the OS when the
    process ends, however it ends) -- so a run of any length holds at most one block.

    Blocks are written column-major, so :meth:`column` reads one column back without touching the
    others (at exit: one column in memory at a time).  Without ``spill_dir`` the blocks stay in
    memory (short runs, tests)."""

    def __init__(self, ncols: int, spill_dir: "str | Path | None" = None, block_rows: int = 4096):
        import numpy as np

        self.ncols = int(ncols)
        self.block_rows = int(block_rows)
        self.block = np.empty((self.block_rows, self.ncols), dtype=np.float64)
        self.i = 0
        self.n_spilled_blocks = 0
        self.mem_blocks: list = []
        self._dir = spill_dir
        self._f = None

    def add(self, row) -> None:
        if self.i == self.block_rows:
            self._spill()
        self.block[self.i] = row
        self.i += 1

    def _spill(self) -> None:
        import numpy as np

        if self._dir is None:
            self.mem_blocks.append(self.block)
            self.block = np.empty((self.block_rows, self.ncols), dtype=np.float64)
        else:
            if self._f is None:
                import tempfile

                Path(self._dir).mkdir(parents=True, exist_ok=True)
                self._f = tempfile.TemporaryFile(dir=self._dir, prefix=".orni-spill-")
            self._f.write(np.ascontiguousarray(self.block.T).tobytes())
            self.n_spilled_blocks += 1
        self.i = 0

    def __len__(self) -> int:
        return (self.n_spilled_blocks + len(self.mem_blocks)) * self.block_rows + self.i

    def column(self, j: int):
        """Column ``j`` of every row so far (a new float64 array)."""
        import numpy as np

        out = np.empty(len(self), dtype=np.float64)
        b, pos = self.block_rows, 0
        if self._f is not None:
            nbytes = b * 8
            for k in range(self.n_spilled_blocks):
                self._f.seek((k * self.ncols + j) * nbytes)
                out[pos:pos + b] = np.frombuffer(self._f.read(nbytes), dtype=np.float64)
                pos += b
            self._f.seek(0, 2)   # back to the end for the next spill
        for blk in self.mem_blocks:
            out[pos:pos + b] = blk[:, j]
            pos += b
        out[pos:pos + self.i] = self.block[:self.i, j]
        return out

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


class SeriesLog:
    """Append messages of one type as rows of their numeric leaf fields; save as ``.npz``.

    Keys: flattened field names (``header.stamp.sec`` ...) plus ``t_s`` (the stamp in s), the
    same scheme as ``orni.recording.mcap_reader.read_recording``'s per-topic dicts.  Rows go into
    :class:`SpillRows` (float64: integers up to 2**53 and bools round-trip exactly): with
    ``spill_dir`` memory stays flat however long the run (issue 7 soak), and a long run creates no
    objects for the cyclic garbage collector to walk (a gen-2 collection over hundreds of thousands
    of row tuples took milliseconds: real-time jitter).  :meth:`save` writes the file one column
    at a time."""

    BLOCK_ROWS = 4096

    def __init__(self, spill_dir: "str | Path | None" = None):
        self.spill_dir = spill_dir
        self.names = None
        self.getters = None
        self.kinds = None
        self.rows = None

    def set_layout(self, names, kinds) -> None:
        """Rows will come from :meth:`add_values`: these numeric leaf names and their Python kinds
        (bool / int / float), e.g. a WirePublisher's ``names`` and ``kinds``."""
        self.names, self.kinds = list(names), list(kinds)
        self.rows = SpillRows(len(self.names), self.spill_dir, self.BLOCK_ROWS)

    def add_values(self, values) -> None:
        """One row, in :meth:`set_layout` order (the serialized-message path: no message object)."""
        self.rows.add(values)

    def add(self, msg) -> None:
        if self.names is None:
            self.names = _leaves(msg)
            self.getters = [field_getter(n) for n in self.names]
            self.kinds = [type(g(msg)) for g in self.getters]
            self.rows = SpillRows(len(self.names), self.spill_dir, self.BLOCK_ROWS)
        self.rows.add([g(msg) for g in self.getters])

    def __len__(self) -> int:
        return 0 if self.rows is None else len(self.rows)

    def iter_arrays(self):
        """(name, column) pairs, one column materialized at a time (typed: bool, int64, float64)."""
        import numpy as np

        if not len(self):
            return
        sec = nsec = None
        for j, (name, kind) in enumerate(zip(self.names, self.kinds)):
            col = self.rows.column(j)
            if kind is bool:
                col = col != 0.0
            elif kind is int:
                col = col.astype(np.int64)
            if name == "header.stamp.sec":
                sec = col
            elif name == "header.stamp.nanosec":
                nsec = col
            yield name, col
        if sec is not None and nsec is not None:
            ns = sec.astype(np.int64) * 1_000_000_000 + nsec
            yield "t_s", ns.astype(np.float64) * 1e-9

    def arrays(self) -> dict:
        return dict(self.iter_arrays())

    def save(self, path: "str | Path", meta: "dict | None" = None, extra: "dict | None" = None) -> Path:
        """Write ``path`` (.npz; ``meta`` as a JSON string under ``meta_json``, ``extra`` arrays
        beside the columns); streamed one column at a time, atomic rename."""
        return write_npz_stream(path, meta or {}, self.iter_arrays(), extra)

    def close(self) -> None:
        if self.rows is not None:
            self.rows.close()


def write_npz_stream(path: "str | Path", meta: dict, columns, extra: "dict | None" = None) -> Path:
    """An ``np.load``-able ``.npz`` written entry by entry (as ``np.savez`` does, without holding
    every array at once): ``meta_json``, then each (name, array) of ``columns``, then ``extra``.
    Written to ``path.tmp`` and renamed, so a reader never sees half a file."""
    import json
    import os
    import zipfile

    import numpy as np

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + ".tmp")

    def put(zf, name, arr):
        with zf.open(name + ".npy", "w", force_zip64=True) as f:
            np.lib.format.write_array(f, np.asanyarray(arr), allow_pickle=False)

    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        put(zf, "meta_json", np.array(json.dumps(meta)))
        for name, arr in columns:
            put(zf, name, arr)
        for name, arr in (extra or {}).items():
            put(zf, name, arr)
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


# --------------------------------------------------------------------------------------------
# Serialized messages (the lockstep hot path, orni_sim.ros.cdr): values in FixedCodec.names order
# --------------------------------------------------------------------------------------------
def _kind(typ: str):
    return bool if typ == "boolean" else (float if typ in ("double", "float") else int)


class WireReader:
    """Serialized message (a ``raw=True`` subscription's bytes) -> its numeric values, in
    ``names`` order.  The precompiled layout when the bytes have it (checked per message), else
    ``rclpy.serialization.deserialize_message`` -- the same values either way."""

    def __init__(self, msg_type, strings: "dict | None" = None):
        self.msg_type = msg_type
        self.codec = FixedCodec(msg_type, strings)
        self.fast = self.codec.self_check()
        self.names = self.codec.names
        self.index = self.codec.index
        self.slow_reads = 0

    def read(self, data: bytes) -> tuple:
        v = self.codec.decode(data) if self.fast else None
        if v is None:
            from rclpy.serialization import deserialize_message

            self.slow_reads += 1
            v = tuple(self.codec.values_of(deserialize_message(data, self.msg_type)))
        return v


class RunFilter:
    """Tells a run's own serialized messages from another run's by their ``run_id`` field
    (:data:`orni_sim.ros.topics.RUN_ID`) without decoding them: :meth:`FixedCodec.peek`, else
    ``deserialize_message``.  ``run_id`` None takes every message (a recorder or viewer started on
    its own).  Counts ``own`` and ``foreign``."""

    def __init__(self, msg_type, run_id: "int | None", strings: "dict | None" = None):
        self.msg_type = msg_type
        self.run_id = None if run_id is None else int(run_id)
        self.codec = FixedCodec(msg_type, strings)
        self.own = 0
        self.foreign = 0

    def run_of(self, data: bytes) -> int:
        r = self.codec.peek(data, "run_id")
        if r is None:
            from rclpy.serialization import deserialize_message

            r = deserialize_message(data, self.msg_type).run_id
        return int(r)

    def accept(self, data: bytes) -> bool:
        if self.run_id is not None and self.run_of(data) != self.run_id:
            self.foreign += 1
            return False
        self.own += 1
        return True


class BatchReader:
    """Serialized messages of one type (a ``raw=True`` subscription's bytes), kept as they come and
    decoded per batch into float64 columns: the viewer's path.  The same codec as :class:`WireReader`
    (``FixedCodec``; a whole batch is one strided numpy view per field); messages with another layout
    (a longer frame_id, say) and a codec that failed its self-check go through ``deserialize_message``.
    ``drain()`` -> {field: column, ..., "t_s": header stamp in s} or None when empty."""

    def __init__(self, msg_type, fields, strings: "dict | None" = None):
        self.msg_type = msg_type
        self.fields = list(fields)
        self.codec = FixedCodec(msg_type, strings)
        missing = [f for f in self.fields if f not in self.codec.index]
        if missing:
            raise KeyError(f"{msg_type.__name__} has no numeric field {missing[0]!r}")
        self.fast = self.codec.self_check()
        self._names = self.fields + ["header.stamp.sec", "header.stamp.nanosec"]
        self.raw: list = []
        self.slow_reads = 0

    def add(self, data: bytes) -> None:
        self.raw.append(data)

    def __len__(self) -> int:
        return len(self.raw)

    def drain(self) -> "dict | None":
        raw, self.raw = self.raw, []
        if not raw:
            return None
        import numpy as np

        if self.fast:
            cols, other = self.codec.columns(raw, self._names)
        else:
            cols, other = {k: np.full(len(raw), np.nan) for k in self._names}, list(range(len(raw)))
        if other:
            from rclpy.serialization import deserialize_message

            self.slow_reads += len(other)
            for i in other:
                vals = self.codec.values_of(deserialize_message(raw[i], self.msg_type))
                for k in self._names:
                    cols[k][i] = vals[self.codec.index[k]]
        cols["t_s"] = cols.pop("header.stamp.sec") + cols.pop("header.stamp.nanosec") * 1e-9
        return cols


class WirePublisher:
    """Publish a message given its numeric values (``names`` order): packed bytes when the layout
    passed its self-check, else a message object built field by field (same message on the wire).
    ``strings``: the constant string fields (``header.frame_id``, ...)."""

    def __init__(self, publisher, msg_type, strings: "dict | None" = None):
        self.pub = publisher
        self.msg_type = msg_type
        self.codec = FixedCodec(msg_type, strings)
        self.fast = self.codec.self_check()
        self.names = self.codec.names
        self.index = self.codec.index
        self.kinds = [_kind(t) for n, t in self.codec.leaves if t != "string"]

    def message(self, values):
        """The message object for ``values`` (the fallback path; also for tests)."""
        m = self.msg_type()
        for name, val in list(zip(self.names, values)) + list(self.codec.strings.items()):
            parts = name.split(".")
            obj = m
            for p in parts[:-1]:
                obj = getattr(obj, p)
            kind = type(getattr(obj, parts[-1]))
            setattr(obj, parts[-1], kind(val))
        return m

    def publish(self, values) -> None:
        self.pub.publish(self.codec.encode(values) if self.fast else self.message(values))


def stamp_ns(t_s: float) -> "tuple[int, int]":
    """(sec, nanosec) of sim time ``t_s`` rounded to the nearest ns (as nodes.common.stamp_from_s)."""
    return divmod(int(round(float(t_s) * 1e9)), 1_000_000_000)


class StateValues:
    """orni_msgs/State values (``names`` order) <-> the :mod:`orni_sim.ros.frames` dicts."""

    def __init__(self, names):
        self.names = list(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        ix = self.index
        self._vec3 = [(k, ix[k + ".x"], ix[k + ".y"], ix[k + ".z"]) for k in _VEC3]
        self._quat = tuple(ix["orientation_enu_flu." + c] for c in "xyzw")
        self._wrench = [(k, tuple(ix[f"{k}.{p}.{c}"] for p in ("force", "torque") for c in "xyz")) for k in _WRENCH]
        self._scalars = [(k, ix[k]) for k in _SCALARS]
        self._n = len(self.names)

    def values(self, d: dict, stamp, failures: dict, failsafe: bool, rejected: int, late: int, overruns: int,
               run_id: int = 0) -> list:
        """The State the plant publishes: ``d`` from frames.plant_output_to_ros, the header stamp
        (sec, nanosec), the failures in force, the health counters and the run's id."""
        ix = self.index
        v = [0.0] * self._n
        v[ix["header.stamp.sec"]], v[ix["header.stamp.nanosec"]] = stamp
        v[ix["step"]] = int(d["step"])
        v[ix["run_id"]] = int(run_id)
        v[ix["sim_time_s"]] = float(d["sim_time_s"])
        for k, a, b, c in self._vec3:
            x = d[k]
            v[a], v[b], v[c] = float(x[0]), float(x[1]), float(x[2])
        q = d["orientation_enu_flu"]
        for i, j in enumerate(self._quat):
            v[j] = float(q[i])
        for k, idx in self._wrench:
            (fx, fy, fz), (tx, ty, tz) = d[k]
            for j, val in zip(idx, (fx, fy, fz, tx, ty, tz)):
                v[j] = float(val)
        for k, j in self._scalars:
            v[j] = float(d[k])
        v[ix["failures.cm_alpha_scale"]] = float(failures["cm_alpha_scale"])
        v[ix["failures.tail_effectiveness"]] = float(failures["tail_effectiveness"])
        v[ix["failsafe_active"]] = bool(failsafe)
        v[ix["commands_rejected"]] = int(rejected)
        v[ix["commands_late"]] = int(late)
        v[ix["step_overruns"]] = int(overruns)
        return v

    def to_dict(self, v) -> dict:
        """What :func:`state_msg_to_dict` gives for the same message."""
        ix = self.index
        d = {"step": int(v[ix["step"]]), "sim_time_s": v[ix["sim_time_s"]]}
        for k, a, b, c in self._vec3:
            d[k] = (v[a], v[b], v[c])
        d["orientation_enu_flu"] = tuple(v[j] for j in self._quat)
        for k, idx in self._wrench:
            d[k] = ((v[idx[0]], v[idx[1]], v[idx[2]]), (v[idx[3]], v[idx[4]], v[idx[5]]))
        for k, j in self._scalars:
            d[k] = v[j]
        d["failures"] = {"cm_alpha_scale": v[ix["failures.cm_alpha_scale"]],
                         "tail_effectiveness": v[ix["failures.tail_effectiveness"]]}
        return d

    def stamp(self, v) -> "tuple[int, int]":
        ix = self.index
        return int(v[ix["header.stamp.sec"]]), int(v[ix["header.stamp.nanosec"]])
