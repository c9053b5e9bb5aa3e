"""The plant node's parameters: the table, their validation, and the run they resolve to.

Parameters (``--ros-args -p name:=value`` or ``--params-file FILE``):

======================  ==========  ==========================================================
name                    default     meaning (unit)
======================  ==========  ==========================================================
run_spec                ""          a resolved run (``orni run`` writes it: ``orni.runspec``); when set, the
                                    scenario, aircraft and rate parameters below must stay unset
scenario                default     scenario name (config/scenarios/<name>.yaml) or YAML path
aircraft_config         ""          aircraft YAML path ("" = embedded config/slowhawk.yaml)
physics_dt_s            (scenario)  RK4 physics step (s)
substeps                (scenario)  physics steps per control step (control step = substeps * physics_dt_s)
duration_s              (scenario)  sim time to run (s); 0 = until stopped
cm_alpha_scale          (scenario)  failure s_A from t = 0 (unitless, 1 = nominal)
tail_effectiveness      (scenario)  failure s_B from t = 0 (unitless, 1 = nominal)
timing                  lockstep    ``lockstep`` or ``realtime``
command_timeout_s       0.5         wall time without a valid command before the failsafe (s); lockstep: not for
                                    state 0, which waits up to startup_timeout_s (no failsafe at t = 0)
failsafe_command        hold        ``hold`` (last valid command) or ``trim`` (trim tail angle, 0 roll)
failsafe_action         end         ``end`` or ``continue``
failsafe_end_after_s    2.0         with ``end``: sim time in failsafe before the run ends (s)
failsafe_step_wait_s    0.0         lockstep failsafe: wall wait per step for a command (s; 0 = one control step)
tail_pitch_min_rad      (aircraft)  accepted tail setting angle range (rad); default tail.actuator of the aircraft;
tail_pitch_max_rad      (aircraft)  setting them sets the plant's actuator limits too
tail_roll_limit_rad     (aircraft)  accepted |tail roll| (rad)
startup_timeout_s       30.0        wall time to wait for the controller at start-up (s), and, lockstep, for the
                                    answer to state 0 (published again every second until it comes)
min_state_subscribers   2           matched /orni/state subscriptions to wait for (mrac, pilot; + recorders, viewers)
min_clock_subscribers   0           matched /clock subscriptions to wait for (no orni node subscribes /clock)
min_recorders           0           recorders that must be subscribed to the command/status topics too
startup_settle_s        0.1         extra wall time after everything matched (s)
spin_margin_s           0.0005      real time: wake this long before each deadline, then busy-spin (s)
stop_on_divergence      true        end the run when the state leaves the divergence envelope
result_file             ""          write the State stream + summary here at exit (.npz; "" = none)
run_id                  0           the run's id (orni_sim.ros.topics.RUN_ID): commands of another run are counted
                                    (``commands_foreign``) and ignored
======================  ==========  ==========================================================
"""
from __future__ import annotations

from dataclasses import dataclass

from orni_sim.base.configio import load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.schema import bounds
from orni_sim.plant_run import FailsafePolicy, PlantSpec, TailLimits
from orni_sim.model.aircraft import resolve_aircraft
from orni_sim.ros.topics import RUN_ID_MAX
from orni_sim.scenario import Failure, Rates, load_scenario

_UNSET = None
#: the parameters that define the run; with ``run_spec`` they come from the spec instead
RUN_PARAMS = ("physics_dt_s", "substeps", "duration_s", "cm_alpha_scale", "tail_effectiveness")

