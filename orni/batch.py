"""Closed loop without ROS: plant + MRAC + pilot, stepped in lockstep in one process.

    from orni.batch import run_scenario
    res = run_scenario("default")            # name, path or orni.scenario.Scenario
    res.series["q_radps"], res.metrics["rms_tracking_error_radps"]
    res.save("out.npz")                       # every plotted signal + scenario + metrics

Determinism (batch == SIL, docs/architecture.md): every PlantOutput goes through
``orni_sim.frames.plant_output_to_ros()`` (what the plant node publishes) and back through
``orni_sim.frames.ros_to_model()`` + ``controller_input_from_model()`` (what the mrac node
reconstructs), and the command is passed as float64 -- so the controller sees exactly the
numbers it would see over ROS, and a lockstep SIL run gives a bit-identical trajectory.

Per control step k (t_k = k dt):
  1. failures whose onset t_s <= t_k are applied (they act from the next physics step);
  2. the controller reads the state at t_k and the pilot's q_cmd(t_k);
  3. the plant advances one control step with that command held.
Samples are recorded at t_0 .. t_N (N = duration / dt); the last sample's controller
values are computed but not applied.

Divergence: the run stops (remaining samples NaN, ``diverged`` True, ``divergence_time_s``
set) when the state is non-finite or leaves the envelope in :data:`DIVERGENCE_LIMITS`.

Series keys (plain numpy float64 arrays, thesis units, body FRD; see :data:`SERIES_UNITS`)
are the format orni.metrics and orni.report consume; the MCAP reader produces the same dict.
"""
from __future__ import annotations

import io
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orni_sim.errors import ConfigError, OrniError
from orni_sim.scenario import DIVERGENCE_LIMITS, initial_state  # noqa: F401 (re-exported)
from orni_sim.scenario import diverged_reason as _diverged

#: every recorded series and its unit (name suffix carries the unit too)
SERIES_UNITS = {
    "t_s": "s",
    "u_fts": "ft/s", "v_fts": "ft/s", "w_fts": "ft/s", "airspeed_fts": "ft/s",
    "alpha_rad": "rad", "beta_rad": "rad",
    "phi_rad": "rad", "theta_rad": "rad", "psi_rad": "rad",
    "p_radps": "rad/s", "q_radps": "rad/s", "r_radps": "rad/s",
    "qdot_radps2": "rad/s^2",
    "x_ned_ft": "ft", "y_ned_ft": "ft", "z_ned_ft": "ft",
    "flap_angle_rad": "rad",
    "wing_moment_lbf_ft": "lbf ft", "tail_moment_lbf_ft": "lbf ft",
    "tail_pitch_rad": "rad", "tail_roll_rad": "rad",            # applied during the step ending at t
    "q_cmd_radps": "rad/s", "q_model_radps": "rad/s", "qdot_model_radps2": "rad/s^2",
    "tracking_error_radps": "rad/s", "pid_output_radps2": "rad/s^2",
    "adaptive_bias_radps2": "rad/s^2", "pseudo_control_radps2": "rad/s^2",
    "modelling_error_radps2": "rad/s^2", "control_effectiveness_lbf_ft_per_rad": "lbf ft/rad",
    "tail_pitch_cmd_rad": "rad", "tail_roll_cmd_rad": "rad", "sideslip_error_rad": "rad",
    "tail_pitch_saturated": "bool", "tail_pitch_rate_limited": "bool", "tail_roll_saturated": "bool",
    "inverse_guard_active": "bool", "adaptive_bias_limited": "bool",
    "cm_alpha_scale": "1", "tail_effectiveness": "1",
}


