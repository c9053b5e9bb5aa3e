"""Aircraft config loading and validation: one-line errors naming the key."""
import os
import subprocess
import sys

import pytest
import yaml

from orni_sim.ros.env import ensure_ros_env
from orni_sim.base.errors import ConfigError
from orni_sim.model.aircraft import LBM_PER_SLUG, load_aircraft
from orni_sim.base.resources import aircraft_file

ensure_ros_env()


def _write(tmp_path, mutate):
    raw = yaml.safe_load(aircraft_file().read_text())
    mutate(raw)
    p = tmp_path / "ac.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_default_loads_with_thesis_values():
    ac = load_aircraft()
    assert ac.wing.n_sections == 12
    assert abs(ac.wing.dy_ft - 2.001 / 12) < 1e-15
    assert abs(ac.wing.ys_ft[0] - 0.5 * 2.001 / 12) < 1e-15
    assert ac.mass.reading == "table13" and abs(ac.mass.total_slug - 0.9324) < 1e-12     # Table 13 as given
    assert abs(ac.replace(**{"mass.reading": "physical"}).mass.total_slug - 0.9324 / LBM_PER_SLUG) < 1e-12
    assert abs(ac.weight_lbf - 0.9324) < 1e-12
    assert ac.mass.body_inertia_slug_ft2[1][1] == 0.09015876
    assert ac.tail.cm_form == "original" and ac.tail.tail_angle_gain == 1.0
    assert ac.sim.physics_dt_s == 0.005 and ac.sim.substeps == 1


@pytest.mark.parametrize("key,value,expect", [
    ("air.density_slug_ft3", "abc", "air.density_slug_ft3"),
    ("air.density_slug_ft3", float("nan"), "air.density_slug_ft3"),
    ("wing.flap_amplitude_deg", -5.0, "wing.flap_amplitude_deg"),
    ("mass.body_lbm", 0.0, "mass.body_lbm"),
    ("simulation.substeps", 0, "simulation.substeps"),
    ("tail.cm_form", "sideways", "tail.cm_form"),
    ("mass.hinge_port_ft", [0.0, 1.0], "mass.hinge_port_ft"),
    ("wing.chords_ft", [1.0, "x"], "wing.chords_ft[1]"),
])
def test_bad_values_name_the_key(tmp_path, key, value, expect):
    def mut(raw):
        a, b = key.split(".")
        raw[a][b] = value
    with pytest.raises(ConfigError) as ei:
        load_aircraft(_write(tmp_path, mut))
    msg = str(ei.value)
    assert expect in msg and "\n" not in msg


def test_missing_and_unknown_keys(tmp_path):
    with pytest.raises(ConfigError, match="wing.cmac.*missing"):
        load_aircraft(_write(tmp_path, lambda r: r["wing"].pop("cmac")))
    with pytest.raises(ConfigError, match="tail.cm_alfa.*unknown"):
        load_aircraft(_write(tmp_path, lambda r: r["tail"].__setitem__("cm_alfa", 1.0)))


def test_lbm_inertia_reading(tmp_path):
    ac = load_aircraft(_write(tmp_path, lambda r: r["mass"].__setitem__("inertia_unit", "lbm_ft2")))
    assert abs(ac.mass.wing_inertia_slug_ft2[0][0] - 0.0217147 / LBM_PER_SLUG) < 1e-15


def test_cli_bad_flag_one_line_exit_2():
    env = dict(os.environ)
    root = os.path.join(os.path.dirname(__file__), "..")
    env["PYTHONPATH"] = os.pathsep.join([root, os.path.join(root, "orni_sim"), os.path.join(root, "orni_control"),
                                         env.get("PYTHONPATH", "")])
    for args in (["aero", "--freq-hz", "nan"], ["aero", "--freq-hz", "-1"], ["tail", "--airspeed-fts", "fast"],
                 ["aero", "--airspeed-fts", "0"]):
        r = subprocess.run([sys.executable, "-m", "orni", *args], capture_output=True, text=True, env=env, cwd=root)
        assert r.returncode == 2, (args, r.stderr)
        assert r.stderr.count("\n") == 1 and "error" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_one_aircraft_file_shipped_with_orni_sim(monkeypatch, tmp_path):
    """The aircraft file is orni_sim's package data; config/slowhawk.yaml is a link to it (one file), and
    $ORNI_CONFIG_DIR/slowhawk.yaml, when there, is the one read."""
    from pathlib import Path

    import orni_sim

    root = Path(__file__).resolve().parents[1]
    pkg = Path(orni_sim.__file__).resolve().parent / "config" / "slowhawk.yaml"
    monkeypatch.delenv("ORNI_CONFIG_DIR", raising=False)
    assert aircraft_file().resolve() == pkg and pkg.is_file() and not pkg.is_symlink()
    link = root / "config" / "slowhawk.yaml"
    assert link.is_symlink() and link.resolve() == pkg
    (tmp_path / "scenarios").mkdir()
    monkeypatch.setenv("ORNI_CONFIG_DIR", str(tmp_path))
    assert aircraft_file().resolve() == pkg                      # no aircraft there: the shipped one
    (tmp_path / "slowhawk.yaml").write_text(pkg.read_text().replace("  substeps: 1 ", "  substeps: 4 ", 1))
    assert aircraft_file() == tmp_path / "slowhawk.yaml"
    assert load_aircraft().sim.substeps == 4 and load_aircraft(pkg).sim.substeps == 1
