"""``ros2 run orni_sim plant`` -- the plant node: the flight model on ROS, lockstep or real time.

Publishes ``/orni/state`` (orni_msgs/State) and ``/clock`` (rosgraph_msgs/Clock, sim time) once per
control step, subscribes ``/orni/tail_cmd`` (orni_msgs/TailCommand) and serves
``/orni/plant/set_failure`` (orni_msgs/SetFailure).  QoS: reliable, keep-last 1000, volatile
(README "Topics").  The model is ``orni_sim.model.plant.Plant``, built and reset exactly as
``orni.batch`` does it (same scenario, same rates, same initial state, same failure schedule), and
every output goes through ``orni_sim.ros.frames.plant_output_to_ros`` -- so a lockstep run publishes
bit-for-bit the states ``orni sim`` computes.

Timing (``timing``)
-------------------
* ``lockstep`` (default): state k is published, then the plant waits for the TailCommand with
  ``step == k``; only then does it advance to k+1.  Start-up: the plant waits until
  ``/orni/tail_cmd`` has a matched publisher, ``/orni/state`` has ``min_state_subscribers``
  matched subscriptions (the mrac; ``orni run`` adds the recorder and viewer) and ``/clock``
  ``min_clock_subscribers`` (the pilot; + the recorder),
  the graph shows ``min_recorders`` extra subscriptions on ``/orni/tail_cmd`` (beyond the plant),
  ``/orni/pilot_cmd`` (beyond the mrac) and ``/orni/controller_status`` -- so a recording holds
  every command from step 0 --, then ``startup_settle_s`` more, then publishes state 0.  Nothing matched within
  ``startup_timeout_s`` -> one error line, exit 2.
* ``realtime``: the plant steps on a wall-clock grid t0 + k dt (it sleeps in ``spin_once`` until
  the deadline minus ``spin_margin_s``, then spins without blocking until the deadline) with the
  latest valid command.  A command answering state k that has not arrived by the next tick
  counts as late; a tick that starts a full period late counts as an overrun (the grid is then
  re-anchored), and so does a step whose own work runs past the next deadline -- the summary
  counts the two kinds apart (``step_overruns_late_wakeup``: the scheduler woke the plant late;
  ``step_overruns_past_deadline``: the step itself -- its work, or a preemption during it --
  ended past the next deadline).  The exit summary gives step-period jitter and state-to-command
  latency.

Failsafe (command timeout) -- documented behaviour
--------------------------------------------------
No valid command for ``command_timeout_s`` (wall): the plant enters failsafe: State.failsafe_active
is true, State.commands_late counts every step that went without its command, and the tail gets
``failsafe_command`` (``hold``: the last valid command, default; ``trim``: the trim tail angle and 0
roll).  In lockstep, a plant in failsafe no longer waits the full timeout per step: it waits
``failsafe_step_wait_s`` (default: one control period) of wall time per step for a command, i.e. it
flies on at about real time.  A valid command for the current step, or for a state newer than any
answered before, ends the failsafe: a restarted controller takes over, and the next state again
waits the full ``command_timeout_s``.
``failsafe_action``: ``end`` (default) ends the run after ``failsafe_end_after_s`` of sim time in
failsafe, exit status 3 and one line ``plant: error: failsafe: ...``; ``continue`` flies on to the
end of the scenario.

Bad commands: NaN / inf / out of [tail_pitch_min_rad, tail_pitch_max_rad] or |roll| >
``tail_roll_limit_rad``, or a ``step`` ahead of the current state, are rejected and counted in
State.commands_rejected; the last valid command is held.  In lockstep a rejected command for step
k still answers state k (the plant advances with the held command: the controller did answer).

Failures: the scenario's ``failures`` list (each at its onset t_s, applied at the first step with
t_k >= t_s, as orni.batch does); ``cm_alpha_scale`` / ``tail_effectiveness`` parameters (applied at
t = 0 after the scenario's t = 0 entries); the set_failure service at run time.  A change is
applied at the next step boundary: State k+1's ``failures`` are the scales used from t_{k+1} on.

End: after the answer to state N (N = duration_s / dt) the plant exits 0; divergence (the
envelope of ``orni_sim.scenario.DIVERGENCE_LIMITS``) also ends the run, exit 0, with a log line.
``result_file``: every published State as columns (.npz, see ``orni_sim.ros.wire``) plus a
JSON summary (counters, divergence, real-time figures), written at exit, also on SIGINT/SIGTERM.
Memory stays flat however long the run: the State columns, the tick times and the latencies are
kept in 4096-row blocks that spill to an anonymous temporary file beside ``result_file`` (or in
the temp dir); the file is written one column at a time at exit.

Parameters (``--ros-args -p name:=value`` or ``--params-file FILE``); "(scenario)" = from the scenario.

======================  ==========  ==========================================================
name                    default     meaning (unit)
======================  ==========  ==========================================================
scenario                default     scenario name (config/scenarios/<name>.yaml) or YAML path
aircraft_config         ""          aircraft YAML path ("" = embedded config/slowhawk.yaml)
timing                  lockstep    ``lockstep`` or ``realtime``
physics_dt_s            (scenario)  RK4 physics step (s)
substeps                (scenario)  physics steps per control step (control step = substeps * physics_dt_s)
duration_s              (scenario)  sim time to run (s); 0 = until stopped
cm_alpha_scale          (scenario)  failure s_A from t = 0 (unitless, 1 = nominal)
tail_effectiveness      (scenario)  failure s_B from t = 0 (unitless, 1 = nominal)
command_timeout_s       0.5         wall time without a valid command before the failsafe (s)
failsafe_command        hold        ``hold`` (last valid command) or ``trim`` (trim tail angle, 0 roll)
failsafe_action         end         ``end`` or ``continue``
failsafe_end_after_s    2.0         with ``end``: sim time in failsafe before the run ends (s)
failsafe_step_wait_s    0.0         lockstep failsafe: wall wait per step for a command (s; 0 = one control step)
tail_pitch_min_rad      (aircraft)  accepted tail setting angle range (rad); default tail.actuator of the aircraft
tail_pitch_max_rad      (aircraft)
tail_roll_limit_rad     (aircraft)  accepted |tail roll| (rad)
startup_timeout_s       30.0        wall time to wait for the controller at start-up (s)
min_state_subscribers   1           matched /orni/state subscriptions to wait for (the mrac; + recorders, viewers)
min_clock_subscribers   1           matched /clock subscriptions to wait for (the pilot; + recorders)
min_recorders           0           recorders that must be subscribed to the command/status topics too
startup_settle_s        0.1         extra wall time after everything matched (s)
spin_margin_s           0.0005      real time: wake this long before each deadline, then busy-spin (s)
stop_on_divergence      true        end the run when the state leaves the divergence envelope
result_file             ""          write the State stream + summary here at exit (.npz; "" = none)
======================  ==========  ==========================================================
"""
from __future__ import annotations

