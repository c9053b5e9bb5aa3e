"""``ros2 run orni_control mrac`` -- the MRAC controller node.

Subscribes ``/orni/state`` (orni_msgs/State) and ``/orni/pilot_cmd`` (orni_msgs/PilotCommand);
publishes ``/orni/tail_cmd`` (orni_msgs/TailCommand) and ``/orni/controller_status``
(orni_msgs/ControllerStatus), one of each per State answered.  QoS: reliable, keep-last 10000,
volatile (README "Topics").  State is taken and the answers are sent as serialized CDR
(``orni_sim.ros.cdr``, self-checked at start-up; message objects otherwise).

The controller input is rebuilt from the State message with exactly the functions orni.batch
uses -- ``controller_input_from_model(frames.ros_to_model(state_dict))`` -- and the controller is
``orni_control.core.mrac.MRAC`` configured as ``orni.batch.build`` configures it (same scenario,
same control step), so a lockstep SIL run gives the batch runner's commands bit for bit.

Timing
* ``lockstep``: the answer to State k is computed when both State k and the PilotCommand with
  ``step == k`` are here.  If the pilot's command k has not come ``pilot_timeout_s`` (wall) after
  State k, the last pilot command is held (0 before the first), the answer is sent, and the
  fallback is counted and logged (summary at exit: ``pilot fallbacks``).  The pilot normally
  publishes up to 200 steps ahead, so command k is here first (kept in step order, dropped
  once answered).  The TailCommand
  publisher is created only once the State and PilotCommand subscriptions are matched, so the
  plant (which waits for a matched TailCommand publisher) cannot start before the whole loop is
  connected.  A repeated State k (same step) is answered again with the same, cached, command.
* ``realtime``: every State is answered at once with the latest pilot command.

Status conversion: ControllerStatus carries the pitch axis about body FLU +y, so each thesis
(FRD, nose-up +) pitch quantity is negated; the control effectiveness goes lbf ft/rad -> N m/rad
with ``orni_sim.ros.frames.LBFFT_TO_NM``.

Parameters (``--ros-args -p name:=value`` or ``--params-file FILE``); "(scenario)" = from the scenario.

==================  ==========  ====================================================
name                default     meaning (unit)
==================  ==========  ====================================================
scenario            default     scenario name or YAML path (mode, adaptation, gains, rates)
mode                (scenario)  ``pi`` or ``pd`` (thesis Tables 15 / 16)
adaptation          (scenario)  Adaptive Bias Corrector on/off
controller_config   (scenario)  gains YAML ("" = config/control_<mode>.yaml)
aircraft_config     ""          aircraft YAML path ("" = embedded config/slowhawk.yaml)
timing              lockstep    ``lockstep`` or ``realtime``
physics_dt_s        (scenario)  physics step (s); the control step is substeps * physics_dt_s
substeps            (scenario)  physics steps per control step
pi_kp_per_s         (config)    gain overrides: PI proportional gain (1/s)
pi_ki_per_s2        (config)    PI integral gain (1/s^2)
pd_kp_per_s         (config)    PD proportional gain (1/s)
pd_kd               (config)    PD derivative gain (unitless)
learning_rate       (config)    ABC learning rate eta (1/s)
pilot_timeout_s     0.5         lockstep: wall time to wait for PilotCommand k (s)
status_file         ""          write every ControllerStatus here at exit (.npz; "" = none)
==================  ==========  ====================================================
"""
from __future__ import annotations

import sys
import time

from orni_sim.base.errors import ConfigError, OrniError
from orni_sim.ros.frames import LBFFT_TO_NM as _LBFFT_TO_NM
from orni_sim.ros.runner import declare_parameters, format_params, run_node, stop_requested
from orni_sim.ros.runner import cpu_s as _cpu_s

PROG = "mrac"
NODE_NAME = "mrac"
MODES = ("pi", "pd")

#: gain parameters -> (section, key) in config/control_<mode>.yaml
GAIN_PARAMS = {
    "pi_kp_per_s": ("pi", "kp_per_s"), "pi_ki_per_s2": ("pi", "ki_per_s2"),
    "pd_kp_per_s": ("pd", "kp_per_s"), "pd_kd": ("pd", "kd"),
    "learning_rate": ("adaptive_bias", "learning_rate"),
}