PARAMETERS = [
    ("run_spec", "", "resolved run spec YAML (orni run writes it); empty = from the parameters below"),
    ("scenario", "default", "scenario name or YAML path"),
    ("aircraft_config", "", "aircraft YAML path; empty = embedded config/slowhawk.yaml"),
    ("timing", "lockstep", "lockstep | realtime"),
    ("physics_dt_s", _UNSET, "RK4 physics step (s); unset = from the scenario"),
    ("substeps", _UNSET, "physics steps per control step; unset = from the scenario"),
    ("duration_s", _UNSET, "sim time to run (s); 0 = until stopped; unset = from the scenario"),
    ("cm_alpha_scale", _UNSET, "failure s_A from t = 0 (unitless, 1 = nominal); unset = scenario"),
    ("tail_effectiveness", _UNSET, "failure s_B from t = 0 (unitless, 1 = nominal); unset = scenario"),
    ("command_timeout_s", 0.5, "wall time without a valid tail command before the failsafe (s); lockstep state 0 "
                               "waits startup_timeout_s instead"),
    ("failsafe_command", "hold", "hold | trim"),
    ("failsafe_action", "end", "end | continue"),
    ("failsafe_end_after_s", 2.0, "failsafe_action end: sim time in failsafe before the run ends (s)"),
    ("failsafe_step_wait_s", 0.0, "lockstep failsafe: wall time to wait per step for a command (s); 0 = one control step"),
    ("tail_pitch_min_rad", _UNSET, "smallest accepted tail setting angle (rad); unset = aircraft tail.actuator"),
    ("tail_pitch_max_rad", _UNSET, "largest accepted tail setting angle (rad); unset = aircraft tail.actuator"),
    ("tail_roll_limit_rad", _UNSET, "largest accepted |tail roll angle| (rad); unset = aircraft tail.actuator"),
    ("startup_timeout_s", 30.0, "wall time to wait for the controller at start-up, and (lockstep) for the answer "
                                "to state 0 (s)"),
    ("min_state_subscribers", 2, "matched /orni/state subscriptions to wait for at start-up (the mrac, the pilot)"),
    ("min_clock_subscribers", 0, "matched /clock subscriptions to wait for at start-up (no orni node subscribes it)"),
    ("min_recorders", 0, "start-up: recorders that must subscribe to /orni/tail_cmd, /orni/pilot_cmd and "
                         "/orni/controller_status before state 0 (orni run: 1 when recording)"),
    ("startup_settle_s", 0.1, "wall time to wait after everything matched (s)"),
    ("spin_margin_s", 0.0005, "real time: wake this long before a deadline, then busy-spin (s)"),
    ("stop_on_divergence", True, "end the run when the state leaves the divergence envelope"),
    ("result_file", "", "State stream + summary at exit (.npz); empty = none"),
    ("run_id", 0, "the run's id (orni run sets it); tail commands of another run are counted and ignored"),
]


def resolve(v) -> dict:
    """Validated parameter values (raises ConfigError naming the bad parameter)."""
    out = {
        "run_spec": v.string("run_spec"),
        "scenario": v.string("scenario"),
        "aircraft_config": v.string("aircraft_config"),
        "timing": v.choice("timing", ["lockstep", "realtime"]),
        "physics_dt_s": v.optional("physics_dt_s", v.number, **bounds(Rates, "physics_dt_s")),
        "substeps": v.optional("substeps", v.integer, **bounds(Rates, "substeps")),
        "duration_s": v.optional("duration_s", v.number, min=0.0, max=1e6),
        "cm_alpha_scale": v.optional("cm_alpha_scale", v.number, **bounds(Failure, "cm_alpha_scale")),
        "tail_effectiveness": v.optional("tail_effectiveness", v.number, **bounds(Failure, "tail_effectiveness")),
        "command_timeout_s": v.number("command_timeout_s", min=0.0, exclusive_min=True, max=3600.0),
        "failsafe_command": v.choice("failsafe_command", ["hold", "trim"]),
        "failsafe_action": v.choice("failsafe_action", ["end", "continue"]),
        "failsafe_end_after_s": v.number("failsafe_end_after_s", min=0.0, max=1e6),
        "failsafe_step_wait_s": v.number("failsafe_step_wait_s", min=0.0, max=60.0),
        "tail_pitch_min_rad": v.optional("tail_pitch_min_rad", v.number, min=-3.2, max=3.2),
        "tail_pitch_max_rad": v.optional("tail_pitch_max_rad", v.number, min=-3.2, max=3.2),
        "tail_roll_limit_rad": v.optional("tail_roll_limit_rad", v.number, min=0.0, max=3.2),
        "startup_timeout_s": v.number("startup_timeout_s", min=0.0, exclusive_min=True, max=3600.0),
        "min_state_subscribers": v.integer("min_state_subscribers", min=0, max=100),
        "min_clock_subscribers": v.integer("min_clock_subscribers", min=0, max=100),
        "min_recorders": v.integer("min_recorders", min=0, max=100),
        "startup_settle_s": v.number("startup_settle_s", min=0.0, max=60.0),
        "spin_margin_s": v.number("spin_margin_s", min=0.0, max=0.1),
        "stop_on_divergence": v.boolean("stop_on_divergence"),
        "result_file": v.string("result_file"),
        "run_id": v.integer("run_id", min=0, max=RUN_ID_MAX),
    }
    lo, hi = out["tail_pitch_min_rad"], out["tail_pitch_max_rad"]
    if lo is not None and hi is not None and not hi > lo:
        raise ConfigError("parameters: 'tail_pitch_max_rad': must be > tail_pitch_min_rad")
    return out


