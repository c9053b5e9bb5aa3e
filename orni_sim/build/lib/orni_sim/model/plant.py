"""The plant: wing + tail + 2-panel multibody dynamics, fixed-step RK4 (the kernels of orni_sim.model.kernels).

Thesis units (ft, slug, lbf, s, rad), body FRD, world NED.  numpy + the flight-model kernels, no rclpy.

Backend (docs/model.md section 7): ``Plant(..., backend="numba"|"python")``; default ``$ORNI_BACKEND``
or ``"numba"`` (one compiled call per control step); ``"python"`` runs the same kernel code as plain
Python (``"numpy"`` is accepted as its former name).  Without numba the python backend is used (one
warning line on stderr).

    plant = Plant(load_aircraft())                 # physics step / substeps from the yaml `simulation:`
    out = plant.reset()                            # periodic trim (cached), or reset(state=PlantState(...))
    out = plant.step(tail_pitch_rad, tail_roll_rad)  # ONE control step = substeps RK4 physics steps

State x (14): pos_ned_ft[3], quat_ned_frd[4] (w,x,y,z), vel_body_fts[3], omega_body_radps[3], flap_phase_rad.
The tail command is held constant over the control step (zero-order hold).  The quaternion is
renormalised after every physics step.  Everything is deterministic (no randomness, fixed order of
floating-point operations): the same inputs give bit-identical outputs.
"""
from __future__ import annotations

import math

import numpy as np

from orni_sim.base.errors import OrniError
from orni_sim.model.aircraft import Aircraft
from orni_sim.model.dynamics import FlightDynamics
from orni_sim.model.kinematics import quat_from_euler, quat_to_euler
from orni_sim.model.state import PlantOutput, PlantState
from orni_sim.model.tail import command_within_limits
from orni_sim.model.trim import periodic_trim

__all__ = ["Plant", "PlantOutput", "PlantState", "open_loop_run"]

TWO_PI = 2.0 * math.pi
_TRIM_CACHE: dict = {}   # (Aircraft, physics_dt_s, backend) -> TrimResult; trim is deterministic, so caching is safe