@dataclass
class RunResult:
    scenario: dict
    series: dict
    metrics: dict
    diverged: bool
    divergence_time_s: "float | None"
    divergence_reason: str
    wall_time_s: float
    sim_time_s: float
    control_dt_s: float
    meta: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        """Simulated time actually run (up to a divergence) / wall time."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf

    def header(self) -> dict:
        return {"scenario": self.scenario, "metrics": self.metrics, "diverged": self.diverged,
                "divergence_time_s": self.divergence_time_s, "divergence_reason": self.divergence_reason,
                "wall_time_s": self.wall_time_s, "sim_time_s": self.sim_time_s,
                "control_dt_s": self.control_dt_s, "meta": self.meta, "units": SERIES_UNITS}

    def save(self, path: "str | Path") -> Path:
        """Write ``.npz`` (arrays + a JSON header under key ``header_json``) or ``.csv``."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        if p.suffix == ".csv":
            keys = list(self.series)
            arr = np.column_stack([np.asarray(self.series[k], dtype=float) for k in keys])
            with p.open("w", encoding="utf-8") as fh:
                fh.write("# " + json.dumps({k: v for k, v in self.header().items() if k != "units"}) + "\n")
                fh.write(",".join(keys) + "\n")
                np.savetxt(fh, arr, delimiter=",", fmt="%.17g")
        else:
            if p.suffix != ".npz":
                raise ConfigError(f"-o {p}: result file must end in .npz or .csv")
            buf = io.BytesIO()
            np.savez_compressed(buf, header_json=np.array(json.dumps(self.header())), **self.series)
            p.write_bytes(buf.getvalue())
        return p


