"""Help texts state the defaults they describe, read from where the defaults live (issue 20): the aircraft
config for the model CLIs, the matrix for the campaign's run counts (which the progress bar and the summary
count too)."""
from __future__ import annotations

import re
import subprocess
import sys

import pytest

from orni.cli import SUBCOMMANDS, build_parser


def _help(cmd: str) -> str:
    p = build_parser(cmd)
    sub = next(a for a in p._actions if a.dest == "command").choices[cmd]
    return " ".join(sub.format_help().split())        # argparse's line wrapping undone


def test_model_cli_defaults_come_from_the_aircraft_config():
    from orni_sim.model.aircraft import load_aircraft

    ac = load_aircraft(None)
    V = f"default: the config's simulation.trim_airspeed_fts ({ac.sim.trim_airspeed_fts:g} in the embedded slowhawk.yaml)"
    assert V in _help("aero") and V in _help("tail")
    assert f"default: the config's wing.flap_frequency_hz ({ac.wing.flap_frequency_hz:g} in" in _help("aero")
    t = _help("trim")
    assert f"default: the config's simulation.trim_mode ({ac.sim.trim_mode} in the embedded slowhawk.yaml)" in t
    assert "15.65" not in SUBCOMMANDS["trim"][1] and "near" not in SUBCOMMANDS["trim"][1]


@pytest.mark.parametrize("cmd,args", [("aero", []), ("tail", [])])
def test_model_cli_airspeed_default_is_the_config_value(cmd, args):
    import json

    from orni_sim.model.aircraft import load_aircraft

    r = subprocess.run([sys.executable, "-m", "orni", cmd, "--json", *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["condition"]["airspeed_fts"] == load_aircraft(None).sim.trim_airspeed_fts


def test_no_hard_coded_default_numbers_in_the_cli_help():
    """Every 'default N' in a sub-command's help is argparse's %(default) or a value read at build time:
    after formatting, each number stated as a default equals the option's real default."""
    for cmd in SUBCOMMANDS:
        p = build_parser(cmd)
        sub = next(a for a in p._actions if a.dest == "command").choices[cmd]
        for a in sub._actions:
            m = re.search(r"\bdefault (-?\d+(?:\.\d+)?)\b", (a.help or "") % {"default": a.default, "prog": cmd}
                          if a.help and "%(" in a.help else (a.help or ""))
            if m and a.default is not None:
                assert float(m.group(1)) == float(a.default), (cmd, a.option_strings, a.help)


def test_campaign_counts_agree_with_the_matrix(monkeypatch, tmp_path):
    import orni.campaign as C

    seen = {}

    class Stop(Exception):
        pass

    def fake(plan, jobs, bar):
        seen["bar"], seen["plan"] = bar.total, sum(len(p[1]) for p in plan)
        raise Stop

    monkeypatch.setattr(C, "run_matrices", fake)
    with pytest.raises(Stop):
        C.run_campaign(tmp_path / "c", report=False, progress=False, trim_sensitivity=True)
    n = C.campaign_run_count()
    assert seen["bar"] == seen["plan"] == n["total"] == n["campaign"] + n["trim_sensitivity"]
    assert n["campaign"] == len(C.campaign_scenarios()) and n["trim_sensitivity"] == 2 * len(C.matrix_scenarios())
    h = _help("campaign")
    assert f"{n['campaign']} runs, and {n['trim_sensitivity']} more" in h and f"({n['total']} in all" in h
    assert f"the {len(C.matrix_scenarios())}-run matrix under each of the other 2 trim modes" in h
    with pytest.raises(Stop):
        C.run_sensitivity(tmp_path / "s", progress=False)
    sens = C.sensitivity_plan()
    assert seen["bar"] == seen["plan"] == sum(len(s) for _, s in sens)
    assert f"{len(sens)} variants, {seen['bar']} more runs" in h and not re.search(r"\d+ ?s\b|minutes", h.split(
        "--sensitivity", 2)[-1].split("--json")[0])
