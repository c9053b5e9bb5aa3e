"""Aircraft parameters: load and validate ``config/slowhawk.yaml`` into a frozen dataclass.

Thesis US-customary units (ft, slug, lbf, s, rad), body FRD.  Angles given in the yaml in
degrees (``*_deg``) are converted to rad here (``*_rad`` attributes).

    ac = load_aircraft()            # embedded config/slowhawk.yaml
    ac = load_aircraft("my.yaml")   # ConfigError (one line, naming the key) on bad input
"""
from __future__ import annotations

import copy
import dataclasses
import difflib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

from orni_sim.base.configio import Validator, load_yaml
from orni_sim.base.errors import ConfigError
from orni_sim.base.resources import aircraft_file

LBM_PER_SLUG = 32.174  #: lbm per slug (standard gravity in ft/s^2)
#: readings of Table 13's masses (``mass.reading``; docs/model.md sec 3)
MASS_READINGS = ("table13", "physical")
#: where a Cm_alpha failure acts (``tail.cm_alpha_error``; docs/model.md sec 2)
CM_ALPHA_ERRORS = ("about_trim", "whole")


@dataclass(frozen=True)
class AirParams:
    density_slug_ft3: float
    kinematic_viscosity_ft2_s: float
    gravity_fts2: float


@dataclass(frozen=True)
class WingParams:
    chords_ft: tuple            # mean chord of each section, root -> tip (ft)
    semi_span_ft: float
    surface_area_ft2: float
    aspect_ratio: float
    alpha0_rad: float
    eta_s: float
    cmac: float
    stall_angle_rad: float
    crossflow_drag_coeff: float
    flap_amplitude_rad: float   # Gamma
    flap_axis_pitch_rad: float  # theta_a
    chord_pitch_rad: float      # theta_w
    dynamic_twist_deg_per_ft: float  # Beta0 (deg/ft, as Appendix A)
    flap_frequency_hz: float
    moment_wings: float         # total wing moment = moment_wings x Appendix A dM_t
    pitch_rate_in_aero: bool
    load_application: str = "hinge"   # "hinge": each wing's force at its hinge/cg; "strips": each strip's
                                      # force at its own spanwise position on the flapping wing (r x F summed)

    @property
    def n_sections(self) -> int:
        return len(self.chords_ft)

    @property
    def dy_ft(self) -> float:
        """Section width (ft): semi-span / n."""
        return self.semi_span_ft / self.n_sections

    @property
    def ys_ft(self) -> tuple:
        """Section centres along the semi-span (ft): (i - 1/2) dy."""
        dy = self.dy_ft
        return tuple((i + 0.5) * dy for i in range(self.n_sections))


@dataclass(frozen=True)
class TailParams:
    ref_area_ft2: float
    ref_chord_ft: float
    cx0: float
    cx_alpha2: float
    cy_alpha_beta: float
    cz0: float
    cz_alpha: float
    cz_beta: float
    cm0: float
    cm0_scale: float
    cm_alpha: float
    cm_alpha_v_per_fts: float
    cm_beta: float
    cm_beta2: float
    cn_beta: float
    moment_scale: float
    yaw_arm_ft: float
    cm_form: str
    tail_angle_gain: float
    density_slug_ft3: float     # copied from air so tail_loads() needs only TailParams
    # actuator limits (rad, rad/s): the plant rejects a command outside [pitch_min, pitch_max] or
    # |roll| > roll_limit; the controller's inverse saturates at them and rate-limits at pitch_rate_max
    pitch_min_rad: float = -0.8
    pitch_max_rad: float = 0.8
    pitch_rate_max_radps: float = 30.0
    roll_limit_rad: float = 0.5
    # where a Cm_alpha failure (s_A != 1) acts: "whole" scales the whole alpha_body term of the moment;
    # "about_trim" scales it about the trim's cycle-mean alpha, so the failure leaves the trim alone
    # (sec 11.3.1; docs/model.md sec 2).  The plant sets the reference from its trim.
    cm_alpha_error: str = "whole"


