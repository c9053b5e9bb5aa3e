"""``ros2 run orni_control mrac`` -- the MRAC controller node.

Subscribes ``/orni/state`` (orni_msgs/State) and ``/orni/pilot_cmd`` (orni_msgs/PilotCommand);
publishes ``/orni/tail_cmd`` (orni_msgs/TailCommand) and ``/orni/controller_status``
(orni_msgs/ControllerStatus), one of each per State answered.  QoS: :mod:`orni_sim.ros.topics`;
State is taken and the answers are sent as serialized CDR (:mod:`orni_sim.ros.wire`).

The node converts messages, keeps time and calls the core: the controller is
``orni_control.core.mrac.MRAC`` built by ``ControllerSpec.build`` from the run spec (``run_spec``,
written by ``orni run``) or from the scenario parameters (:mod:`orni_control.nodes.mrac_params`,
which holds the parameter table) -- the object the batch runner builds.  Its input is rebuilt from
the State with ``frames.ros_to_model``, the status goes out through ``frames.status_to_wire``: a
lockstep SIL run gives the batch runner's commands bit for bit.

Timing
* ``lockstep``: State k is answered when the PilotCommand with ``step == k`` is here (the pilot
  publishes ahead).  If it has not come ``pilot_timeout_s`` (wall) after State k, the last pilot
  command is held (0 before the first) and the fallback counted.  The first command cannot come
  ahead (the pilot starts on the plant's first /clock tick: a round trip), so until one has come
  the wait is at least ``FIRST_PILOT_WAIT_S``.  The TailCommand publisher exists
  only once the State and PilotCommand subscriptions are matched, and /orni/state is subscribed only
  once ``min_cmd_subscribers`` / ``min_status_subscribers`` are matched, so the plant cannot start
  before the loop (and the recorder) is connected.  A repeated State k gets the same answer again.
* ``realtime``: every State is answered at once with the latest pilot command.
"""
from __future__ import annotations

import sys
import time

from rclpy.duration import Duration
from rclpy.node import Node

from orni_msgs.msg import ControllerStatus, PilotCommand, State, TailCommand

from orni_sim.base.errors import OrniError
from orni_sim.ros import frames
from orni_sim.ros import topics as T
from orni_sim.ros.runner import SPIN_POLL_S, cpu_s, declare_parameters, format_params, run_node, stop_requested
from orni_sim.ros.wire import SeriesLog, StateValues, WirePublisher, WireReader

from orni_control.core.controller import controller_input_from_model
from orni_control.nodes.mrac_params import PARAMETERS, controller_spec, resolve

PROG = "mrac"
FIRST_PILOT_WAIT_S = 0.25     # wall s: the least wait for the first pilot command (a /clock round trip)


class PilotQueue:
    """Lockstep: the pilot's commands by step (they arrive in step order, ahead of the states)."""

    def __init__(self):
        self.by_step: dict = {}       # step -> (q_cmd thesis sign, stamp)
        self.last_q = 0.0
        self.received = False         # any command yet

    def put(self, k: int, q: float, stamp) -> None:
        self.by_step[k] = (q, stamp)
        self.received = True

    def take(self, k: int):
        """(q_cmd, stamp) for step k or None; drops every command up to k (O(1) per step)."""
        got = self.by_step.pop(k, None)
        while self.by_step:
            first = next(iter(self.by_step))
            if first > k:
                break
            del self.by_step[first]
        return got


