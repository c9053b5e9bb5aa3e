"""Pilot pitch-rate commands (thesis sign: nose-up positive, rad/s).  Pure classes.

Every pilot has ``command(t_s) -> q_cmd_radps``.

* :class:`Doublet` -- +A for ``half_duration_s`` starting at ``start_s``, then -A for
  ``half_duration_s``, then 0.  Thesis reconstruction (MODEL_NOTES section 8, Figs 40-75):
  amplitude 0.1 rad/s, start near t = 20 s, about 3 s in all, theta rises by about
  0.15 rad and returns.  A rate of 0.1 rad/s held 1.5 s gives 0.15 rad, so the default
  is start 20.0 s, halves of 1.5 s (nose-up first), back to zero at 23.0 s.
* :class:`Step` -- 0 before ``start_s``, ``amplitude_radps`` after.
* :class:`Ramp` -- 0 before ``start_s``, rising at ``slope_radps2`` until ``end_s``, held after.
* :class:`TimeSeries` -- piecewise-linear (or zero-order-hold) interpolation of a CSV file
  with columns ``t_s, q_cmd_radps`` (header line required; times strictly increasing;
  held constant outside the table).
* :class:`Zero` -- always 0 (trim hold).

Times are compared as ``t >= start`` so each edge lands on a well-defined control step.

``command`` is the kernel ``kernels.pilot_command`` on the pilot's parameters (:meth:`kernel_args`:
the ``PP_*`` vector and the CSV table), the same function the lane loop runs compiled.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from orni_sim.base.errors import ConfigError

from orni_control.core import kernels as K


class _Pilot:
    """A pilot's command is the kernel ``pilot_command`` on its parameter vector (``kernels.PILOT_PARAMS``)
    and table."""

    kind = "none"
    _code = K.PILOT_NONE

    def _pack(self, **fields) -> None:
        """The parameter vector by field name (``kernels.PILOT_PARAMS``; unnamed fields 0)."""
        self._pp = K.PILOT_PARAMS.pack({"kind": self._code, **fields}, complete=False)
        self._tab = K.NO_TABLE
        self._K = K.default_kernels()

    def kernel_args(self) -> tuple:
        """(pp, tab): the arguments of ``kernels.pilot_command`` (the lane loop packs these)."""
        return self._pp, self._tab

    def command(self, t_s: float) -> float:
        return float(self._K.pilot_command(self._pp, self._tab, float(t_s)))


class Zero(_Pilot):
    kind = "none"
    _code = K.PILOT_NONE

    def __init__(self):
        self._pack()

    def window_s(self) -> tuple[float, float]:
        return (0.0, 0.0)


class Doublet(_Pilot):
    kind = "doublet"
    _code = K.PILOT_DOUBLET

    def __init__(self, amplitude_radps: float = 0.1, start_s: float = 20.0, half_duration_s: float = 1.5):
        self.amplitude_radps = float(amplitude_radps)
        self.start_s = float(start_s)
        self.half_duration_s = float(half_duration_s)
        self._pack(amplitude_radps=self.amplitude_radps, start_s=self.start_s, half_duration_s=self.half_duration_s)

    def window_s(self) -> tuple[float, float]:
        """(start, end) of the command activity (s)."""
        return (self.start_s, self.start_s + 2.0 * self.half_duration_s)


class Step(_Pilot):
    kind = "step"
    _code = K.PILOT_STEP

    def __init__(self, amplitude_radps: float, start_s: float):
        self.amplitude_radps = float(amplitude_radps)
        self.start_s = float(start_s)
        self._pack(amplitude_radps=self.amplitude_radps, start_s=self.start_s)

    def window_s(self) -> tuple[float, float]:
        return (self.start_s, math.inf)


class Ramp(_Pilot):
    kind = "ramp"
    _code = K.PILOT_RAMP

    def __init__(self, slope_radps2: float, start_s: float, end_s: float):
        if not end_s > start_s:
            raise ValueError("ramp end_s must be > start_s")
        self.slope_radps2 = float(slope_radps2)
        self.start_s = float(start_s)
        self.end_s = float(end_s)
        self._pack(slope_radps2=self.slope_radps2, start_s=self.start_s, end_s=self.end_s)

    def window_s(self) -> tuple[float, float]:
        return (self.start_s, math.inf)


class TimeSeries(_Pilot):
    kind = "csv"
    _code = K.PILOT_CSV

    def __init__(self, t_s, q_cmd_radps, interpolation: str = "linear", source: str = "time series"):
        if interpolation not in ("linear", "hold"):
            raise ConfigError(f"{source}: 'interpolation': {interpolation!r} is not one of linear, hold")
        self.t = [float(x) for x in t_s]
        self.q = [float(x) for x in q_cmd_radps]
        if len(self.t) == 0 or len(self.t) != len(self.q):
            raise ConfigError(f"{source}: needs at least one row of t_s, q_cmd_radps")
        for i in range(1, len(self.t)):
            if not self.t[i] > self.t[i - 1]:
                raise ConfigError(f"{source}: row {i + 2}: 't_s' must be strictly increasing")
        self.interpolation = interpolation
        self._pack(hold=interpolation == "hold", n=len(self.t))
        self._tab = np.array([self.t, self.q], dtype=np.float64)

    @classmethod
    def from_csv(cls, path: "str | Path", interpolation: str = "linear") -> "TimeSeries":
        """Read ``t_s,q_cmd_radps`` rows (header required).  ConfigError (one line) on any bad cell."""
        p = Path(path)
        if not p.is_file():
            raise ConfigError(f"{p}: file not found")
        try:
            with p.open(newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
        except (OSError, UnicodeDecodeError, csv.Error) as exc:
            raise ConfigError(f"{p}: cannot read CSV: {exc}") from None
        rows = [r for r in rows if r and not (len(r) == 1 and not r[0].strip())]
        if not rows:
            raise ConfigError(f"{p}: empty CSV; expected header 't_s,q_cmd_radps'")
        header = [h.strip() for h in rows[0]]
        if header[:2] != ["t_s", "q_cmd_radps"]:
            raise ConfigError(f"{p}: line 1: header must be 't_s,q_cmd_radps', got {','.join(header)!r}")
        ts, qs = [], []
        for n, row in enumerate(rows[1:], start=2):
            if len(row) < 2:
                raise ConfigError(f"{p}: line {n}: expected 2 columns t_s,q_cmd_radps")
            for col, cell in zip(("t_s", "q_cmd_radps"), row[:2]):
                try:
                    x = float(cell)
                except ValueError:
                    raise ConfigError(f"{p}: line {n}: '{col}': not a number: {cell.strip()!r}") from None
                if math.isnan(x) or math.isinf(x):
                    raise ConfigError(f"{p}: line {n}: '{col}': must be finite, got {cell.strip()!r}")
                (ts if col == "t_s" else qs).append(x)
        return cls(ts, qs, interpolation, source=str(p))

    def window_s(self) -> tuple[float, float]:
        return (self.t[0], self.t[-1])


def make_pilot(spec: dict, source: str = "scenario"):
    """The pilot object for a validated scenario ``pilot`` section (orni_sim.scenario)."""
    t = spec["type"]
    if t == "doublet":
        return Doublet(spec["amplitude_radps"], spec["start_s"], spec["half_duration_s"])
    if t == "step":
        return Step(spec["amplitude_radps"], spec["start_s"])
    if t == "ramp":
        return Ramp(spec["slope_radps2"], spec["start_s"], spec["end_s"])
    if t == "csv":
        return TimeSeries.from_csv(spec["file"], spec.get("interpolation", "linear"))
    return Zero()


class CommandSchedule:
    """Which pilot commands to send when, in lockstep (the pilot node's bookkeeping, without ROS).

    Command k is ``pilot.command(t_k)`` with t_k accumulated exactly as the plant accumulates it
    (t_0 = 0, t_{j+1} = t_j + control_dt_s: ``Plant.step``), so the value is the batch runner's.
    :meth:`top_up` returns the (step, t) pairs that keep the commands ``lookahead_steps`` ahead of
    step k; :meth:`anchor` re-anchors the accumulation when the plant's clock says otherwise.
    """

    def __init__(self, pilot, control_dt_s: float, lookahead_steps: int):
        self.pilot = pilot
        self.dt = float(control_dt_s)
        half = int(math.ceil(0.5 / self.dt - 1e-9))              # steps per half second of sim time
        self.lookahead_steps = max(int(lookahead_steps), half + max(2, half // 2))
        self.published_upto = -1
        self._acc = (0, 0.0)

    def t_of(self, k: int) -> float:
        j, t = self._acc
        if k < j:
            j, t = 0, 0.0
        dt = self.dt
        while j < k:
            t = t + dt
            j += 1
        self._acc = (j, t)
        return t

    def anchor(self, k: int, t_s: float) -> None:
        self._acc = (k, float(t_s))

    def top_up(self, k: int) -> list:
        """(step, t) for every step up to k + lookahead_steps not sent yet (from k on if the plant is
        past them, from k again if it restarted far behind)."""
        if k < self.published_upto - 2 * self.lookahead_steps:      # the plant restarted
            self.published_upto = k - 1
        out = []
        j = max(self.published_upto + 1, k)
        end = k + self.lookahead_steps
        while j <= end:
            out.append((j, self.t_of(j)))
            j += 1
        self.published_upto = max(self.published_upto, end)
        return out

    def window_from(self, k: int) -> list:
        """(step, t) from step k to the last one sent (for a subscriber that joined late)."""
        return [(j, self.t_of(j)) for j in range(k, self.published_upto + 1)]
