"""``ros2 run orni_sim plant`` -- the plant node: the flight model on ROS, lockstep or real time.

Publishes ``/orni/state`` and ``/clock`` once per control step, subscribes ``/orni/tail_cmd``, serves
``/orni/plant/set_failure`` (QoS :mod:`orni_sim.ros.topics`).  It converts messages, keeps time and
calls the core: the step, the failure schedule, the command gate with its failsafe, divergence and
the end of the run are :class:`orni_sim.plant_run.PlantEpisode` -- the object the batch runner drives --
built from the run spec or the scenario parameters (:mod:`orni_sim.nodes.plant_params`, the
parameter table).  Every state goes out through ``frames.plant_output_to_ros``: a lockstep run
publishes bit for bit the states ``orni sim`` computes.  Tail commands of another run (``run_id``)
are counted (``commands_foreign``) and ignored.

* ``lockstep`` (default): state k is published; the plant advances only once the TailCommand with
  ``step == k`` is here; none valid within ``command_timeout_s`` (wall): the step goes late into the
  failsafe (``CommandGate.missed``), where a step waits only ``failsafe_step_wait_s``.  Start-up waits
  until ``/orni/tail_cmd`` has a publisher, ``/orni/state`` ``min_state_subscribers``, ``/clock``
  ``min_clock_subscribers`` and the command topics ``min_recorders`` extra subscriptions, then
  ``startup_settle_s``; state 0 then waits for its answer up to ``startup_timeout_s`` (the
  controller's own start-up can take seconds on a loaded machine: no failsafe at t = 0), published
  again every ``STARTUP_REPUBLISH_S`` (a reader matched late gets it too).  Else one line, exit 2.
* ``realtime``: a wall-clock grid t0 + k dt (sleep until ``spin_margin_s`` before the deadline, then
  spin without blocking) with the latest valid command; late commands, overruns, period jitter and
  state->command latency are counted.

Exit: 0 at the end of the scenario or on a divergence (a result); 3 when the failsafe ended the run;
2 on bad parameters or a start-up timeout; 128+N when stopped by signal N.  ``result_file``: every
published State (.npz) plus a JSON summary, written at exit, also when stopped; memory stays flat.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from orni_msgs.msg import State, TailCommand
from orni_msgs.srv import SetFailure

from orni_sim.plant_run import Offer, StepResult
from orni_sim.nodes.plant_params import PARAMETERS, in_force, plant_run, resolve
from orni_sim.ros import frames
from orni_sim.ros import topics as T
from orni_sim.ros.runner import (SPIN_POLL_S, cpu_s, declare_parameters, format_resolved, run_node, stop_requested,
                               wait_acked)
from orni_sim.ros.timing import RunTiming
from orni_sim.ros.wire import SeriesLog, StateValues, WirePublisher, WireReader, stamp_ns

PROG = "plant"
#: lockstep: wall s between publications of state 0 while it waits for its first answer
STARTUP_REPUBLISH_S = 1.0


class PlantNode(Node):
    def __init__(self):
        super().__init__(PROG)
        p = resolve(declare_parameters(self, PARAMETERS))
        run = plant_run(p)
        self.params = p
        self.scenario_name = run.spec.scenario
        self.get_logger().info(f"resolved parameters: {format_resolved(p, *in_force(run, p))}")
        self.ep = run.spec.episode(run.spec.build_plant(run.aircraft), limits=run.limits, policy=run.policy,
                                   stop_on_divergence=p["stop_on_divergence"])
        self.gate = self.ep.gate
        self.dt = self.ep.dt
        self.exit_status = None
        qos = T.qos_reliable()
        self.pub_state = self.create_publisher(State, T.TOPIC_STATE, qos)
        self.pub_clock = self.create_publisher(Clock, T.TOPIC_CLOCK, qos)
        # serialized messages (orni_sim.ros.cdr, self-checked against rclpy; message objects otherwise)
        self.state_wire = WirePublisher(self.pub_state, State, {"header.frame_id": T.STATE_FRAME_ID})
        self.state_values = StateValues(self.state_wire.names)
        self.clock_wire = WirePublisher(self.pub_clock, Clock)
        self.cmd_reader = WireReader(TailCommand)
        ci = self.cmd_reader.index
        self._cmd_ix = (ci["step"], ci["tail_pitch_rad"], ci["tail_roll_rad"], ci["run_id"])
        self.sub_cmd = self.create_subscription(TailCommand, T.TOPIC_TAIL_CMD, self._on_cmd, qos, raw=True)
        self.srv = self.create_service(SetFailure, T.SRV_SET_FAILURE, self._on_set_failure)
        spill = Path(p["result_file"]).resolve().parent if p["result_file"] else Path(tempfile.gettempdir())
        self.log = SeriesLog(spill_dir=spill) if p["result_file"] else None
        if self.log is not None:
            self.log.set_layout(self.state_wire.names, self.state_wire.kinds)
        self.timing = RunTiming(spill)
        self.last_valid_wall = None
        self._n_logged = 0          # gate events (failsafe enter / leave) logged so far
        self.run_id, self.foreign = p["run_id"], 0      # this run's id; tail commands of another run
        self.first_answer_wait_s = self._last_state = None
        n = self.ep.n_steps
        self.get_logger().info(f"scenario {run.spec.scenario}: {n if n is not None else 'unlimited'} steps of "
                               f"{self.dt * 1e3:g} ms, timing {p['timing']}; waiting for the controller")

    # -- messages ---------------------------------------------------------------------------------
    def publish_state(self):
        out = self.ep.begin_step()
        g = self.gate
        stamp = stamp_ns(out.t_s)
        vals = self.state_values.values(frames.plant_output_to_ros(out), stamp, self.ep.plant.failures,
                                        g.failsafe, g.rejected, g.late, self.timing.overruns, self.run_id)
        self._last_state = vals
        if self.log is not None:
            self.log.add_values(vals)   # before it is sent: a SIGINT can never leave a sent State unlogged
        self.timing.published(out.step)
        self.state_wire.publish(vals)
        self.clock_wire.publish(stamp)

    def _on_cmd(self, data):
        now = time.perf_counter()
        v = self.cmd_reader.read(data)
        i, j, r, run = self._cmd_ix
        if v[run] != self.run_id:
            self.foreign += 1
            if self.foreign == 1:
                self.get_logger().warning(f"tail command of run {v[run]} (this run is {self.run_id}): ignored, counted")
            return
        step = int(v[i])
        if step > self.gate.latest_step:
            self.timing.answered(step, now)
        if self.gate.offer(step, v[j], v[r], self.ep.out.step) in (Offer.ANSWER, Offer.ACCEPTED):
            self.last_valid_wall = now

    def _on_set_failure(self, req, resp):
        f = self.ep.plant.failures
        cur = self.ep.schedule.requested or (f["cm_alpha_scale"], f["tail_effectiveness"])
        active, why = self.ep.schedule.request_checked(cur, req.clear, req.cm_alpha_scale, req.tail_effectiveness)
        resp.success = not why
        resp.message = why or (f"cm_alpha_scale={active[0]:g} tail_effectiveness={active[1]:g} from the next step "
                               f"(after t={self.ep.out.t_s:.3f} s)")
        resp.active.cm_alpha_scale, resp.active.tail_effectiveness = active
        if not why:
            self.get_logger().info(f"set_failure: {resp.message}")
        return resp

    # -- stepping ---------------------------------------------------------------------------------
    def advance(self, it, roll) -> bool:
        """Fly one step with this command and publish the next state; False when the run ends."""
        res = self.ep.advance(it, roll)
        if res is not StepResult.ENDED:
            self.publish_state()
        new, self._n_logged = self.gate.events[self._n_logged:], len(self.gate.events)
        for what, t in new:
            if what == "enter":
                self.get_logger().warning(f"failsafe: no valid tail command at t={t:.3f} s; applying "
                                          f"'{self.params['failsafe_command']}'")
            else:
                self.get_logger().info(f"failsafe cleared at t={t:.3f} s: commands are back")
        if res is StepResult.CONTINUE:
            return True
        end = self.ep.end
        self.exit_status = end.exit_status
        if end.failsafe_message:
            print(f"{PROG}: error: {end.failsafe_message}", file=sys.stderr, flush=True)
        if end.diverged:
            self.get_logger().warning(f"diverged at t={end.divergence_time_s:.3f} s ({end.divergence_reason}); "
                                      "run ended")
        return False

    def _graph_ready(self) -> bool:
        p, n = self.params, self.params["min_recorders"]
        recorders = n <= 0 or (self.count_subscribers(T.TOPIC_TAIL_CMD) >= 1 + n
                               and self.count_subscribers(T.TOPIC_PILOT_CMD) >= 1 + n
                               and self.count_subscribers(T.TOPIC_STATUS) >= n)
        return (self.sub_cmd.get_publisher_count() >= 1 and recorders
                and self.pub_state.get_subscription_count() >= p["min_state_subscribers"]
                and self.pub_clock.get_subscription_count() >= p["min_clock_subscribers"])

    def wait_for_graph(self, ex) -> bool:
        p = self.params
        t_end = time.monotonic() + p["startup_timeout_s"]
        ready_at = None
        while not stop_requested():
            now = time.monotonic()
            if self._graph_ready():
                ready_at = ready_at or now
                if now - ready_at >= p["startup_settle_s"]:
                    return True
            else:
                ready_at = None
            if now > t_end:
                return self._startup_failed(
                    f"after {p['startup_timeout_s']:g} s /orni/tail_cmd has {self.sub_cmd.get_publisher_count()} "
                    f"publishers (need 1: the mrac node), /orni/state {self.pub_state.get_subscription_count()} "
                    f"subscriptions (need {p['min_state_subscribers']}: min_state_subscribers), /clock "
                    f"{self.pub_clock.get_subscription_count()} (need {p['min_clock_subscribers']}), min_recorders "
                    f"{p['min_recorders']}")
            ex.spin_once(timeout_sec=0.01)
        return False

    def _startup_failed(self, why: str) -> bool:
        print(f"{PROG}: error: startup: {why}", file=sys.stderr, flush=True)
        self.exit_status, self.ep.end.ended_by = 2, "startup timeout"
        return False

    def spin_loop(self, ex) -> int:
        if not self.wait_for_graph(ex):
            return self.exit_status or 0
        self.get_logger().info("controller matched: running")
        self.timing.start()
        self.publish_state()
        if self.params["timing"] == "lockstep":
            self.loop_lockstep(ex)
        else:
            self.loop_realtime(ex)
        self.timing.stop()
        wait_acked((self.pub_state, self.pub_clock), 10.0)    # a lagging reader gets the last states
        return self.exit_status or 0

    def loop_lockstep(self, ex):
        p, g, clock, spin = self.params, self.gate, time.perf_counter, ex.spin_once
        fs_wait = p["failsafe_step_wait_s"] or self.dt
        t0 = clock()       # state 0 waits startup_timeout_s, published again meanwhile (module docstring)
        deadline, again = t0 + p["startup_timeout_s"], t0 + STARTUP_REPUBLISH_S
        while not stop_requested():
            cmd = g.take_answer(self.ep.out.t_s)
            now = clock()
            first = self.first_answer_wait_s is None
            if cmd is None and now >= deadline:
                if first:
                    return self._startup_failed(f"no answer to state 0 within {p['startup_timeout_s']:g} s")
                cmd = g.missed(self.ep.out.t_s)
            if cmd is None:
                if first and now >= again:
                    again = now + STARTUP_REPUBLISH_S
                    self.state_wire.publish(self._last_state)
                spin(timeout_sec=min(deadline - now, SPIN_POLL_S))
                continue
            if first:
                self.first_answer_wait_s = now - t0
            if not self.advance(*cmd):
                return
            deadline = clock() + (fs_wait if g.failsafe else p["command_timeout_s"])

    def loop_realtime(self, ex):
        p, g, dt, clock, spin = self.params, self.gate, self.dt, time.perf_counter, ex.spin_once
        t_end = clock() + p["command_timeout_s"]      # the grid starts once state 0 is answered:
        while g.answer is None and clock() < t_end and not stop_requested():   # a fresh DDS graph is slow
            spin(timeout_sec=min(t_end - clock(), SPIN_POLL_S))
        t0 = clock()
        k = 1
        self.last_valid_wall = t0
        while not stop_requested():
            deadline = t0 + k * dt
            rem = deadline - clock()
            if rem > p["spin_margin_s"]:
                spin(timeout_sec=min(rem - p["spin_margin_s"], SPIN_POLL_S))
                continue
            while clock() < deadline:
                spin(timeout_sec=0.0)
            now = clock()
            if self.timing.tick(now, deadline, dt):     # a full period late: re-anchor the grid
                t0 = now - k * dt
            timed_out = now - self.last_valid_wall > p["command_timeout_s"]
            cmd = g.realtime_tick(self.ep.out.t_s, self.ep.out.step, timed_out)
            if not self.advance(*cmd):
                return
            k += 1
            self.timing.step_done(clock(), t0 + k * dt)

    # -- exit -------------------------------------------------------------------------------------
    def summary(self) -> dict:
        ep, tm = self.ep, self.timing
        end = ep.end
        s = {"scenario": self.scenario_name, "timing": self.params["timing"], "steps": int(ep.out.step),
             "sim_time_s": float(ep.out.t_s), "wall_time_s": tm.wall_s(), "control_dt_s": self.dt,
             "ended_by": end.ended_by or "stopped", "exit_status": self.exit_status, **ep.counters(),
             **tm.counters(), "diverged": end.diverged, "cpu_s": cpu_s(),
             "divergence_time_s": end.divergence_time_s, "divergence_reason": end.divergence_reason,
             "run_id": self.run_id, "commands_foreign": self.foreign, "first_answer_wait_s": self.first_answer_wait_s}
        s.update(tm.percentiles(self.dt, ep.out.step))
        return s

    def on_shutdown(self):
        s = self.summary()
        msg = (f"{s['ended_by']}: {s['steps']} steps, {s['sim_time_s']:.3f} s sim in {s['wall_time_s']:.2f} s wall; "
               f"rejected {s['commands_rejected']}, late {s['commands_late']}, overruns {s['step_overruns']} "
               f"({s['step_overruns_late_wakeup']} late wake-ups, {s['step_overruns_past_deadline']} steps past the "
               f"deadline), failsafe steps {s['failsafe_steps']}; foreign {s['commands_foreign']}; cpu {s['cpu_s']:.2f} s")
        lat = s["latency_ms"]
        if lat["p50"] is not None:
            msg += f"; state->command latency p50 {lat['p50']:.3f} ms p99 {lat['p99']:.3f} ms"
        if "period_jitter_ms" in s:
            msg += f"; period jitter p50 {s['period_jitter_ms']['p50']:.3f} ms p99 {s['period_jitter_ms']['p99']:.3f} ms"
        print(f"{PROG}: {msg}", file=sys.stderr, flush=True)
        if self.log is not None:
            self.log.save(self.params["result_file"], s, self.timing.arrays())
            self.log.close()
        self.timing.close()


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, PlantNode, argv)


if __name__ == "__main__":
    sys.exit(main())
