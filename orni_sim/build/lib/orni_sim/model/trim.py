"""Trim of the flapping aircraft (thesis units, FRD/NED).

Two levels (docs/model.md "Trim"):

1. ``quasi_steady_trim(ac)``: the body is frozen at (V, alpha = theta, q = 0) while the wings flap;
   find airspeed V (ft/s), alpha (rad) and tail angle i_t (rad) such that the CYCLE-AVERAGED body-axis
   X, Z force and pitching moment vanish (level flight, theta = alpha).
2. ``periodic_trim(ac)``: the true limit cycle of the full multibody dynamics.  Shooting over one
   flapping period T = 1/f: unknowns (u0, w0, q0, theta0, i_t) at flap phase 0, residual
   (u(T)-u0, w(T)-w0, q(T)-q0, theta(T)-theta0, altitude(T)-altitude0).  Newton with a forward-difference
   Jacobian, started from level 1.  Deterministic (fixed iteration count limits, fixed steps).

``periodic_trim`` is cached per (aircraft, step) by :class:`orni_sim.model.plant.Plant`.  The loads and the
integration are the kernels of :mod:`orni_sim.model.kernels` (through ``FlightDynamics`` / ``WingMST``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from orni_sim.base.errors import OrniError
from orni_sim.model.aircraft import Aircraft
from orni_sim.model.dynamics import FlightDynamics
from orni_sim.model.kinematics import quat_from_euler
from orni_sim.model.state import PlantState


@dataclass(frozen=True)
class TrimResult:
    it_rad: float                  # trim tail setting angle
    airspeed_fts: float            # at phase 0 (periodic) / constant (quasi-steady)
    alpha_rad: float
    theta_rad: float
    u_fts: float
    w_fts: float
    q_radps: float
    residual: tuple                # final residual vector
    iterations: int
    kind: str                      # "quasi_steady" | "periodic"
    state: object = None           # PlantState at phase 0 (periodic trim)
    cycle_means: dict = field(default_factory=dict)
    quasi_steady: "TrimResult | None" = None

    def as_dict(self) -> dict:
        d = {"kind": self.kind, "it_rad": self.it_rad, "it_deg": math.degrees(self.it_rad),
             "airspeed_fts": self.airspeed_fts, "alpha_rad": self.alpha_rad, "theta_rad": self.theta_rad,
             "u_fts": self.u_fts, "w_fts": self.w_fts, "q_radps": self.q_radps,
             "residual": list(self.residual), "iterations": self.iterations}
        d.update(self.cycle_means)
        if self.quasi_steady is not None:
            d["quasi_steady"] = self.quasi_steady.as_dict()
        return d


def cycle_mean_loads(ac: Aircraft, V, alpha, it, n=180, dyn: "FlightDynamics | None" = None):
    """Cycle-mean body-axis (X, Z, M) of wings + tail + weight, body frozen at theta = alpha (lbf, lbf ft)."""
    dyn = dyn or FlightDynamics(ac)
    cy = dyn.wing.cycle(V, alpha, ac.wing.flap_frequency_hz, n=n)
    L = cy["lift_lbf"].mean()
    T = cy["thrust_lbf"].mean()
    Mw = cy["moment_lbf_ft"].mean()
    ca, sa = math.cos(alpha), math.sin(alpha)
    Fx, _, Fz = dyn.K.wing_body_force(float(L), 0.0, float(T), ca, sa, 1.0)
    Ft, Mt = dyn.tail_loads((V * ca, 0.0, V * sa), alpha, 0.0, it, 0.0)
    W = ac.weight_lbf
    X = Fx + Ft[0] - W * math.sin(alpha)
    Z = Fz + Ft[2] + W * math.cos(alpha)
    M = Mw + Mt[1]
    return np.array([X, Z, M]), dict(lift_mean_lbf=L, thrust_mean_lbf=T, wing_moment_mean_lbf_ft=Mw,
                                    tail_force_lbf=Ft, tail_moment_lbf_ft=Mt, weight_lbf=W)


def quasi_steady_trim(ac: Aircraft, V0=None, tol=1e-11, max_iter=30, backend: "str | None" = None) -> TrimResult:
    dyn = FlightDynamics(ac, backend=backend)
    z = np.array([V0 or ac.sim.trim_airspeed_fts, 0.0, 0.1])
    scale = np.array([1e-6, 1e-7, 1e-7])
    it_count = 0
    for it_count in range(1, max_iter + 1):
        r, _ = cycle_mean_loads(ac, *z, dyn=dyn)
        if np.max(np.abs(r)) < tol:
            break
        Jm = np.empty((3, 3))
        for j in range(3):
            dz = z.copy()
            dz[j] += scale[j]
            Jm[:, j] = (cycle_mean_loads(ac, *dz, dyn=dyn)[0] - r) / scale[j]
        z = z - np.linalg.solve(Jm, r)
        if not (0.5 < z[0] < 100 and abs(z[1]) < 1.0 and abs(z[2]) < 3.0):
            raise OrniError(f"trim: quasi-steady trim diverged (V={z[0]:.3g} ft/s, alpha={z[1]:.3g}, it={z[2]:.3g})")
    r, info = cycle_mean_loads(ac, *z, dyn=dyn)
    V, a, it = (float(c) for c in z)
    info = dict(info)
    info["tail_alpha_t_rad"] = a + ac.tail.tail_angle_gain * it
    return TrimResult(it_rad=it, airspeed_fts=V, alpha_rad=a, theta_rad=a, u_fts=V * math.cos(a), w_fts=V * math.sin(a),
                      q_radps=0.0, residual=tuple(float(c) for c in r), iterations=it_count, kind="quasi_steady",
                      cycle_means=info)


TRIM_MODES = ("airspeed", "level", "frequency")


def _orbit(dyn, z, mode, n_steps, f0, trim_V, collect=False):
    """Integrate one flapping period from phase 0; returns (residual, samples or None)."""
    u0, w0, q0, th0, it = z[:5]
    f = z[5] if mode == "frequency" else f0
    T = 1.0 / f
    om = 2.0 * math.pi * f
    x = np.zeros(14)
    x[3:7] = quat_from_euler(0.0, th0, 0.0)
    x[7], x[9], x[11] = u0, w0, q0
    vsum = 0.0
    rows = []
    h = T / n_steps
    for _ in range(n_steps):
        x = dyn.integrate(x, h, 1, (it, 0.0, 1.0, 1.0, om))
        V = math.sqrt(x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        vsum += V
        if collect:
            th = math.asin(max(-1.0, min(1.0, 2 * (x[3] * x[5] - x[6] * x[4]))))
            rows.append((x[7], x[9], x[11], th, V, -x[2]))
    thT = math.asin(max(-1.0, min(1.0, 2 * (x[3] * x[5] - x[6] * x[4]))))
    r = [x[7] - u0, x[9] - w0, x[11] - q0, thT - th0]
    Vmean = vsum / n_steps
    if mode == "level":
        r.append(-x[2])
    elif mode == "airspeed":
        r.append(Vmean - trim_V)
    else:
        r += [-x[2], Vmean - trim_V]
    return np.array(r), (np.array(rows) if collect else None)


def periodic_trim(ac: Aircraft, physics_dt_s=None, mode: "str | None" = None, airspeed_fts=None,
                  tol=1e-11, max_iter=30, backend: "str | None" = None) -> TrimResult:
    """Limit-cycle trim by shooting over one flapping period (see module doc).

    mode "airspeed" (default): f fixed (yaml), cycle-mean airspeed = trim_airspeed_fts, flight path free
         (residual: periodicity of u, w, q, theta + mean airspeed).
    mode "level": f fixed, level (altitude periodic), airspeed free.
    mode "frequency": level AND cycle-mean airspeed = trim_airspeed_fts; the flapping frequency is solved for.
    Damped Newton with forward differences; deterministic.  OrniError if it does not converge.
    ``backend``: flight-model backend of the shooting integrations (orni_sim.model.backend).
    """
    mode = mode or ac.sim.trim_mode
    if mode not in TRIM_MODES:
        raise OrniError(f"trim: mode must be one of {', '.join(TRIM_MODES)}, got {mode!r}")
    qs = quasi_steady_trim(ac, backend=backend)
    f0 = ac.wing.flap_frequency_hz
    if f0 <= 0:
        return qs
    dt = physics_dt_s or ac.sim.physics_dt_s
    n_steps = max(8, int(math.ceil(1.0 / f0 / dt)))
    dyn = FlightDynamics(ac, backend=backend)
    trim_V = float(airspeed_fts or ac.sim.trim_airspeed_fts)
    z = np.array([qs.u_fts, qs.w_fts, 0.0, qs.theta_rad, qs.it_rad] + ([f0] if mode == "frequency" else []))
    r, _ = _orbit(dyn, z, mode, n_steps, f0, trim_V)
    k = 0
    for k in range(1, max_iter + 1):
        if np.max(np.abs(r)) < tol:
            break
        m = len(z)
        Jm = np.empty((m, m))
        for j in range(m):
            dz = z.copy()
            dz[j] += 1e-7
            Jm[:, j] = (_orbit(dyn, dz, mode, n_steps, f0, trim_V)[0] - r) / 1e-7
        step = np.linalg.solve(Jm, r)
        lam = 1.0
        while True:
            zn = z - lam * step
            rn, _ = _orbit(dyn, zn, mode, n_steps, f0, trim_V)
            if np.max(np.abs(rn)) < np.max(np.abs(r)) or lam < 1e-3:
                break
            lam *= 0.5
        z, r = zn, rn
    if not np.max(np.abs(r)) < 1e-8:
        raise OrniError(f"trim: periodic trim ({mode}) did not converge (residual {np.max(np.abs(r)):.3g})")
    _, rows = _orbit(dyn, z, mode, n_steps, f0, trim_V, collect=True)
    u0, w0, q0, th0, it = (float(c) for c in z[:5])
    f = float(z[5]) if mode == "frequency" else f0
    T = 1.0 / f
    us, ws, qq, ths, Vs, hs = rows.T
    climb = (hs[-1] - 0.0) / T
    means = dict(flap_freq_hz=f, u_mean_fts=float(us.mean()), w_mean_fts=float(ws.mean()),
                 q_mean_radps=float(qq.mean()), theta_mean_rad=float(ths.mean()),
                 alpha_mean_rad=float(np.mean(np.arctan2(ws, us))), airspeed_mean_fts=float(Vs.mean()),
                 climb_rate_fts=float(climb), flight_path_angle_rad=float(math.asin(max(-1, min(1, climb / Vs.mean())))),
                 u_range_fts=(float(us.min()), float(us.max())), w_range_fts=(float(ws.min()), float(ws.max())),
                 q_range_radps=(float(qq.min()), float(qq.max())),
                 theta_range_rad=(float(ths.min()), float(ths.max())), shooting_steps=n_steps, mode=mode)
    state = PlantState(pos_ned_ft=(0.0, 0.0, 0.0), euler_rad=(0.0, th0, 0.0), vel_body_fts=(u0, 0.0, w0),
                       omega_body_radps=(0.0, q0, 0.0), flap_phase_rad=0.0, tail_pitch_rad=it)
    return TrimResult(it_rad=it, airspeed_fts=math.hypot(u0, w0), alpha_rad=math.atan2(w0, u0), theta_rad=th0,
                      u_fts=u0, w_fts=w0, q_radps=q0, residual=tuple(float(c) for c in r), iterations=k,
                      kind="periodic", state=state, cycle_means=means, quasi_steady=qs)


def monodromy_eigenvalues(ac: Aircraft, tr: "TrimResult | None" = None, physics_dt_s=None,
                          backend: "str | None" = None):
    """Floquet multipliers of the longitudinal periodic orbit (u, w, q, theta) with i_t held at trim.

    |lambda| > 1 means a perturbation grows by that factor per flapping cycle (open-loop unstable).
    """
    tr = tr or periodic_trim(ac, physics_dt_s=physics_dt_s, backend=backend)
    f = tr.cycle_means["flap_freq_hz"]
    dt = physics_dt_s or ac.sim.physics_dt_s
    n_steps = max(8, int(math.ceil(1.0 / ac.wing.flap_frequency_hz / dt)))
    dyn = FlightDynamics(ac, backend=backend)
    trim_V = ac.sim.trim_airspeed_fts
    z0 = np.array([tr.u_fts, tr.w_fts, tr.q_radps, tr.theta_rad, tr.it_rad] + ([f] if tr.cycle_means["mode"] == "frequency" else []))
    mode = tr.cycle_means["mode"]

    def pmap(z):
        r, _ = _orbit(dyn, z, mode, n_steps, ac.wing.flap_frequency_hz, trim_V)
        return r[:4] + z[:4]
    base = pmap(z0)
    Phi = np.empty((4, 4))
    for j in range(4):
        dz = z0.copy()
        dz[j] += 1e-6
        Phi[:, j] = (pmap(dz) - base) / 1e-6
    return np.linalg.eigvals(Phi)
