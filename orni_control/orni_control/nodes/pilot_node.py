"""``ros2 run orni_control pilot`` -- the pilot command node.

Publishes ``/orni/pilot_cmd`` (orni_msgs/PilotCommand: the commanded pitch rate about body FLU +y,
so a nose-up command is negative on the wire).  The command is ``pilot.command(t)`` of
``orni_control.core.pilot``, built by ``orni_control.core.pilot.make_pilot`` from the scenario's ``pilot``
section -- exactly the object and the function the batch runner evaluates.

* ``lockstep``: subscribes ``/orni/state``.  With ``lookahead`` (default) it answers State k with
  the PilotCommand for ``step == k+1``, evaluated at ``t_{k+1} = t_k + control_dt_s`` -- the same
  float addition the plant makes (``Plant.step``), so the value is the one ``q_cmd(t_{k+1})`` the
  batch runner uses -- and answers the first State it sees with its own ``step == k`` command as
  well.  The mrac node then has command k+1 before State k+1 arrives: the pilot is off the
  critical path of a lockstep step (one message hop fewer per step).  ``lookahead:=false``: State k
  gets the command ``step == k`` at ``t_k``.  The mrac node checks that each command's stamp equals
  its State's stamp (a pilot with another control step would be caught).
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
timing             lockstep     ``lockstep`` (answer each State) or ``realtime`` (on /clock)
rate_hz            200.0        realtime: most commands per sim second (Hz)
control_dt_s       (scenario)   control step (s): lockstep look-ahead time, realtime ``step`` field
lookahead          true         lockstep: send the command for k+1 on State k (see above)
=================  ===========  ===================================================
"""
from __future__ import annotations

import sys

from orni_sim.errors import ConfigError
from orni_sim.nodes.common import declare_parameters, format_params, run_node
from orni_sim.nodes.common import cpu_s as _cpu_s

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
    ("lookahead", True, "lockstep: answer State k with the commands for k+1 (t_k + control_dt_s) ahead of time"),
    ("min_cmd_subscribers", 1, "lockstep: matched /orni/pilot_cmd subscriptions (mrac + recorders) before "
                               "subscribing to /orni/state"),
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

    from orni_msgs.msg import PilotCommand, State

    from orni_sim.nodes import common as C

    class PilotNode(Node):
        def __init__(self):
            super().__init__(NODE_NAME)
            p = resolve(declare_parameters(self, PARAMETERS))
            self.params = p
            self.pilot = make_pilot(p["spec"])
            shown = {k: val for k, val in p.items() if k != "spec" and val is not None}
            self.get_logger().info(f"resolved parameters: {format_params(shown)}")
            qos = C.qos_reliable()
            self.pub = self.create_publisher(PilotCommand, C.TOPIC_PILOT_CMD, qos)
            self.msg = PilotCommand()
            self.n = 0
            self.last_t = None
            self.next_step = None
            from builtin_interfaces.msg import Time

            self.stamp = Time()
            if p["timing"] == "lockstep":
                # /orni/state is subscribed only once the mrac and the recorders are matched on
                # /orni/pilot_cmd: the plant waits for this subscription, so nothing is missed
                self.sub = None
                self._qos = qos

                def _gate():
                    if self.sub is None and self.pub.get_subscription_count() >= p["min_cmd_subscribers"]:
                        self.sub = self.create_subscription(State, C.TOPIC_STATE, self._on_state, self._qos)
                        self._gate_timer.cancel()

                self._gate_timer = self.create_timer(0.01, _gate)
            else:
                self.sub = self.create_subscription(Clock, C.TOPIC_CLOCK, self._on_clock, qos)

        def _publish(self, step, stamp, t_s):
            m = self.msg
            m.header.stamp = stamp
            m.step = step
            m.pitch_rate_cmd_flu_radps = -float(self.pilot.command(t_s))  # thesis nose-up + -> FLU +y
            self.pub.publish(m)
            self.n += 1

        def _on_state(self, msg):
            k, t = int(msg.step), msg.sim_time_s
            if not self.params["lookahead"]:
                self._publish(k, msg.header.stamp, t)
                return
            if self.next_step != k:          # first state (or the plant restarted): answer k itself
                self._publish(k, msg.header.stamp, t)
            # then the command for k+1, at t_{k+1} = t_k + dt -- the plant's own accumulation
            # (Plant.step: t = t + control_dt_s), so it is the exact float the plant will publish
            t1 = t + self.params["control_dt_s"]
            C.stamp_from_s(self.stamp, t1)
            self._publish(k + 1, self.stamp, t1)
            self.next_step = k + 1

        def _on_clock(self, msg):
            t = msg.clock.sec + msg.clock.nanosec * 1e-9
            if self.last_t is not None and t - self.last_t < 1.0 / self.params["rate_hz"] - 1e-9 and t >= self.last_t:
                return
            self.last_t = t
            self._publish(int(round(t / self.params["control_dt_s"])), msg.clock, t)

        def on_shutdown(self):
            from rclpy.duration import Duration

            try:   # a lagging recorder gets the last commands
                self.pub.wait_for_all_acked(Duration(seconds=1.0))
            except Exception:  # noqa: BLE001 -- shutting down anyway (context may be gone)
                pass
            print(f"{PROG}: published {self.n} pilot commands; cpu {_cpu_s():.2f} s", file=sys.stderr, flush=True)

    return PilotNode


def main(argv: "list[str] | None" = None) -> int:
    return run_node(PROG, lambda: _make_node_class()(), argv)


if __name__ == "__main__":
    sys.exit(main())