PARAMETERS = [
    ("scenario", "default", "scenario name or YAML path"),
    ("mode", None, "controller mode: pi | pd; unset = from the scenario"),
    ("adaptation", None, "Adaptive Bias Corrector on (true) or off (false); unset = from the scenario"),
    ("controller_config", None, "gains YAML path; unset = scenario / embedded config/control_<mode>.yaml"),
    ("aircraft_config", "", "aircraft YAML path; empty = embedded config/slowhawk.yaml"),
    ("timing", "lockstep", "lockstep | realtime"),
    ("physics_dt_s", None, "physics step (s); unset = from the scenario"),
    ("substeps", None, "physics steps per control step; unset = from the scenario"),
    *[(k, None, f"gain override {sec}.{key}; unset = from the controller config") for k, (sec, key) in GAIN_PARAMS.items()],
    ("pilot_timeout_s", 0.5, "lockstep: wall time to wait for the pilot command of a state (s)"),
    ("status_file", "", "every ControllerStatus at exit (.npz); empty = none"),
    ("min_cmd_subscribers", 1, "lockstep: matched /orni/tail_cmd subscriptions (plant + recorders) before "
                               "subscribing to /orni/state"),
    ("min_status_subscribers", 0, "lockstep: matched /orni/controller_status subscriptions (recorders, viewers) "
                                  "before subscribing to /orni/state"),
]


def resolve(v) -> dict:
    """Validated parameter values (raises ConfigError naming the bad parameter)."""
    def opt(name, fn):
        return fn() if v.raw(name, None) is not None else None

    out = {
        "scenario": v.string("scenario"),
        "mode": opt("mode", lambda: v.choice("mode", MODES)),
        "adaptation": opt("adaptation", lambda: v.boolean("adaptation")),
        "controller_config": opt("controller_config", lambda: v.string("controller_config")),
        "aircraft_config": v.string("aircraft_config"),
        "timing": v.choice("timing", ["lockstep", "realtime"]),
        "physics_dt_s": opt("physics_dt_s", lambda: v.number("physics_dt_s", min=1e-5, max=0.05)),
        "substeps": opt("substeps", lambda: v.integer("substeps", min=1, max=1000)),
        "pilot_timeout_s": v.number("pilot_timeout_s", min=0.0, exclusive_min=True, max=3600.0),
        "status_file": v.string("status_file"),
        "min_cmd_subscribers": v.integer("min_cmd_subscribers", min=0, max=100),
        "min_status_subscribers": v.integer("min_status_subscribers", min=0, max=100),
    }
    for k in GAIN_PARAMS:
        out[k] = opt(k, lambda k=k: v.number(k, min=0.0, max=1e4))
    return out


def build_controller(p: dict):
    """(scenario, aircraft, MRAC, control_dt_s, resolved params) -- as orni.batch.build does it."""
    from orni_sim.model.aircraft import load_aircraft

    from orni_control.core.mrac import MRAC, load_controller_config

    from orni_sim.scenario import load_scenario
    sc = load_scenario(p["scenario"] or "default")
    ac = load_aircraft(p["aircraft_config"] or None)
    p = dict(p)
    mode = p["mode"] or sc.mode
    adaptation = sc.adaptation if p["adaptation"] is None else p["adaptation"]
    cfg_src = p["controller_config"] or (sc.controller_config if mode == sc.mode else None) or mode
    overrides = dict(sc.controller_overrides)
    import copy

    overrides = copy.deepcopy(overrides)
    for k, (sec, key) in GAIN_PARAMS.items():
        if p[k] is not None:
            overrides.setdefault(sec, {})[key] = p[k]
    cfg = load_controller_config(cfg_src, overrides, adaptation=adaptation, feedback=sc.feedback)
    if cfg.mode != mode:
        raise ConfigError(f"parameters: 'mode': {mode!r} but the controller config {cfg.source} is mode {cfg.mode!r}")
    dt = p["physics_dt_s"] if p["physics_dt_s"] is not None else (
        sc.physics_dt_s if sc.physics_dt_s is not None else ac.sim.physics_dt_s)
    ns = p["substeps"] if p["substeps"] is not None else (sc.substeps if sc.substeps is not None else ac.sim.substeps)
    control_dt = float(dt) * int(ns)  # as orni_sim.model.plant.Plant.control_dt_s
    p.update(mode=mode, adaptation=cfg.adaptation, controller_config=str(cfg.source),
             physics_dt_s=dt, substeps=ns)
    return sc, ac, MRAC(cfg, ac, control_dt), control_dt, p


