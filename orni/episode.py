"""The closed loop in one process: a RunSpec's plant, controller and pilot, stepped together.

    from orni.episode import Episode, run_scenario
    res = run_scenario("default")                     # orni.results.RunResult
    res = Episode(resolve_run("default", aircraft_overrides={"sim.trim_mode": "frequency"})).run()

Think of Drake's ``Simulator`` over its systems: the three sides are built from the spec exactly as
the plant, mrac and pilot nodes build them (``PlantSpec.episode``, ``ControllerSpec.build``,
``PilotSpec.build``), and each control step k (t_k = k dt) is

  1. ``PlantEpisode.begin_step``: the failures due at t_k are applied (they act from the next
     physics step);
  2. the controller reads state k as the mrac node reconstructs it from the State message
     (``orni_sim.ros.frames.controller_view``: the same floating-point operations as the ROS round trip)
     and the pilot's q_cmd(t_k);
  3. the sample is recorded (``SERIES_UNITS``);
  4. ``PlantEpisode.advance`` flies one control step with the command through the same gate rules
     as the plant node (the controller answers every step here, so the failsafe never triggers).

Samples t_0 .. t_N (N = duration / dt); the last sample's controller values are computed but not
applied.  A divergence (``orni_sim.scenario.DIVERGENCE_LIMITS``) records the departed state and
stops; the rest of the series stays NaN.  Determinism: no randomness, fixed operation order; a
lockstep SIL run gives the same numbers bit for bit (tests/test_sil_equivalence.py).
"""
from __future__ import annotations

import time

import numpy as np

from orni_sim.ros import frames
from orni_sim.episode import StepResult

from orni_control.core.mrac import controller_input_from_model

from orni.metrics import compute_metrics
from orni.results import SERIES_UNITS, RunResult
from orni.runspec import RunSpec, resolve_run


class Episode:
    def __init__(self, spec: RunSpec, aircraft=None):
        self.spec = spec
        if spec.plant.aircraft_overrides != spec.controller.aircraft_overrides or \
                spec.plant.aircraft_source != spec.controller.aircraft_source:
            raise ValueError("run spec: the plant and the controller name different aircraft")
        self.aircraft = aircraft or spec.plant.aircraft()
        self.plant_side = spec.plant.episode(spec.plant.build_plant(self.aircraft))
        self.plant = self.plant_side.plant
        self.controller = spec.controller.build(self.aircraft)
        self.pilot = spec.pilot.build()

    def run(self) -> RunResult:
        ps, ctrl, pilot, plant = self.plant_side, self.controller, self.pilot, self.plant
        t0 = time.perf_counter()
        n = ps.n_steps
        rows = np.full((n + 1, len(SERIES_UNITS)), np.nan)
        res = StepResult.CONTINUE
        out = ps.out
        for k in range(n + 1):
            out = ps.begin_step()
            inp = controller_input_from_model(frames.controller_view(out))
            cmd = ctrl.update(inp, float(pilot.command(out.t_s)))
            rows[k] = _row(out, cmd.status, plant.failures)
            if res is StepResult.FINAL:
                break
            res = ps.advance(float(cmd.tail_pitch_rad), float(cmd.tail_roll_rad))
            if res is StepResult.ENDED:
                break
        S = {key: rows[:, j].copy() for j, key in enumerate(SERIES_UNITS)}
        wall = time.perf_counter() - t0
        end = ps.end
        win = pilot.window_s()
        metrics = compute_metrics(S, doublet_window_s=win, diverged=end.diverged,
                                  divergence_time_s=end.divergence_time_s)
        return RunResult(scenario=dict(self.spec.scenario), series=S, metrics=metrics, diverged=end.diverged,
                         divergence_time_s=end.divergence_time_s, divergence_reason=end.divergence_reason,
                         wall_time_s=wall, sim_time_s=float(out.t_s - rows[0, 0]), control_dt_s=ps.dt,
                         meta={"controller": ctrl.config.as_dict(), "pilot_window_s": list(win)})


def run_scenario(scenario, **overrides) -> RunResult:
    """Resolve a scenario (name, path or Scenario; ``overrides``: see ``resolve_run``) and run it."""
    return Episode(resolve_run(scenario, **overrides)).run()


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
assert _ROW_KEYS == tuple(SERIES_UNITS), "episode._row order must follow SERIES_UNITS"
