"""The plant's state and output contract (docs/architecture.md): ``PlantState``, ``PlantOutput``.

Thesis units (ft, slug, lbf, s, rad), body FRD, world NED; moments about the body cg.  Plain dataclasses
(no physics), shared by :mod:`orni_sim.model.plant` and :mod:`orni_sim.model.trim`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional


@dataclass(frozen=True)
class PlantState:
    """An initial state for :meth:`Plant.reset` (thesis units, FRD/NED)."""
    pos_ned_ft: tuple = (0.0, 0.0, 0.0)
    quat_ned_frd: Optional[tuple] = None      # (w,x,y,z); if None, euler_rad is used
    euler_rad: tuple = (0.0, 0.0, 0.0)         # (phi, theta, psi)
    vel_body_fts: tuple = (15.65, 0.0, 0.0)
    omega_body_radps: tuple = (0.0, 0.0, 0.0)
    flap_phase_rad: float = 0.0
    t_s: float = 0.0
    tail_pitch_rad: float = 0.0
    tail_roll_rad: float = 0.0


@dataclass(frozen=True)
class PlantOutput:
    """Plant state and loads after a control step (thesis units, body FRD, world NED; moments about cg)."""
    step: int
    t_s: float
    pos_ned_ft: tuple
    quat_ned_frd: tuple
    euler_rad: tuple
    vel_body_fts: tuple
    omega_body_radps: tuple
    omega_dot_body_radps2: tuple
    airspeed_fts: float
    alpha_rad: float
    beta_rad: float
    flap_angle_rad: float
    flap_rate_radps: float
    flap_phase_rad: float
    flap_freq_hz: float
    force_port_lbf: tuple
    moment_port_lbf_ft: tuple
    force_stbd_lbf: tuple
    moment_stbd_lbf_ft: tuple
    force_tail_lbf: tuple
    moment_tail_lbf_ft: tuple
    tail_pitch_rad: float
    tail_roll_rad: float
    cm_alpha_scale: float
    tail_effectiveness: float
    vel_dot_body_fts2: tuple = (0.0, 0.0, 0.0)

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}
