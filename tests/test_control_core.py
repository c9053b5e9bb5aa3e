"""Unit tests of the pure controller core (no plant): reference model, PI/PD, ABC, lateral, inverse algebra."""
import math

import numpy as np
import pytest

from orni_control.core.adaptive_bias import AdaptiveBiasCorrector
from orni_control.core.lateral import LateralPI
from orni_control.core.mrac import MRAC, load_controller_config
from orni_control.core.pid import PDController, PIController, pi_gains
from orni_control.core.reference_model import ReferenceModel, omega_from_rise_time

DT = 0.005


# --- reference model ---------------------------------------------------------------------------
def test_reference_model_bandwidth_from_rise_time():
    # eq 78: w_m = 2.2 / t_r; t_r = 0.275 s -> 8 rad/s, tau = 1/8 s
    assert omega_from_rise_time(0.275) == pytest.approx(8.0, rel=1e-12)
    cfg = load_controller_config("pi")
    assert cfg.omega_m_radps == pytest.approx(8.0, rel=1e-12)
    assert ReferenceModel(cfg.omega_m_radps, DT).time_constant_s == pytest.approx(0.125, rel=1e-12)


def test_reference_model_step_response_time_constant():
    rm = ReferenceModel(8.0, DT)
    n = 400
    q = np.array([rm.update(1.0)[0] for _ in range(n + 1)])
    t = np.arange(n + 1) * DT
    # exact ZOH discretisation: samples equal the continuous response 1 - exp(-t/tau)
    assert np.max(np.abs(q - (1.0 - np.exp(-t / 0.125)))) < 1e-12
    # the 63.2 % crossing (interpolated) is at tau = 0.125 s
    target = 1.0 - math.exp(-1.0)
    i = int(np.argmax(q >= target))
    t63 = t[i - 1] + (target - q[i - 1]) / (q[i] - q[i - 1]) * DT
    assert t63 == pytest.approx(0.125, abs=2e-4)   # linear interpolation error < 0.2 ms
    # 10-90 % rise time = tau ln 9 = 0.2747 s ~ the thesis's 0.275 s
    t10 = t[np.argmax(q >= 0.1)]
    t90 = t[np.argmax(q >= 0.9)]
    assert t90 - t10 == pytest.approx(0.125 * math.log(9.0), abs=DT)


def test_reference_model_derivative_is_fed_forward_exactly():
    rm = ReferenceModel(8.0, DT)
    qm, qd = rm.update(0.1)
    assert qm == 0.0 and qd == pytest.approx(0.8, rel=1e-15)  # w_m (q_cmd - q_m) at the sample
    qm2, qd2 = rm.update(0.1)
    assert qd2 == pytest.approx(8.0 * (0.1 - qm2), rel=1e-15)


# --- PI / PD ---------------------------------------------------------------------------------------
def test_pi_gains_follow_from_zeta_and_wn_table15():
    kp, ki = pi_gains(0.9, 5.77)
    assert kp == pytest.approx(2 * 0.9 * 5.77, rel=1e-15)
    assert ki == pytest.approx(5.77 ** 2, rel=1e-15)
    # Table 15 prints Kp = 10.38, Ki = 33.25 (w_n = 5.766 rounded to 5.77): within 0.2 %
    assert kp == pytest.approx(10.38, rel=2e-3)
    assert ki == pytest.approx(33.25, rel=2e-3)
    cfg = load_controller_config("pi")
    assert (cfg.pi.kp_per_s, cfg.pi.ki_per_s2) == (kp, ki)
    assert cfg.adaptive_bias.learning_rate == 0.02


def test_pd_gains_table16():
    cfg = load_controller_config("pd")
    assert (cfg.pd.kp_per_s, cfg.pd.kd, cfg.adaptive_bias.learning_rate) == (10.0, 1.27, 0.02)


def _integrator_loop(ctrl, d_radps2, n, measured_accel=True):
    """Ideal inverse: the plant's pitch acceleration is v - d.  Returns the error history."""
    q, qdot, es = 0.0, 0.0, []
    for _ in range(n):
        e = 0.0 - q                      # q_m = 0, dq_m/dt = 0
        u = ctrl.update(e, 0.0, qdot)
        qdot = u - d_radps2
        q += qdot * DT
        es.append(e)
    return np.array(es)


