"""``ros2 run orni_control pilot`` -- the pilot command node.

Publishes ``/orni/pilot_cmd`` (orni_msgs/PilotCommand: the commanded pitch rate about body FLU +y,
so a nose-up command is negative on the wire).  The command is ``pilot.command(t)`` of
``orni_control.core.pilot``, built by ``orni_control.core.pilot.make_pilot`` from the scenario's ``pilot``
section -- exactly the object and the function the batch runner evaluates.

* ``lockstep``: subscribes ``/clock`` (the plant publishes one tick per step, stamped t_k) and
  stays ahead of the plant: with ``lookahead`` (default) it publishes the PilotCommands for every
  step up to ``lookahead_steps`` ahead (default 200 = 1 s at 200 Hz) and tops them up twice per
  second of sim time.  A content filter on the subscription (``clock.nanosec`` in the first 1.5
  control steps of each half second) means the other ticks are never delivered to it: the pilot
  wakes twice per sim second instead of every step, and it is off the lockstep critical path
  (measured: 1.02 -> 0.89 ms per step on the default run).  Command k is ``pilot.command(t_k)``
  with ``t_k`` accumulated as the plant does (t_0 = 0, t_{k+1} = t_k + control_dt_s, Plant.step),
  so the value is the one the batch runner uses; a clock that disagrees re-anchors it (one
  warning).  ``lookahead:=false``: every tick k is answered with the command for k (the pilot is
  then on the critical path).  The mrac node checks each command's stamp against its State's.
* ``realtime``: subscribes ``/clock`` and publishes the command for each tick's sim time (at most
  ``rate_hz`` per sim second); ``step`` = round(t / control step).  The mrac node uses the latest.

Parameters (``--ros-args -p name:=value`` or ``--params-file FILE``).  With a ``scenario`` (default
``default``) its ``pilot`` section is the base and any parameter set here overrides one field; with
``scenario:=''`` the parameters alone define the command (unset ones take the defaults in brackets).

=================  ===========  ===================================================
name               default      meaning (unit)
=================  ===========  ===================================================
scenario           default      scenario name or YAML path ("" = the parameters below)
command            (scenario)   ``doublet``, ``step``, ``ramp``, ``csv`` or ``none`` [doublet]
amplitude_radps    (scenario)   doublet / step amplitude, nose-up positive, thesis sign (rad/s) [0.1]
start_s            (scenario)   sim time the command starts (s) [20.0]
half_duration_s    (scenario)   doublet: duration of each half (s) [1.5]
slope_radps2       (scenario)   ramp: slope (rad/s^2) [0.1]
end_s              (scenario)   ramp: sim time the ramp stops rising (s) [start_s + 1]
csv_file           (scenario)   csv: file of ``t_s, q_cmd_radps`` rows
timing             lockstep     ``lockstep`` (commands by step, ahead of the plant) or ``realtime`` (on /clock)
rate_hz            200.0        realtime: most commands per sim second (Hz)
control_dt_s       (scenario)   control step (s): lockstep look-ahead time, realtime ``step`` field
lookahead          true         lockstep: publish ahead of the plant (see above); false: answer tick k with k
lookahead_steps    200          lockstep: how far ahead (steps; raised to 1.5 x the steps in 0.5 s if smaller)
min_cmd_subscribers 1           lockstep: /orni/pilot_cmd subscriptions (mrac + recorders) before subscribing /clock
=================  ===========  ===================================================
"""
from __future__ import annotations

import math
import sys

from orni_sim.base.errors import ConfigError
from orni_sim.ros.runner import declare_parameters, format_params, run_node
from orni_sim.ros.runner import cpu_s as _cpu_s

PROG = "pilot"
NODE_NAME = "pilot"
COMMANDS = ("doublet", "step", "ramp", "csv", "none")

PARAMETERS = [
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
                        "second (false: answer each /clock tick k with the command for k)"),
    ("lookahead_steps", 200, "lockstep look-ahead: commands published ahead of the plant (steps; at least "
                             "1.5 x the steps in 0.5 s)"),
    ("min_cmd_subscribers", 1, "lockstep: matched /orni/pilot_cmd subscriptions (mrac + recorders) before "
                               "subscribing to /clock"),
]

#: parameter -> key of the scenario's pilot section
_SPEC_KEYS = {"amplitude_radps": "amplitude_radps", "start_s": "start_s", "half_duration_s": "half_duration_s",
              "slope_radps2": "slope_radps2", "end_s": "end_s", "csv_file": "file"}
_DEFAULTS = {"amplitude_radps": 0.1, "start_s": 20.0, "half_duration_s": 1.5, "slope_radps2": 0.1}
_NEEDS = {"doublet": ("amplitude_radps", "start_s", "half_duration_s"), "step": ("amplitude_radps", "start_s"),
          "ramp": ("slope_radps2", "start_s", "end_s"), "csv": ("csv_file",), "none": ()}


