"""The pilot node's parameters: the table, their validation, and the command they resolve to.

Parameters (``--ros-args -p name:=value`` or ``--params-file FILE``).  With a ``scenario`` (default
``default``) its ``pilot`` section is the base and any parameter set here overrides one field; with
``scenario:=''`` the parameters alone define the command (unset ones take the defaults in brackets).

=================  ===========  ===================================================
name               default      meaning (unit)
=================  ===========  ===================================================
run_spec           ""           a resolved run (``orni run`` writes it): its pilot section and control step; when
                                set, the scenario, command and control_dt_s parameters must stay unset
scenario           default      scenario name or YAML path ("" = the parameters below)
command            (scenario)   ``doublet``, ``step``, ``ramp``, ``csv`` or ``none`` [doublet]
amplitude_radps    (scenario)   doublet / step amplitude, nose-up positive, thesis sign (rad/s) [0.1]
start_s            (scenario)   sim time the command starts (s) [20.0]
half_duration_s    (scenario)   doublet: duration of each half (s) [1.5]
slope_radps2       (scenario)   ramp: slope (rad/s^2) [0.1]
end_s              (scenario)   ramp: sim time the ramp stops rising (s) [start_s + 1]
csv_file           (scenario)   csv: file of ``t_s, q_cmd_radps`` rows
timing             lockstep     ``lockstep`` (commands by step, ahead of the plant) or ``realtime`` (on each State)
rate_hz            200.0        realtime: most commands per sim second (Hz)
control_dt_s       (scenario)   control step (s): lockstep look-ahead time, realtime ``step`` field
lookahead          true         lockstep: publish ahead of the plant (see above); false: answer tick k with k
lookahead_steps    200          lockstep: how far ahead (steps; raised to 1.5 x the steps in 0.5 s if smaller)
min_cmd_subscribers 1           lockstep: /orni/pilot_cmd subscriptions (mrac + recorders) before subscribing /orni/state
run_id             0            the run's id (orni_sim.ros.topics.RUN_ID): States of another run are counted and ignored
=================  ===========  ===================================================
"""
from __future__ import annotations

from orni_control.core.specs import PilotSpec
from orni_sim.base.configio import load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.schema import as_mapping, bounds
from orni_sim.plant_run import PlantSpec
from orni_sim.ros.topics import RUN_ID_MAX
from orni_sim.scenario import DoubletPilot, RampPilot, load_scenario

COMMANDS = ("doublet", "step", "ramp", "csv", "none")

PARAMETERS = [
    ("run_spec", "", "resolved run spec YAML (orni run writes it); empty = from the parameters below"),
    ("scenario", "default", "scenario whose pilot section is the base; empty = the parameters alone"),
    ("command", None, "doublet | step | ramp | csv | none; unset = from the scenario"),
    ("amplitude_radps", None, "doublet/step amplitude, nose-up positive, thesis sign (rad/s)"),
    ("start_s", None, "sim time the command starts (s)"),
    ("half_duration_s", None, "doublet: duration of each half (s)"),
    ("slope_radps2", None, "ramp: slope (rad/s^2)"),
    ("end_s", None, "ramp: sim time the ramp stops rising (s)"),
    ("csv_file", None, "csv: file of t_s, q_cmd_radps rows"),
    ("timing", "lockstep", "lockstep | realtime"),
    ("rate_hz", 200.0, "realtime: most commands per sim second (Hz)"),
    ("control_dt_s", None, "control step (s); unset = from the scenario rates (physics_dt_s * substeps)"),
    ("lookahead", True, "lockstep: publish the commands up to lookahead_steps ahead, topped up twice per sim "
                        "second (false: answer each State k with the command for k)"),
    ("lookahead_steps", 200, "lockstep look-ahead: commands published ahead of the plant (steps; at least "
                             "1.5 x the steps in 0.5 s)"),
    ("min_cmd_subscribers", 1, "lockstep: matched /orni/pilot_cmd subscriptions (mrac + recorders) before "
                               "subscribing to /orni/state"),
    ("run_id", 0, "the run's id (orni run sets it); States of another run are counted and ignored"),
]

