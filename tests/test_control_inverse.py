"""The dynamic inverse on the real plant (nominal tail): it achieves the commanded pitch acceleration."""
import dataclasses
import math

import numpy as np
import pytest

from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.plant import Plant, PlantState

from orni_control.core.dynamic_inverse import DynamicInverse, InverseConfig
from orni_control.core.controller import controller_input_from_model

from oracles.multibody import MultiBody

AC = load_aircraft()


@pytest.fixture(scope="module")
def cycle_states():
    """Plant outputs over one flapping cycle at trim, holding the trim tail angle."""
    plant = Plant(AC)
    out = plant.reset()
    outs = [out]
    n = int(round(1.0 / (3.24 * plant.control_dt_s)))
    for _ in range(n):
        outs.append(plant.step(out.tail_pitch_rad, 0.0))
    return plant, outs


def _state_of(out, it):
    return PlantState(pos_ned_ft=out.pos_ned_ft, quat_ned_frd=out.quat_ned_frd, vel_body_fts=out.vel_body_fts,
                      omega_body_radps=out.omega_body_radps, flap_phase_rad=out.flap_phase_rad, t_s=out.t_s,
                      tail_pitch_rad=it, tail_roll_rad=0.0)


def test_inverse_is_exact_at_the_instant(cycle_states):
    """Evaluated at the sample itself (no mid-step prediction), the inverse of the nominal model must give a
    tail angle for which the plant's own pitch acceleration at that state equals v: the inverse uses the same
    tail model, the live wing moments and inertia terms equal to the multibody ones (checked below), so the
    only residual is floating-point rounding -> 1e-9 rad/s^2."""
    plant, outs = cycle_states
    inv = DynamicInverse(AC, InverseConfig(tail_pitch_min_rad=-3.0, tail_pitch_max_rad=3.0, tail_pitch_rate_max_radps=0.0,
                                           predict_half_step=False), 0.005)
    probe = Plant(AC)
    worst = 0.0
    for out in outs[::4]:
        inp = controller_input_from_model(out)
        for v in (-2.0, 0.0, 1.5):
            sol = inv.solve(inp, v, out.tail_pitch_rad)
            assert not sol.saturated and not sol.guard_active
            got = probe.reset(_state_of(out, sol.tail_pitch_rad)).omega_dot_body_radps2[1]
            worst = max(worst, abs(got - v))
    assert worst < 1e-9


@pytest.mark.parametrize("app", ["hinge", "strips"])
def test_inverse_step_average_acceleration(app):
    """Over a 5 ms control step with the tail held, the mean pitch acceleration (q[k+1]-q[k])/dt must match v.
    The flapping makes the wing moment swing at 3.24 Hz (several rad/s^2 on the pitch axis); the mid-step
    (Adams-Bashforth-2) prediction makes the residual second order in dt where the moment is smooth.
    hinge loads (the default): measured max 0.015 (0.17 without the prediction) -> tolerance 0.05, and at most half.
    strip loads: the thrust acting on the raised wing switches with the sections' stall, so the
    moment has corners that no extrapolation follows: measured mean 0.084, max 0.47 (0.24 / 0.88 without)
    -> mean below 0.1 and at most half of the unpredicted mean."""
    # wide actuator limits: the probe plant applies whatever the unlimited inverse asks (strip loads need
    # i_t beyond -0.8 rad at some instants)
    ac = AC.replace(**{"wing.load_application": app, "tail.pitch_min_rad": -3.0, "tail.pitch_max_rad": 3.0})
    plant = Plant(ac)
    out = plant.reset()
    outs = [out]
    for _ in range(int(round(1.0 / (3.24 * plant.control_dt_s)))):
        outs.append(plant.step(out.tail_pitch_rad, 0.0))
    errs = {}
    for pred in (True, False):
        inv = DynamicInverse(ac, InverseConfig(tail_pitch_min_rad=-3.0, tail_pitch_max_rad=3.0, tail_pitch_rate_max_radps=0.0,
                                               predict_half_step=pred), 0.005)
        probe = Plant(ac)
        e = []
        for k in range(1, len(outs) - 1):
            inv._prev = None
            inv.solve(controller_input_from_model(outs[k - 1]), 0.0, 0.0)   # prime the previous sample
            inp = controller_input_from_model(outs[k])
            for v in (-1.0, 1.0):
                sol = inv.solve(inp, v, outs[k].tail_pitch_rad)
                inv._prev = (outs[k - 1].airspeed_fts, outs[k - 1].alpha_rad, outs[k - 1].beta_rad,
                             outs[k - 1].moment_port_lbf_ft[1] + outs[k - 1].moment_stbd_lbf_ft[1],
                             outs[k - 1].flap_angle_rad, outs[k - 1].flap_rate_radps)
                q0 = probe.reset(_state_of(outs[k], sol.tail_pitch_rad)).omega_body_radps[1]
                q1 = probe.step(sol.tail_pitch_rad, 0.0).omega_body_radps[1]
                e.append((q1 - q0) / probe.control_dt_s - v)
        errs[pred] = np.array(e)
    w, wo = np.abs(errs[True]), np.abs(errs[False])
    print(f"{app}: |mean accel - v| max {w.max():.4f} / mean {w.mean():.4f} with prediction, "
          f"{wo.max():.4f} / {wo.mean():.4f} without (rad/s^2)")
    if app == "hinge":
        assert w.max() < 0.05 and w.max() < 0.5 * wo.max()
    else:
        assert w.mean() < 0.1 and w.mean() < 0.5 * wo.mean() and w.max() < 0.6


