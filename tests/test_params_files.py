"""The shipped ROS params files (config/params/*.yaml) work as docs/setup.md documents them: the three SIL
nodes started by hand, each with ``--params-file config/params/sil_lockstep.yaml``, fly the default scenario
to its end; every section of every shipped file is accepted by its node's parameter table."""
from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from sil_util import stop

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted((ROOT / "config" / "params").glob("*.yaml"))


def _tables() -> dict:
    from orni_control.nodes import mrac_params, pilot_params
    from orni_sim.nodes import plant_params

    return {"plant": plant_params.PARAMETERS, "mrac": mrac_params.PARAMETERS, "pilot": pilot_params.PARAMETERS}


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_shipped_params_file_names_only_declared_parameters(path):
    tables = _tables()
    d = yaml.safe_load(path.read_text(encoding="utf-8"))
    assert d and set(d) <= set(tables), (path.name, sorted(d))
    for node, sec in d.items():
        declared = {name for name, _default, _meaning in tables[node]}
        given = set(sec["ros__parameters"])
        assert given <= declared, (path.name, node, sorted(given - declared))
        # the plant waits for these at start-up: counts no orni node can meet would hang it
        if node == "plant":
            assert sec["ros__parameters"].get("min_clock_subscribers", 0) == 0, path.name


def test_three_terminals_with_the_shipped_lockstep_file(ros2_exe, ros_env, tmp_path):
    params = str(ROOT / "config" / "params" / "sil_lockstep.yaml")
    logs, procs = {}, {}
    try:
        for pkg, exe in (("orni_control", "pilot"), ("orni_control", "mrac"), ("orni_sim", "plant")):
            logs[exe] = tmp_path / f"{exe}.log"
            procs[exe] = subprocess.Popen([str(ros2_exe), "run", pkg, exe, "--ros-args", "--params-file", params],
                                          stdout=open(logs[exe], "w"), stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL, env=ros_env, cwd=tmp_path,
                                          start_new_session=True)
        rc = procs["plant"].wait(timeout=240)
        text = logs["plant"].read_text(errors="replace")
        assert rc == 0, text[-2000:]
        # its exit summary: the 30-s default scenario flown to its end, every command on time
        m = re.search(r"plant: ([\w ]+): (\d+) steps, ([\d.]+) s sim .*?rejected (\d+), late (\d+)", text)
        assert m, text[-2000:]
        assert float(m.group(3)) == pytest.approx(30.0, abs=0.006) and m.group(4) == "0" and m.group(5) == "0", m.group(0)
        # the mrac and the pilot stay up after the plant (docs/setup.md): Ctrl-C ends them
        time.sleep(0.5)
        for exe in ("mrac", "pilot"):
            assert procs[exe].poll() is None, logs[exe].read_text(errors="replace")[-2000:]
            assert stop(procs[exe], sig=2) in (0, 130), logs[exe].read_text(errors="replace")[-2000:]
    finally:
        for p in procs.values():
            stop(p, sig=9, timeout_s=5)