@dataclass(frozen=True)
class MassParams:
    body_lbm: float                  # Table 13's "Mass_body 0.75 lbs" (the printed figure; ``reading`` says how it is used)
    wing_lbm: float                  # Table 13's "Mass_wing 0.0912 lbs", each wing
    body_inertia_slug_ft2: tuple     # 3x3 nested tuple, body FRD, about body cg
    wing_inertia_slug_ft2: tuple     # 3x3 nested tuple, wing axes, about wing cg
    hinge_port_ft: tuple
    hinge_stbd_ft: tuple
    wing_cg_port_ft: tuple
    wing_cg_stbd_ft: tuple
    inertia_unit: str
    #: how Table 13's "lbs" masses are read (docs/model.md sec 3): "physical" = pound-mass, m = lbm / 32.174
    #: slug; "table13" = the numbers used as given, as inertial masses in slug beside the inertias in
    #: slug ft^2 (the thesis's model as built).  The weight is the same in both: lbm x g / 32.174 lbf.
    reading: str = "physical"

    @property
    def _lbm_per_slug(self) -> float:
        return LBM_PER_SLUG if self.reading == "physical" else 1.0    # table13: the numbers are the slugs

    @property
    def body_slug(self) -> float:
        """Inertial mass of the body (slug): body_lbm / 32.174 (``physical``) or body_lbm (``table13``)."""
        return self.body_lbm / self._lbm_per_slug

    @property
    def wing_slug(self) -> float:
        """Inertial mass of each wing (slug), read as :attr:`body_slug` is."""
        return self.wing_lbm / self._lbm_per_slug

    @property
    def total_slug(self) -> float:
        """Inertial mass of body + both wings (slug)."""
        return self.body_slug + 2.0 * self.wing_slug


@dataclass(frozen=True)
class SimParams:
    physics_dt_s: float
    substeps: int
    trim_airspeed_fts: float
    trim_mode: str = "airspeed"


@dataclass(frozen=True)
class Aircraft:
    air: AirParams
    wing: WingParams
    tail: TailParams
    mass: MassParams
    sim: SimParams
    source: str = "config/slowhawk.yaml"

    @property
    def weight_accel_fts2(self) -> float:
        """The acceleration the weight gives the inertial mass, W / m (ft/s^2): g under the ``physical``
        mass reading, g / 32.174 under ``table13`` (whose inertial masses are 32.174 x its weights' lbm)."""
        g = self.air.gravity_fts2
        return g if self.mass.reading == "physical" else g / LBM_PER_SLUG

    @property
    def weight_lbf(self) -> float:
        """Weight of body + both wings (lbf): 0.9324 lbf at standard gravity under either mass reading."""
        return self.mass.total_slug * self.weight_accel_fts2

    def replace(self, **sections: Any) -> "Aircraft":
        """Copy with whole sections or dotted fields replaced, e.g. ``ac.replace(**{"mass.wing_cg_port_ft": (0, 0, .1)})``."""
        groups = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for key, val in sections.items():
            if "." in key:
                grp, field = key.split(".", 1)
                groups[grp] = dataclasses.replace(groups[grp], **{field: val})
            else:
                groups[key] = val
        return Aircraft(**groups)


def _diag(v) -> tuple:
    return tuple(tuple(float(v[i]) if i == j else 0.0 for j in range(3)) for i in range(3))


def aircraft_from_mapping(raw: Mapping, source: str = "config") -> Aircraft:
    """Validate a parsed yaml mapping; ConfigError names the first bad key."""
    return _parse(raw, source)[0]