class Plant:
    """Fixed-step RK4 plant.  ``aero``, ``gravity``, ``flapping`` switch parts off (invariant tests)."""

    def __init__(self, aircraft: Aircraft, physics_dt_s: "float | None" = None, substeps: "int | None" = None,
                 *, aero: bool = True, gravity: bool = True, flapping: bool = True,
                 flap_freq_hz: "float | None" = None, backend: "str | None" = None):
        self.ac = aircraft
        dt = aircraft.sim.physics_dt_s if physics_dt_s is None else physics_dt_s
        ns = aircraft.sim.substeps if substeps is None else substeps
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or not 0 < dt <= 0.1:
            raise OrniError(f"physics_dt_s: must be a number in (0, 0.1] s, got {dt!r}")
        if isinstance(ns, bool) or not isinstance(ns, int) or ns < 1:
            raise OrniError(f"substeps: must be an integer >= 1, got {ns!r}")
        self.dt = float(dt)
        self.substeps = int(ns)
        self.control_dt_s = self.dt * self.substeps
        self.aero = bool(aero)
        self.gravity = bool(gravity)
        self.flapping = bool(flapping)
        f = aircraft.wing.flap_frequency_hz if flap_freq_hz is None else float(flap_freq_hz)
        self.flap_freq_hz = f if flapping else 0.0
        self.dyn = FlightDynamics(aircraft, aero=self.aero, gravity=self.gravity, flapping=self.flapping,
                                backend=backend)
        self.backend = self.dyn.backend          # the backend actually used ("numba" or "python")
        self._cm_alpha_scale = 1.0
        self._tail_effectiveness = 1.0
        self._trim_cache = None
        self.x = np.zeros(14)
        self.x[3] = 1.0
        self.k = 0
        self.t = 0.0
        self._cmd = (0.0, 0.0)
        self._last: "PlantOutput | None" = None

    # -- failures ----------------------------------------------------------
    def set_failures(self, cm_alpha_scale=None, tail_effectiveness=None):
        """Set the plant-side failure scales (None leaves a value unchanged)."""
        for name, val in (("cm_alpha_scale", cm_alpha_scale), ("tail_effectiveness", tail_effectiveness)):
            if val is None:
                continue
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise OrniError(f"{name}: must be a finite number, got {val!r}")
            if abs(val) > 10:
                raise OrniError(f"{name}: {val!r} out of range [-10, 10]")
        if cm_alpha_scale is not None:
            self._cm_alpha_scale = float(cm_alpha_scale)
        if tail_effectiveness is not None:
            self._tail_effectiveness = float(tail_effectiveness)

    @property
    def failures(self) -> dict:
        return {"cm_alpha_scale": self._cm_alpha_scale, "tail_effectiveness": self._tail_effectiveness}

    # -- trim --------------------------------------------------------------
    @property
    def trim(self):
        """The periodic trim (computed once per Plant, deterministic); a trim.TrimResult."""
        if self._trim_cache is None:
            key = (self.ac, self.dt, self.backend)
            if key not in _TRIM_CACHE:
                _TRIM_CACHE[key] = periodic_trim(self.ac, physics_dt_s=self.dt, backend=self.backend)
            self._trim_cache = _TRIM_CACHE[key]
        return self._trim_cache

    @property
    def trim_alpha_rad(self) -> float:
        """The trim's angle of attack (rad): the cycle mean of the periodic orbit (the quasi-steady
        trim's alpha without flapping); a Cm_alpha failure ``about_trim`` acts about it."""
        tr = self.trim
        return float(tr.cycle_means.get("alpha_mean_rad", tr.alpha_rad)) if tr.kind == "periodic" else tr.alpha_rad

    # -- reset / step ------------------------------------------------------
    def reset(self, state=None) -> PlantOutput:
        """Reset to ``state`` (PlantState, PlantOutput or mapping) or, if None, to the periodic trim."""
        if state is None:
            tr = self.trim
            state = tr.state
            if self.flapping and tr.kind == "periodic":
                self.flap_freq_hz = tr.cycle_means["flap_freq_hz"]
        if self.ac.tail.cm_alpha_error == "about_trim":
            self.dyn.set_cm_alpha_reference(self.trim_alpha_rad)
        if isinstance(state, dict):
            state = PlantState(**state)
        q = getattr(state, "quat_ned_frd", None)
        if q is None:
            q = quat_from_euler(*state.euler_rad)
        x = np.zeros(14)
        x[0:3] = state.pos_ned_ft
        n = math.sqrt(sum(c * c for c in q))
        x[3:7] = [c / n for c in q]
        x[7:10] = state.vel_body_fts
        x[10:13] = state.omega_body_radps
        x[13] = getattr(state, "flap_phase_rad", 0.0) if self.flapping else 0.0
        if not np.all(np.isfinite(x)):
            raise OrniError("reset: state contains a non-finite value")
        self.x = x
        self.t = float(getattr(state, "t_s", 0.0))
        self.k = 0
        self._cmd = (float(getattr(state, "tail_pitch_rad", 0.0)), float(getattr(state, "tail_roll_rad", 0.0)))
        self._last = self._output()
        return self._last

    def step(self, tail_pitch_rad: float, tail_roll_rad: float) -> PlantOutput:
        """Advance one control step with the tail command held; return the new output."""
        it = float(tail_pitch_rad)
        tr = float(tail_roll_rad)
        if not (math.isfinite(it) and math.isfinite(tr)):
            raise OrniError(f"step: tail command must be finite, got ({tail_pitch_rad!r}, {tail_roll_rad!r})")
        tp = self.ac.tail
        if not command_within_limits(it, tr, tp.pitch_min_rad, tp.pitch_max_rad, tp.roll_limit_rad):
            raise OrniError(f"step: tail command (i_t {it!r} rad, roll {tr!r} rad) outside the actuator limits "
                            f"[{tp.pitch_min_rad}, {tp.pitch_max_rad}] rad, |roll| <= {tp.roll_limit_rad} rad "
                            "(tail.actuator in the aircraft config)")
        self._cmd = (it, tr)
        params = self._params()
        x, d = self.dyn.step_eval(self.x, self.dt, self.substeps, params)
        self.x = x
        self.k += 1
        self.t = self.t + self.control_dt_s
        self._last = self._output(d)
        return self._last

    def _params(self):
        return (self._cmd[0], self._cmd[1], self._cm_alpha_scale, self._tail_effectiveness,
                TWO_PI * self.flap_freq_hz)

    @property
    def output(self) -> "PlantOutput | None":
        return self._last

    @property
    def state_vector(self) -> np.ndarray:
        return self.x.copy()

    def _output(self, d=None) -> PlantOutput:
        x = self.x
        params = self._params()
        if d is None:
            d = self.dyn.evaluate(x, params)
        xl = x.tolist()
        phase = xl[13]
        q = (xl[3], xl[4], xl[5], xl[6])
        return PlantOutput(
            step=self.k, t_s=self.t,
            pos_ned_ft=(xl[0], xl[1], xl[2]), quat_ned_frd=q, euler_rad=quat_to_euler(q),
            vel_body_fts=(xl[7], xl[8], xl[9]), omega_body_radps=(xl[10], xl[11], xl[12]),
            omega_dot_body_radps2=d["omega_dot"], vel_dot_body_fts2=d["vel_dot"],
            airspeed_fts=d["V"], alpha_rad=d["alpha"], beta_rad=d["beta"],
            flap_angle_rad=d["gamma"], flap_rate_radps=d["gd"],
            flap_phase_rad=phase % TWO_PI, flap_freq_hz=self.flap_freq_hz,
            force_port_lbf=d["F_port"], moment_port_lbf_ft=d["M_port"],
            force_stbd_lbf=d["F_stbd"], moment_stbd_lbf_ft=d["M_stbd"],
            force_tail_lbf=d["F_tail"], moment_tail_lbf_ft=d["M_tail"],
            tail_pitch_rad=self._cmd[0], tail_roll_rad=self._cmd[1],
            cm_alpha_scale=self._cm_alpha_scale, tail_effectiveness=self._tail_effectiveness)

    # -- convenience --------------------------------------------------------
    def run_open_loop(self, duration_s: float, tail_pitch_rad: float, tail_roll_rad: float = 0.0):
        """Hold a tail command for ``duration_s``; returns the list of outputs (including the current one)."""
        n = int(round(duration_s / self.control_dt_s))
        outs = [self._last if self._last is not None else self._output()]
        for _ in range(n):
            outs.append(self.step(tail_pitch_rad, tail_roll_rad))
        return outs