import math
import sys
import time

from orni_sim.base.errors import ConfigError, OrniError
from orni_sim.model.tail import command_within_limits
from orni_sim.ros.runner import declare_parameters, format_params, run_node, stop_requested
from orni_sim.ros.runner import cpu_s as _cpu_s

PROG = "plant"
NODE_NAME = "plant"
EXIT_FAILSAFE = 3
_UNSET = None

PARAMETERS = [
    ("scenario", "default", "scenario name or YAML path"),
    ("aircraft_config", "", "aircraft YAML path; empty = embedded config/slowhawk.yaml"),
    ("timing", "lockstep", "lockstep | realtime"),
    ("physics_dt_s", _UNSET, "RK4 physics step (s); unset = from the scenario"),
    ("substeps", _UNSET, "physics steps per control step; unset = from the scenario"),
    ("duration_s", _UNSET, "sim time to run (s); 0 = until stopped; unset = from the scenario"),
    ("cm_alpha_scale", _UNSET, "failure s_A from t = 0 (unitless, 1 = nominal); unset = scenario"),
    ("tail_effectiveness", _UNSET, "failure s_B from t = 0 (unitless, 1 = nominal); unset = scenario"),
    ("command_timeout_s", 0.5, "wall time without a valid tail command before the failsafe (s)"),
    ("failsafe_command", "hold", "hold | trim"),
    ("failsafe_action", "end", "end | continue"),
    ("failsafe_end_after_s", 2.0, "failsafe_action end: sim time in failsafe before the run ends (s)"),
    ("failsafe_step_wait_s", 0.0, "lockstep failsafe: wall time to wait per step for a command (s); 0 = one control step"),
    ("tail_pitch_min_rad", _UNSET, "smallest accepted tail setting angle (rad); unset = aircraft tail.actuator"),
    ("tail_pitch_max_rad", _UNSET, "largest accepted tail setting angle (rad); unset = aircraft tail.actuator"),
    ("tail_roll_limit_rad", _UNSET, "largest accepted |tail roll angle| (rad); unset = aircraft tail.actuator"),
    ("startup_timeout_s", 30.0, "wall time to wait for the controller at start-up (s)"),
    ("min_state_subscribers", 1, "matched /orni/state subscriptions to wait for at start-up (the mrac)"),
    ("min_clock_subscribers", 1, "matched /clock subscriptions to wait for at start-up (the pilot)"),
    ("min_recorders", 0, "start-up: recorders that must subscribe to /orni/tail_cmd, /orni/pilot_cmd and "
                         "/orni/controller_status before state 0 (orni run: 1 when recording)"),
    ("startup_settle_s", 0.1, "wall time to wait after everything matched (s)"),
    ("spin_margin_s", 0.0005, "real time: wake this long before a deadline, then busy-spin (s)"),
    ("stop_on_divergence", True, "end the run when the state leaves the divergence envelope"),
    ("result_file", "", "State stream + summary at exit (.npz); empty = none"),
]


