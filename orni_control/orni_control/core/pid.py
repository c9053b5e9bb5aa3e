"""PI (thesis Table 15) and PD (Table 16) on the pitch-rate tracking error.

Tracking error ``e = q_m - q`` (rad/s), output ``u_pid`` is a pitch-acceleration
correction (rad/s^2) added to the pseudo-control ``v = dq_m/dt + u_pid + u_ad``.

PI (section 5.3, eq 79-80)::

    u = Kp e + Ki  integral(e) dt,     Kp = 2 zeta w_n,  Ki = w_n^2

With an ideal inverse the plant is an integrator (dq/dt = v) and the error obeys
``e'' + Kp e' + Ki e = 0`` -- the second-order dynamics with damping zeta and natural
frequency w_n the thesis designs for (zeta = 0.9, w_n = 5.77 rad/s -> Kp = 10.39,
Ki = 33.29; Table 15 prints 10.38 and 33.25, i.e. w_n = 5.766 rounded to 5.77).
The integral is backward Euler: I[k] = I[k-1] + e[k] dt.

PD (section 5.6, eq 79a)::

    u = Kp e + Kd de/dt,   Kp = 10, Kd = 1.27

With an ideal inverse, ``(1 + Kd) e' = -Kp e``: a first-order error decay at
Kp / (1 + Kd) = 4.41 rad/s (the thesis: "the system behaved like a first order system").

How de/dt is formed matters (MODEL_NOTES section 9): the flapping puts a 3.24 Hz ripple
on q, and in discrete time a raw derivative with Kd > 1 and a one-step delay is
unstable: the loop ``dq[k+1] ~ v[k] = ... - Kd dq[k]`` has an eigenvalue of -Kd = -1.27
(an alternating divergence at the Nyquist rate).  ``derivative_source`` selects:

* ``"measured_accel"`` (default): de/dt = dq_m/dt - dq/dt_measured, using the reference
  model's exact derivative and the body angular acceleration the plant publishes
  (State.angular_acceleration_body_flu_radps2); no differencing at all.
* ``"difference"``: de/dt = (e[k] - e[k-1]) / dt (a backward difference).
* ``"measurement"``: derivative on the measurement only, de/dt ~ -dq/dt_measured (the
  reference-model derivative left out: no derivative kick from the command).
* ``"implicit"``: the ideal-inverse algebraic solution, i.e. de/dt = dq_m/dt - v with
  v solved from v = dq_m/dt + Kp e + Kd (dq_m/dt - v)  ->  u = Kp e / (1 + Kd).

For the first two the derivative then passes a first-order low-pass filter with cutoff
``derivative_cutoff_hz`` (0 = unfiltered), discretised exactly (ZOH):
y[k] = b y[k-1] + (1 - b) x[k], b = exp(-2 pi f_c dt).  With the one-step delay the
filtered loop is stable while b > (Kd - 1)/(Kd + 1), i.e. f_c < ~68 Hz at dt = 5 ms.

The steps are the kernels ``kernels.pi_step`` and ``kernels.pd_step`` (one source with the compiled
MRAC step); these classes hold the gains and their state (a view of the MRAC's state array when
they are its parts).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from orni_sim.base.schema import param

from orni_control.core import kernels as K
from orni_control.core.kernels import StateSlots, kernels_for

DERIVATIVE_SOURCES = ("measured_accel", "difference", "measurement", "implicit")   # index = kernels.SRC_*


def pi_gains(zeta: float, omega_n_radps: float) -> tuple[float, float]:
    """(Kp [1/s], Ki [1/s^2]) from damping ratio zeta and natural frequency w_n (rad/s)."""
    return 2.0 * zeta * omega_n_radps, omega_n_radps * omega_n_radps


_KP0, _KI0 = 2.0 * 0.9 * 5.77, 5.77 * 5.77      # Table 15's design (zeta 0.9, w_n 5.77 rad/s)


@dataclass(frozen=True, kw_only=True)
class PIConfig:
    """``pi:`` section: the ONE place the PI gains are set (a run overrides them by these keys)."""
    kp_per_s: float = param(_KP0, unit="1/s", min=0.0, max=1e4, doc="proportional gain Kp = 2 zeta w_n (Table 15)")
    ki_per_s2: float = param(_KI0, unit="1/s^2", min=0.0, max=1e5, doc="integral gain Ki = w_n^2 (Table 15)")
    anti_windup: bool = param(False, doc="freeze the integrator while the tail is on a limit or its authority is low")


@dataclass(frozen=True, kw_only=True)
class PDConfig:
    """``pd:`` section (Table 16)."""
    kp_per_s: float = param(10.0, unit="1/s", min=0.0, max=1e4, doc="proportional gain Kp (Table 16)")
    kd: float = param(1.27, unit="-", min=0.0, max=1e3, doc="derivative gain Kd (Table 16; e in rad/s, de/dt in rad/s^2)")
    derivative_source: str = param("measured_accel", choices=DERIVATIVE_SOURCES, doc="how de/dt is formed (see pid.py)")
    derivative_cutoff_hz: float = param(0.0, unit="Hz", min=0.0, max=1e4, doc="low-pass cutoff on de/dt (0 = none)")


_PI_I, _PI_FREEZE = K.PI_STATE.offset("integral_rad"), K.PI_STATE.offset("freeze")
_PD_E, _PD_HAS_E, _PD_Y, _PD_HAS_Y = (K.PD_STATE.offset(n) for n in ("e_prev_radps", "has_e_prev", "y_radps2", "has_y"))


class PIController(StateSlots):
    """u = Kp e + Ki I,  I[k] = I[k-1] + e[k] dt.  e in rad/s, u in rad/s^2.  Blocks: ``kernels.PI_PARAMS``,
    ``kernels.PI_STATE``."""

    PARAMS, STATE = K.PI_PARAMS, K.PI_STATE
    N_STATE = STATE.size

    def __init__(self, kp_per_s: float, ki_per_s2: float, dt_s: float, *, backend: "str | None" = None):
        self.kp = float(kp_per_s)
        self.ki = float(ki_per_s2)
        self.dt_s = float(dt_s)
        self._K = kernels_for(backend)
        self._init_state()

    def params(self, anti_windup: bool = False) -> dict:
        """Its PARAMS block by name."""
        return {"kp_per_s": self.kp, "ki_per_s2": self.ki, "anti_windup": anti_windup}

    @property
    def integral_rad(self) -> float:
        return float(self._s[_PI_I])

    @integral_rad.setter
    def integral_rad(self, value: float) -> None:
        self._s[_PI_I] = float(value)

    @property
    def freeze(self) -> bool:
        """Integrator frozen (set by the facade for anti-windup; off by default)."""
        return bool(self._s[_PI_FREEZE] != 0.0)

    @freeze.setter
    def freeze(self, value: bool) -> None:
        self._s[_PI_FREEZE] = 1.0 if value else 0.0

    def reset(self) -> None:
        self._s[_PI_I] = 0.0

    def update(self, e_radps: float, edot_hint_radps2: float = 0.0, v_ff_radps2: float = 0.0) -> float:
        """Return u_pid (rad/s^2).  The extra arguments are ignored (same call shape as PD)."""
        u, integ = self._K.pi_step(self.kp, self.ki, self.dt_s, self._s[_PI_I], self._s[_PI_FREEZE], float(e_radps))
        self._s[_PI_I] = integ
        return float(u)


class PDController(StateSlots):
    """u = Kp e + Kd de/dt, de/dt formed per ``derivative_source`` (see module docstring).  Blocks:
    ``kernels.PD_PARAMS``, ``kernels.PD_STATE``."""

    PARAMS, STATE = K.PD_PARAMS, K.PD_STATE
    N_STATE = STATE.size

    def __init__(self, kp_per_s: float, kd: float, dt_s: float,
                 derivative_source: str = "measured_accel", derivative_cutoff_hz: float = 0.0, *,
                 backend: "str | None" = None):
        if derivative_source not in DERIVATIVE_SOURCES:
            raise ValueError(f"derivative_source must be one of {DERIVATIVE_SOURCES}, got {derivative_source!r}")
        self.kp = float(kp_per_s)
        self.kd = float(kd)
        self.dt_s = float(dt_s)
        self.source = derivative_source
        self.source_code = float(DERIVATIVE_SOURCES.index(derivative_source))
        self.cutoff_hz = float(derivative_cutoff_hz)
        self.b = math.exp(-2.0 * math.pi * self.cutoff_hz * self.dt_s) if self.cutoff_hz > 0.0 else 0.0
        self._K = kernels_for(backend)
        self._init_state()

    def params(self) -> dict:
        """Its PARAMS block by name."""
        return {"kp_per_s": self.kp, "kd": self.kd, "source": self.source_code, "b": self.b}

    @property
    def e_prev(self) -> "float | None":
        return float(self._s[_PD_E]) if self._s[_PD_HAS_E] != 0.0 else None

    @property
    def edot_filt_radps2(self) -> "float | None":
        return float(self._s[_PD_Y]) if self._s[_PD_HAS_Y] != 0.0 else None

    def reset(self) -> None:
        self._s[:] = 0.0

    def update(self, e_radps: float, qdot_m_radps2: float = 0.0, qdot_meas_radps2: float = 0.0) -> float:
        """Return u_pid (rad/s^2).

        e_radps: tracking error q_m - q (rad/s); qdot_m_radps2: reference-model derivative;
        qdot_meas_radps2: measured body pitch acceleration (rad/s^2, FRD, nose-up +).
        """
        s = self._s
        u, s[_PD_E], s[_PD_HAS_E], s[_PD_Y], s[_PD_HAS_Y] = self._K.pd_step(
            self.kp, self.kd, self.dt_s, self.source_code, self.b, s[_PD_E], s[_PD_HAS_E], s[_PD_Y], s[_PD_HAS_Y],
            float(e_radps), float(qdot_m_radps2), float(qdot_meas_radps2))
        return float(u)