class MracNode(Node):
    def __init__(self):
        super().__init__(PROG)
        p = resolve(declare_parameters(self, PARAMETERS))
        spec = controller_spec(p)
        self.ctrl = spec.build()
        self.params = p
        self.get_logger().info(f"resolved parameters: {format_params(p)}; controller {spec.source}")
        self.lockstep = p["timing"] == "lockstep"
        self.qos = T.qos_reliable()
        self.state_reader = WireReader(State, {"header.frame_id": T.STATE_FRAME_ID})
        self.state_values = StateValues(self.state_reader.names)
        self.sub_state = None if self.lockstep else self._subscribe_state()
        self.sub_pilot = self.create_subscription(PilotCommand, T.TOPIC_PILOT_CMD, self._on_pilot, self.qos)
        self.pub_status = self.create_publisher(ControllerStatus, T.TOPIC_STATUS, self.qos)
        self.status_wire = WirePublisher(self.pub_status, ControllerStatus, {"mode": self.ctrl.mode})
        self.pub_cmd = self.cmd_wire = None
        if not self.lockstep:
            self._create_cmd_publisher()
        self.states: dict = {}        # step -> (step, stamp, values) waiting for its pilot command
        self.state_wall: dict = {}    # step -> wall time it arrived
        self.pilot = PilotQueue()
        self.answered: dict = {}      # step -> (it, roll) for repeated states
        self.last_answered = -1
        self.counts = {"answers": 0, "pilot_fallbacks": 0, "pilot_time_mismatches": 0, "pilot_rejected": 0}
        self.log = None
        if p["status_file"]:
            from pathlib import Path

            self.log = SeriesLog(spill_dir=Path(p["status_file"]).resolve().parent)
            self.log.set_layout(self.status_wire.names, self.status_wire.kinds)
        self.exit_status = None

    def _subscribe_state(self):
        return self.create_subscription(State, T.TOPIC_STATE, self._on_state, self.qos, raw=True)

    def _create_cmd_publisher(self):
        self.pub_cmd = self.create_publisher(TailCommand, T.TOPIC_TAIL_CMD, self.qos)
        self.cmd_wire = WirePublisher(self.pub_cmd, TailCommand)

    # -- callbacks --------------------------------------------------------------------------------
    def _on_pilot(self, msg):
        q = frames.pitch_rate_from_flu(msg.pitch_rate_cmd_flu_radps)      # FLU +y -> thesis nose-up +
        if not (q == q and abs(q) != float("inf")):
            # NaN / inf would poison the reference model and the integrator for good: hold the last
            self.counts["pilot_rejected"] += 1
            if self.counts["pilot_rejected"] == 1:
                self.get_logger().warning(f"pilot command for step {int(msg.step)} is not finite "
                                          f"({msg.pitch_rate_cmd_flu_radps!r}); holding the last one")
            q = self.pilot.last_q
        if not self.lockstep:
            self.pilot.last_q = q
            return
        k = int(msg.step)
        if k > self.last_answered:
            self.pilot.put(k, q, (msg.header.stamp.sec, msg.header.stamp.nanosec))
            if k in self.states:
                self.try_answer()

    def _on_state(self, data):
        v = self.state_reader.read(data)
        k, stamp = int(v[self.state_values.index["step"]]), self.state_values.stamp(v)
        if not self.lockstep:
            self.answer(k, stamp, v, self.pilot.last_q)
        elif k in self.answered:                         # a repeated state: the same answer again
            self.publish_cmd(k, stamp, *self.answered[k])
        elif k >= self.last_answered:
            self.states[k] = (k, stamp, v)
            self.state_wall[k] = time.perf_counter()
            if k in self.pilot.by_step:
                self.try_answer()

    def try_answer(self):
        """Lockstep: answer the newest waiting state once its pilot command is here (or timed out);
        older waiting states are dropped (the plant moved on past them)."""
        if not self.states:
            return
        k = max(self.states)
        got = self.pilot.take(k)
        if got is None:
            wait_s = self.params["pilot_timeout_s"]
            if not self.pilot.received:
                wait_s = max(wait_s, FIRST_PILOT_WAIT_S)
            if time.perf_counter() - self.state_wall[k] < wait_s:
                return
            self.counts["pilot_fallbacks"] += 1
            if self.counts["pilot_fallbacks"] == 1:
                self.get_logger().warning(f"pilot command for step {k} missing after "
                                          f"{self.params['pilot_timeout_s']:g} s; holding the last one")
            q = self.pilot.last_q
        else:
            q, ps = got
            if ps != self.states[k][1]:
                self.counts["pilot_time_mismatches"] += 1
                if self.counts["pilot_time_mismatches"] == 1:
                    self.get_logger().warning(f"pilot command for step {k} is stamped {ps[0]}.{ps[1]:09d} s, the "
                                              "state otherwise: the pilot's control_dt_s differs from the plant's")
        _k, stamp, v = self.states.pop(k)
        self.states.clear()
        self.state_wall.clear()
        self.pilot.last_q = q
        self.answer(k, stamp, v, q)

    # -- the step ---------------------------------------------------------------------------------
    def answer(self, k, stamp, v, q_cmd):
        inp = controller_input_from_model(frames.ros_to_model(self.state_values.to_dict(v)))
        cmd = self.ctrl.update(inp, q_cmd)
        self.publish_cmd(k, stamp, cmd.tail_pitch_rad, cmd.tail_roll_rad)
        if self.lockstep:
            self.answered[k] = (cmd.tail_pitch_rad, cmd.tail_roll_rad)
            if len(self.answered) > 64:
                del self.answered[min(self.answered)]
        self.last_answered = max(self.last_answered, k)
        self.counts["answers"] += 1
        st = cmd.status
        if st.mode != self.status_wire.codec.strings["mode"]:
            raise OrniError(f"controller mode {st.mode!r} is not the node's {self.ctrl.mode!r}")
        d = frames.status_to_wire(st)
        d["header.stamp.sec"], d["header.stamp.nanosec"] = stamp
        vals = [d[n] for n in self.status_wire.names]
        if self.log is not None:
            self.log.add_values(vals)                    # before it is sent (see the plant)
        self.status_wire.publish(vals)

    def publish_cmd(self, k, stamp, it, roll):
        if self.cmd_wire is not None:
            self.cmd_wire.publish((stamp[0], stamp[1], k, it, roll))

    # -- loop -------------------------------------------------------------------------------------
    def connect(self, spin) -> None:
        """Lockstep start-up gating (see the module docstring)."""
        p = self.params
        while not stop_requested() and self.pub_cmd is None:
            if self.count_publishers(T.TOPIC_STATE) >= 1 and self.sub_pilot.get_publisher_count() >= 1:
                self._create_cmd_publisher()
            else:
                spin(timeout_sec=0.01)
        while not stop_requested() and self.sub_state is None:
            if (self.pub_cmd.get_subscription_count() >= p["min_cmd_subscribers"]
                    and self.pub_status.get_subscription_count() >= p["min_status_subscribers"]):
                self.sub_state = self._subscribe_state()
                self.get_logger().info("state, pilot command and subscribers matched: answering")
            else:
                spin(timeout_sec=0.01)

    def spin_loop(self, ex) -> int:
        spin = ex.spin_once
        if self.lockstep:
            self.connect(spin)
        while not stop_requested():
            if self.lockstep and self.states:
                self.try_answer()
                if self.states:
                    spin(timeout_sec=0.002)
                    continue
            spin(timeout_sec=SPIN_POLL_S)
        return 0

    def on_shutdown(self):
        for pub in (self.pub_cmd, self.pub_status):     # a lagging recorder gets the last messages
            try:
                if pub is not None:
                    pub.wait_for_all_acked(Duration(seconds=5.0))   # > one heartbeat period (3 s)
            except Exception:  # noqa: BLE001 -- shutting down anyway (context may be gone)
                pass
        c = self.counts
        print(f"{PROG}: answered {c['answers']} states; pilot fallbacks {c['pilot_fallbacks']}; pilot time "
              f"mismatches {c['pilot_time_mismatches']}; pilot commands rejected {c['pilot_rejected']}; "
              f"cpu {cpu_s():.2f} s", file=sys.stderr, flush=True)
        if self.log is not None:
            self.log.save(self.params["status_file"], {**c, "mode": self.ctrl.mode})
            self.log.close()


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, MracNode, argv)


if __name__ == "__main__":
    sys.exit(main())