def load_scenario_for_node(name_or_path: str):
    """The scenario (orni_sim.scenario: data only, shared by every layer)."""
    from orni_sim.scenario import load_scenario
    return load_scenario(name_or_path)


def resolve(v) -> dict:
    """Validated parameter values (raises ConfigError naming the bad parameter)."""
    def opt(name, fn):
        return fn() if v.raw(name, None) is not None else None

    out = {
        "scenario": v.string("scenario"),
        "aircraft_config": v.string("aircraft_config"),
        "timing": v.choice("timing", ["lockstep", "realtime"]),
        "physics_dt_s": opt("physics_dt_s", lambda: v.number("physics_dt_s", min=1e-5, max=0.05)),
        "substeps": opt("substeps", lambda: v.integer("substeps", min=1, max=1000)),
        "duration_s": opt("duration_s", lambda: v.number("duration_s", min=0.0, max=1e6)),
        "cm_alpha_scale": opt("cm_alpha_scale", lambda: v.number("cm_alpha_scale", min=-10.0, max=10.0)),
        "tail_effectiveness": opt("tail_effectiveness", lambda: v.number("tail_effectiveness", min=-10.0, max=10.0)),
        "command_timeout_s": v.number("command_timeout_s", min=0.0, exclusive_min=True, max=3600.0),
        "failsafe_command": v.choice("failsafe_command", ["hold", "trim"]),
        "failsafe_action": v.choice("failsafe_action", ["end", "continue"]),
        "failsafe_end_after_s": v.number("failsafe_end_after_s", min=0.0, max=1e6),
        "failsafe_step_wait_s": v.number("failsafe_step_wait_s", min=0.0, max=60.0),
        "tail_pitch_min_rad": opt("tail_pitch_min_rad", lambda: v.number("tail_pitch_min_rad", min=-3.2, max=3.2)),
        "tail_pitch_max_rad": opt("tail_pitch_max_rad", lambda: v.number("tail_pitch_max_rad", min=-3.2, max=3.2)),
        "tail_roll_limit_rad": opt("tail_roll_limit_rad", lambda: v.number("tail_roll_limit_rad", min=0.0, max=3.2)),
        "startup_timeout_s": v.number("startup_timeout_s", min=0.0, exclusive_min=True, max=3600.0),
        "min_state_subscribers": v.integer("min_state_subscribers", min=0, max=100),
        "min_clock_subscribers": v.integer("min_clock_subscribers", min=0, max=100),
        "min_recorders": v.integer("min_recorders", min=0, max=100),
        "startup_settle_s": v.number("startup_settle_s", min=0.0, max=60.0),
        "spin_margin_s": v.number("spin_margin_s", min=0.0, max=0.1),
        "stop_on_divergence": v.boolean("stop_on_divergence"),
        "result_file": v.string("result_file"),
    }
    lo, hi = out["tail_pitch_min_rad"], out["tail_pitch_max_rad"]
    if lo is not None and hi is not None and not hi > lo:
        raise ConfigError("parameters: 'tail_pitch_max_rad': must be > tail_pitch_min_rad")
    return out


