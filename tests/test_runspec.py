"""RunSpec: resolved once, one override order, and the nodes build from the same spec as the batch
runner without parsing the scenario or the configs again."""
import dataclasses
import math

import numpy as np
import pytest

import orni.runspec as R
from orni_sim.ros import frames
from orni_sim.ros.env import ensure_ros_env
from orni_sim.plant_run import PlantSpec
from orni_sim.base.errors import ConfigError
from orni_control.core import mrac as mrac_mod
from orni_control.core.controller import controller_input_from_model
from orni_control.core.specs import ControllerSpec, PilotSpec
from orni.lanes import run_lane

ensure_ros_env()


def test_override_order_file_scenario_run(tmp_path):
    """Kp: config file < scenario overrides < run overrides; rates: aircraft < scenario < explicit."""
    base = R.resolve_run("pi_nominal")
    assert base.controller.config().pi.kp_per_s == pytest.approx(10.386, abs=1e-3)   # 2 zeta w_n, the file
    sc = tmp_path / "sc.yaml"
    sc.write_text("controller: {mode: pi, adaptation: false, overrides: {pi: {kp_per_s: 8.0}}}\n"
                  "rates: {physics_dt_s: 0.0025, substeps: 2}\nduration_s: 1.0\n")
    s = R.resolve_run(str(sc))
    assert s.controller.config().pi.kp_per_s == 8.0 and s.plant.physics_dt_s == 0.0025 and s.plant.substeps == 2
    s = R.resolve_run(str(sc), controller_overrides={"pi": {"kp_per_s": 6.0}}, physics_dt_s=0.005, substeps=1)
    assert s.controller.config().pi.kp_per_s == 6.0 and s.control_dt_s == 0.005 and s.n_steps == 200
    assert s.pilot.control_dt_s == s.controller.control_dt_s == s.plant.control_dt_s
    with pytest.raises(ConfigError, match="pi.kp_per_s"):
        R.resolve_run(str(sc), controller_overrides={"pi": {"kp_per_s": -1.0}})
    with pytest.raises(ConfigError, match="aircraft override"):
        R.resolve_run("pi_nominal", aircraft_overrides={"sim.no_such_field": 1})


@pytest.mark.parametrize("old,new", [("sim.trim_mode", "simulation.trim_mode"),
                                     ("tail.pitch_max_rad", "tail.actuator.pitch_max_rad"),
                                     ("mass.body_inertia_slug_ft2", "mass.body_inertia"),
                                     ("wing.flap_amplitude_rad", "wing.flap_amplitude_deg")])
def test_aircraft_overrides_are_the_yaml_keys(old, new):
    """One key space: an override is the aircraft file's own dotted key, in its units; any other key is one
    line naming it and the file's key."""
    with pytest.raises(ConfigError) as ei:
        R.resolve_run("pi_nominal", aircraft_overrides={old: 1.0})
    msg = str(ei.value)
    assert f"'{old}': not a key of slowhawk.yaml (the YAML key is '{new}')" in msg and "\n" not in msg
    s = R.resolve_run("pi_nominal", aircraft_overrides={"simulation.trim_mode": "frequency",
                                                        "wing.flap_amplitude_deg": 30.0,
                                                        "tail.actuator.pitch_max_rad": 1.0,
                                                        "mass.body_inertia": [0.003, 0.09, 0.09]})
    ac = s.plant.aircraft()
    assert ac.sim.trim_mode == "frequency" and ac.wing.flap_amplitude_rad == 30.0 * math.pi / 180.0
    assert ac.tail.pitch_max_rad == 1.0 and ac.mass.body_inertia_slug_ft2[1][1] == 0.09
    assert s.plant.aircraft_overrides == s.controller.aircraft_overrides
    assert dict(s.plant.aircraft_overrides)["mass.body_inertia"] == (0.003, 0.09, 0.09)