def test_rigid_inertia_terms_equal_multibody():
    inv = DynamicInverse(AC, InverseConfig(), 0.005)
    mb = MultiBody(AC)
    om = 2 * math.pi * 3.24
    for g, gd, w in [(0.3, 5.0, (0.01, 0.1, 0.02)), (0.6, -12.0, (0.1, -0.2, 0.05)), (-0.61, 0.0, (0.0, 0.3, 0.0))]:
        a = inv.pitch_inertia_terms(g, gd, *w)
        b = mb.pitch_inertia_terms(w, (15.6, 0.1, 0.5), g, gd, -om * om * g)
        assert a[0] == pytest.approx(b[0], rel=1e-12, abs=1e-15)
        assert a[1] == pytest.approx(b[1], rel=1e-9, abs=1e-14)


def test_multibody_inertia_model_is_the_kernel_and_equals_the_oracle():
    """``inertia_model: multibody`` evaluates the flight model's kernel (FastDynamics.pitch_inertia_terms);
    it equals the 6x6 oracle (rho = 0 and rho != 0), and for rho = 0 the rigid closed form to 1e-16."""
    ac_rho = AC.replace(**{"mass.wing_cg_port_ft": (0.05, -0.6, 0.03), "mass.wing_cg_stbd_ft": (-0.02, 0.5, -0.04)})
    om = 2 * math.pi * 3.24
    for ac in (AC, ac_rho):
        inv = DynamicInverse(ac, InverseConfig(inertia_model="multibody"), 0.005)
        assert inv._use_multibody and inv._mb is not None
        mb = MultiBody(ac)
        rigid = DynamicInverse(ac, InverseConfig(inertia_model="rigid"), 0.005)
        for g, gd, w in [(0.3, 5.0, (0.01, 0.1, 0.02)), (0.6, -12.0, (0.1, -0.2, 0.05)), (-0.61, 0.0, (0.0, 0.3, 0.0))]:
            a = inv._mb.pitch_inertia_terms(w, (15.6, 0.1, 0.5), g, gd, -om * om * g)
            b = mb.pitch_inertia_terms(w, (15.6, 0.1, 0.5), g, gd, -om * om * g)
            assert a[0] == pytest.approx(b[0], rel=1e-13) and a[1] == pytest.approx(b[1], rel=1e-11, abs=1e-15)
            if ac is AC:
                r = rigid.pitch_inertia_terms(g, gd, *w)
                assert abs(a[0] - r[0]) <= 1e-16 * 2 and abs(a[1] - r[1]) <= 1e-16, (a, r)
    # and the solve uses it: with rho != 0 the multibody inverse differs from the rigid one
    p = Plant(ac_rho)
    inp = controller_input_from_model(p.reset())
    s_mb = DynamicInverse(ac_rho, InverseConfig(inertia_model="multibody"), 0.005).solve(inp, 0.5, 0.1)
    s_r = DynamicInverse(ac_rho, InverseConfig(inertia_model="rigid"), 0.005).solve(inp, 0.5, 0.1)
    assert s_mb.inertia_slug_ft2 != s_r.inertia_slug_ft2


def test_guard_and_limits(cycle_states):
    _, outs = cycle_states
    out = outs[0]
    # at V = 3.3182 / 0.3053 = 10.87 ft/s dM/di_t vanishes: the guard divides by the floor
    V0 = 3.3182 / 0.3053
    s = V0 / out.airspeed_fts
    slow = dataclasses.replace(out, vel_body_fts=tuple(x * s for x in out.vel_body_fts), airspeed_fts=V0)
    cfg = InverseConfig(tail_pitch_min_rad=-1.0, tail_pitch_max_rad=1.2, tail_pitch_rate_max_radps=10.0,
                        effectiveness_floor_lbf_ft_per_rad=0.05, predict_half_step=False)
    inv = DynamicInverse(AC, cfg, 0.005)
    sol = inv.solve(controller_input_from_model(slow), 0.0, 0.0)
    assert abs(sol.effectiveness_lbf_ft_per_rad) < 1e-6 and sol.guard_active
    assert math.isfinite(sol.tail_pitch_rad)
    # rate limit: at most 10 rad/s * 5 ms = 0.05 rad from the previous command
    sol = inv.solve(controller_input_from_model(out), 50.0, 0.0)
    assert sol.rate_limited
    assert abs(sol.tail_pitch_rad) == pytest.approx(0.05, rel=1e-12)
    # angle limit
    inv2 = DynamicInverse(AC, dataclasses.replace(cfg, tail_pitch_rate_max_radps=0.0), 0.005)
    sol = inv2.solve(controller_input_from_model(out), -50.0, 0.0)
    assert sol.saturated and sol.tail_pitch_rad in (-1.0, 1.2)
    assert sol.saturation_direction == (1 if sol.tail_pitch_rad == 1.2 else -1)