def resolve(v) -> dict:
    """Validated parameters and the resolved pilot spec (raises ConfigError naming the bad parameter)."""
    def opt(name, fn):
        return fn() if v.raw(name, None) is not None else None

    out = {
        "scenario": v.string("scenario"),
        "command": opt("command", lambda: v.choice("command", COMMANDS)),
        "amplitude_radps": opt("amplitude_radps", lambda: v.number("amplitude_radps", min=-5.0, max=5.0)),
        "start_s": opt("start_s", lambda: v.number("start_s", min=0.0)),
        "half_duration_s": opt("half_duration_s", lambda: v.number("half_duration_s", min=0.0, exclusive_min=True)),
        "slope_radps2": opt("slope_radps2", lambda: v.number("slope_radps2", min=-5.0, max=5.0)),
        "end_s": opt("end_s", lambda: v.number("end_s", min=0.0)),
        "csv_file": opt("csv_file", lambda: v.string("csv_file")),
        "timing": v.choice("timing", ["lockstep", "realtime"]),
        "rate_hz": v.number("rate_hz", min=0.0, exclusive_min=True, max=10000.0),
        "control_dt_s": opt("control_dt_s", lambda: v.number("control_dt_s", min=1e-5, max=1.0)),
        "lookahead": v.boolean("lookahead"),
        "lookahead_steps": v.integer("lookahead_steps", min=1, max=5000),
        "min_cmd_subscribers": v.integer("min_cmd_subscribers", min=0, max=100),
    }
    spec = {"type": "doublet"}
    if out["scenario"]:
        from orni_sim.scenario import load_scenario
        sc = load_scenario(out["scenario"])
        if out["control_dt_s"] is None:
            from orni_sim.model.aircraft import load_aircraft

            ac = load_aircraft()
            dt = sc.physics_dt_s if sc.physics_dt_s is not None else ac.sim.physics_dt_s
            ns = sc.substeps if sc.substeps is not None else ac.sim.substeps
            out["control_dt_s"] = float(dt) * int(ns)  # exactly as Plant.control_dt_s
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


def make_pilot(spec: dict):
    from orni_control.core.pilot import make_pilot as _mk

    return _mk(spec, "parameters")


