"""``ros2 run orni_control mrac`` -- the MRAC node: ``/orni/state`` + ``/orni/pilot_cmd`` in,
``/orni/tail_cmd`` + ``/orni/controller_status`` out (one each per State answered; serialized CDR,
:mod:`orni_sim.ros.wire`; QoS :mod:`orni_sim.ros.topics`).

It converts messages, keeps time and calls the cores: the controller ``MRAC`` from ``ControllerSpec``
(the run spec or the scenario parameters: :mod:`orni_control.nodes.mrac_params`), fed through
``frames.ros_to_model`` -- so a lockstep run gives the batch commands bit for bit -- and, in lockstep,
:class:`orni_control.core.lockstep.LockstepPairing` (which State to answer with which PilotCommand, and
when to give up: ``pilot_timeout_s``, ``pilot_startup_timeout_s``).  Lockstep start-up: the TailCommand
publisher exists once the State and PilotCommand publishers are matched, /orni/state is subscribed once
``min_cmd_subscribers`` / ``min_status_subscribers`` are: the plant cannot start before the loop (and the
recorder) is connected.  Real time: each State is answered at once with the latest pilot command.
Messages of another run (``run_id``) are counted and ignored.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from rclpy.node import Node

from orni_msgs.msg import ControllerStatus, PilotCommand, State, TailCommand

from orni_sim.base.errors import OrniError
from orni_sim.ros import frames
from orni_sim.ros import topics as T
from orni_sim.ros.runner import (SPIN_POLL_S, cpu_s, declare_parameters, format_resolved, log_when_publishers_leave,
                               run_node, stop_requested, wait_acked)
from orni_sim.ros.wire import SeriesLog, StateValues, WirePublisher, WireReader

from orni_control.core.lockstep import LockstepPairing
from orni_control.core.controller import controller_input_from_model
from orni_control.nodes.mrac_params import PARAMETERS, controller_spec, in_force, resolve

PROG = "mrac"
#: lockstep start-up: a TailCommand publisher no subscriber matched within this (s) is made again
CMD_REANNOUNCE_S = 5.0


class MracNode(Node):
    def __init__(self):
        super().__init__(PROG)
        self.params = p = resolve(declare_parameters(self, PARAMETERS))
        spec = controller_spec(p)
        self.ctrl = spec.build()
        self.get_logger().info(f"resolved parameters: {format_resolved(p, in_force(spec), spec.source)}")
        self.lockstep, self.run_id, qos = p["timing"] == "lockstep", p["run_id"], T.qos_reliable()
        self.reader = WireReader(State, {"header.frame_id": T.STATE_FRAME_ID})
        self.sv = StateValues(self.reader.names)
        self.sub_state = None
        self.sub_pilot = self.create_subscription(PilotCommand, T.TOPIC_PILOT_CMD, self._on_pilot, qos)
        self.pub_status = self.create_publisher(ControllerStatus, T.TOPIC_STATUS, qos)
        self.status_wire = WirePublisher(self.pub_status, ControllerStatus, {"mode": self.ctrl.mode})
        self.pub_cmd = self.create_publisher(TailCommand, T.TOPIC_TAIL_CMD, qos) if not self.lockstep else None
        self.cmd_wire = WirePublisher(self.pub_cmd, TailCommand) if self.pub_cmd else None
        self.pairing = LockstepPairing(p["pilot_timeout_s"], p["pilot_startup_timeout_s"])
        self.counts = {"answers": 0, "foreign_states": 0, "foreign_pilot_commands": 0}
        self.log = SeriesLog(spill_dir=Path(p["status_file"]).resolve().parent) if p["status_file"] else None
        if self.log is not None:
            self.log.set_layout(self.status_wire.names, self.status_wire.kinds)
        if not self.lockstep:
            self.sub_state = self.create_subscription(State, T.TOPIC_STATE, self._on_state, qos, raw=True)
        self._plant_watch = log_when_publishers_leave(self, T.TOPIC_STATE, "the plant")

    def _warn_once(self, n: int, what: str) -> None:
        if n == 1:
            self.get_logger().warning(what)

    def _on_pilot(self, msg):
        if msg.run_id != self.run_id:
            self.counts["foreign_pilot_commands"] += 1
            return self._warn_once(self.counts["foreign_pilot_commands"], f"pilot command of run {msg.run_id}: ignored")
        q, pg = frames.pitch_rate_from_flu(msg.pitch_rate_cmd_flu_radps), self.pairing   # FLU +y -> thesis nose-up +
        n = pg.rejected
        if not self.lockstep:
            pg.last_q = pg.checked(q)
        else:
            pg.add_pilot(int(msg.step), q, (msg.header.stamp.sec, msg.header.stamp.nanosec))
        if pg.rejected > n:
            self._warn_once(pg.rejected, f"pilot command for step {msg.step} is not finite "
                                         f"({msg.pitch_rate_cmd_flu_radps!r}); holding the last one")
        self.try_answer()

    def _on_state(self, data):
        v = self.reader.read(data)
        if v[self.sv.index["run_id"]] != self.run_id:
            self.counts["foreign_states"] += 1
            return self._warn_once(self.counts["foreign_states"], f"state of run {v[self.sv.index['run_id']]}: ignored")
        k, stamp = int(v[self.sv.index["step"]]), self.sv.stamp(v)
        if not self.lockstep:
            return self.answer(k, stamp, v, self.pairing.last_q)
        again = self.pairing.add_state(k, stamp, v, time.perf_counter())
        if again is not None:                                 # a repeated state: the same answer again
            return self.publish_cmd(k, stamp, *again)
        self.try_answer()

    def try_answer(self):
        pg = self.pairing
        pair = pg.take(time.perf_counter()) if self.lockstep else None
        if pair is not None:
            if pair.fallback:
                self._warn_once(pg.fallbacks, f"pilot command for step {pair.step} missing after "
                                              f"{pg.wait_limit_s():g} s; holding the last one")
            if pair.time_mismatch:
                self._warn_once(pg.time_mismatches, f"pilot command for step {pair.step} stamped otherwise than "
                                                    "its state: the pilot's control_dt_s differs from the plant's")
            self.answer(pair.step, pair.stamp, pair.payload, pair.q_cmd)

    def answer(self, k, stamp, v, q_cmd):
        cmd = self.ctrl.update(controller_input_from_model(frames.ros_to_model(self.sv.to_dict(v))), q_cmd)
        self.publish_cmd(k, stamp, cmd.tail_pitch_rad, cmd.tail_roll_rad)
        self.pairing.answered(k, (cmd.tail_pitch_rad, cmd.tail_roll_rad))
        self.counts["answers"] += 1
        if cmd.status.mode != self.status_wire.codec.strings["mode"]:
            raise OrniError(f"controller mode {cmd.status.mode!r} is not the node's {self.ctrl.mode!r}")
        d = frames.status_to_wire(cmd.status)
        d["header.stamp.sec"], d["header.stamp.nanosec"], d["step"], d["run_id"] = stamp[0], stamp[1], k, self.run_id
        vals = [d[n] for n in self.status_wire.names]
        if self.log is not None:
            self.log.add_values(vals)                         # before it is sent (see the plant)
        self.status_wire.publish(vals)

    def publish_cmd(self, k, stamp, it, roll):
        if self.cmd_wire is not None:    # TailCommand: header.stamp.sec, .nanosec, step, run_id, pitch, roll
            self.cmd_wire.publish((stamp[0], stamp[1], k, self.run_id, it, roll))

    def spin_loop(self, ex) -> int:
        p, qos = self.params, T.qos_reliable()
        t_note = t_pub = time.monotonic()
        while self.lockstep and self.sub_state is None and not stop_requested():      # start-up gating
            now, n_state, n_pilot = time.monotonic(), self.count_publishers(T.TOPIC_STATE), self.sub_pilot.get_publisher_count()
            n_cmd = self.pub_cmd.get_subscription_count() if self.pub_cmd is not None else 0
            if self.pub_cmd is None and n_state and n_pilot:
                self.pub_cmd, t_pub = self.create_publisher(TailCommand, T.TOPIC_TAIL_CMD, qos), now
                self.cmd_wire = WirePublisher(self.pub_cmd, TailCommand)
            elif (self.pub_cmd is not None and n_cmd >= p["min_cmd_subscribers"]
                  and self.pub_status.get_subscription_count() >= p["min_status_subscribers"]):
                self.sub_state = self.create_subscription(State, T.TOPIC_STATE, self._on_state, qos, raw=True)
                self.get_logger().info("state, pilot command and subscribers matched: answering")
            elif self.pub_cmd is not None and not n_cmd and now - t_pub > CMD_REANNOUNCE_S:
                # a publisher that no subscriber matched in that time is made again (a new endpoint, announced
                # afresh): an endpoint's announcement lost in Fast DDS's discovery is not repeated
                self.get_logger().warning(f"/orni/tail_cmd: no subscriber matched in {CMD_REANNOUNCE_S:g} s "
                                          "while the plant publishes /orni/state; creating the publisher again")
                self.destroy_publisher(self.pub_cmd)
                self.pub_cmd, t_pub = self.create_publisher(TailCommand, T.TOPIC_TAIL_CMD, qos), now
                self.cmd_wire = WirePublisher(self.pub_cmd, TailCommand)
            if now - t_note > 10.0:
                t_note = now
                self.get_logger().info(f"start-up: waiting: /orni/state publishers {n_state}, /orni/pilot_cmd "
                                       f"publishers {n_pilot}, /orni/tail_cmd subscribers {n_cmd} (need "
                                       f"{p['min_cmd_subscribers']}), /orni/controller_status subscribers "
                                       f"{self.pub_status.get_subscription_count()} (need {p['min_status_subscribers']})")
            ex.spin_once(timeout_sec=0.01)
        while not stop_requested():
            self.try_answer()
            ex.spin_once(timeout_sec=0.002 if self.pairing.waiting else SPIN_POLL_S)
        return 0

    def on_shutdown(self):
        wait_acked((self.pub_cmd, self.pub_status), 5.0)     # a lagging recorder gets the last messages
        c, w = {**self.counts, **self.pairing.counters()}, self.pairing.first_pilot_wait_s
        print(f"{PROG}: answered {c['answers']} states; pilot fallbacks {c['pilot_fallbacks']}; pilot time mismatches "
              f"{c['pilot_time_mismatches']}; pilot commands rejected {c['pilot_rejected']}; foreign states "
              f"{c['foreign_states']}, pilot commands {c['foreign_pilot_commands']}; first pilot command "
              f"{'-' if w is None else f'{w:.3f} s'} after state 0; cpu {cpu_s():.2f} s", file=sys.stderr, flush=True)
        if self.log is not None:
            self.log.save(self.params["status_file"], {**c, "mode": self.ctrl.mode, "run_id": self.run_id})
            self.log.close()


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, MracNode, argv)


if __name__ == "__main__":
    sys.exit(main())