def load_result(path: "str | Path") -> tuple[dict, dict]:
    """(header, series) from a ``.npz`` written by :meth:`RunResult.save`."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: file not found")
    try:
        with np.load(p, allow_pickle=False) as z:
            header = json.loads(str(z["header_json"]))
            series = {k: z[k] for k in z.files if k != "header_json"}
    except Exception as exc:  # noqa: BLE001
        raise ConfigError(f"{p}: not an orni result file: {type(exc).__name__}") from None
    return header, series


def _resolve(scenario):
    from orni.scenario import Scenario, load_scenario

    if isinstance(scenario, Scenario):
        return scenario
    return load_scenario(scenario)


_CACHE: dict = {}


def cached_plant(aircraft=None, physics_dt_s=None, substeps=None):
    """A Plant for the default aircraft, reused across runs in this process (its periodic trim is
    computed once; a forked campaign worker inherits the parent's).  Failures are reset to nominal."""
    from orni_sim.model.aircraft import load_aircraft
    from orni_sim.model.plant import Plant

    if aircraft is None:
        if "aircraft" not in _CACHE:
            _CACHE["aircraft"] = load_aircraft()
        ac = _CACHE["aircraft"]
        key = ("plant", physics_dt_s, substeps)
        if key not in _CACHE:
            _CACHE[key] = Plant(ac, physics_dt_s=physics_dt_s, substeps=substeps)
        plant = _CACHE[key]
    else:
        ac = aircraft
        plant = Plant(ac, physics_dt_s=physics_dt_s, substeps=substeps)
    plant.set_failures(cm_alpha_scale=1.0, tail_effectiveness=1.0)
    return ac, plant


def build(sc, aircraft=None):
    """(aircraft, plant, controller, pilot) for a scenario."""
    from orni_control.core.mrac import MRAC, load_controller_config

    ac, plant = cached_plant(aircraft, sc.physics_dt_s, sc.substeps)
    cfg = load_controller_config(sc.controller_config or sc.mode, sc.controller_overrides,
                                 adaptation=sc.adaptation, feedback=sc.feedback)
    if cfg.mode != sc.mode:
        raise ConfigError(f"{sc.source}: 'controller.mode': {sc.mode!r} but the controller config "
                          f"{cfg.source} is mode {cfg.mode!r}")
    ctrl = MRAC(cfg, ac, plant.control_dt_s)
    from orni_control.core.pilot import make_pilot

    return ac, plant, ctrl, make_pilot(sc.pilot, sc.source)


def run_scenario(scenario, aircraft=None, *, plant=None) -> RunResult:
    """Run one scenario closed loop; never raises on divergence (reports it instead)."""
    from orni_sim import frames

    from orni_control.core.mrac import controller_input_from_model
    from orni.metrics import compute_metrics

    sc = _resolve(scenario)
    ac, plant_new, ctrl, pilot = build(sc, aircraft)
    plant = plant if plant is not None else plant_new
    t_wall0 = time.perf_counter()
    out = plant.reset(initial_state(plant, sc))
    dt = plant.control_dt_s
    n = int(round(sc.duration_s / dt))
    N = n + 1
    rows = np.full((N, len(SERIES_UNITS)), np.nan)
    pending = list(sc.failures)
    lim = DIVERGENCE_LIMITS
    diverged, t_div, reason = False, None, ""
    f64 = np.float64
    for k in range(N):
        # 1. failures due at t_k
        while pending and pending[0].t_s <= out.t_s + 1e-9:
            f = pending.pop(0)
            plant.set_failures(cm_alpha_scale=f.cm_alpha_scale, tail_effectiveness=f.tail_effectiveness)
        # 2. the controller sees what the SIL mrac node would see
        inp = controller_input_from_model(frames.controller_view(out))
        q_cmd = float(pilot.command(out.t_s))
        cmd = ctrl.update(inp, q_cmd)
        st = cmd.status
        it_cmd = float(f64(cmd.tail_pitch_rad))
        roll_cmd = float(f64(cmd.tail_roll_rad))
        rows[k] = _row(out, st, plant.failures)
        # divergence check on the state at t_k
        why = _diverged(out, lim)
        if why:
            diverged, t_div, reason = True, float(out.t_s), why
            break
        if k == N - 1:
            break
        # 3. advance
        try:
            out = plant.step(it_cmd, roll_cmd)
        except (OrniError, FloatingPointError, ValueError, np.linalg.LinAlgError) as exc:
            diverged, t_div, reason = True, float(out.t_s + dt), f"plant: {exc}"
            break
    S = {key: rows[:, j].copy() for j, key in enumerate(SERIES_UNITS)}
    wall = time.perf_counter() - t_wall0
    win = pilot.window_s()
    metrics = compute_metrics(S, doublet_window_s=win, diverged=diverged, divergence_time_s=t_div)
    return RunResult(scenario=sc.to_dict(), series=S, metrics=metrics, diverged=diverged,
                     divergence_time_s=t_div, divergence_reason=reason, wall_time_s=wall,
                     sim_time_s=float(out.t_s - rows[0, 0]), control_dt_s=dt,
                     meta={"controller": ctrl.config.as_dict(), "pilot_window_s": list(win)})


def _row(out, st, failures) -> tuple:
    """One sample of every series, in SERIES_UNITS order (thesis units, FRD)."""
    u, v, w = out.vel_body_fts
    ph, th, ps = out.euler_rad
    p, q, r = out.omega_body_radps
    x, y, z = out.pos_ned_ft
    return (out.t_s, u, v, w, out.airspeed_fts, out.alpha_rad, out.beta_rad, ph, th, ps, p, q, r,
            out.omega_dot_body_radps2[1], x, y, z, out.flap_angle_rad,
            out.moment_port_lbf_ft[1] + out.moment_stbd_lbf_ft[1], out.moment_tail_lbf_ft[1],
            out.tail_pitch_rad, out.tail_roll_rad,
            st.q_cmd_radps, st.q_model_radps, st.qdot_model_radps2, st.tracking_error_radps, st.u_pid_radps2,
            st.u_ad_radps2, st.v_radps2, st.modelling_error_radps2, st.control_effectiveness_lbf_ft_per_rad,
            st.tail_pitch_cmd_rad, st.tail_roll_cmd_rad, st.sideslip_error_rad,
            st.tail_pitch_saturated, st.tail_pitch_rate_limited, st.tail_roll_saturated,
            st.inverse_guard_active, st.adaptive_bias_limited,
            failures["cm_alpha_scale"], failures["tail_effectiveness"])


_ROW_KEYS = ("t_s", "u_fts", "v_fts", "w_fts", "airspeed_fts", "alpha_rad", "beta_rad", "phi_rad", "theta_rad",
             "psi_rad", "p_radps", "q_radps", "r_radps", "qdot_radps2", "x_ned_ft", "y_ned_ft", "z_ned_ft",
             "flap_angle_rad", "wing_moment_lbf_ft", "tail_moment_lbf_ft", "tail_pitch_rad", "tail_roll_rad",
             "q_cmd_radps", "q_model_radps", "qdot_model_radps2", "tracking_error_radps", "pid_output_radps2",
             "adaptive_bias_radps2", "pseudo_control_radps2", "modelling_error_radps2",
             "control_effectiveness_lbf_ft_per_rad", "tail_pitch_cmd_rad", "tail_roll_cmd_rad", "sideslip_error_rad",
             "tail_pitch_saturated", "tail_pitch_rate_limited", "tail_roll_saturated", "inverse_guard_active",
             "adaptive_bias_limited", "cm_alpha_scale", "tail_effectiveness")
assert _ROW_KEYS == tuple(SERIES_UNITS), "batch._row order must follow SERIES_UNITS"
