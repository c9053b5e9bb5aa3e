"""Adaptive Bias Corrector (ABC), thesis section 5.5, eq 82-83.

    u_ad[k+1] = u_ad[k] + eta * e_m[k]      (every control step; eta = 0.02, Tables 15/16)

``e_m`` is the modelling error (rad/s^2): the pitch acceleration asked for minus the one the
aircraft produced (``error_signal``, docs/model.md sec 9).  The thesis prints eq 82 with two
terms on its right-hand side and has the ABC act within the 3-s doublet ("re-adapting to the
change in direction", "behaved like a first order system"): the per-step recursion
(``update: discrete``, the default) is a first-order filter with time constant dt / eta =
0.25 s at 200 Hz.  ``update: continuous`` reads eq 82 as du_ad/dt = eta e_m (forward Euler,
u_ad += dt eta e_m): a 50-s integrator, 1/200 as strong (docs/model.md sec 9 compares both).

Optional robustness extras, ALL OFF by default so that the thesis runs reproduce:

* dead-zone ``dead_zone_radps2`` (> 0 enables): e_m inside +-d adapts nothing; outside
  it the excess (|e_m| - d) sign(e_m) is used (continuous dead-zone).
* sigma-modification ``sigma_per_s`` (> 0 enables): du_ad/dt = eta e_m - sigma u_ad.
* projection ``limit_radps2`` (> 0 enables): u_ad is kept in [-limit, +limit]; a step
  that would leave the set is clipped (flag ``limited``).
* ``update: continuous`` -- the other reading of eq 82 (the campaign's sensitivity runs).
* anti-windup ``anti_windup`` (bool): while the tail command is saturated (angle or
  rate), adaptation that would push further into the saturation is frozen.

The step is the kernel ``kernels.abc_step`` (one source with the compiled MRAC step).
"""
from __future__ import annotations

from dataclasses import dataclass

from orni_sim.base.schema import param

from orni_control.core import kernels as K
from orni_control.core.kernels import StateSlots, kernels_for

ERROR_SIGNALS = ("desired", "pseudo_control")
UPDATES = ("continuous", "discrete")


@dataclass(frozen=True, kw_only=True)
class ABCConfig:
    """``adaptive_bias:`` section (sec 5.5, eq 82-83)."""
    enabled: bool = param(True, doc="ABC on/off (a scenario's controller.adaptation decides it)")
    learning_rate: float = param(0.02, unit="per step (discrete) or 1/s (continuous)", min=0.0, max=1e3,
                                 doc="eta (Tables 15, 16)")
    dead_zone_radps2: float = param(0.0, unit="rad/s^2", min=0.0, doc="dead-zone on e_m (0 = off)")
    sigma_per_s: float = param(0.0, unit="1/s", min=0.0, doc="sigma-modification leak (0 = off)")
    projection_limit_radps2: float = param(0.0, unit="rad/s^2", min=0.0, doc="|u_ad| bound (0 = off)")
    anti_windup: bool = param(False, doc="freeze adaptation pushing further into a tail saturation")
    error_signal: str = param("desired", choices=ERROR_SIGNALS, doc="e_m reading (mrac.py; docs/model.md sec 9)")
    update: str = param("discrete", choices=UPDATES, doc="eq 82 as a per-step recursion or a continuous integral")


_U, _LIM = K.ABC_STATE.offset("u_ad_radps2"), K.ABC_STATE.offset("limited")


class AdaptiveBiasCorrector(StateSlots):
    """The ABC (per-step or continuous update) with optional dead-zone, sigma-mod, projection, anti-windup."""

    PARAMS, STATE = K.ABC_PARAMS, K.ABC_STATE      # its blocks of a controller's cp / cs
    N_STATE = STATE.size

    def __init__(self, learning_rate: float, dt_s: float, enabled: bool = True, *,
                 dead_zone_radps2: float = 0.0, sigma_per_s: float = 0.0,
                 limit_radps2: float = 0.0, anti_windup: bool = False, update: str = "discrete",
                 backend: "str | None" = None):
        if update not in UPDATES:
            raise ValueError(f"update must be continuous or discrete, got {update!r}")
        #: "discrete" (default): u_ad += eta * e_m every step;  "continuous": u_ad += dt * eta * e_m
        #: (the other reading of eq 82, 1/200 as strong at 200 Hz)
        self.step_gain = float(dt_s) if update == "continuous" else 1.0
        self.eta = float(learning_rate)
        self.dt_s = float(dt_s)
        self.enabled = bool(enabled)
        self.dead_zone = float(dead_zone_radps2)
        self.sigma = float(sigma_per_s)
        self.limit = float(limit_radps2)
        self.anti_windup = bool(anti_windup)
        self._K = kernels_for(backend)
        self._init_state()

    def params(self) -> dict:
        """Its PARAMS block by name."""
        return {"enabled": self.enabled, "eta": self.eta, "step_gain": self.step_gain,
                "dead_zone_radps2": self.dead_zone, "sigma_per_s": self.sigma, "limit_radps2": self.limit,
                "anti_windup": self.anti_windup}

    @property
    def u_ad_radps2(self) -> float:
        return float(self._s[_U])

    @u_ad_radps2.setter
    def u_ad_radps2(self, value: float) -> None:
        self._s[_U] = float(value)

    @property
    def limited(self) -> bool:
        return bool(self._s[_LIM] != 0.0)

    def reset(self, u0_radps2: float = 0.0) -> None:
        self._s[_U] = float(u0_radps2)
        self._s[_LIM] = 0.0

    @property
    def output_radps2(self) -> float:
        """Current bias u_ad (rad/s^2); 0 when disabled."""
        return self.u_ad_radps2 if self.enabled else 0.0

    def adapt(self, e_m_radps2: float, saturation_sign: int = 0) -> float:
        """Advance u_ad one control step with modelling error e_m (rad/s^2); return the new u_ad.

        saturation_sign: +1 if the tail command is saturated at its upper limit (more u_ad
        would push it further), -1 at the lower limit, 0 if free (used only with anti_windup).
        Sign convention: more u_ad -> more commanded nose-up acceleration -> larger i_t demand
        when dM/di_t > 0; the facade passes the sign already mapped to u_ad's direction.
        """
        s = self._s
        s[_U], s[_LIM] = self._K.abc_step(1.0 if self.enabled else 0.0, self.eta, self.step_gain, self.dead_zone,
                                          self.sigma, self.limit, 1.0 if self.anti_windup else 0.0, s[_U],
                                          float(e_m_radps2), float(saturation_sign))
        return float(s[_U]) if self.enabled else 0.0