def _parse(raw: Mapping, source: str) -> "tuple[Aircraft, set]":
    """(the Aircraft, the dotted YAML keys it read)."""
    v = Validator(dict(raw), source=source)
    air = AirParams(
        density_slug_ft3=v.number("air.density_slug_ft3", min=0.0, exclusive_min=True, max=0.01),
        kinematic_viscosity_ft2_s=v.number("air.kinematic_viscosity_ft2_s", min=0.0, exclusive_min=True, max=1.0),
        gravity_fts2=v.number("air.gravity_fts2", min=0.0, max=100.0),
    )
    chords = v.vector("wing.chords_ft", len(v.raw("wing.chords_ft")) if isinstance(v.raw("wing.chords_ft"), list) else 12,
                      min=0.0, exclusive_min=True, max=10.0)
    if not 1 <= len(chords) <= 200:
        raise ConfigError(f"{source}: 'wing.chords_ft': needs 1..200 sections, got {len(chords)}")
    d2r = math.pi / 180.0
    wing = WingParams(
        chords_ft=tuple(chords),
        semi_span_ft=v.number("wing.semi_span_ft", min=0.0, exclusive_min=True, max=50.0),
        surface_area_ft2=v.number("wing.surface_area_ft2", min=0.0, exclusive_min=True, max=100.0),
        aspect_ratio=v.number("wing.aspect_ratio", min=0.0, exclusive_min=True, max=100.0),
        alpha0_rad=v.number("wing.alpha0_deg", min=-20.0, max=20.0) * d2r,
        eta_s=v.number("wing.eta_s", min=0.0, max=1.0),
        cmac=v.number("wing.cmac", min=-1.0, max=1.0),
        stall_angle_rad=v.number("wing.stall_angle_deg", min=0.0, exclusive_min=True, max=90.0) * d2r,
        crossflow_drag_coeff=v.number("wing.crossflow_drag_coeff", min=0.0, max=5.0),
        flap_amplitude_rad=v.number("wing.flap_amplitude_deg", min=0.0, max=80.0) * d2r,
        flap_axis_pitch_rad=v.number("wing.flap_axis_pitch_deg", min=-45.0, max=45.0) * d2r,
        chord_pitch_rad=v.number("wing.chord_pitch_deg", min=-45.0, max=45.0) * d2r,
        dynamic_twist_deg_per_ft=v.number("wing.dynamic_twist_deg_per_ft", min=-100.0, max=100.0),
        flap_frequency_hz=v.number("wing.flap_frequency_hz", min=0.0, max=50.0),
        moment_wings=v.number("wing.moment_wings", min=0.0, max=2.0),
        pitch_rate_in_aero=v.boolean("wing.pitch_rate_in_aero", False),
        load_application=v.choice("wing.load_application", ["hinge", "strips"], "hinge"),
    )
    tail = TailParams(
        ref_area_ft2=v.number("tail.ref_area_ft2", min=0.0, exclusive_min=True, max=100.0),
        ref_chord_ft=v.number("tail.ref_chord_ft", min=0.0, exclusive_min=True, max=100.0),
        cx0=v.number("tail.cx0", min=-10, max=10),
        cx_alpha2=v.number("tail.cx_alpha2", min=-10, max=10),
        cy_alpha_beta=v.number("tail.cy_alpha_beta", min=-10, max=10),
        cz0=v.number("tail.cz0", min=-10, max=10),
        cz_alpha=v.number("tail.cz_alpha", min=-10, max=10),
        cz_beta=v.number("tail.cz_beta", min=-10, max=10),
        cm0=v.number("tail.cm0", min=-10, max=10),
        cm0_scale=v.number("tail.cm0_scale", min=-100, max=100),
        cm_alpha=v.number("tail.cm_alpha", min=-100, max=100),
        cm_alpha_v_per_fts=v.number("tail.cm_alpha_v_per_fts", min=-10, max=10),
        cm_beta=v.number("tail.cm_beta", min=-10, max=10),
        cm_beta2=v.number("tail.cm_beta2", min=-10, max=10),
        cn_beta=v.number("tail.cn_beta", min=-10, max=10),
        moment_scale=v.number("tail.moment_scale", min=0.0, max=100.0),
        yaw_arm_ft=v.number("tail.yaw_arm_ft", min=-20.0, max=20.0),
        cm_form=v.choice("tail.cm_form", ["original", "changed"]),
        tail_angle_gain=v.number("tail.tail_angle_gain", min=0.0, max=2.0),
        density_slug_ft3=air.density_slug_ft3,
        pitch_min_rad=v.number("tail.actuator.pitch_min_rad", min=-3.2, max=3.2),
        pitch_max_rad=v.number("tail.actuator.pitch_max_rad", min=-3.2, max=3.2),
        pitch_rate_max_radps=v.number("tail.actuator.pitch_rate_max_radps", min=0.0, exclusive_min=True, max=1e4),
        roll_limit_rad=v.number("tail.actuator.roll_limit_rad", min=0.0, max=3.2),
        cm_alpha_error=v.choice("tail.cm_alpha_error", list(CM_ALPHA_ERRORS), "whole"),
    )
    if not tail.pitch_max_rad > tail.pitch_min_rad:
        raise ConfigError(f"{source}: 'tail.actuator.pitch_max_rad': must be > tail.actuator.pitch_min_rad")
    unit = v.choice("mass.inertia_unit", ["slug_ft2", "lbm_ft2"])
    iscale = 1.0 if unit == "slug_ft2" else 1.0 / LBM_PER_SLUG
    bi = v.vector("mass.body_inertia", 3, min=0.0, exclusive_min=True, max=100.0)
    wi = v.vector("mass.wing_inertia", 3, min=0.0, max=100.0)
    vec = dict(min=-10.0, max=10.0)
    mass = MassParams(
        body_lbm=v.number("mass.body_lbm", min=0.0, exclusive_min=True, max=1000.0),
        wing_lbm=v.number("mass.wing_lbm", min=0.0, max=1000.0),
        body_inertia_slug_ft2=_diag([x * iscale for x in bi]),
        wing_inertia_slug_ft2=_diag([x * iscale for x in wi]),
        hinge_port_ft=tuple(v.vector("mass.hinge_port_ft", 3, **vec)),
        hinge_stbd_ft=tuple(v.vector("mass.hinge_stbd_ft", 3, **vec)),
        wing_cg_port_ft=tuple(v.vector("mass.wing_cg_port_ft", 3, **vec)),
        wing_cg_stbd_ft=tuple(v.vector("mass.wing_cg_stbd_ft", 3, **vec)),
        inertia_unit=unit,
        reading=v.choice("mass.reading", list(MASS_READINGS), "physical"),
    )
    sim = SimParams(
        physics_dt_s=v.number("simulation.physics_dt_s", min=1e-5, max=0.1),
        substeps=v.integer("simulation.substeps", min=1, max=1000),
        trim_airspeed_fts=v.number("simulation.trim_airspeed_fts", min=1.0, max=100.0),
        trim_mode=v.choice("simulation.trim_mode", ["airspeed", "level", "frequency"]),
    )
    v.no_unknown_keys()
    return Aircraft(air=air, wing=wing, tail=tail, mass=mass, sim=sim, source=source), set(v.read)