def resolve_with_scenario(p: dict) -> tuple:
    """Fill the "(scenario)" parameters from the scenario; returns (params, scenario, aircraft)."""
    sc = load_scenario_for_node(p["scenario"] or "default")
    from orni_sim.model.aircraft import load_aircraft

    ac = load_aircraft(p["aircraft_config"] or None)
    p = dict(p)
    if p["physics_dt_s"] is None:
        p["physics_dt_s"] = sc.physics_dt_s if sc.physics_dt_s is not None else ac.sim.physics_dt_s
    if p["substeps"] is None:
        p["substeps"] = sc.substeps if sc.substeps is not None else ac.sim.substeps
    if p["duration_s"] is None:
        p["duration_s"] = sc.duration_s
    for key, val in (("tail_pitch_min_rad", ac.tail.pitch_min_rad), ("tail_pitch_max_rad", ac.tail.pitch_max_rad),
                     ("tail_roll_limit_rad", ac.tail.roll_limit_rad)):
        if p[key] is None:
            p[key] = val       # the actuator limits of the aircraft (tail.actuator)
    if not p["tail_pitch_max_rad"] > p["tail_pitch_min_rad"]:
        raise ConfigError("parameters: 'tail_pitch_max_rad': must be > tail_pitch_min_rad")
    # the node's limits ARE the plant's actuator limits (one rule: model.tail.command_within_limits)
    ac = ac.replace(**{"tail.pitch_min_rad": p["tail_pitch_min_rad"], "tail.pitch_max_rad": p["tail_pitch_max_rad"],
                       "tail.roll_limit_rad": p["tail_roll_limit_rad"]})
    p["control_rate_hz"] = 1.0 / (p["physics_dt_s"] * p["substeps"])  # derived, for the log
    return p, sc, ac


def _percentiles(x, ps=(50, 99)):
    import numpy as np

    a = np.asarray(x, dtype=float)
    if a.size == 0:
        return {f"p{p}": None for p in ps}
    return {f"p{p}": float(np.percentile(a, p)) for p in ps}