def open_loop_run(ac: Aircraft, seconds=30.0, it_offset_rad=0.0, png: "str | None" = None,
                  backend: "str | None" = None):
    """Hold the trim tail angle (plus an offset) from the periodic trim; returns a summary dict.

    Optionally saves a PNG plot (u, alpha, theta, q, altitude vs time).
    """
    p = Plant(ac, backend=backend)
    out = p.reset()
    it = p.trim.it_rad + it_offset_rad
    rows = [(out.t_s, out.vel_body_fts[0], out.alpha_rad, out.euler_rad[1], out.omega_body_radps[1], -out.pos_ned_ft[2],
             out.airspeed_fts)]
    for _ in range(int(round(seconds / p.control_dt_s))):
        out = p.step(it, 0.0)
        rows.append((out.t_s, out.vel_body_fts[0], out.alpha_rad, out.euler_rad[1], out.omega_body_radps[1],
                     -out.pos_ned_ft[2], out.airspeed_fts))
    a = np.array(rows)
    n_cyc = max(1, int(round(1.0 / (p.flap_freq_hz * p.control_dt_s))))
    first = a[:n_cyc]
    last = a[-n_cyc:]
    summary = {
        "seconds": seconds, "it_rad": it,
        "theta_first_cycle_mean_rad": float(first[:, 3].mean()), "theta_last_cycle_mean_rad": float(last[:, 3].mean()),
        "airspeed_first_cycle_mean_fts": float(first[:, 6].mean()), "airspeed_last_cycle_mean_fts": float(last[:, 6].mean()),
        "alpha_last_cycle_mean_rad": float(last[:, 2].mean()),
        "max_theta_departure_rad": float(np.max(np.abs(a[:, 3] - first[:, 3].mean()))),
        "max_airspeed_departure_fts": float(np.max(np.abs(a[:, 6] - first[:, 6].mean()))),
        "altitude_change_ft": float(a[-1, 5] - a[0, 5]),
        "final_euler_theta_rad": float(a[-1, 3]),
    }
    if png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(5, 1, figsize=(8, 10), sharex=True)
        for k, (col, lab) in enumerate([(1, "u (ft/s)"), (2, "alpha (rad)"), (3, "theta (rad)"), (4, "q (rad/s)"),
                                        (5, "altitude (ft)")]):
            ax[k].plot(a[:, 0], a[:, col], lw=0.8)
            ax[k].set_ylabel(lab)
            ax[k].grid(True, alpha=0.3)
        ax[-1].set_xlabel("time (s)")
        ax[0].set_title(f"Open loop, tail held at trim i_t = {it:.4f} rad ({p.trim.cycle_means['mode']} trim)")
        fig.tight_layout()
        fig.savefig(png, dpi=90)
        plt.close(fig)
    return summary, a
