"""First-order reference model (model follower), thesis section 5.2, eq 76-78.

    dq_m/dt = w_m (q_cmd - q_m),    w_m = 2.2 / t_r   (t_r = 0.275 s  ->  w_m = 8 rad/s)

Discretised EXACTLY for a command held constant over each control step (zero-order hold):

    q_m[k+1] = a q_m[k] + (1 - a) q_cmd[k],    a = exp(-w_m dt)

so the sampled step response equals the continuous one, 1 - exp(-t w_m), at every
sample.  The derivative dq_m/dt = w_m (q_cmd[k] - q_m[k]) at the sample instant is fed
forward (never obtained by differencing a noisy signal).  Pure arithmetic on floats:
bit-reproducible.  The step is the kernel ``kernels.reference_step`` (one source with the
compiled MRAC step).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from orni_sim.base.schema import param

from orni_control.core import kernels as K
from orni_control.core.kernels import StateSlots, kernels_for

#: rise-time factor of a first-order lag (10 % -> 90 %): t_r = 2.2 / w_m  (eq 78)
RISE_TIME_FACTOR = 2.2


def omega_from_rise_time(rise_time_s: float) -> float:
    """Reference-model bandwidth w_m (rad/s) from the 10-90 % rise time t_r (s): w_m = 2.2 / t_r."""
    if not rise_time_s > 0.0:
        raise ValueError(f"rise_time_s must be > 0, got {rise_time_s!r}")
    return RISE_TIME_FACTOR / rise_time_s


@dataclass(frozen=True, kw_only=True)
class ReferenceModelConfig:
    """``reference_model:`` section of config/control_*.yaml."""
    rise_time_s: float = param(unit="s", min=0.0, exclusive_min=True, max=10.0,
                               doc="10-90 % rise time t_r of the first-order model (sec 5.2); w_m = 2.2 / t_r")

    @property
    def omega_m_radps(self) -> float:
        return omega_from_rise_time(self.rise_time_s)


_QM = K.REF_STATE.offset("q_m_radps")


class ReferenceModel(StateSlots):
    """First-order model follower on the pitch rate (rad/s), exact ZOH discretisation.

    ``update(q_cmd_radps)`` returns ``(q_m_radps, qdot_m_radps2)`` at the current sample
    and then advances the state by one control step ``dt_s``.
    """

    PARAMS, STATE = K.REF_PARAMS, K.REF_STATE      # its blocks of a controller's cp / cs
    N_STATE = STATE.size

    def __init__(self, omega_radps: float, dt_s: float, q0_radps: float = 0.0, *, backend: "str | None" = None):
        if not omega_radps > 0.0:
            raise ValueError(f"omega_radps must be > 0, got {omega_radps!r}")
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        self.omega_radps = float(omega_radps)
        self.dt_s = float(dt_s)
        self.a = math.exp(-self.omega_radps * self.dt_s)
        self._K = kernels_for(backend)
        self._init_state()
        self.q_m_radps = float(q0_radps)

    def params(self) -> dict:
        """Its PARAMS block by name."""
        return {"omega_radps": self.omega_radps, "a": self.a}

    @property
    def q_m_radps(self) -> float:
        return float(self._s[_QM])

    @q_m_radps.setter
    def q_m_radps(self, value: float) -> None:
        self._s[_QM] = float(value)

    @property
    def time_constant_s(self) -> float:
        """tau = 1 / w_m (s)."""
        return 1.0 / self.omega_radps

    def reset(self, q0_radps: float = 0.0) -> None:
        self.q_m_radps = float(q0_radps)

    def update(self, q_cmd_radps: float) -> tuple[float, float]:
        """Return (q_m, dq_m/dt) at this sample (rad/s, rad/s^2), then step the state."""
        q_m = self.q_m_radps
        qdot_m, q_next = self._K.reference_step(self.omega_radps, self.a, q_m, float(q_cmd_radps))
        self._s[_QM] = q_next
        return q_m, float(qdot_m)
