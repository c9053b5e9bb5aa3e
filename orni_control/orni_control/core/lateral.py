"""Lateral loop: PI on the tail roll angle holding sideslip beta -> 0 (thesis section 5.7.3).

    err = beta_ref - beta (rad),   tail_roll = Kp err + Ki integral(err) dt + Kr r

clipped to +-roll_limit_rad (flag ``saturated``; the integrator is frozen while
saturated in the direction of the error: clamping anti-windup).  The thesis auto-tuned
this PI in Simulink and gives no gains; the (signed) gains come from
config/control_*.yaml, where the tuning procedure and the measured response are recorded.
The step is the kernel ``kernels.lateral_step`` (one source with the compiled MRAC step).
"""
from __future__ import annotations

from dataclasses import dataclass

from orni_sim.base.schema import param

from orni_control.core import kernels as K
from orni_control.core.kernels import StateSlots, kernels_for


@dataclass(frozen=True, kw_only=True)
class LateralConfig:
    """``lateral:`` section (sec 5.7.3; gains tuned here, recorded in config/control_*.yaml)."""
    enabled: bool = param(True, doc="tail-roll sideslip hold on/off")
    kp: float = param(0.0, unit="rad/rad", min=-1e3, max=1e3, doc="tail roll per rad of sideslip error")
    ki_per_s: float = param(0.0, unit="1/s", min=-1e3, max=1e3, doc="integral gain on the sideslip error")
    yaw_rate_gain_s: float = param(0.0, unit="s", min=-1e3, max=1e3, doc="tail roll per rad/s of yaw rate r")


_INT, _SAT, _ERR = (K.LAT_STATE.offset(n) for n in ("integral_rad_s", "saturated", "error_rad"))


class LateralPI(StateSlots):
    PARAMS, STATE = K.LAT_PARAMS, K.LAT_STATE      # its blocks of a controller's cp / cs
    N_STATE = STATE.size

    def __init__(self, kp: float, ki_per_s: float, dt_s: float, roll_limit_rad: float,
                 enabled: bool = True, beta_ref_rad: float = 0.0, kr_s: float = 0.0, *,
                 backend: "str | None" = None):
        self.kr = float(kr_s)  # optional yaw-rate damping (rad of tail roll per rad/s of r)
        self.kp = float(kp)
        self.ki = float(ki_per_s)
        self.dt_s = float(dt_s)
        self.limit = float(roll_limit_rad)
        self.enabled = bool(enabled)
        self.beta_ref_rad = float(beta_ref_rad)
        self._K = kernels_for(backend)
        self._init_state()

    def params(self) -> dict:
        """Its PARAMS block by name."""
        return {"enabled": self.enabled, "kp": self.kp, "ki_per_s": self.ki, "kr_s": self.kr, "limit_rad": self.limit,
                "beta_ref_rad": self.beta_ref_rad}

    @property
    def integral_rad_s(self) -> float:
        return float(self._s[_INT])

    @property
    def saturated(self) -> bool:
        return bool(self._s[_SAT] != 0.0)

    @property
    def error_rad(self) -> float:
        return float(self._s[_ERR])

    def reset(self) -> None:
        self._s[:] = 0.0

    def update(self, beta_rad: float, r_radps: float = 0.0) -> float:
        """Return the tail roll command (rad) for measured sideslip beta (rad) and yaw rate r (rad/s)."""
        s = self._s
        u, s[_INT], s[_SAT], s[_ERR] = self._K.lateral_step(1.0 if self.enabled else 0.0, self.kp, self.ki, self.kr,
                                                            self.dt_s, self.limit, self.beta_ref_rad, s[_INT],
                                                            float(beta_rad), float(r_radps))
        return float(u)
