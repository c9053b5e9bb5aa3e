"""``orni tail``: Grauer tail forces and moments (Appendix B) at one condition."""
from __future__ import annotations

import math

from orni.cli._modelargs import add_airspeed, airspeed_of, dump_json, finite, print_table
from orni_sim.base.errors import OrniError
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.tail import cm_slope, tail_loads, tail_pitch_moment


def add_arguments(p):
    p.add_argument("--alpha-t-deg", type=finite("--alpha-t-deg"), default=0.0,
                   help="tail angle of attack alpha_body + k i_t (deg); applied as alpha_body = 0, i_t = alpha_t/k")
    add_airspeed(p, "V")
    p.add_argument("--beta-deg", type=finite("--beta-deg"), default=0.0, help="sideslip (deg), default %(default)g")
    p.add_argument("--roll-deg", type=finite("--roll-deg"), default=0.0, help="tail roll angle (deg), default %(default)g")
    p.add_argument("--cm-alpha-scale", type=finite("--cm-alpha-scale"), default=1.0, help="failure scale s_A")
    p.add_argument("--tail-effectiveness", type=finite("--tail-effectiveness"), default=1.0, help="failure scale s_B")
    p.add_argument("--config", default=None, help="aircraft yaml (default: embedded slowhawk.yaml)")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")


def run(args) -> int:
    if abs(args.alpha_t_deg) > 90 or abs(args.beta_deg) > 90:
        raise OrniError("--alpha-t-deg/--beta-deg: must be within +-90 deg")
    ac = load_aircraft(args.config)
    p = ac.tail
    V = airspeed_of(args, ac)
    b = math.radians(args.beta_deg)
    k = p.tail_angle_gain
    it = math.radians(args.alpha_t_deg) / k if k else 0.0
    vel = (V * math.cos(b), V * math.sin(b), 0.0)
    F, M = tail_loads(vel, 0.0, b, it, math.radians(args.roll_deg), p, args.cm_alpha_scale, args.tail_effectiveness)
    _, dM = tail_pitch_moment(V, 0.0, b, it, p, args.cm_alpha_scale, args.tail_effectiveness)
    res = {
        "condition": {"alpha_t_deg": args.alpha_t_deg, "airspeed_fts": V, "beta_deg": args.beta_deg,
                      "roll_deg": args.roll_deg, "tail_angle_it_deg": math.degrees(it),
                      "cm_alpha_scale": args.cm_alpha_scale, "tail_effectiveness": args.tail_effectiveness},
        "force_x_lbf": F[0], "force_y_lbf": F[1], "force_z_lbf": F[2],
        "moment_roll_lbf_ft": M[0], "moment_pitch_lbf_ft": M[1], "moment_yaw_lbf_ft": M[2],
        "dM_dit_lbf_ft_per_rad": dM, "cm_slope_per_rad": cm_slope(V, p),
        "cm_form": p.cm_form, "tail_angle_gain": k,
        "notes": "FRD body axes: +x forward (X<0 is drag), +z down (Z>0 is a download); M<0 nose-down",
    }
    if args.json:
        print(dump_json(res))
    else:
        print_table(res)
    return 0
