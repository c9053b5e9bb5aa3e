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


#: Table 10 (thesis p. 51): the tail's loads "in an approximately trim condition" (FRD: X drag, Z "lift")
TABLE10 = {"x_lbf": -0.0401, "z_lbf": 0.0385, "m_lbf_ft": -0.4892}
#: the condition that reproduces Table 10 (MODEL_NOTES "Table 10 check"; the thesis does not state it):
#: V = 15.65 ft/s (Table 9's U), tail angle of attack alpha_body + k i_t = 0.10 rad at alpha_body = 0
TABLE10_CONDITION = {"airspeed_fts": 15.65, "tail_alpha_t_rad": 0.10}


def table10_row(F, M, condition: str) -> dict:
    """Our tail X, Z, M beside Table 10's, with the deviations (%: ours / Table 10's - 1, + = larger in size)."""
    ours = {"x_lbf": F[0], "z_lbf": F[2], "m_lbf_ft": M[1]}
    return {"condition": condition, **{f"tail_{k}": v for k, v in ours.items()},
            **{f"deviation_{k.rsplit('_', 2)[0]}_pct": 100.0 * (ours[k] / t - 1.0) for k, t in TABLE10.items()}}


def table10_comparison(ac, qs) -> dict:
    """Table 10 beside the tail loads at its condition (the model check, within 0.3 %) and at our quasi-steady
    trim (a different condition: our trim needs a larger tail angle, so Z and M differ by about 10 %)."""
    V, a_t = TABLE10_CONDITION["airspeed_fts"], TABLE10_CONDITION["tail_alpha_t_rad"]
    k = ac.tail.tail_angle_gain
    F0, M0 = tail_loads((V, 0.0, 0.0), 0.0, 0.0, a_t / k, 0.0, ac.tail)
    F1, M1 = tail_loads((qs.u_fts, 0.0, qs.w_fts), qs.alpha_rad, 0.0, qs.it_rad, 0.0, ac.tail)
    a_q = qs.alpha_rad + k * qs.it_rad
    return {"table10": dict(TABLE10),
            "at_table10_condition": table10_row(F0, M0, f"V = {V:g} ft/s, tail alpha_t = {a_t:g} rad (the condition "
                                                        f"that reproduces Table 10; the thesis does not state it)"),
            "at_quasi_steady_trim": table10_row(F1, M1, f"our quasi-steady trim: V = {qs.airspeed_fts:.4g} ft/s, "
                                                        f"tail alpha_t = {a_q:.4g} rad")}


def run(args) -> int:
    import math

    ac = load_aircraft(args.config)
    tr = periodic_trim(ac, mode=args.mode)
    d = tr.as_dict()
    qs = tr.quasi_steady
    d["quasi_steady"]["tail_alpha_t_rad"] = qs.alpha_rad + ac.tail.tail_angle_gain * qs.it_rad
    d["table10_comparison"] = table10_comparison(ac, qs)
    d["it_deg"] = math.degrees(tr.it_rad)
    if args.json:
        print(dump_json(d))
    else:
        print_table(d)
    return 0
