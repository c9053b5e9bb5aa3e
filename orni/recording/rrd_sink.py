"""Where a live rerun stream goes: a viewer (gRPC, loopback by default) and/or an ``.rrd`` file.

    stream = make_stream("rerun+http://127.0.0.1:9876/proxy", "run.rrd", write_footer=False)
    ...
    why = finalize_rrd("run.rrd")        # None, or one line saying why the file was left as it is

``write_footer=False``: the FileSink writes no RRD footer.  With a footer, rerun keeps a manifest
entry for every chunk in memory until the file is closed (about 0.2 kB per chunk, measured), so
memory grows with the number of ``send_columns`` calls; without it memory stays flat, and
:func:`finalize_rrd` (``rerun rrd merge``, a separate process) writes the footer at the end.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import rerun as rr

from orni_sim.base.errors import OrniError

from orni.recording.rerun_views import blueprint


def make_stream(connect: "str | None", save: "str | None", application_id: str = "orni",
                write_footer: bool = True) -> "rr.RecordingStream":
    """RecordingStream with a GrpcSink (``connect``) and/or a FileSink (``save``)."""
    stream = rr.RecordingStream(application_id)
    sinks = []
    if connect:
        sinks.append(rr.GrpcSink(connect))
    if save:
        sinks.append(rr.FileSink(save, write_footer=write_footer))
    if not sinks:
        raise OrniError("viewer: nothing to do: give --connect URL and/or --save FILE.rrd")
    stream.set_sinks(*sinks, default_blueprint=blueprint())
    return stream


def finalize_rrd(path: "str | Path") -> "str | None":
    """Rewrite a footerless ``.rrd`` with its footer (``rerun rrd merge``, atomic rename).
    Returns None, or a one-line reason it was left as it is."""
    p = Path(path)
    if not p.is_file():
        return f"{p}: not written"
    exe = Path(sys.prefix) / "bin" / "rerun"
    exe = str(exe) if exe.is_file() else shutil.which("rerun")
    if exe is None:
        return "no `rerun` command to finalize it with"
    tmp = p.with_name(p.name + ".merge.tmp")
    try:
        r = subprocess.run([exe, "rrd", "merge", "-o", str(tmp), str(p)], capture_output=True, text=True,
                           timeout=600, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        tmp.unlink(missing_ok=True)
        return f"`rerun rrd merge` failed ({type(exc).__name__})"
    if r.returncode != 0 or not tmp.is_file():
        tmp.unlink(missing_ok=True)
        last = (r.stderr.strip().splitlines() or ["no output"])[-1]
        return f"`rerun rrd merge` exited {r.returncode} ({last[:200]})"
    os.replace(tmp, p)
    return None