def _make_node_class():
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from orni_msgs.msg import PilotCommand

    from orni_sim.ros import runner as C
    from orni_sim.ros import topics as T
    from orni_sim.ros.wire import WirePublisher, WireReader, stamp_ns

    class PilotNode(Node):
        def __init__(self):
            super().__init__(NODE_NAME)
            p = resolve(declare_parameters(self, PARAMETERS))
            self.params = p
            self.pilot = make_pilot(p["spec"])
            shown = {k: val for k, val in p.items() if k != "spec" and val is not None}
            self.get_logger().info(f"resolved parameters: {format_params(shown)}")
            qos = T.qos_reliable()
            # lockstep: a subscriber that joins late (a restarted mrac) gets the look-ahead window again
            from rclpy.event_handler import PublisherEventCallbacks

            self._n_matched = 0          # subscriptions ever matched on /orni/pilot_cmd
            self.pub = self.create_publisher(PilotCommand, T.TOPIC_PILOT_CMD, qos,
                                             event_callbacks=PublisherEventCallbacks(matched=self._on_matched))
            # PilotCommand packed straight to CDR (orni_sim.ros.cdr; self-checked, message objects otherwise)
            self.wire = WirePublisher(self.pub, PilotCommand)
            self.n = 0
            self.last_t = None
            dt = p["control_dt_s"]
            self.dt_ns = dt * 1e9
            half = int(math.ceil(0.5 / dt - 1e-9))               # steps per half second of sim time
            self.lookahead_steps = max(p["lookahead_steps"], half + max(2, half // 2))
            self.published_upto = -1     # lockstep: highest step commanded so far
            self.last_tick = None        # lockstep: the step of the last /clock tick received
            self.republished = 0
            self._acc = (0, 0.0)         # lockstep: (k, t_k) -- t_k accumulated as the plant does
            self._anchor_warned = False
            if p["timing"] == "lockstep":
                # /clock is subscribed only once the mrac and the recorders are matched on
                # /orni/pilot_cmd: the plant waits for this subscription, so nothing is missed
                self.sub = None
                self._qos = qos

                def _gate():
                    if self.sub is None and self.pub.get_subscription_count() >= p["min_cmd_subscribers"]:
                        self._subscribe_lockstep()
                        self._gate_timer.cancel()

                self._gate_timer = self.create_timer(0.01, _gate)
            else:
                self.sub = self.create_subscription(Clock, T.TOPIC_CLOCK, self._on_clock, qos)

        def _subscribe_lockstep(self):
            p = self.params
            cfo = None
            if p["lookahead"]:
                # wake only on the ticks in the first 1.5 control steps of each half second of sim
                # time (a content filter: the other ticks are never delivered to this process)
                from rclpy.subscription_content_filter_options import ContentFilterOptions

                w = int(math.ceil(1.5 * self.dt_ns))
                cfo = ContentFilterOptions(
                    "clock.nanosec < %0 OR (clock.nanosec >= %1 AND clock.nanosec < %2)",
                    [str(w), "500000000", str(500_000_000 + w)])
            try:
                self.sub = self.create_subscription(Clock, T.TOPIC_CLOCK, self._on_clock_lockstep, self._qos,
                                                    content_filter_options=cfo)
            except Exception as exc:  # noqa: BLE001 -- an RMW without content filters: every tick
                self.get_logger().warning(f"no content filter on /clock ({exc}); the pilot wakes every step")
                self.sub = self.create_subscription(Clock, T.TOPIC_CLOCK, self._on_clock_lockstep, self._qos)
            if p["lookahead"]:
                self._top_up(0)          # the plant starts at step 0, t = 0: the first block goes now

        def _publish(self, step, stamp, t_s):
            # thesis nose-up + -> FLU +y: the wire carries -q_cmd
            self.wire.publish((stamp[0], stamp[1], step, -float(self.pilot.command(t_s))))
            self.n += 1

        def _t_of(self, k):
            """t_k as the plant computes it: t_0 = 0, t_{j+1} = t_j + control_dt_s (Plant.step), so
            the command is evaluated at the exact float the plant will publish."""
            j, t = self._acc
            if k < j:
                j, t = 0, 0.0
            dt = self.params["control_dt_s"]
            while j < k:
                t = t + dt
                j += 1
            self._acc = (j, t)
            return t

        def _check_anchor(self, k, sec, nsec):
            """The clock says step k is at (sec, nsec): re-anchor the accumulation if it disagrees
            (a plant that did not start at t = 0)."""
            t = self._t_of(k)
            if stamp_ns(t) != (sec, nsec):
                self._acc = (k, sec + nsec * 1e-9)
                if not self._anchor_warned:
                    self._anchor_warned = True
                    self.get_logger().warning(f"/clock step {k} is at {sec}.{nsec:09d} s, not k * control_dt_s "
                                              f"from 0: command times follow the clock from here")

        def _top_up(self, k):
            """Commands for every step up to k + lookahead_steps (from k if the plant is past them)."""
            if k < self.published_upto - 2 * self.lookahead_steps:   # the plant restarted
                self.published_upto = k - 1
            j = max(self.published_upto + 1, k)
            end = k + self.lookahead_steps
            while j <= end:
                t = self._t_of(j)
                self._publish(j, stamp_ns(t), t)
                j += 1
            self.published_upto = max(self.published_upto, end)

        def _on_matched(self, info):
            """A new /orni/pilot_cmd subscriber (volatile QoS: it has none of the commands already
            sent): re-send the window from the last tick on, so a restarted mrac is not left without."""
            # total_count only grows, one per new match: a leave and a join reported in one event
            # (the killed mrac's reader expiring as the new one matches) still count as a join
            joined = int(info.total_count) > self._n_matched
            self._n_matched = int(info.total_count)
            if (joined and self.params["timing"] == "lockstep" and self.params["lookahead"]
                    and self.last_tick is not None and self.published_upto >= self.last_tick):
                for j in range(self.last_tick, self.published_upto + 1):
                    t = self._t_of(j)
                    self._publish(j, stamp_ns(t), t)
                    self.republished += 1
                self.get_logger().info(f"a /orni/pilot_cmd subscriber joined: re-sent steps {self.last_tick}.."
                                       f"{self.published_upto}")

        def _on_clock_lockstep(self, msg):
            sec, nsec = msg.clock.sec, msg.clock.nanosec
            k = int(round((sec * 1_000_000_000 + nsec) / self.dt_ns))
            self.last_tick = k
            self._check_anchor(k, sec, nsec)
            if self.params["lookahead"]:
                self._top_up(k)
            else:
                t = self._t_of(k)
                self._publish(k, (sec, nsec), t)

        def _on_clock(self, msg):
            t = msg.clock.sec + msg.clock.nanosec * 1e-9
            if self.last_t is not None and t - self.last_t < 1.0 / self.params["rate_hz"] - 1e-9 and t >= self.last_t:
                return
            self.last_t = t
            self._publish(int(round(t / self.params["control_dt_s"])), (msg.clock.sec, msg.clock.nanosec), t)

        def on_shutdown(self):
            from rclpy.duration import Duration

            try:   # a lagging recorder gets the last commands
                self.pub.wait_for_all_acked(Duration(seconds=5.0))  # > one heartbeat period (3 s)
            except Exception:  # noqa: BLE001 -- shutting down anyway (context may be gone)
                pass
            print(f"{PROG}: published {self.n} pilot commands ({self.republished} re-sent to late subscribers); "
                  f"cpu {_cpu_s():.2f} s", file=sys.stderr, flush=True)

    return PilotNode


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, lambda: _make_node_class()(), argv)


if __name__ == "__main__":
    sys.exit(main())
