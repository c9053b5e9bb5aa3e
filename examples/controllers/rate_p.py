"""RateP: the smallest controller orni runs -- a proportional law on q_m - q plus the nominal inverse.

The template of docs/controllers.md.  Copy this file anywhere, put its folder on PYTHONPATH, and name it
``rate_p:RateP``: ``controller.mode: "rate_p:RateP"`` in a scenario, ``-p mode:=rate_p:RateP`` on the mrac
node.  It has no compiled step, so the lanes (orni sim, campaign, sweep) run it as a Python lane.
"""
from dataclasses import dataclass

from orni_sim.base.schema import param

from orni_control.core.controller import Controller, ControllerCommand, ControllerStatus
from orni_control.core.dynamic_inverse import DynamicInverse, InverseConfig
from orni_control.core.lateral import LateralPI
from orni_control.core.reference_model import ReferenceModel, omega_from_rise_time


@dataclass(frozen=True, kw_only=True)
class RatePConfig:
    kp_per_s: float = param(10.0, unit="1/s", min=0.0, max=1e3, doc="gain on q_m - q")
    rise_time_s: float = param(0.275, unit="s", min=0.01, max=10.0, doc="reference model rise time (sec 5.2)")


class RateP(Controller):
    Config = RatePConfig

    def __init__(self, config, aircraft, dt_s, **kw):
        super().__init__(config, aircraft, dt_s, **kw)
        self.ref = ReferenceModel(omega_from_rise_time(config.rise_time_s), dt_s)
        self.inverse = DynamicInverse(aircraft, InverseConfig(predict_half_step=True), dt_s)
        self.lateral = LateralPI(-5.0, -0.5, dt_s, aircraft.tail.roll_limit_rad, kr_s=-2.0)   # the MRAC's gains
        self.reset()

    def reset(self):
        self.ref.reset(), self.inverse.reset(), self.lateral.reset()
        self.it_prev = None

    def update(self, inp, q_cmd_radps):
        q_m, qdot_m = self.ref.update(q_cmd_radps)
        e = q_m - inp.omega_body_radps[1]
        v = qdot_m + self.config.kp_per_s * e                      # commanded pitch acceleration (rad/s^2)
        it_prev = inp.tail_pitch_rad if self.it_prev is None else self.it_prev
        sol = self.inverse.solve(inp, v, it_prev)
        self.it_prev = sol.tail_pitch_rad
        roll = self.lateral.update(inp.beta_rad, inp.omega_body_radps[2])
        status = ControllerStatus(
            inp.step, inp.t_s, self.mode, False, q_cmd_radps, q_m, qdot_m, inp.omega_body_radps[1],
            self.config.kp_per_s * e, 0.0, v, e, 0.0, sol.effectiveness_lbf_ft_per_rad, sol.tail_pitch_rad, roll,
            self.lateral.error_rad, sol.saturated, sol.rate_limited, self.lateral.saturated, sol.guard_active, False)
        return ControllerCommand(sol.tail_pitch_rad, roll, status)
