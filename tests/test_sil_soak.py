"""The concurrency soak of issue 19: 20 lockstep `orni run`s of a short scenario, 2 at a time (each on a
ROS_DOMAIN_ID of its own), while 2 busy loops compete for this machine's 2 cores.  Every run must
end clean (exit 0: no late, rejected or fallback message), give `orni sim`'s numbers bit for bit
and leave a complete recording (every State, /clock tick, TailCommand and ControllerStatus once,
the PilotCommand of every step).  The start-up waits it measures are printed (pytest -s) and quoted
in docs/faults.md.  About 3-4 minutes here (the slowest test of the suite, on purpose)."""
from __future__ import annotations

import json
import subprocess
import sys
import time

from sil_util import assert_bit_identical_to_batch, assert_recording_complete, load_run, write_scenario

ROUNDS = 10           # x 2 concurrent runs = 20 runs
PER_ROUND = 2
BUSY_LOOPS = 2


def test_soak_20_runs_2_at_a_time_under_load_bit_identical(tmp_path, venv_prefix, ros_env):
    from orni.lanes import run_scenario

    sc = write_scenario(tmp_path, duration_s=2.0)
    S = run_scenario(sc).series
    n = len(S["t_s"])
    env = {k: v for k, v in ros_env.items() if k != "ROS_DOMAIN_ID"}     # each run claims its own domain
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(BUSY_LOOPS)]
    figures = []
    t0 = time.monotonic()
    try:
        for r in range(ROUNDS):
            outs = [tmp_path / f"r{r:02d}{c}" for c in "ab"[:PER_ROUND]]
            procs = [subprocess.Popen([str(venv_prefix / "bin" / "orni"), "run", str(sc), "-o", str(o), "--no-viewer",
                                       "--no-report", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True, env=env) for o in outs]
            for o, p in zip(outs, procs):
                so, se = p.communicate(timeout=300)
                assert p.returncode == 0, f"{o.name}: exit {p.returncode}\n{se}"
                j = json.loads(so)
                assert "lockstep_faults" not in j and sum(j["foreign_messages"].values()) == 0, (o.name, j)
                st, cs = load_run(o)
                assert_bit_identical_to_batch(S, st, cs)
                assert_recording_complete(o / "run.mcap", n, j["run_id"])
                figures.append((j["plant"]["first_answer_wait_s"], j["controller"]["first_pilot_wait_s"] or 0.0,
                                j["wall_time_s"]))
    finally:
        for b in busy:
            b.kill()
            b.wait()
    fa, fp, wall = zip(*figures)
    print(f"\nsoak: {len(figures)} runs in {time.monotonic() - t0:.0f} s, {PER_ROUND} at a time, {BUSY_LOOPS} busy "
          f"loops; state 0 answered after max {max(fa):.3f} s (median {sorted(fa)[len(fa) // 2]:.3f}); first pilot "
          f"command after max {max(fp):.3f} s; orni run wall {min(wall):.1f}..{max(wall):.1f} s")
    assert len(figures) == ROUNDS * PER_ROUND
