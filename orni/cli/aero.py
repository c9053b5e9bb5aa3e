"""``orni aero``: cycle statistics of the DeLaurier wing (both wings, Appendix A) at one flight condition."""
from __future__ import annotations

import math

from orni.cli._modelargs import add_airspeed, airspeed_of, default_aircraft, dump_json, finite, print_table
from orni_sim.base.errors import OrniError
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.wing_mst import WingMST


def add_arguments(p):
    ac = default_aircraft()
    p.add_argument("--freq-hz", type=finite("--freq-hz", 0.0), default=None,
                   help=f"flapping frequency (Hz); default: the config's wing.flap_frequency_hz "
                        f"({ac.wing.flap_frequency_hz:g} in the embedded slowhawk.yaml)")
    add_airspeed(p, "U")
    p.add_argument("--alpha-deg", type=finite("--alpha-deg"), default=0.0,
                   help="body angle of attack (deg), default %(default)g")
    p.add_argument("--points", type=int, default=720, help="phase samples per cycle (default %(default)d)")
    p.add_argument("--config", default=None, help="aircraft yaml (default: embedded slowhawk.yaml)")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")


def run(args) -> int:
    if not 8 <= args.points <= 100000:
        raise OrniError(f"--points: must be in 8..100000, got {args.points}")
    if abs(args.alpha_deg) > 45:
        raise OrniError(f"--alpha-deg: must be within +-45 deg, got {args.alpha_deg}")
    ac = load_aircraft(args.config)
    w = ac.wing
    f = w.flap_frequency_hz if args.freq_hz is None else args.freq_hz
    V = airspeed_of(args, ac)
    wing = WingMST(w, ac.air)
    cy = wing.cycle(V, math.radians(args.alpha_deg), f, n=args.points)
    L, T, M = cy["lift_lbf"], cy["thrust_lbf"], cy["moment_lbf_ft"]
    res = {
        "condition": {"freq_hz": f, "airspeed_fts": V, "alpha_body_deg": args.alpha_deg,
                      "phase_points": args.points},
        "lift_mean_lbf": float(L.mean()), "lift_min_lbf": float(L.min()), "lift_max_lbf": float(L.max()),
        "thrust_mean_lbf": float(T.mean()), "thrust_min_lbf": float(T.min()), "thrust_max_lbf": float(T.max()),
        "moment_mean_lbf_ft": float(M.mean()), "moment_min_lbf_ft": float(M.min()), "moment_max_lbf_ft": float(M.max()),
        "attached_fraction_mean": float(cy["attached_fraction"].mean()),
        "weight_lbf": ac.weight_lbf,
        "wing_parameters": {
            "flap_amplitude_deg": math.degrees(w.flap_amplitude_rad),
            "flap_axis_pitch_deg": math.degrees(w.flap_axis_pitch_rad),
            "chord_pitch_deg": math.degrees(w.chord_pitch_rad),
            "dynamic_twist_deg_per_ft": w.dynamic_twist_deg_per_ft,
            "alpha0_deg": math.degrees(w.alpha0_rad), "eta_s": w.eta_s, "cmac": w.cmac,
            "stall_angle_deg": math.degrees(w.stall_angle_rad), "crossflow_drag_coeff": w.crossflow_drag_coeff,
            "semi_span_ft": w.semi_span_ft, "n_sections": w.n_sections, "section_width_ft": w.dy_ft,
            "section_centres_ft": list(w.ys_ft), "chords_ft": list(w.chords_ft),
            "surface_area_ft2": w.surface_area_ft2, "aspect_ratio": w.aspect_ratio,
            "moment_wings": w.moment_wings, "density_slug_ft3": ac.air.density_slug_ft3,
            "kinematic_viscosity_ft2_s": ac.air.kinematic_viscosity_ft2_s,
        },
        "notes": "lift/thrust/moment: both wings, wind axes (Appendix A); moment = moment_wings x dM_t, + nose-up",
    }
    if args.json:
        print(dump_json(res))
    else:
        print_table(res)
    return 0