#: parameter -> key of the scenario's pilot section
_SPEC_KEYS = {"amplitude_radps": "amplitude_radps", "start_s": "start_s", "half_duration_s": "half_duration_s",
              "slope_radps2": "slope_radps2", "end_s": "end_s", "csv_file": "file"}
#: defaults when the parameters alone define the command: the doublet's own (orni_sim.scenario.DoubletPilot)
_DEFAULTS = {**as_mapping(DoubletPilot()), "slope_radps2": 0.1}
_NEEDS = {"doublet": ("amplitude_radps", "start_s", "half_duration_s"), "step": ("amplitude_radps", "start_s"),
          "ramp": ("slope_radps2", "start_s", "end_s"), "csv": ("csv_file",), "none": ()}


def resolve(v) -> dict:
    """Validated parameters and the resolved pilot spec (raises ConfigError naming the bad parameter)."""
    out = {
        "run_spec": v.string("run_spec"),
        "scenario": v.string("scenario"),
        "command": v.optional("command", v.choice, COMMANDS),
        "amplitude_radps": v.optional("amplitude_radps", v.number, **bounds(DoubletPilot, "amplitude_radps")),
        "start_s": v.optional("start_s", v.number, **bounds(DoubletPilot, "start_s")),
        "half_duration_s": v.optional("half_duration_s", v.number, **bounds(DoubletPilot, "half_duration_s")),
        "slope_radps2": v.optional("slope_radps2", v.number, **bounds(RampPilot, "slope_radps2")),
        "end_s": v.optional("end_s", v.number, **bounds(RampPilot, "end_s")),
        "csv_file": v.optional("csv_file", v.string),
        "timing": v.choice("timing", ["lockstep", "realtime"]),
        "rate_hz": v.number("rate_hz", min=0.0, exclusive_min=True, max=10000.0),
        "control_dt_s": v.optional("control_dt_s", v.number, min=1e-5, max=1.0),
        "lookahead": v.boolean("lookahead"),
        "lookahead_steps": v.integer("lookahead_steps", min=1, max=5000),
        "min_cmd_subscribers": v.integer("min_cmd_subscribers", min=0, max=100),
        "run_id": v.integer("run_id", min=0, max=RUN_ID_MAX),
    }
    spec = {"type": "doublet"}
    if out["run_spec"]:
        given = [k for k in ("command", "control_dt_s", *_SPEC_KEYS) if out[k] is not None]
        if given:
            raise ConfigError(f"parameters: '{given[0]}': comes from run_spec ({out['run_spec']}); leave it unset")
        d = load_yaml(out["run_spec"])
        if "pilot" not in d:
            raise ConfigError(f"{out['run_spec']}: 'pilot': missing required key (not an orni run spec)")
        ps = PilotSpec.from_dict(d["pilot"], out["run_spec"])
        out.update(command=ps.pilot["type"], control_dt_s=ps.control_dt_s, spec=dict(ps.pilot))
        return out
    if out["scenario"]:
        sc = load_scenario(out["scenario"])
        if out["control_dt_s"] is None:
            out["control_dt_s"] = PlantSpec.from_scenario(sc).control_dt_s   # exactly as Plant.control_dt_s
        spec = dict(sc.pilot)
        if "file" in spec:
            spec["csv_file"] = spec.pop("file")
        spec = {("csv_file" if k == "file" else k): val for k, val in spec.items()}
    if out["command"] is not None and out["command"] != spec["type"]:
        spec = {"type": out["command"]}  # another command type: its fields come from the parameters
    if out["control_dt_s"] is None:
        out["control_dt_s"] = 0.005
    t = spec["type"]
    for k in _NEEDS[t]:
        if out[k] is not None:
            spec[k] = out[k]
        elif k not in spec:
            if k in _DEFAULTS:
                spec[k] = _DEFAULTS[k]
            elif k == "end_s":
                spec[k] = spec["start_s"] + 1.0
            else:
                raise ConfigError(f"parameters: '{k}': required when command is {t}")
    if t == "ramp" and not spec["end_s"] > spec["start_s"]:
        raise ConfigError("parameters: 'end_s': must be > start_s")
    out["command"] = t
    for k in _NEEDS[t]:
        out[k] = spec[k]
    out["spec"] = {("file" if k == "csv_file" else k): val for k, val in spec.items()}
    return out
