"""Lateral loop: PI on the tail roll angle holding sideslip beta -> 0 (thesis section 5.7.3).

    err = beta_ref - beta (rad),   tail_roll = Kp err + Ki integral(err) dt + Kr r

clipped to +-roll_limit_rad (flag ``saturated``; the integrator is frozen while
saturated in the direction of the error: clamping anti-windup).  The thesis auto-tuned
this PI in Simulink and gives no gains; the (signed) gains come from
config/control_*.yaml, where the tuning procedure and the measured response are recorded.
"""
from __future__ import annotations

from dataclasses import dataclass

from orni_sim.base.schema import param


@dataclass(frozen=True, kw_only=True)
class LateralConfig:
    """``lateral:`` section (sec 5.7.3; gains tuned here, recorded in config/control_*.yaml)."""
    enabled: bool = param(True, doc="tail-roll sideslip hold on/off")
    kp: float = param(0.0, unit="rad/rad", min=-1e3, max=1e3, doc="tail roll per rad of sideslip error")
    ki_per_s: float = param(0.0, unit="1/s", min=-1e3, max=1e3, doc="integral gain on the sideslip error")
    yaw_rate_gain_s: float = param(0.0, unit="s", min=-1e3, max=1e3, doc="tail roll per rad/s of yaw rate r")


class LateralPI:
    def __init__(self, kp: float, ki_per_s: float, dt_s: float, roll_limit_rad: float,
                 enabled: bool = True, beta_ref_rad: float = 0.0, kr_s: float = 0.0):
        self.kr = float(kr_s)  # optional yaw-rate damping (rad of tail roll per rad/s of r)
        self.kp = float(kp)
        self.ki = float(ki_per_s)
        self.dt_s = float(dt_s)
        self.limit = float(roll_limit_rad)
        self.enabled = bool(enabled)
        self.beta_ref_rad = float(beta_ref_rad)
        self.integral_rad_s = 0.0
        self.saturated = False
        self.error_rad = 0.0

    def reset(self) -> None:
        self.integral_rad_s = 0.0
        self.saturated = False
        self.error_rad = 0.0

    def update(self, beta_rad: float, r_radps: float = 0.0) -> float:
        """Return the tail roll command (rad) for measured sideslip beta (rad) and yaw rate r (rad/s)."""
        err = self.beta_ref_rad - beta_rad
        self.error_rad = err
        if not self.enabled:
            self.saturated = False
            return 0.0
        integ = self.integral_rad_s + err * self.dt_s
        u = self.kp * err + self.ki * integ + self.kr * r_radps
        if u > self.limit:
            self.saturated = True
            if err < 0.0:  # error pulls back inside: keep integrating
                self.integral_rad_s = integ
            u = self.limit
        elif u < -self.limit:
            self.saturated = True
            if err > 0.0:
                self.integral_rad_s = integ
            u = -self.limit
        else:
            self.saturated = False
            self.integral_rad_s = integ
        return u