def load_aircraft(path: "str | Path | None" = None) -> Aircraft:
    """Load and validate the aircraft yaml (default: the embedded ``config/slowhawk.yaml``)."""
    if path is None:
        path = aircraft_file()
    raw = load_yaml(path)
    return aircraft_from_mapping(raw, source=str(path))


def resolve_aircraft(source: str = "", overrides: "Mapping | Iterable | None" = None) -> Aircraft:
    """The aircraft of a run: the YAML at ``source`` ("" = embedded) with ``overrides`` applied.

    An override is a dotted key of the aircraft YAML with a value in the YAML's own units -- the key the
    file has, e.g. ``{"simulation.trim_mode": "frequency", "tail.actuator.pitch_max_rad": 1.0,
    "mass.body_inertia": [0.003, 0.09, 0.09], "wing.flap_amplitude_deg": 30.0}`` -- and the result is
    the file with those values, validated as the file is.  ConfigError (one line naming the key) on a
    key the file does not have or a bad value."""
    path = Path(source) if source else aircraft_file()
    raw = load_yaml(path)
    base, keys = _parse(raw, str(path))
    over = dict(overrides or {})
    if not over:
        return base
    for key in over:
        if key not in keys or "[" in key:
            near = difflib.get_close_matches(str(key), sorted(k for k in keys if "[" not in k), n=1, cutoff=0.6)
            hint = f" (the YAML key is '{near[0]}')" if near else ""
            raise ConfigError(f"aircraft override: '{key}': not a key of {path.name}{hint}")
    try:
        return aircraft_from_mapping(apply_overrides(raw, over), source=str(path))
    except ConfigError as exc:
        raise ConfigError(f"aircraft override: {exc}") from None


def apply_overrides(raw: Mapping, overrides: Mapping) -> dict:
    """A copy of an aircraft YAML mapping with the dotted keys of ``overrides`` set (tuples as lists)."""
    out = copy.deepcopy(dict(raw))
    for key, val in overrides.items():
        parts = str(key).split(".")
        node = out
        for p in parts[:-1]:
            if not isinstance(node.get(p), dict):
                node[p] = {}
            node = node[p]
        node[parts[-1]] = thaw(val)
    return out


def freeze_overrides(overrides: "Mapping | Iterable | None") -> tuple:
    """Aircraft overrides as a run spec holds them: ((YAML key, value), ...) sorted, lists as tuples
    (hashable, so a batch can key its aircraft by them)."""
    return tuple(sorted((str(k), _freeze(v)) for k, v in dict(overrides or {}).items()))


def _freeze(v):
    return tuple(_freeze(x) for x in v) if isinstance(v, (list, tuple)) else v


def thaw(v):
    """An override value as YAML holds it (tuples as lists)."""
    return [thaw(x) for x in v] if isinstance(v, (list, tuple)) else v
