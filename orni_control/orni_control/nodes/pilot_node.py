"""``ros2 run orni_control pilot`` -- the pilot command node.

Publishes ``/orni/pilot_cmd`` (orni_msgs/PilotCommand: the commanded pitch rate about body FLU +y,
so a nose-up command is negative on the wire).  The command is ``pilot.command(t)`` of
``orni_control.core.pilot``, built from the run spec's pilot section (``run_spec``, written by
``orni run``) or from the scenario and the parameters (:mod:`orni_control.nodes.pilot_params`, which
holds the parameter table) -- the object and the function the batch runner evaluates.

The plant's ticks are its States (``/orni/state``, one per step, stamped t_k): not ``/clock``, which
cannot say which run it belongs to (``run_id``, :data:`orni_sim.ros.topics.RUN_ID`); States of another
run are counted and ignored.

* ``lockstep``: stays ahead of the plant: it publishes the commands up to ``lookahead_steps`` ahead
  and tops them up twice per second of sim time (``core.pilot.CommandSchedule``: t_k accumulated as
  the plant does).  A content filter on the subscription lets only the States near each half second
  through, so the pilot is off the lockstep critical path.  A tick that disagrees with k *
  control_dt_s re-anchors the schedule (one warning).  A subscriber that joins late (a restarted
  mrac, or one whose match came after the first window was sent) is sent the window again.
  ``lookahead:=false``: every State k is answered with the command for k.
* ``realtime``: publishes the command for each State's sim time (at most ``rate_hz`` per sim
  second); ``step`` = round(t / control step).
"""
from __future__ import annotations

import math
import sys

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.subscription_content_filter_options import ContentFilterOptions
from orni_msgs.msg import PilotCommand, State

from orni_sim.ros import frames
from orni_sim.ros import topics as T
from orni_sim.ros.runner import (cpu_s, declare_parameters, format_resolved, log_when_publishers_leave, run_node,
                               wait_acked)
from orni_sim.ros.wire import WirePublisher, WireReader, stamp_ns

from orni_control.core.pilot import CommandSchedule, make_pilot
from orni_control.nodes.pilot_params import PARAMETERS, resolve

PROG = "pilot"