def test_the_spec_file_round_trips_and_loading_parses_nothing_else(tmp_path, monkeypatch):
    spec = R.resolve_run("pi_tail_half_midflight_abc", aircraft_overrides={"tail.actuator.pitch_rate_max_radps": 25.0},
                         controller_overrides={"adaptive_bias": {"learning_rate": 0.03}})
    path = spec.save(tmp_path / "spec.yaml")

    def no_parse(*a, **k):
        raise AssertionError("a node parsed the scenario or a config file again")
    monkeypatch.setattr(R, "load_scenario", no_parse)
    monkeypatch.setattr(mrac_mod, "load_controller_mapping", no_parse)
    import orni_control.core.specs as S
    monkeypatch.setattr(S, "controller_mapping", no_parse)
    back = R.load_spec(path)
    assert back == spec
    # what each node builds from its own section (plant: orni_sim, mrac/pilot: orni_control)
    d = R.load_yaml(path)
    assert PlantSpec.from_dict(d["plant"]) == spec.plant
    assert ControllerSpec.from_dict(d["controller"]) == spec.controller
    assert PilotSpec.from_dict(d["pilot"]) == spec.pilot
    assert back.plant.aircraft().tail.pitch_rate_max_radps == 25.0
    assert back.controller.config().adaptive_bias.learning_rate == 0.03


def test_nodes_and_batch_build_the_same_loop(tmp_path):
    """The plant, controller and pilot a node builds from the spec file fly the batch runner's first
    300 steps bit for bit (the loop as the SIL graph runs it: state -> ROS round trip -> mrac)."""
    spec = R.resolve_run("pi_tail_half_midflight_abc")
    res = run_lane(spec)
    loaded = R.load_spec(spec.save(tmp_path / "spec.yaml"))
    ps = loaded.plant.episode()                          # the plant node's side
    ctrl = loaded.controller.build()                     # the mrac node's
    pilot = loaded.pilot.build()                         # the pilot node's
    q = []
    for k in range(300):
        out = ps.begin_step()
        inp = controller_input_from_model(frames.ros_to_model(frames.plant_output_to_ros(out)))
        cmd = ctrl.update(inp, pilot.command(out.t_s))
        q.append(out.omega_body_radps[1])
        ps.advance(cmd.tail_pitch_rad, cmd.tail_roll_rad)
    assert np.array(q).tobytes() == res.series["q_radps"][:300].tobytes()


def test_bad_spec_files_are_one_line_errors(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("version: 99\n")
    with pytest.raises(ConfigError, match="'version'"):
        R.load_spec(p)
    spec = R.resolve_run("pd_nominal").to_dict()
    spec["plant"]["physics_dt_s"] = 1.0
    with pytest.raises(ConfigError, match="plant.physics_dt_s"):
        R.spec_from_dict(spec)
    spec = R.resolve_run("pd_nominal").to_dict()
    spec["controller"]["mapping"]["pd"]["kd"] = "x"
    with pytest.raises(ConfigError, match="pd.kd"):
        R.spec_from_dict(spec)
    assert math.isfinite(R.resolve_run("pd_nominal").control_dt_s)


def test_controller_config_is_validated_once_per_mapping_and_bad_ones_fail_every_time(tmp_path):
    """ControllerSpec.config caches the validated (frozen) config per distinct mapping: the same spec
    gives the same object, another gain another config; a bad mapping raises its one-line error on
    every call (nothing cached)."""
    spec = R.resolve_run("default").controller
    a, b = spec.config(), spec.config()
    assert a is b and dataclasses.is_dataclass(a)
    m = dict(spec.mapping)
    m["pi"] = {**m["pi"], "kp_per_s": m["pi"]["kp_per_s"] * 2}
    other = dataclasses.replace(spec, mapping=m).config()
    assert other is not a and other.pi.kp_per_s == 2 * a.pi.kp_per_s
    bad = dataclasses.replace(spec, mapping={**spec.mapping, "pi": {**spec.mapping["pi"], "kp_per_s": "fast"}})
    for _ in range(2):
        with pytest.raises(ConfigError, match="kp_per_s"):
            bad.config()
