"""``orni trim``: quasi-steady and periodic (limit-cycle) trim of the flapping aircraft."""
from __future__ import annotations

from orni.cli._modelargs import default_aircraft, dump_json, print_table
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.tail import tail_loads
from orni_sim.model.trim import TRIM_MODES, periodic_trim


def add_arguments(p):
    sim = default_aircraft().sim
    p.add_argument("--mode", choices=TRIM_MODES, default=None,
                   help=f"periodic trim condition; default: the config's simulation.trim_mode ({sim.trim_mode} in "
                        f"the embedded slowhawk.yaml). level: the config's flapping frequency, level flight, airspeed "
                        f"free; airspeed: the frequency and a cycle-mean airspeed of simulation.trim_airspeed_fts "
                        f"({sim.trim_airspeed_fts:g} ft/s), climb free; frequency: level at that airspeed, the "
                        f"frequency solved")
    p.add_argument("--config", default=None, help="aircraft yaml (default: embedded slowhawk.yaml)")
    p.add_argument("--json", action="store_true", help="print JSON on stdout")


def run(args) -> int:
    import math

    ac = load_aircraft(args.config)
    tr = periodic_trim(ac, mode=args.mode)
    d = tr.as_dict()
    qs = tr.quasi_steady
    a_t = qs.alpha_rad + ac.tail.tail_angle_gain * qs.it_rad
    d["quasi_steady"]["tail_alpha_t_rad"] = a_t
    F, M = tail_loads((qs.u_fts, 0.0, qs.w_fts), qs.alpha_rad, 0.0, qs.it_rad, 0.0, ac.tail)
    d["table10_comparison"] = {"condition": "quasi-steady trim", "tail_x_lbf": F[0], "table10_drag_lbf": -0.0401,
                               "tail_z_lbf": F[2], "table10_lift_lbf": 0.0385,
                               "tail_m_lbf_ft": M[1], "table10_m_lbf_ft": -0.4892}
    d["it_deg"] = math.degrees(tr.it_rad)
    if args.json:
        print(dump_json(d))
    else:
        print_table(d)
    return 0
