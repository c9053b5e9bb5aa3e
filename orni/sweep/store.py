"""A sweep's output directory: the manifest, the chunk files written as they arrive, the merged table.

    DIR/sweep.json                  the manifest: the spec, its fingerprint, the sample count (written first)
    DIR/samples.parquet             the design: sample, draw, seed and every parameter, one row per sample
    DIR/chunks/part-<first>-<last>.parquet   one file per finished chunk (atomic: written, then renamed),
                                    beside it ``.crc32`` (the file's CRC-32); damaged ones go to chunks/damaged/
    DIR/results.parquet             the merged table, one row per sample, sorted by sample (results.csv on request)

A crash loses at most the chunks in flight: every finished chunk is already on disk, and
``--resume`` runs only the samples that no chunk file holds.  Every table is written with Parquet page
checksums and its whole file's CRC-32 beside it (``<name>.crc32``); on ``--resume`` a chunk file that
does not read back whole (a CRC mismatch, damaged, partial, or not holding the samples its name
says) is named, moved to ``DIR/chunks/damaged/`` and its samples run again; a damaged
``results.parquet`` is named and rebuilt from the chunk files.
"""
from __future__ import annotations

import json
import os
import re
import zlib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from orni_sim.base.errors import ConfigError

MANIFEST = "sweep.json"
SAMPLES = "samples.parquet"
CHUNKS = "chunks"
TABLE = "results.parquet"
CSV = "results.csv"
#: the first columns of every result table, in this order
LEAD = ("sample", "draw", "seed")
TAIL_BASE = ("controller_mode", "abc", "sim_time_s")


def columns_to_table(cols: dict) -> pa.Table:
    """A pyarrow table from {name: list | ndarray}; numbers float64 (None = null), flags bool."""
    arrays, names = [], []
    for k, vals in cols.items():
        if isinstance(vals, np.ndarray) and vals.dtype != object:
            arr = pa.array(vals)
        else:
            vals = list(vals)
            present = [x for x in vals if x is not None]
            if present and all(isinstance(x, (bool, np.bool_)) for x in present):
                arr = pa.array([None if x is None else bool(x) for x in vals], type=pa.bool_())
            elif present and all(isinstance(x, (int, float, np.integer, np.floating)) for x in present):
                typ = pa.int64() if k in LEAD else pa.float64()
                arr = pa.array([None if x is None else (int(x) if k in LEAD else float(x)) for x in vals], type=typ)
            elif not present:
                arr = pa.array(vals, type=pa.float64())
            else:
                arr = pa.array([None if x is None else str(x) for x in vals], type=pa.string())
        arrays.append(arr)
        names.append(k)
    return pa.table(arrays, names=names)


def crc_path(path: Path) -> Path:
    """The checksum file beside a table: ``<name>.crc32`` holds the CRC-32 of the table file's bytes
    (Parquet's own page checksums leave its footer, and with it the schema, unprotected)."""
    return path.with_name(path.name + ".crc32")


def _crc32(path: Path) -> int:
    crc = 0
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            crc = zlib.crc32(block, crc)
    return crc