class PilotNode(Node):
    def __init__(self):
        super().__init__(PROG)
        p = resolve(declare_parameters(self, PARAMETERS))
        self.params = p
        self.pilot = make_pilot(p["spec"], "parameters")
        shown = {k: val for k, val in p.items() if k != "spec"}
        self.get_logger().info(f"resolved parameters: {format_resolved(shown)}")
        self.qos = T.qos_reliable()
        self._n_matched = 0          # subscriptions ever matched on /orni/pilot_cmd
        self.pub = self.create_publisher(PilotCommand, T.TOPIC_PILOT_CMD, self.qos,
                                         event_callbacks=PublisherEventCallbacks(matched=self._on_matched))
        self.wire = WirePublisher(self.pub, PilotCommand)      # packed straight to CDR (self-checked)
        self.run_id, self.foreign = p["run_id"], 0
        self.reader = WireReader(State, {"header.frame_id": T.STATE_FRAME_ID})
        ix = self.reader.index
        self._ix = (ix["header.stamp.sec"], ix["header.stamp.nanosec"], ix["run_id"])
        self.n = 0
        self.republished = 0
        self.last_t = None
        self.last_tick = None        # lockstep: the step of the last /clock tick received
        self.dt_ns = p["control_dt_s"] * 1e9
        self.schedule = CommandSchedule(self.pilot, p["control_dt_s"], p["lookahead_steps"])
        self._anchor_warned = False
        self.sub = None
        self._plant_watch = log_when_publishers_leave(self, T.TOPIC_STATE, "the plant")
        if p["timing"] == "lockstep":
            # /orni/state is subscribed only once the mrac and the recorders are matched on
            # /orni/pilot_cmd: the plant waits for this subscription, so nothing is missed
            self._gate_timer = self.create_timer(0.01, self._gate)
        else:
            self.sub = self.create_subscription(State, T.TOPIC_STATE, self._tick(self._on_clock_realtime), self.qos,
                                                raw=True)

    def _gate(self):
        if self.sub is None and self.pub.get_subscription_count() >= self.params["min_cmd_subscribers"]:
            self._gate_timer.cancel()
            self._subscribe_lockstep()

    def _subscribe_lockstep(self):
        cfo = None
        if self.params["lookahead"]:
            # only the States in the first 1.5 control steps of each half second reach this process
            w = int(math.ceil(1.5 * self.dt_ns))
            cfo = ContentFilterOptions("header.stamp.nanosec < %0 OR (header.stamp.nanosec >= %1 AND "
                                       "header.stamp.nanosec < %2)", [str(w), "500000000", str(500_000_000 + w)])
        cb = self._tick(self._on_clock_lockstep)
        try:
            self.sub = self.create_subscription(State, T.TOPIC_STATE, cb, self.qos, raw=True,
                                                content_filter_options=cfo)
        except Exception as exc:  # noqa: BLE001 -- an RMW without content filters: every tick
            self.get_logger().warning(f"no content filter on /orni/state ({exc}); the pilot wakes every step")
            self.sub = self.create_subscription(State, T.TOPIC_STATE, cb, self.qos, raw=True)
        if self.params["lookahead"]:
            self._send(self.schedule.top_up(0))      # the plant starts at step 0, t = 0

    def _tick(self, handler):
        """A raw State callback: this run's ticks go to ``handler(sec, nanosec)``, others are counted."""
        i_sec, i_nsec, i_run = self._ix

        def cb(data):
            v = self.reader.read(data)
            if v[i_run] != self.run_id:
                self.foreign += 1
                if self.foreign == 1:
                    self.get_logger().warning(f"state of run {v[i_run]} (this run is {self.run_id}): ignored")
                return
            handler(int(v[i_sec]), int(v[i_nsec]))
        return cb

    def _publish(self, step, stamp, t_s):
        # PilotCommand: header.stamp.sec, .nanosec, step, run_id, pitch rate (thesis nose-up + -> FLU +y: -q_cmd)
        self.wire.publish((stamp[0], stamp[1], step, self.run_id,
                           frames.pitch_rate_to_flu(float(self.pilot.command(t_s)))))
        self.n += 1

    def _send(self, pairs):
        for j, t in pairs:
            self._publish(j, stamp_ns(t), t)

    def _on_matched(self, info):
        """A new /orni/pilot_cmd subscriber (volatile QoS: it has none of the commands already sent):
        re-send the window from the last tick on, so a restarted mrac is not left without."""
        # total_count only grows, one per new match: a leave and a join in one event still count
        joined = int(info.total_count) > self._n_matched
        self._n_matched = int(info.total_count)
        s = self.schedule
        start = 0 if self.last_tick is None else self.last_tick
        if (joined and self.params["timing"] == "lockstep" and self.params["lookahead"] and self.sub is not None
                and s.published_upto >= start):
            pairs = s.window_from(start)
            self._send(pairs)
            self.republished += len(pairs)
            self.get_logger().info(f"a /orni/pilot_cmd subscriber joined: re-sent steps {start}..{s.published_upto}")

    def _on_clock_lockstep(self, sec, nsec):
        k = int(round((sec * 1_000_000_000 + nsec) / self.dt_ns))
        self.last_tick = k
        if stamp_ns(self.schedule.t_of(k)) != (sec, nsec):     # a plant that did not start at t = 0
            self.schedule.anchor(k, sec + nsec * 1e-9)
            if not self._anchor_warned:
                self._anchor_warned = True
                self.get_logger().warning(f"/clock step {k} is at {sec}.{nsec:09d} s, not k * control_dt_s from "
                                          "0: command times follow the clock from here")
        if self.params["lookahead"]:
            self._send(self.schedule.top_up(k))
        else:
            self._publish(k, (sec, nsec), self.schedule.t_of(k))

    def _on_clock_realtime(self, sec, nsec):
        t = sec + nsec * 1e-9
        if self.last_t is not None and self.last_t <= t < self.last_t + 1.0 / self.params["rate_hz"] - 1e-9:
            return
        self.last_t = t
        self._publish(int(round(t / self.params["control_dt_s"])), (sec, nsec), t)

    def on_shutdown(self):
        wait_acked((self.pub,), 5.0)      # a lagging recorder gets the last commands
        print(f"{PROG}: published {self.n} pilot commands ({self.republished} re-sent to late subscribers); "
              f"foreign states {self.foreign}; cpu {cpu_s():.2f} s", file=sys.stderr, flush=True)


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, PilotNode, argv)


if __name__ == "__main__":
    sys.exit(main())