#: ControllerStatus field -> its value from (header stamp (sec, nanosec), orni_control.core.mrac status);
#: FLU signs on the wire (thesis nose-up + -> FLU -y), N*m per rad for the effectiveness
_STATUS_SOURCE = {
    "header.stamp.sec": lambda t, s: t[0],
    "header.stamp.nanosec": lambda t, s: t[1],
    "step": lambda t, s: int(s.step),
    "adaptation_enabled": lambda t, s: bool(s.adaptation_enabled),
    "pitch_rate_cmd_flu_radps": lambda t, s: -s.q_cmd_radps,
    "pitch_rate_model_flu_radps": lambda t, s: -s.q_model_radps,
    "pitch_accel_model_flu_radps2": lambda t, s: -s.qdot_model_radps2,
    "pitch_rate_flu_radps": lambda t, s: -s.q_radps,
    "pid_output_flu_radps2": lambda t, s: -s.u_pid_radps2,
    "adaptive_bias_flu_radps2": lambda t, s: -s.u_ad_radps2,
    "pseudo_control_flu_radps2": lambda t, s: -s.v_radps2,
    "tracking_error_flu_radps": lambda t, s: -s.tracking_error_radps,
    "modelling_error_flu_radps2": lambda t, s: -s.modelling_error_radps2,
    "control_effectiveness_nm_per_rad": lambda t, s: s.control_effectiveness_lbf_ft_per_rad * _LBFFT_TO_NM,
    "tail_pitch_cmd_rad": lambda t, s: s.tail_pitch_cmd_rad,
    "tail_roll_cmd_rad": lambda t, s: s.tail_roll_cmd_rad,
    "sideslip_error_rad": lambda t, s: s.sideslip_error_rad,
    "tail_pitch_saturated": lambda t, s: bool(s.tail_pitch_saturated),
    "tail_pitch_rate_limited": lambda t, s: bool(s.tail_pitch_rate_limited),
    "tail_roll_saturated": lambda t, s: bool(s.tail_roll_saturated),
    "inverse_guard_active": lambda t, s: bool(s.inverse_guard_active),
    "adaptive_bias_limited": lambda t, s: bool(s.adaptive_bias_limited),
}


