"""The plant side of a run: its resolved input (:class:`PlantSpec`), the failure schedule, the command
gate with the failsafe state machine, divergence and the end of the run, driven step by step by
:class:`PlantEpisode` -- plain Python, no rclpy, no clocks.

The batch runner (``orni.lanes``) and the plant node (``orni_sim.nodes.plant_node``) both
drive a :class:`PlantEpisode`; the node adds only what a ROS graph needs (messages, wall-clock
deadlines, statistics).  The node tells the gate *that* a deadline passed (:meth:`CommandGate.missed`);
the gate never reads a clock, so every rule here is unit-tested without ROS (tests/test_plant_run.py).

Per control step k (t_k = k dt; thesis units, FRD)::

    out_k = episode.begin_step()        # failures due at t_k applied (they act from the next physics step)
    ... the controller answers state k: gate.offer(k, i_t, roll) ...
    result = episode.advance(i_t, roll) # CONTINUE: state k+1 exists; FINAL: it exists and the run ends
                                        # after it; ENDED: the run ended without a new state

Command rules (:class:`CommandGate`):
* NaN / inf, outside the actuator limits (a command ON a limit is accepted:
  ``model.tail.command_within_limits``), or a ``step`` ahead of the current state: rejected and
  counted; the last valid command is held.  A rejected command for the current step still answers it
  (the controller did answer; the plant flies on with the held command).
* A command for an older step than the newest answered one is stale and ignored.
* No answer in time (the caller's deadline): the step counts as late, the plant enters failsafe and
  flies ``hold`` (the last valid command) or ``trim`` (the trim tail angle, 0 roll).  A valid
  command for the current step, or for a newer state than any answered before, ends it.  With
  ``action: end`` the run ends once it has lasted ``end_after_s`` of sim time.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Iterable, Optional

import numpy as np

from orni_sim.model.kernels import episode as _ek
from orni_sim.base.configio import Validator
from orni_sim.base.errors import ConfigError, OrniError
from orni_sim.base.schema import as_mapping
from orni_sim.model.aircraft import freeze_overrides, resolve_aircraft, thaw
from orni_sim.model.plant import Plant, PlantOutput
from orni_sim.model.tail import command_within_limits
from orni_sim.scenario import (DIVERGENCE_LIMITS, EXPLICIT_IC_KEYS, Failure, Scenario, diverged_reason,
                               failure_from_mapping, initial_state_of)

EXIT_OK = 0
EXIT_FAILSAFE = 3
FAILSAFE_COMMANDS = ("hold", "trim")
FAILSAFE_ACTIONS = ("end", "continue")


@dataclass(frozen=True)
class FailsafePolicy:
    """What the plant does without valid commands (see the module docstring)."""
    command: str = "hold"          # hold | trim
    action: str = "end"            # end | continue
    end_after_s: float = 2.0       # sim time in failsafe before ``end`` ends the run (s)

    def __post_init__(self):
        if self.command not in FAILSAFE_COMMANDS:
            raise ConfigError(f"failsafe_command: {self.command!r} is not one of {', '.join(FAILSAFE_COMMANDS)}")
        if self.action not in FAILSAFE_ACTIONS:
            raise ConfigError(f"failsafe_action: {self.action!r} is not one of {', '.join(FAILSAFE_ACTIONS)}")
        if not (math.isfinite(self.end_after_s) and self.end_after_s >= 0.0):
            raise ConfigError(f"failsafe_end_after_s: must be a number >= 0, got {self.end_after_s!r}")


@dataclass(frozen=True)
class TailLimits:
    """Accepted tail command (rad): pitch in [pitch_min, pitch_max], |roll| <= roll_limit."""
    pitch_min_rad: float
    pitch_max_rad: float
    roll_limit_rad: float

    @classmethod
    def of(cls, aircraft) -> "TailLimits":
        t = aircraft.tail
        return cls(t.pitch_min_rad, t.pitch_max_rad, t.roll_limit_rad)

    def accepts(self, it_rad: float, roll_rad: float) -> bool:
        return command_within_limits(it_rad, roll_rad, self.pitch_min_rad, self.pitch_max_rad, self.roll_limit_rad)


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantSpec:
    """What the plant side of a run needs, resolved (the ``plant`` section of a run spec).

    ``orni.runspec.resolve_run`` builds it from the scenario and the configs; the plant node reads it
    from the run-spec file; both then build the same :class:`PlantEpisode` (:meth:`episode`).
    """
    scenario: str                       # the scenario's name (for logs)
    aircraft_source: str                # aircraft YAML ("" = embedded)
    aircraft_overrides: tuple           # ((dotted aircraft YAML key, value), ...): model.aircraft.resolve_aircraft
    physics_dt_s: float
    substeps: int
    duration_s: float                   # 0 = until stopped
    failures: tuple                     # (Failure, ...) at their onsets
    initial_condition: dict             # {"type": "trim"} or {"type": "explicit", <EXPLICIT_IC_KEYS>: ...}

    @property
    def control_dt_s(self) -> float:
        return self.physics_dt_s * self.substeps          # exactly Plant.control_dt_s

    @property
    def n_steps(self) -> "Optional[int]":
        return int(round(self.duration_s / self.control_dt_s)) if self.duration_s > 0 else None

    @classmethod
    def from_scenario(cls, sc: Scenario, aircraft_source: str = "", aircraft_overrides=None,
                      physics_dt_s=None, substeps=None, aircraft=None) -> "PlantSpec":
        ac = aircraft or resolve_aircraft(aircraft_source, aircraft_overrides)
        dt = physics_dt_s if physics_dt_s is not None else (sc.physics_dt_s if sc.physics_dt_s is not None
                                                            else ac.sim.physics_dt_s)
        ns = substeps if substeps is not None else (sc.substeps if sc.substeps is not None else ac.sim.substeps)
        return cls(scenario=sc.name, aircraft_source=aircraft_source,
                   aircraft_overrides=freeze_overrides(aircraft_overrides),
                   physics_dt_s=float(dt), substeps=int(ns), duration_s=float(sc.duration_s),
                   failures=tuple(sc.failures), initial_condition=dict(sc.initial_condition))

    def to_dict(self) -> dict:
        return {"scenario": self.scenario, "aircraft_source": self.aircraft_source,
                "aircraft_overrides": {k: thaw(v) for k, v in self.aircraft_overrides},
                "physics_dt_s": self.physics_dt_s, "substeps": self.substeps, "duration_s": self.duration_s,
                "failures": [as_mapping(f) for f in self.failures],
                "initial_condition": dict(self.initial_condition)}

    @classmethod
    def from_dict(cls, d: dict, source: str = "run spec") -> "PlantSpec":
        v = Validator({"plant": d}, source=source)
        fl = []
        for i, f in enumerate(v.raw("plant.failures", [])):
            fl.append(failure_from_mapping(f, f"plant.failures[{i}]", source))
        ic = v.mapping("plant.initial_condition")
        bad = set(ic) - {"type", *EXPLICIT_IC_KEYS}
        if bad or ic.get("type") not in ("trim", "explicit"):
            raise ConfigError(f"{source}: 'plant.initial_condition': not a resolved initial condition ({ic!r})")
        over = v.mapping("plant.aircraft_overrides", {})
        out = cls(scenario=v.string("plant.scenario"), aircraft_source=v.string("plant.aircraft_source", ""),
                  aircraft_overrides=freeze_overrides(over),
                  physics_dt_s=v.number("plant.physics_dt_s", min=1e-5, max=0.05),
                  substeps=v.integer("plant.substeps", min=1, max=1000),
                  duration_s=v.number("plant.duration_s", min=0.0, max=1e6), failures=tuple(fl),
                  initial_condition=dict(ic))
        for k in ("plant.failures", "plant.initial_condition", "plant.aircraft_overrides"):
            v._mark(k)
            _mark_all(v, k, v.raw(k, {}))
        v.no_unknown_keys()
        return out

    def aircraft(self):
        return resolve_aircraft(self.aircraft_source, dict(self.aircraft_overrides))

    def build_plant(self, aircraft=None) -> Plant:
        return Plant(aircraft or self.aircraft(), physics_dt_s=self.physics_dt_s, substeps=self.substeps)

    def episode(self, plant: "Optional[Plant]" = None, **kw) -> "PlantEpisode":
        """A PlantEpisode of this spec (``kw``: PlantEpisode options -- limits, policy, stop_on_divergence)."""
        plant = plant or self.build_plant()
        return PlantEpisode(plant, failures=self.failures, n_steps=self.n_steps,
                            initial=initial_state_of(plant, self.initial_condition), **kw)


def _mark_all(v: Validator, prefix: str, node) -> None:
    if isinstance(node, dict):
        for k, val in node.items():
            v._mark(f"{prefix}.{k}")
            _mark_all(v, f"{prefix}.{k}", val)
    elif isinstance(node, list):
        for i, val in enumerate(node):
            _mark_all(v, f"{prefix}[{i}]", val)


# ---------------------------------------------------------------------------------------------
class FailureSchedule:
    """The scenario's failures at their onset times, plus run-time requests (the set_failure service).

    A failure with onset t_s takes effect at the first step with t_k >= t_s (1e-9 s tolerance against
    the accumulated t_k), a request at the next step boundary.  ``None`` leaves a scale unchanged.
    """

    def __init__(self, failures: Iterable[Failure] = ()):
        self.pending = sorted(failures, key=lambda f: f.t_s)
        self.requested: "Optional[tuple]" = None

    def request(self, cm_alpha_scale: "float | None", tail_effectiveness: "float | None") -> None:
        self.requested = (cm_alpha_scale, tail_effectiveness)

    def request_checked(self, current: tuple, clear: bool, cm_alpha_scale: float,
                        tail_effectiveness: float) -> "tuple[tuple, str]":
        """A set_failure request (orni_msgs/srv/SetFailure: NaN leaves a value as it is, ``clear`` asks
        for 1, 1): ((the settings asked for), "") and requested; or, when a value is not finite or
        outside [-10, 10], (``current``, the one-line reason) and nothing requested."""
        new = [1.0, 1.0] if clear else list(current)
        for i, (name, val) in enumerate((("cm_alpha_scale", cm_alpha_scale), ("tail_effectiveness", tail_effectiveness))):
            if clear or math.isnan(val):
                continue
            if not math.isfinite(val) or abs(val) > 10.0:
                return tuple(current), f"{name}: {val!r} out of range [-10, 10]; nothing changed"
            new[i] = float(val)
        self.request(*new)
        return tuple(new), ""

    def apply_due(self, plant: Plant, t_s: float) -> list:
        """Apply every failure due at t_s (then a pending request); returns what was applied."""
        done = []
        while self.pending and _ek.plain.failure_due(self.pending[0].t_s, t_s):
            f = self.pending.pop(0)
            plant.set_failures(cm_alpha_scale=f.cm_alpha_scale, tail_effectiveness=f.tail_effectiveness)
            done.append(f)
        if self.requested is not None:
            cma, te = self.requested
            self.requested = None
            plant.set_failures(cm_alpha_scale=cma, tail_effectiveness=te)
            done.append(Failure(t_s=t_s, cm_alpha_scale=cma, tail_effectiveness=te))
        return done


# ---------------------------------------------------------------------------------------------
class Offer(enum.Enum):
    ANSWER = "answer"        # valid, answers the current state
    ACCEPTED = "accepted"    # valid, for an older state (held; a sign the controller is back)
    REJECTED = "rejected"    # invalid (counted); may still answer the current state
    STALE = "stale"          # older than the newest answered step: ignored


class CommandGate:
    """Tail-command validation and the failsafe state machine (no clocks; see the module docstring)."""

    def __init__(self, limits: TailLimits, policy: FailsafePolicy, initial_cmd: tuple, trim_cmd: tuple):
        self.limits = limits
        self.policy = policy
        self.held = (float(initial_cmd[0]), float(initial_cmd[1]))
        self.trim_cmd = (float(trim_cmd[0]), float(trim_cmd[1]))
        self.answer: "Optional[tuple]" = None     # (step, valid, it, roll) answering the current state
        self.latest_step = -1                     # highest step answered by a valid command
        self.rejected = 0
        self.late = 0
        self.failsafe = False
        self.failsafe_since_t: "Optional[float]" = None
        self.failsafe_steps = 0
        self.recovered = False
        self.events: list = []                    # ("enter" | "leave", t_s) transitions, for logs and tests

    def new_state(self) -> None:
        """The plant published a new state: nothing answers it yet."""
        self.answer = None

    def offer(self, step: int, it_rad: float, roll_rad: float, current_step: int) -> Offer:
        it, roll = float(it_rad), float(roll_rad)
        ok = self.limits.accepts(it, roll) and step <= current_step
        if not ok:
            self.rejected += 1
            if step == current_step and self.answer is None:
                self.answer = (step, False, *self.held)
            return Offer.REJECTED
        if step <= self.latest_step and step != current_step:
            return Offer.STALE
        if self.failsafe and step < current_step:
            self.recovered = True          # the controller is back (it answered a recent state)
        self.latest_step = max(self.latest_step, step)
        self.held = (it, roll)
        if step == current_step:
            self.answer = (step, True, it, roll)
            return Offer.ANSWER
        return Offer.ACCEPTED

    def missed(self, t_s: float) -> tuple:
        """The current state's deadline passed without an answer: count it late, enter (or stay in)
        failsafe and return the command to fly.  A controller that answered an older state since
        (``recovered``) ends the failsafe: this step still goes with the newest valid command."""
        self.late += 1
        self.failsafe_steps += 1
        if not self.failsafe:
            self.failsafe = True
            self.failsafe_since_t = float(t_s)
            self.events.append(("enter", float(t_s)))
        if self.recovered:
            cmd = self.held
            self.leave(t_s)
            return cmd
        return self.failsafe_command()

    def realtime_tick(self, t_s: float, current_step: int, timed_out: bool) -> tuple:
        """Real time: the tick for the current state has come; returns the command to fly.  A state whose
        answer has not arrived counts late; ``timed_out`` (no valid command for the caller's timeout)
        enters the failsafe, a valid command within it leaves it and is flown (the latest one)."""
        if self.latest_step < current_step:
            self.late += 1
        if timed_out:
            if not self.failsafe:
                self.failsafe = True
                self.failsafe_since_t = float(t_s)
                self.events.append(("enter", float(t_s)))
            self.failsafe_steps += 1
            return self.failsafe_command()
        if self.failsafe:
            self.leave(t_s)
        return self.held

    def failsafe_command(self) -> tuple:
        return self.held if self.policy.command == "hold" else self.trim_cmd

    def leave(self, t_s: float) -> None:
        if self.failsafe:
            self.events.append(("leave", float(t_s)))
        self.failsafe = False
        self.failsafe_since_t = None
        self.recovered = False

    def take_answer(self, t_s: float) -> "Optional[tuple]":
        """(it, roll) answering the current state, or None; a valid answer ends the failsafe."""
        a = self.answer
        if a is None:
            return None
        if a[1]:
            self.leave(t_s)
        return a[2], a[3]

    def failsafe_over(self, t_s: float) -> bool:
        """``action: end`` and the failsafe has lasted ``end_after_s`` of sim time."""
        return (self.failsafe and self.policy.action == "end"
                and t_s - self.failsafe_since_t >= self.policy.end_after_s - 1e-9)


# ---------------------------------------------------------------------------------------------
class StepResult(enum.Enum):
    CONTINUE = "continue"    # a new state; the run goes on
    FINAL = "final"          # a new state, and the run ends after it (divergence)
    ENDED = "ended"          # no new state: the run ended (end of scenario, failsafe, plant error)


@dataclass
class EndState:
    ended_by: str = ""
    exit_status: "Optional[int]" = None
    diverged: bool = False
    divergence_reason: str = ""
    divergence_time_s: "Optional[float]" = None
    failsafe_message: str = ""


class PlantEpisode:
    """A plant flown through one scenario: failures on schedule, commands through the gate, the run's end.

    ``n_steps``: the run ends after the answer to state n_steps (None = until stopped).
    ``initial``: PlantState for ``Plant.reset`` (None = the periodic trim).
    """

    def __init__(self, plant: Plant, *, failures: Iterable[Failure] = (), n_steps: "Optional[int]" = None,
                 initial=None, limits: "Optional[TailLimits]" = None, policy: FailsafePolicy = FailsafePolicy(),
                 stop_on_divergence: bool = True, divergence_limits: "Optional[dict]" = None):
        self.plant = plant
        self.schedule = FailureSchedule(failures)
        self.n_steps = n_steps
        self.stop_on_divergence = bool(stop_on_divergence)
        self.limits_env = DIVERGENCE_LIMITS if divergence_limits is None else divergence_limits
        self.out: PlantOutput = plant.reset(initial)
        self.dt = plant.control_dt_s
        trim_it = float(plant.trim.it_rad) if policy.command == "trim" else 0.0
        self.gate = CommandGate(limits or TailLimits.of(plant.ac), policy,
                                (self.out.tail_pitch_rad, self.out.tail_roll_rad), (trim_it, 0.0))
        self.end = EndState()

    # -- the step -----------------------------------------------------------------------------
    def begin_step(self) -> PlantOutput:
        """Apply the failures due at the current t_k; returns the current state (to publish)."""
        self.schedule.apply_due(self.plant, self.out.t_s)
        self.gate.new_state()
        return self.out

    def advance(self, it_rad: float, roll_rad: float) -> StepResult:
        """Fly one control step with this command (the caller chose it: an answer or the failsafe's)."""
        out = self.out
        if self.n_steps is not None and out.step >= self.n_steps:
            self._finish("end of scenario", EXIT_OK)
            return StepResult.ENDED
        g = self.gate
        if g.failsafe_over(out.t_s):
            since = g.failsafe_since_t
            self.end.failsafe_message = (f"failsafe: no valid tail command for {out.t_s - since:.3f} s of sim time "
                                         f"(since t={since:.3f} s); run ended (failsafe_action=end)")
            self._finish("failsafe", EXIT_FAILSAFE)
            return StepResult.ENDED
        try:
            self.out = self.plant.step(it_rad, roll_rad)
        except (OrniError, FloatingPointError, ValueError, np.linalg.LinAlgError) as exc:
            self.diverge(f"plant: {exc}", out.t_s + self.dt)
            return StepResult.ENDED
        why = diverged_reason(self.out, self.limits_env) if self.stop_on_divergence else ""
        if why:
            self.diverge(why, self.out.t_s)
            return StepResult.FINAL
        return StepResult.CONTINUE

    def diverge(self, why: str, t_s: float) -> None:
        self.end.diverged, self.end.divergence_reason, self.end.divergence_time_s = True, why, float(t_s)
        self._finish("divergence", EXIT_OK)

    def _finish(self, by: str, status: int) -> None:
        self.end.ended_by = by
        self.end.exit_status = status

    def counters(self) -> dict:
        g = self.gate
        return {"commands_rejected": g.rejected, "commands_late": g.late, "failsafe_steps": g.failsafe_steps,
                "failsafe_active": g.failsafe}
