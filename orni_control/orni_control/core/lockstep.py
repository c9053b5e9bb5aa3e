"""The controller side of a lockstep run: which State to answer, with which pilot command, and when
to give up waiting -- plain Python, no rclpy, no clock (the caller passes the wall time ``now_s``).

It is the mrac node's counterpart of the plant's :class:`orni_sim.plant_run.CommandGate`: the node
(:mod:`orni_control.nodes.mrac_node`) converts messages, keeps time and calls the controller; the
pairing rules are here, unit-tested without ROS (tests/test_lockstep_pairing.py).

Rules (lockstep):

* The pilot publishes its commands by step, ahead of the plant; State k is answered with the
  PilotCommand whose ``step`` is k.  Commands for a step already answered are stale (dropped).
* State k waits for its pilot command up to ``pilot_timeout_s`` (wall) after it came.  Until the
  first pilot command of the run has come, it waits up to ``startup_timeout_s`` instead: on a
  loaded machine the pilot's first commands can take a DDS heartbeat period (3 s) and more to
  arrive (measured: docs/faults.md "Start-up").  After the wait the last pilot command is held
  (0 before the first) and the answer is a **fallback** (counted: the run is then not the batch
  run any more, and ``orni run`` says so).
* Only the newest waiting state is answered; older ones are dropped (the plant moved past them).
* A state answered before (the plant published it again) gets the same answer again.
* A pilot command stamped otherwise than its state is a **time mismatch** (counted): the pilot's
  control step differs from the plant's.
* A pilot command that is not finite is **rejected** (counted; lockstep and real time): NaN / inf
  would poison the reference model and the integrator for good, so the last one is held.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional

#: how many answers are kept for repeated states
ANSWER_HISTORY = 64


@dataclass(frozen=True)
class Pairing:
    """State ``step`` (its ``stamp`` and the caller's ``payload``) to answer with ``q_cmd``."""
    step: int
    stamp: tuple
    payload: Any
    q_cmd: float
    fallback: bool = False          # no pilot command came in time: the last one is held
    time_mismatch: bool = False     # the pilot command's stamp differs from the state's


class LockstepPairing:
    """Pairs States with PilotCommands by step (see the module docstring)."""

    def __init__(self, pilot_timeout_s: float, startup_timeout_s: float):
        if not (pilot_timeout_s > 0 and startup_timeout_s > 0):
            raise ValueError("pilot_timeout_s and startup_timeout_s must be > 0")
        self.pilot_timeout_s = float(pilot_timeout_s)
        self.startup_timeout_s = float(startup_timeout_s)
        self.pilot: dict = {}          # step -> (q_cmd, stamp), in arrival (= step) order
        self.states: dict = {}         # step -> (stamp, payload, wall time it came)
        self.answers: dict = {}        # step -> the caller's answer, for repeated states
        self.last_answered = -1
        self.last_q = 0.0              # the pilot command last used (held on a fallback)
        self.received = False          # any pilot command yet
        self.fallbacks = 0
        self.time_mismatches = 0
        self.rejected = 0
        self.first_state_wall: "Optional[float]" = None
        self.first_pilot_wait_s: "Optional[float]" = None   # wall s from the first state to its pilot command

    # -- input ---------------------------------------------------------------------------------
    def checked(self, q_cmd: float) -> float:
        """``q_cmd`` if finite, else the last pilot command (counted in ``rejected``)."""
        if q_cmd == q_cmd and abs(q_cmd) != float("inf"):
            return q_cmd
        self.rejected += 1
        return self.last_q

    def add_pilot(self, step: int, q_cmd: float, stamp: tuple) -> None:
        """A lockstep pilot command for ``step`` (through :meth:`checked`)."""
        q_cmd = self.checked(q_cmd)
        if step > self.last_answered:
            self.pilot[step] = (q_cmd, stamp)
            self.received = True

    def add_state(self, step: int, stamp: tuple, payload: Any, now_s: float):
        """A State; returns the earlier answer if this state was answered before (publish it
        again), else None (the state waits: see :meth:`take`)."""
        if step in self.answers:
            return self.answers[step]
        if step >= self.last_answered and step not in self.states:
            self.states[step] = (stamp, payload, now_s)
            if self.first_state_wall is None:
                self.first_state_wall = now_s
        return None

    # -- decisions -----------------------------------------------------------------------------
    @property
    def waiting(self) -> bool:
        return bool(self.states)

    def wait_limit_s(self) -> float:
        return self.pilot_timeout_s if self.received else max(self.pilot_timeout_s, self.startup_timeout_s)

    def take(self, now_s: float) -> "Optional[Pairing]":
        """The newest waiting state with its pilot command, or with the held one once its wait is
        over; None while it still waits (or nothing waits)."""
        if not self.states:
            return None
        k = max(self.states)
        stamp, payload, came = self.states[k]
        got = self._pop_pilot(k)
        fallback = mismatch = False
        if got is None:
            if now_s - came < self.wait_limit_s():
                return None
            fallback = True
            self.fallbacks += 1
            q = self.last_q
        else:
            q, ps = got
            if ps != stamp:
                mismatch = True
                self.time_mismatches += 1
            if self.first_pilot_wait_s is None and self.first_state_wall is not None:
                self.first_pilot_wait_s = max(0.0, now_s - self.first_state_wall)
        self.states.clear()
        self.last_q = q
        return Pairing(k, stamp, payload, q, fallback, mismatch)

    def answered(self, step: int, answer: Any) -> None:
        """The caller answered ``step`` with ``answer`` (kept for a repeated state)."""
        self.answers[step] = answer
        if len(self.answers) > ANSWER_HISTORY:
            del self.answers[min(self.answers)]
        self.last_answered = max(self.last_answered, step)

    def _pop_pilot(self, k: int):
        """(q_cmd, stamp) for step k or None; drops every command up to k (O(1) per step)."""
        got = self.pilot.pop(k, None)
        while self.pilot:
            first = next(iter(self.pilot))
            if first > k:
                break
            del self.pilot[first]
        return got

    def counters(self) -> dict:
        return {"pilot_fallbacks": self.fallbacks, "pilot_time_mismatches": self.time_mismatches,
                "pilot_rejected": self.rejected, "first_pilot_wait_s": self.first_pilot_wait_s}