def _make_node_class():
    from rclpy.node import Node

    from orni_msgs.msg import ControllerStatus, PilotCommand, State, TailCommand

    from orni_sim.ros import frames
    from orni_sim.ros import runner as C
    from orni_sim.ros import topics as T
    from orni_sim.ros.wire import SeriesLog, StateValues, WirePublisher, WireReader

    from orni_control.core.mrac import controller_input_from_model


    class MracNode(Node):
        def __init__(self):
            super().__init__(NODE_NAME)
            p = resolve(declare_parameters(self, PARAMETERS))
            self.sc, self.ac, self.ctrl, self.dt, p = build_controller(p)
            self.params = p
            self.get_logger().info(f"resolved parameters: {format_params(p)}")
            self.lockstep = p["timing"] == "lockstep"
            self.qos = T.qos_reliable()
            # lockstep: /orni/state is subscribed only once every command/status subscriber
            # (plant, recorder, viewer) is matched -- the plant waits for this subscription, so a
            # recording holds every command from step 0 (spin_loop)
            # serialized messages (orni_sim.ros.cdr): State read straight from CDR, TailCommand and
            # ControllerStatus packed straight to it (self-checked; message objects otherwise)
            self.state_reader = WireReader(State, {"header.frame_id": "world"})
            self.state_values = StateValues(self.state_reader.names)
            self.sub_state = (None if self.lockstep else
                              self.create_subscription(State, T.TOPIC_STATE, self._on_state, self.qos, raw=True))
            self.sub_pilot = self.create_subscription(PilotCommand, T.TOPIC_PILOT_CMD, self._on_pilot, self.qos)
            self.pub_status = self.create_publisher(ControllerStatus, T.TOPIC_STATUS, self.qos)
            self.status_wire = WirePublisher(self.pub_status, ControllerStatus, {"mode": self.ctrl.config.mode})
            self.pub_cmd = None
            self.cmd_wire = None
            if not self.lockstep:
                self.pub_cmd = self.create_publisher(TailCommand, T.TOPIC_TAIL_CMD, self.qos)
                self.cmd_wire = WirePublisher(self.pub_cmd, TailCommand)
            self.states = {}         # step -> State (waiting for its pilot command)
            self.pilot = {}          # step -> q_cmd (thesis sign, rad/s)
            self.state_wall = {}     # step -> wall time it arrived
            self.q_cmd_last = 0.0
            self.answered = {}       # step -> (it, roll) for repeated states
            self.last_answered = -1
            self.fallbacks = 0
            self.time_mismatches = 0
            self.pilot_stamp = {}
            self.n_answers = 0
            # spills to disk in 4096-row blocks beside status_file: memory stays flat however long the run
            from pathlib import Path

            self.log = SeriesLog(spill_dir=Path(p["status_file"]).resolve().parent) if p["status_file"] else None
            if self.log is not None:
                self.log.set_layout(self.status_wire.names, self.status_wire.kinds)
            self._status_order = [_STATUS_SOURCE[n] for n in self.status_wire.names]
            self.exit_status = None

        # -- callbacks ----------------------------------------------------------------------
        def _on_pilot(self, msg):
            q = -msg.pitch_rate_cmd_flu_radps  # FLU +y -> thesis nose-up +
            if not (q == q and abs(q) != float("inf")):
                # NaN / inf would poison the reference model and the integrator for good (issue 7,
                # tests/test_fault_matrix.py): reject it, count it, hold the last pilot command
                self.pilot_rejected = getattr(self, "pilot_rejected", 0) + 1
                if self.pilot_rejected == 1:
                    self.get_logger().warning(f"pilot command for step {int(msg.step)} is not finite "
                                              f"({msg.pitch_rate_cmd_flu_radps!r}); holding the last one")
                q = self.q_cmd_last
            if self.lockstep:
                k = int(msg.step)
                if k > self.last_answered:
                    self.pilot[k] = q
                    self.pilot_stamp[k] = (msg.header.stamp.sec, msg.header.stamp.nanosec)
                    if k in self.states:
                        self._try_answer()
            else:
                self.q_cmd_last = q

        def _on_state(self, data):
            v = self.state_reader.read(data)
            sv = self.state_values
            msg = (int(v[sv.index["step"]]), sv.stamp(v), v)      # (step, (sec, nanosec), values)
            k = msg[0]
            if not self.lockstep:
                self._answer(msg, self.q_cmd_last)
                return
            if k in self.answered:   # a repeated state: the same answer again
                it, roll = self.answered[k]
                self._publish_cmd(k, msg[1], it, roll)
                return
            if k < self.last_answered:
                return
            self.states[k] = msg
            self.state_wall[k] = time.perf_counter()
            if k in self.pilot:
                self._try_answer()

        def _try_answer(self):
            """Lockstep: answer the newest waiting state once its pilot command is here (or timed out).

            Older waiting states are dropped: the plant has moved on past them (after a restart,
            the first states can arrive before the pilot's subscription matched)."""
            if not self.states:
                return
            k = max(self.states)
            q = self.pilot.pop(k, None)
            ps = self.pilot_stamp.pop(k, None)
            if q is not None and ps is not None:
                st = self.states[k][1]
                if ps != st:
                    self.time_mismatches += 1
                    if self.time_mismatches == 1:
                        self.get_logger().warning(
                            f"pilot command for step {k} is stamped {ps[0]}.{ps[1]:09d} s but the state "
                            f"{st[0]}.{st[1]:09d} s: the pilot's control_dt_s differs from the plant's")
            if q is None:
                if time.perf_counter() - self.state_wall[k] < self.params["pilot_timeout_s"]:
                    return
                self.fallbacks += 1
                if self.fallbacks == 1:
                    self.get_logger().warning(f"pilot command for step {k} missing after "
                                              f"{self.params['pilot_timeout_s']:g} s; holding the last one")
                q = self.q_cmd_last
            msg = self.states.pop(k)
            self.states.clear()
            self.state_wall.clear()
            self.q_cmd_last = q
            self._answer(msg, q)
            # commands arrive in step order (the pilot publishes ahead): drop the answered ones from
            # the front, O(1) per step however far ahead the pilot is
            pilot = self.pilot
            while pilot:
                first = next(iter(pilot))
                if first > k:
                    break
                del pilot[first]
                self.pilot_stamp.pop(first, None)

        # -- the step -----------------------------------------------------------------------
        def _answer(self, msg, q_cmd):
            k, stamp, v = msg
            inp = controller_input_from_model(frames.ros_to_model(self.state_values.to_dict(v)))
            cmd = self.ctrl.update(inp, q_cmd)
            self._publish_cmd(k, stamp, cmd.tail_pitch_rad, cmd.tail_roll_rad)
            if self.lockstep:
                self.answered[k] = (cmd.tail_pitch_rad, cmd.tail_roll_rad)
                if len(self.answered) > 64:
                    del self.answered[min(self.answered)]
            self.last_answered = max(self.last_answered, k)
            self.n_answers += 1
            self._publish_status(stamp, cmd.status)

        def _publish_cmd(self, k, stamp, it, roll):
            if self.cmd_wire is None:
                return
            self.cmd_wire.publish((stamp[0], stamp[1], k, it, roll))

        def _publish_status(self, stamp, st):
            if st.mode != self.status_wire.codec.strings["mode"]:
                raise OrniError(f"controller mode {st.mode!r} is not the node's {self.ctrl.config.mode!r}")
            vals = [f(stamp, st) for f in self._status_order]
            if self.log is not None:
                self.log.add_values(vals)      # before it is sent (see the plant's _publish_state)
            self.status_wire.publish(vals)

        # -- loop ---------------------------------------------------------------------------
        def spin_loop(self, ex) -> int:
            spin = ex.spin_once
            if self.lockstep:
                from orni_msgs.msg import TailCommand as _TC

                from orni_msgs.msg import State as _State

                p = self.params
                while not stop_requested() and self.pub_cmd is None:
                    if self.count_publishers(T.TOPIC_STATE) >= 1 and self.sub_pilot.get_publisher_count() >= 1:
                        self.pub_cmd = self.create_publisher(_TC, T.TOPIC_TAIL_CMD, self.qos)
                        self.cmd_wire = WirePublisher(self.pub_cmd, _TC)
                        break
                    spin(timeout_sec=0.01)
                while not stop_requested() and self.sub_state is None:
                    if (self.pub_cmd.get_subscription_count() >= p["min_cmd_subscribers"]
                            and self.pub_status.get_subscription_count() >= p["min_status_subscribers"]):
                        self.sub_state = self.create_subscription(_State, T.TOPIC_STATE, self._on_state, self.qos,
                                                                  raw=True)
                        self.get_logger().info("state, pilot command and subscribers matched: answering")
                        break
                    spin(timeout_sec=0.01)
            while not stop_requested():
                if self.lockstep and self.states:
                    self._try_answer()
                    if self.states:
                        spin(timeout_sec=0.002)
                        continue
                spin(timeout_sec=C.SPIN_POLL_S)
            return 0

        def on_shutdown(self):
            from rclpy.duration import Duration

            for pub in (self.pub_cmd, self.pub_status):   # a lagging recorder gets the last messages
                try:
                    if pub is not None:
                        pub.wait_for_all_acked(Duration(seconds=5.0))  # > one heartbeat period (3 s)
                except Exception:  # noqa: BLE001 -- shutting down anyway (context may be gone)
                    pass
            print(f"{PROG}: answered {self.n_answers} states; pilot fallbacks {self.fallbacks}; "
                  f"pilot time mismatches {self.time_mismatches}; "
                  f"pilot commands rejected {getattr(self, 'pilot_rejected', 0)}; cpu {_cpu_s():.2f} s",
                  file=sys.stderr, flush=True)
            if self.log is not None:
                self.log.save(self.params["status_file"], {"answers": self.n_answers, "pilot_fallbacks": self.fallbacks,
                                                           "pilot_time_mismatches": self.time_mismatches,
                                                           "mode": self.params["mode"]})
                self.log.close()

    return MracNode


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, lambda: _make_node_class()(), argv)


if __name__ == "__main__":
    sys.exit(main())