def write_atomic(table: pa.Table, path: Path) -> Path:
    """Write ``table`` to ``path`` through a temporary name (a crash never leaves half a file under
    the real name), with page checksums and the whole file's CRC-32 beside it (``<name>.crc32``,
    written first: a file under its real name always has its checksum)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table, tmp, write_page_checksum=True)
    ctmp = crc_path(tmp)
    ctmp.write_text(f"{_crc32(tmp):08x}\n")
    os.replace(ctmp, crc_path(path))
    os.replace(tmp, path)
    return path


def read_parquet(path: Path) -> pa.Table:
    """Read a table this module wrote, checked against its CRC-32 file (when there is one) and its
    page checksums; ValueError naming what is wrong."""
    c = crc_path(path)
    if c.is_file():
        try:
            stored = int(c.read_text().strip(), 16)
        except ValueError:
            raise ValueError(f"its checksum file {c.name} is damaged") from None
        got = _crc32(path)
        if got != stored:
            raise ValueError(f"CRC mismatch: {c.name} says {stored:08x}, the file gives {got:08x}")
    try:
        return pq.read_table(path, page_checksum_verification=True)
    except (pa.ArrowException, OSError, ValueError) as exc:
        msg = " ".join(str(exc).split()).split(". ")[0][:160]
        raise ValueError(f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__) from None


def chunk_path(out: Path, first: int, last: int) -> Path:
    return out / CHUNKS / f"part-{first:09d}-{last:09d}.parquet"


def chunk_files(out: Path) -> list:
    d = out / CHUNKS
    return sorted(d.glob("part-*.parquet")) if d.is_dir() else []


_PART = re.compile(r"part-(\d{9})-(\d{9})\.parquet")


def read_chunk(path: Path) -> pa.Table:
    """A chunk file's rows, checked: readable (page checksums), with the lead columns, and holding
    exactly the samples its name says (``part-<first>-<last>``); ValueError naming the fault."""
    m = _PART.fullmatch(path.name)
    if m is None:
        raise ValueError("not a chunk file name (part-<first>-<last>.parquet)")
    first, last = int(m.group(1)), int(m.group(2))
    t = read_parquet(path)
    missing = [c for c in (*LEAD, "sim_time_s", "diverged") if c not in t.column_names]
    if missing:
        raise ValueError(f"no column {missing[0]!r}")
    got = t.column("sample").to_numpy(zero_copy_only=False)
    if len(got) != last - first + 1 or not np.array_equal(got, np.arange(first, last + 1)):
        raise ValueError(f"holds {len(got)} rows, not samples {first}..{last} as its name says")
    return t


def scan_chunks(out: Path) -> tuple:
    """(every sample index a sound chunk file holds, sorted and unique; [(path, why)] of the damaged
    or partial chunk files)."""
    parts, damaged = [], []
    for f in chunk_files(out):
        try:
            parts.append(read_chunk(f).column("sample").to_numpy(zero_copy_only=False))
        except ValueError as exc:
            damaged.append((f, str(exc)))
    done = np.unique(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64)
    return done, damaged


def set_aside(out: Path, path: Path) -> Path:
    """Move a damaged chunk file (and its checksum file) to ``DIR/chunks/damaged/`` (kept for a
    post-mortem, out of the merge)."""
    d = out / CHUNKS / "damaged"
    d.mkdir(exist_ok=True)
    dst = d / path.name
    os.replace(path, dst)
    if crc_path(path).is_file():
        os.replace(crc_path(path), crc_path(dst))
    return dst


def read_results(out: Path) -> pa.Table:
    """``DIR/results.parquet``, checked; a one-line ConfigError (with the way to rebuild it) if damaged."""
    p = Path(out) / TABLE
    if not p.is_file():
        raise ConfigError(f"{p}: not found (the sweep has not finished: --resume completes it)")
    try:
        return read_parquet(p)
    except ValueError as exc:
        raise ConfigError(f"{p}: damaged ({exc}); 'orni sweep SPEC -o {out} --resume' rebuilds it from "
                          f"{Path(out) / CHUNKS}") from None


def drop_partial(out: Path) -> int:
    """Delete leftovers of writes a crash interrupted (never renamed into place)."""
    n = 0
    d = out / CHUNKS
    if d.is_dir():
        for f in [*d.glob(".part-*.tmp"), *d.glob(".part-*.tmp.crc32")]:
            f.unlink(missing_ok=True)
            n += 1
        for c in d.glob("part-*.parquet.crc32"):          # a checksum whose file never arrived
            if not c.with_name(c.name[:-len(".crc32")]).exists():
                c.unlink(missing_ok=True)
    return n


def read_manifest(out: Path) -> "dict | None":
    p = out / MANIFEST
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{p}: unreadable manifest ({type(exc).__name__}); use another -o") from None


def write_json(path: Path, data: dict) -> Path:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=1, default=str) + "\n")
    os.replace(tmp, path)
    return path


def merge(out: Path, n_samples: int) -> pa.Table:
    """Read every chunk file into one table sorted by sample; check that every sample is there once.

    A sample in two chunk files (a chunk re-run after a crash between its write and the next one's)
    must hold the same row in both; the merged table keeps one."""
    files = chunk_files(out)
    if not files:
        raise ConfigError(f"{out / CHUNKS}: no chunk files")
    tables = []
    for f in files:
        try:
            tables.append(read_chunk(f))
        except ValueError as exc:
            raise ConfigError(f"{f}: damaged chunk file ({exc}); --resume sets it aside and runs its samples "
                              f"again") from None
    order: list = []
    for t in tables:
        for name in t.column_names:
            if name not in order:
                order.append(name)
    schema = pa.unify_schemas([t.schema for t in tables], promote_options="permissive")
    fields = {f.name: f.type for f in schema}
    tables = [_conform(t, order, fields) for t in tables]
    table = pa.concat_tables(tables)
    idx = table.column("sample").to_numpy()
    sort = np.argsort(idx, kind="stable")
    table = table.take(pa.array(sort))
    idx = idx[sort]
    dup = np.flatnonzero(np.diff(idx) == 0)
    if len(dup):
        keep = np.ones(len(idx), dtype=bool)
        for i in dup:
            a = table.slice(int(i), 1).to_pylist()[0]
            b = table.slice(int(i) + 1, 1).to_pylist()[0]
            if json.dumps(a, sort_keys=True, default=str) != json.dumps(b, sort_keys=True, default=str):
                raise ConfigError(f"{out}: sample {int(idx[i])} is in two chunk files with different results")
            keep[i + 1] = False
        table = table.filter(pa.array(keep))
        idx = idx[keep]
    if len(idx) != n_samples or (len(idx) and (idx[0] != 0 or idx[-1] != n_samples - 1)):
        missing = n_samples - len(idx)
        raise ConfigError(f"{out}: the chunk files hold {len(idx)} of {n_samples} samples ({missing} missing); --resume")
    return table


def _conform(t: pa.Table, order: list, fields: dict) -> pa.Table:
    cols = []
    for name in order:
        if name in t.column_names:
            c = t.column(name)
            cols.append(c.cast(fields[name]) if c.type != fields[name] else c)
        else:
            cols.append(pa.nulls(t.num_rows, type=fields[name]))
    return pa.table(cols, names=order)


def write_csv(table: pa.Table, path: Path) -> Path:
    pacsv.write_csv(table, path)
    return path