def _make_node_class():
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from orni_msgs.msg import State, TailCommand
    from orni_msgs.srv import SetFailure

    from orni_sim.ros import frames
    from orni_sim.ros import runner as C
    from orni_sim.ros import topics as T
    from orni_sim.ros.wire import SeriesLog, SpillRows, StateValues, WirePublisher, WireReader, stamp_ns

    class PlantNode(Node):
        def __init__(self):
            super().__init__(NODE_NAME)
            p = resolve(declare_parameters(self, PARAMETERS))
            p, sc, ac = resolve_with_scenario(p)
            self.params = p
            self.get_logger().info(f"resolved parameters: {format_params(p)}")
            self.sc = sc
            self.exit_status = None
            self._build_model(ac)
            qos = T.qos_reliable()
            self.pub_state = self.create_publisher(State, T.TOPIC_STATE, qos)
            self.pub_clock = self.create_publisher(Clock, T.TOPIC_CLOCK, qos)
            # serialized messages (orni_sim.ros.cdr): State packed straight to CDR, TailCommand
            # read straight from it -- no message objects on the step path; each layout is
            # self-checked against rclpy's serializer, the message-object path otherwise
            self.state_wire = WirePublisher(self.pub_state, State, {"header.frame_id": "world"})
            self.state_values = StateValues(self.state_wire.names)
            self.clock_wire = WirePublisher(self.pub_clock, Clock)
            self.cmd_reader = WireReader(TailCommand)
            ci = self.cmd_reader.index
            self._cmd_ix = (ci["step"], ci["tail_pitch_rad"], ci["tail_roll_rad"])
            self.sub_cmd = self.create_subscription(TailCommand, T.TOPIC_TAIL_CMD, self._on_cmd_raw, qos, raw=True)
            self.srv = self.create_service(SetFailure, T.SRV_SET_FAILURE, self._on_set_failure)
            # every series spills to disk in 4096-row blocks: memory stays flat however long the run
            import tempfile
            from pathlib import Path

            spill = Path(p["result_file"]).resolve().parent if p["result_file"] else Path(tempfile.gettempdir())
            self.log = SeriesLog(spill_dir=spill) if p["result_file"] else None
            if self.log is not None:
                self.log.set_layout(self.state_wire.names, self.state_wire.kinds)
            # health
            self.rejected = 0
            self.late = 0
            self.overruns = 0
            self.overruns_wakeup = 0    # real time: ticks that began a full period late (scheduling)
            self.overruns_step = 0      # real time: steps whose own work ran past the next deadline
            self.failsafe = False
            self.failsafe_since_t = None
            self.failsafe_steps = 0
            self.recovered = False
            self.ended_by = ""
            # command bookkeeping
            self.k = 0
            self.answer = None          # (step, valid, it, roll) answering the current state (lockstep)
            self.latest_step = -1       # highest step answered by a received command
            self.last_valid_wall = None
            self.pub_wall = {}          # step -> wall time the state was published (latency)
            self.latency_s = SpillRows(1, spill)     # state -> command latency (s, wall)
            self.tick_wall = SpillRows(1, spill)     # real time: wall time of every tick (s, perf_counter)
            self.diverged = False
            self.divergence_reason = ""
            self.divergence_time_s = None
            self.get_logger().info(
                f"scenario {sc.name}: {self.N if self.N is not None else 'unlimited'} steps of "
                f"{self.dt * 1e3:g} ms, timing {p['timing']}; waiting for the controller")

        # -- model --------------------------------------------------------------------------
        def _build_model(self, ac):
            from orni_sim.model.plant import Plant

            p, sc = self.params, self.sc
            from orni_sim.scenario import DIVERGENCE_LIMITS, initial_state
            from orni_sim.scenario import diverged_reason as _diverged

            self._diverged_fn, self._lim = _diverged, DIVERGENCE_LIMITS
            self.plant = Plant(ac, physics_dt_s=p["physics_dt_s"], substeps=p["substeps"])
            # warm-up: the first step loads the compiled kernels (~15 ms); do it before the run, then
            # reset -- reset() is a pure function of the (cached, deterministic) trim / initial state
            self.plant.reset(initial_state(self.plant, sc))
            self.plant.step(float(self.plant.output.tail_pitch_rad), 0.0)
            self.plant.set_failures(cm_alpha_scale=1.0, tail_effectiveness=1.0)
            self.out = self.plant.reset(initial_state(self.plant, sc))
            self.dt = self.plant.control_dt_s
            self.N = int(round(p["duration_s"] / self.dt)) if p["duration_s"] > 0 else None
            fl = list(sc.failures)
            from orni_sim.scenario import Failure

            if p["cm_alpha_scale"] is not None or p["tail_effectiveness"] is not None:
                zeros = [f for f in fl if f.t_s <= 0.0]
                rest = [f for f in fl if f.t_s > 0.0]
                fl = zeros + [Failure(0.0, p["cm_alpha_scale"], p["tail_effectiveness"])] + rest
            self.pending_failures = fl
            self.pending_service = None
            self.held = (float(self.out.tail_pitch_rad), float(self.out.tail_roll_rad))
            trim_it = float(getattr(self.plant.trim, "it_rad", self.held[0])) if p["failsafe_command"] == "trim" else 0.0
            self.trim_cmd = (trim_it, 0.0)

        def _apply_failures(self):
            t = self.out.t_s
            while self.pending_failures and self.pending_failures[0].t_s <= t + 1e-9:
                f = self.pending_failures.pop(0)
                self.plant.set_failures(cm_alpha_scale=f.cm_alpha_scale, tail_effectiveness=f.tail_effectiveness)
            if self.pending_service is not None:
                cma, te = self.pending_service
                self.pending_service = None
                self.plant.set_failures(cm_alpha_scale=cma, tail_effectiveness=te)

        # -- publishing ---------------------------------------------------------------------
        def _publish_state(self):
            self._apply_failures()
            out = self.out
            stamp = stamp_ns(out.t_s)
            vals = self.state_values.values(frames.plant_output_to_ros(out), stamp, self.plant.failures,
                                            self.failsafe, self.rejected, self.late, self.overruns)
            self.answer = None
            if self.log is not None:
                # logged before it is sent: a SIGINT between the two can never leave a published
                # (so recorded) State out of the result file
                self.log.add_values(vals)
            self.pub_wall[out.step] = time.perf_counter()
            self.state_wire.publish(vals)
            self.clock_wire.publish(stamp)
            if len(self.pub_wall) > 4096:
                for s in sorted(self.pub_wall)[:2048]:
                    del self.pub_wall[s]

        # -- callbacks ----------------------------------------------------------------------
        def _on_cmd_raw(self, data):
            now = time.perf_counter()
            v = self.cmd_reader.read(data)
            i, j, r = self._cmd_ix
            self._on_cmd_values(now, int(v[i]), v[j], v[r])

        def _on_cmd_values(self, now, step, it, roll):
            p = self.params
            ok = command_within_limits(it, roll, p["tail_pitch_min_rad"], p["tail_pitch_max_rad"],
                                       p["tail_roll_limit_rad"])
            cur = self.out.step
            if step > cur:
                ok = False  # answers a state that does not exist yet
            t_pub = self.pub_wall.get(step)
            if t_pub is not None and step > self.latest_step:
                self.latency_s.add(now - t_pub)
            if not ok:
                self.rejected += 1
                if step == cur and self.answer is None:
                    self.answer = (step, False, *self.held)
                return
            if step <= self.latest_step and step != cur:
                return  # stale: an older answer arriving late (already counted when it missed)
            if self.failsafe and step < cur:
                self.recovered = True  # the controller is back (it answered a recent state)
            self.latest_step = max(self.latest_step, step)
            self.held = (float(it), float(roll))
            self.last_valid_wall = now
            if step == cur:
                self.answer = (step, True, float(it), float(roll))

        def _on_set_failure(self, req, resp):
            cur = self.pending_service or (self.plant.failures["cm_alpha_scale"],
                                           self.plant.failures["tail_effectiveness"])
            if req.clear:
                new = (1.0, 1.0)
            else:
                vals = []
                for name, val, old in (("cm_alpha_scale", req.cm_alpha_scale, cur[0]),
                                       ("tail_effectiveness", req.tail_effectiveness, cur[1])):
                    if math.isnan(val):
                        vals.append(old)
                    elif not math.isfinite(val) or abs(val) > 10.0:
                        resp.success = False
                        resp.message = f"{name}: {val!r} out of range [-10, 10]; nothing changed"
                        resp.active.cm_alpha_scale, resp.active.tail_effectiveness = cur
                        return resp
                    else:
                        vals.append(float(val))
                new = tuple(vals)
            self.pending_service = new
            resp.success = True
            resp.message = (f"cm_alpha_scale={new[0]:g} tail_effectiveness={new[1]:g} from the next step "
                            f"(after t={self.out.t_s:.3f} s)")
            resp.active.cm_alpha_scale, resp.active.tail_effectiveness = new
            self.get_logger().info(f"set_failure: {resp.message}")
            return resp

        # -- stepping -----------------------------------------------------------------------
        def _enter_failsafe(self):
            self.late += 1
            self.failsafe_steps += 1
            if not self.failsafe:
                self.failsafe = True
                self.failsafe_since_t = self.out.t_s
                self.get_logger().warning(
                    f"failsafe: no valid tail command for step {self.out.step} (t={self.out.t_s:.3f} s); "
                    f"applying '{self.params['failsafe_command']}'")

        def _failsafe_cmd(self):
            return self.held if self.params["failsafe_command"] == "hold" else self.trim_cmd

        def _leave_failsafe(self):
            if self.failsafe:
                self.get_logger().info(f"failsafe cleared at t={self.out.t_s:.3f} s: commands are back")
            self.failsafe = False
            self.failsafe_since_t = None
            self.recovered = False

        def _advance(self, it, roll) -> bool:
            """Step the model once; publish the next state.  False when the run ends."""
            if self.N is not None and self.out.step >= self.N:
                self.ended_by = "end of scenario"
                self.exit_status = 0
                return False
            if (self.failsafe and self.params["failsafe_action"] == "end"
                    and self.out.t_s - self.failsafe_since_t >= self.params["failsafe_end_after_s"] - 1e-9):
                self.ended_by = "failsafe"
                self.exit_status = EXIT_FAILSAFE
                print(f"{PROG}: error: failsafe: no valid tail command for "
                      f"{self.out.t_s - self.failsafe_since_t:.3f} s of sim time (since t="
                      f"{self.failsafe_since_t:.3f} s); run ended (failsafe_action=end)", file=sys.stderr, flush=True)
                return False
            try:
                self.out = self.plant.step(it, roll)
            except (OrniError, FloatingPointError, ValueError) as exc:
                self._set_diverged(f"plant: {exc}", self.out.t_s + self.dt)
                return False
            why = self._diverged_fn(self.out, self._lim) if self.params["stop_on_divergence"] else ""
            self._publish_state()
            if why:
                self._set_diverged(why, self.out.t_s)
                return False
            return True

        def _set_diverged(self, why, t):
            self.diverged, self.divergence_reason, self.divergence_time_s = True, why, float(t)
            self.ended_by = "divergence"
            self.exit_status = 0
            self.get_logger().warning(f"diverged at t={t:.3f} s ({why}); run ended")

        def _recorders_ready(self, n: int) -> bool:
            """The graph shows ``n`` recorder subscriptions on every command/status topic."""
            if n <= 0:
                return True
            return (self.count_subscribers(T.TOPIC_TAIL_CMD) >= 1 + n
                    and self.count_subscribers(T.TOPIC_PILOT_CMD) >= 1 + n
                    and self.count_subscribers(T.TOPIC_STATUS) >= n)

        def _startup(self, ex) -> bool:
            p = self.params
            t_end = time.monotonic() + p["startup_timeout_s"]
            ready_at = None
            while not stop_requested():
                ok = (self.sub_cmd.get_publisher_count() >= 1
                      and self.pub_state.get_subscription_count() >= p["min_state_subscribers"]
                      and self.pub_clock.get_subscription_count() >= p["min_clock_subscribers"]
                      and self._recorders_ready(p["min_recorders"]))
                now = time.monotonic()
                if ok:
                    ready_at = ready_at or now
                    if now - ready_at >= p["startup_settle_s"]:
                        return True
                else:
                    ready_at = None
                if now > t_end:
                    print(f"{PROG}: error: startup: after {p['startup_timeout_s']:g} s /orni/tail_cmd has "
                          f"{self.sub_cmd.get_publisher_count()} publishers (need 1: the mrac node) and "
                          f"/orni/state {self.pub_state.get_subscription_count()} subscriptions (need "
                          f"{p['min_state_subscribers']}: min_state_subscribers), /clock "
                          f"{self.pub_clock.get_subscription_count()} (need {p['min_clock_subscribers']}), "
                          f"recorders on the command topics {'ready' if self._recorders_ready(p['min_recorders']) else 'missing'} "
                          f"(need {p['min_recorders']}: min_recorders)",
                          file=sys.stderr, flush=True)
                    self.exit_status = 2
                    self.ended_by = "startup timeout"
                    return False
                ex.spin_once(timeout_sec=0.01)
            return False

        def spin_loop(self, ex) -> int:
            if not self._startup(ex):
                return self.exit_status or 0
            self.get_logger().info("controller matched: running")
            self.t_wall0 = time.perf_counter()
            self._publish_state()
            if self.params["timing"] == "lockstep":
                self._loop_lockstep(ex)
            else:
                self._loop_realtime(ex)
            self.t_wall1 = time.perf_counter()
            self._flush()
            return self.exit_status or 0

        def _flush(self, timeout_s: float = 10.0):
            """Before exiting: wait until every subscriber (a lagging recorder) acknowledged the last
            States and clocks -- a destroyed writer cannot re-send them.  10 s: a sample a lagging
            reader dropped is re-sent only after the writer's next heartbeat (Fast DDS: every 3 s),
            and 2 s once lost 225 of 401 States of a recording on a loaded machine.  Returns at once
            when everyone is up to date."""
            from rclpy.duration import Duration

            end = time.monotonic() + timeout_s
            for pub in (self.pub_state, self.pub_clock):
                try:
                    pub.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))
                except Exception:  # noqa: BLE001 -- shutting down anyway
                    pass

        def _loop_lockstep(self, ex):
            p = self.params
            timeout = p["command_timeout_s"]
            spin = ex.spin_once
            clock = time.perf_counter
            fs_wait = p["failsafe_step_wait_s"] or self.dt
            deadline = clock() + timeout
            while not stop_requested():
                a = self.answer
                if a is not None:
                    if a[1]:
                        self._leave_failsafe()
                    if not self._advance(a[2], a[3]):
                        return
                    deadline = clock() + (fs_wait if self.failsafe else timeout)
                    continue
                now = clock()
                if now >= deadline:
                    self._enter_failsafe()
                    if self.recovered:
                        # the controller answers again, but for an older state: this step goes with
                        # the newest valid command (counted late); the next state waits the full timeout
                        self._leave_failsafe()
                    if not self._advance(*self._failsafe_cmd()):
                        return
                    deadline = clock() + (fs_wait if self.failsafe else timeout)
                    continue
                spin(timeout_sec=min(deadline - now, C.SPIN_POLL_S))

        def _loop_realtime(self, ex):
            p = self.params
            dt = self.dt
            margin = p["spin_margin_s"]
            spin = ex.spin_once
            clock = time.perf_counter
            # the wall-clock grid starts once state 0 is answered (or command_timeout_s passed): the
            # first messages through a fresh DDS graph are slow, and that is start-up, not jitter
            t_end = clock() + p["command_timeout_s"]
            while self.answer is None and clock() < t_end and not stop_requested():
                spin(timeout_sec=min(t_end - clock(), C.SPIN_POLL_S))
            t0 = clock()
            k_grid = 1
            self.last_valid_wall = t0
            while not stop_requested():
                deadline = t0 + k_grid * dt
                now = clock()
                rem = deadline - now
                if rem > margin:
                    spin(timeout_sec=min(rem - margin, C.SPIN_POLL_S))
                    continue
                while rem > 0:
                    spin(timeout_sec=0.0)
                    now = clock()
                    rem = deadline - now
                # tick
                self.tick_wall.add(now)
                if now - deadline >= dt:  # started a full period late: overrun, re-anchor the grid
                    self.overruns += 1
                    self.overruns_wakeup += 1
                    t0 = now - k_grid * dt
                cur = self.out.step
                if self.latest_step < cur:
                    self.late += 1
                if now - self.last_valid_wall > p["command_timeout_s"]:
                    if not self.failsafe:
                        self.failsafe = True
                        self.failsafe_since_t = self.out.t_s
                        self.get_logger().warning(f"failsafe: no valid tail command for "
                                                  f"{p['command_timeout_s']:g} s (t={self.out.t_s:.3f} s)")
                    self.failsafe_steps += 1
                    cmd = self._failsafe_cmd()
                else:
                    if self.failsafe:
                        self._leave_failsafe()
                    cmd = self.held
                if not self._advance(*cmd):
                    return
                k_grid += 1
                if clock() > t0 + k_grid * dt:  # the step itself ran past the next deadline
                    self.overruns += 1
                    self.overruns_step += 1

        # -- exit ---------------------------------------------------------------------------
        def summary(self) -> dict:
            import numpy as np

            wall = getattr(self, "t_wall1", time.perf_counter()) - getattr(self, "t_wall0", time.perf_counter())
            s = {"scenario": self.sc.name, "timing": self.params["timing"], "steps": int(self.out.step),
                 "sim_time_s": float(self.out.t_s), "wall_time_s": wall, "control_dt_s": self.dt,
                 "ended_by": self.ended_by or "stopped", "exit_status": self.exit_status,
                 "commands_rejected": self.rejected, "commands_late": self.late,
                 "step_overruns": self.overruns, "step_overruns_late_wakeup": self.overruns_wakeup,
                 "step_overruns_past_deadline": self.overruns_step, "failsafe_steps": self.failsafe_steps,
                 "failsafe_active": self.failsafe, "diverged": self.diverged, "cpu_s": _cpu_s(),
                 "divergence_time_s": self.divergence_time_s, "divergence_reason": self.divergence_reason,
                 "latency_ms": {k: (v * 1e3 if v is not None else None)
                                for k, v in _percentiles(self.latency_s.column(0)).items()}}
            if wall > 0 and self.out.step:
                s["wall_per_step_ms"] = wall / self.out.step * 1e3
            if len(self.tick_wall) > 2:
                per = np.diff(self.tick_wall.column(0))
                jit = np.abs(per - self.dt)
                s["period_jitter_ms"] = {k: v * 1e3 for k, v in _percentiles(jit).items()}
                s["period_jitter_ms"]["max"] = float(jit.max() * 1e3)
            return s

        def on_shutdown(self):
            s = self.summary()
            lat = s["latency_ms"]
            msg = (f"{s['ended_by']}: {s['steps']} steps, {s['sim_time_s']:.3f} s sim in {s['wall_time_s']:.2f} s wall; "
                   f"rejected {s['commands_rejected']}, late {s['commands_late']}, overruns {s['step_overruns']} "
                   f"({s['step_overruns_late_wakeup']} late wake-ups, {s['step_overruns_past_deadline']} steps past the "
                   f"deadline), "
                   f"failsafe steps {s['failsafe_steps']}; cpu {s['cpu_s']:.2f} s")
            if lat["p50"] is not None:
                msg += f"; state->command latency p50 {lat['p50']:.3f} ms p99 {lat['p99']:.3f} ms"
            if "period_jitter_ms" in s:
                j = s["period_jitter_ms"]
                msg += f"; period jitter p50 {j['p50']:.3f} ms p99 {j['p99']:.3f} ms"
            print(f"{PROG}: {msg}", file=sys.stderr, flush=True)
            if self.log is not None:
                import numpy as np

                extra = {}
                if len(self.tick_wall):
                    extra["rt.tick_wall_s"] = self.tick_wall.column(0)
                if len(self.latency_s):
                    extra["rt.latency_s"] = self.latency_s.column(0)
                self.log.save(self.params["result_file"], s, extra)
                self.log.close()
            self.tick_wall.close()
            self.latency_s.close()

    return PlantNode


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, lambda: _make_node_class()(), argv)


if __name__ == "__main__":
    sys.exit(main())