def test_pi_closed_loop_has_designed_damping_and_frequency():
    # error dynamics e'' + Kp e' + Ki e = 0 -> zeta 0.9, w_n 5.77: fit from the free response
    kp, ki = pi_gains(0.9, 5.77)
    ctrl = PIController(kp, ki, DT)
    q, qdot = 0.1, 0.0  # initial error -0.1 rad/s
    es = []
    for _ in range(800):
        e = -q
        u = ctrl.update(e)
        q += u * DT
        es.append(e)
    es = np.array(es)
    t = np.arange(len(es)) * DT
    # analytic: e(t) for x'' + 2 zeta w x' + w^2 x = 0 with x(0) = -0.1, x'(0) = -Kp*(-0.1)*(-1)... compare by
    # integrating the same ODE with a fine continuous solver
    z, w = 0.9, 5.77
    wd = w * math.sqrt(1 - z * z)
    x0 = -0.1
    xd0 = -kp * x0  # e' = -q' = -u = -(Kp e) at t=0 (integral 0)
    A = x0
    B = (xd0 + z * w * x0) / wd
    e_ref = np.exp(-z * w * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))
    assert np.max(np.abs(es - e_ref)) < 0.003  # 3 % of the initial error: Euler discretisation at 5 ms
    # a constant modelling error is removed by the integral (type-1 loop)
    ctrl2 = PIController(kp, ki, DT)
    es2 = _integrator_loop(ctrl2, 0.5, 1200)
    assert abs(es2[-1]) < 1e-4
    assert ctrl2.integral_rad * ki == pytest.approx(0.5, rel=1e-3)


def test_pd_closed_loop_is_first_order_kp_over_1_plus_kd():
    for src, cutoff in (("measured_accel", 0.0), ("measured_accel", 10.0), ("difference", 10.0), ("implicit", 0.0)):
        ctrl = PDController(10.0, 1.27, DT, src, cutoff)
        q, qdot, es = 0.1, 0.0, []
        for _ in range(300):
            e = -q
            u = ctrl.update(e, 0.0, qdot)
            qdot = u
            q += qdot * DT
            es.append(e)
        es = np.array(es)
        t = np.arange(len(es)) * DT
        lam = 10.0 / 2.27   # 4.405 rad/s
        ref = -0.1 * np.exp(-lam * t)
        if src == "measured_accel" and cutoff == 0.0:
            # raw derivative, Kd > 1 with the one-step measurement delay: eigenvalue -Kd -> diverges
            assert np.max(np.abs(es)) > 1.0
            continue
        assert np.max(np.abs(es - ref)) < 0.01, src   # 10 % of the initial error


# --- Adaptive Bias Corrector -----------------------------------------------------------------------
def test_abc_updates_per_step_or_as_a_continuous_integral():
    abc = AdaptiveBiasCorrector(0.02, DT)                  # the default: u_ad += eta e_m every step
    for _ in range(10):
        abc.adapt(1.0)
    assert abc.output_radps2 == pytest.approx(0.2, rel=1e-12)
    abc = AdaptiveBiasCorrector(0.02, DT, update="continuous")
    for _ in range(200):   # 1 s of e_m = 1 rad/s^2
        abc.adapt(1.0)
    assert abc.output_radps2 == pytest.approx(0.02, rel=1e-12)   # eta * 1 s, not 200 * eta


def test_abc_removes_constant_modelling_error_closed_loop():
    """Ideal inverse with an inversion error d: the plant gives v - d.  Inverse only (no PI/PD):
    the ABC with e_m = (dq_m/dt + u_pid) - dq/dt converges to d and the acceleration error vanishes."""
    d = 0.5
    for eta, n in ((0.02, 200 * 300), (2.0, 200 * 5)):
        abc = AdaptiveBiasCorrector(eta, DT, update="continuous")
        qdot = 0.0
        u_prev = 0.0
        for _ in range(n):
            # the inverse was asked for v = 0 (desired) + u_ad; e_m = (v - u_ad) - achieved
            v_prev = 0.0 + u_prev
            e_m = (v_prev - u_prev) - qdot
            u = abc.adapt(e_m)
            qdot = u - d          # plant response to v = u_ad
            u_prev = u
        # u_ad -> d: residual exp(-eta t): 300 s at eta 0.02 -> e^-6 = 0.25 %, 5 s at eta 2 -> e^-10
        assert abc.output_radps2 == pytest.approx(d, rel=3e-3), eta
        assert abs(qdot) < 2e-3