@dataclass
class PlantRun:
    """What the node flies: the plant spec, its aircraft, the gate's limits and the failsafe policy."""
    spec: PlantSpec
    aircraft: object
    limits: TailLimits
    policy: FailsafePolicy


def in_force(run: PlantRun, p: dict) -> tuple:
    """(the values the plant flies with, where they came from): for the resolved-parameter log line."""
    t = run.aircraft.tail
    force = {"scenario": run.spec.scenario, "duration_s": run.spec.duration_s,
             "physics_dt_s": run.spec.physics_dt_s, "substeps": run.spec.substeps,
             "control_rate_hz": 1.0 / run.spec.control_dt_s,     # the derived rate
             "tail_pitch_min_rad": t.pitch_min_rad, "tail_pitch_max_rad": t.pitch_max_rad,
             "tail_roll_limit_rad": t.roll_limit_rad}
    return force, (f"run_spec {p['run_spec']}" if p["run_spec"] else f"scenario {run.spec.scenario}, aircraft config")


def plant_run(p: dict) -> PlantRun:
    """The node's run from its parameters: the ``run_spec`` file's plant section as it is, or the
    scenario resolved here (standalone ``ros2 run orni_sim plant``)."""
    if p["run_spec"]:
        given = [k for k in RUN_PARAMS if p[k] is not None] + (["aircraft_config"] if p["aircraft_config"] else [])
        if given:
            raise ConfigError(f"parameters: '{given[0]}': comes from run_spec ({p['run_spec']}); leave it unset")
        d = load_yaml(p["run_spec"])
        if "plant" not in d:
            raise ConfigError(f"{p['run_spec']}: 'plant': missing required key (not an orni run spec)")
        spec = PlantSpec.from_dict(d["plant"], p["run_spec"])
    else:
        sc = load_scenario(p["scenario"] or "default")
        spec = PlantSpec.from_scenario(sc, p["aircraft_config"], None, p["physics_dt_s"], p["substeps"])
        fl = list(spec.failures)
        if p["cm_alpha_scale"] is not None or p["tail_effectiveness"] is not None:
            fl = ([f for f in fl if f.t_s <= 0.0] + [Failure(t_s=0.0, cm_alpha_scale=p["cm_alpha_scale"], tail_effectiveness=p["tail_effectiveness"])]
                  + [f for f in fl if f.t_s > 0.0])
        dur = spec.duration_s if p["duration_s"] is None else p["duration_s"]
        spec = PlantSpec(spec.scenario, spec.aircraft_source, spec.aircraft_overrides, spec.physics_dt_s,
                         spec.substeps, dur, tuple(fl), spec.initial_condition)
    ac = resolve_aircraft(spec.aircraft_source, dict(spec.aircraft_overrides))
    t = ac.tail
    lim = TailLimits(t.pitch_min_rad if p["tail_pitch_min_rad"] is None else p["tail_pitch_min_rad"],
                     t.pitch_max_rad if p["tail_pitch_max_rad"] is None else p["tail_pitch_max_rad"],
                     t.roll_limit_rad if p["tail_roll_limit_rad"] is None else p["tail_roll_limit_rad"])
    if not lim.pitch_max_rad > lim.pitch_min_rad:
        raise ConfigError("parameters: 'tail_pitch_max_rad': must be > tail_pitch_min_rad")
    # the node's limits ARE the plant's actuator limits (one rule: model.tail.command_within_limits)
    ac = ac.replace(**{"tail.pitch_min_rad": lim.pitch_min_rad, "tail.pitch_max_rad": lim.pitch_max_rad,
                       "tail.roll_limit_rad": lim.roll_limit_rad})
    policy = FailsafePolicy(p["failsafe_command"], p["failsafe_action"], p["failsafe_end_after_s"])
    return PlantRun(spec, ac, lim, policy)