def test_abc_extras_off_by_default_and_each_works():
    cfg = load_controller_config("pi")
    assert (cfg.adaptive_bias.dead_zone_radps2, cfg.adaptive_bias.sigma_per_s, cfg.adaptive_bias.projection_limit_radps2, cfg.adaptive_bias.anti_windup) == (0.0, 0.0, 0.0, False)
    # dead-zone: |e_m| below d adapts nothing, above it only the excess
    a = AdaptiveBiasCorrector(1.0, 0.1, dead_zone_radps2=0.5, update="continuous")
    a.adapt(0.4)
    assert a.output_radps2 == 0.0
    a.adapt(1.5)
    assert a.output_radps2 == pytest.approx(0.1, rel=1e-12)
    # sigma-modification: steady state eta e / sigma
    s = AdaptiveBiasCorrector(1.0, 0.01, sigma_per_s=2.0, update="continuous")
    for _ in range(2000):
        s.adapt(1.0)
    assert s.output_radps2 == pytest.approx(0.5, rel=1e-6)
    # projection
    p = AdaptiveBiasCorrector(1.0, 0.1, limit_radps2=0.25, update="continuous")
    for _ in range(10):
        p.adapt(1.0)
    assert p.output_radps2 == 0.25 and p.limited
    # anti-windup: frozen while pushing into the saturation, free the other way
    w = AdaptiveBiasCorrector(1.0, 0.1, anti_windup=True, update="continuous")
    w.adapt(1.0, saturation_sign=+1)
    assert w.output_radps2 == 0.0 and w.limited
    w.adapt(-1.0, saturation_sign=+1)
    assert w.output_radps2 == pytest.approx(-0.1)
    # disabled: output 0 whatever the error
    off = AdaptiveBiasCorrector(0.02, DT, enabled=False)
    off.adapt(100.0)
    assert off.output_radps2 == 0.0


# --- lateral PI ------------------------------------------------------------------------------------
def test_lateral_pi_law_and_limits():
    lat = LateralPI(kp=2.0, ki_per_s=1.0, dt_s=0.1, roll_limit_rad=0.3)
    u = lat.update(0.05)           # err = -0.05
    assert u == pytest.approx(2.0 * -0.05 + 1.0 * (-0.05 * 0.1))
    for _ in range(100):
        u = lat.update(0.5)
    assert u == -0.3 and lat.saturated
    integ = lat.integral_rad_s
    lat.update(0.5)
    assert lat.integral_rad_s == integ  # clamped anti-windup


def test_metrics_on_synthetic_series():
    from orni.metrics import compute_metrics, infer_command_window
    from orni_control.core.pilot import Doublet

    t = np.arange(0, 30.0 + 1e-9, DT)
    d = Doublet()
    qc = np.array([d.command(x) for x in t])
    ripple = 0.01 * np.sin(2 * np.pi * 3.24 * t)
    s = {"t_s": t, "q_cmd_radps": qc, "q_model_radps": qc, "q_radps": qc + ripple + 0.002,
         "alpha_rad": 0.05 * np.sin(t), "airspeed_fts": 15.0 - 0.5 * ((t > 20) & (t < 24)),
         "tail_pitch_cmd_rad": 0.1 * t / 30, "adaptive_bias_radps2": -0.01 * t}
    assert infer_command_window(s) == pytest.approx((20.0, 23.0), abs=DT)
    m = compute_metrics(s, doublet_window_s=None)
    # RMS of 0.002 + 0.01 sin over the window = sqrt(0.002^2 + 0.01^2/2)
    assert m["rms_tracking_error_radps"] == pytest.approx(math.sqrt(0.002 ** 2 + 0.01 ** 2 / 2), rel=0.02)
    assert m["rms_tracking_error_cycleavg_radps"] == pytest.approx(0.002, abs=6e-4)  # ripple averaged out
    assert m["max_abs_alpha_rad"] == pytest.approx(0.05, rel=1e-3)
    assert m["airspeed_drop_fts"] == pytest.approx(0.5, abs=1e-9)
    assert m["tail_pitch_range_rad"] == pytest.approx(0.1, rel=1e-9)
    assert m["tail_pitch_rate_max_abs_radps"] == pytest.approx(0.1 / 30, rel=1e-6)
    assert m["adaptive_bias_min_radps2"] == pytest.approx(-0.3) and m["diverged"] is False
    s["q_radps"][5000:] = np.nan
    m = compute_metrics(s, doublet_window_s=(20.0, 23.0))
    assert m["diverged"] is True and m["divergence_time_s"] == pytest.approx(t[4999])
