"""The lane engine (orni.lanes, issue 14 part 4): N closed-loop runs per call of one compiled loop.

* every lane of a mixed sample (PI / PD and their derivative forms, ABC on / off and its options,
  Cm_alpha scale, tail effectiveness, mass, substeps, explicit initial condition, step / ramp / CSV
  pilots, and lanes that diverge while the others fly on) is bit-identical to the SIL loop run in
  Python the way the lockstep graph runs it (plant episode with its command gate, the State through
  the ROS message and back, the mrac node's MRAC, the pilot node's schedule);
* ``Episode.run`` / ``run_scenario`` (``orni sim``) are one lane: the same bits alone or among others,
  in any grouping;
* ``metrics_only`` gives the same metrics without series;
* the python fallback (the same kernel code as plain Python) gives the compiled bits;
* the command gate rejects and holds exactly as ``orni_sim.plant_run.CommandGate``;
* the controller and lane kernels are one source (the plain form is the compiled kernels' code).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from orni_sim.ros.env import ensure_ros_env

ensure_ros_env()

from orni_sim.base import kernelkit  # noqa: E402
from orni_sim.base.errors import ConfigError  # noqa: E402
from orni_sim.plant_run import CommandGate, StepResult, TailLimits  # noqa: E402
from orni_sim.model.kernels import episode as EK  # noqa: E402
from orni_sim.model.backend import kernels as physics_kernels  # noqa: E402
from orni_sim.ros import frames  # noqa: E402
from orni_sim.scenario import diverged_reason  # noqa: E402

from orni_control.core import kernels as CK  # noqa: E402
from orni_control.core.controller import controller_input_from_model  # noqa: E402
from orni_control.core.pilot import CommandSchedule  # noqa: E402

from orni import lane_kernels as LK  # noqa: E402
from orni import lanes as L  # noqa: E402
from orni.lanes import run_scenario  # noqa: E402
from orni.metrics import METRIC_SERIES, compute_metrics  # noqa: E402
from orni.results import SERIES_UNITS  # noqa: E402
from orni.runspec import resolve_run  # noqa: E402
from orni_sim.scenario import parse_scenario  # noqa: E402

DOUBLET = {"type": "doublet", "amplitude_radps": 0.1, "start_s": 1.0, "half_duration_s": 0.75}
REPO = Path(__file__).resolve().parents[1]


def _spec(name, mode="pi", adapt=True, over=None, fail=(), pilot=None, dur=4.0, ic=None, rates=None,
          aircraft_overrides=None, feedback=True):
    raw = {"controller": {"mode": mode, "adaptation": adapt, "feedback": feedback, "overrides": over or {}},
           "duration_s": dur, "failures": list(fail), "pilot": pilot or DOUBLET}
    if ic:
        raw["initial_condition"] = ic
    if rates:
        raw["rates"] = rates
    return resolve_run(parse_scenario(raw, f"{name}.yaml", name), aircraft_overrides=aircraft_overrides)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    """{name: RunSpec}: lanes that differ in every kind of value; two of them diverge."""
    csv = tmp_path_factory.mktemp("lanes") / "q.csv"
    csv.write_text("t_s,q_cmd_radps\n0.0,0.0\n0.8,0.05\n1.6,-0.05\n2.4,0.0\n")
    s = {
        "pi_cma_half_abc": _spec("pi_cma_half_abc", fail=[{"t_s": 0.0, "cm_alpha_scale": 0.5}]),
        "pi_nominal_no_abc": _spec("pi_nominal_no_abc", adapt=False),
        "pd_tail_half_abc": _spec("pd_tail_half_abc", "pd", fail=[{"t_s": 0.0, "tail_effectiveness": 0.5}]),
        "pd_difference_heavy": _spec("pd_difference_heavy", "pd", adapt=False,
                                     over={"pd": {"derivative_source": "difference", "derivative_cutoff_hz": 5.0}},
                                     aircraft_overrides={"mass.body_lbm": 0.03 * 32.174}),
        # the PD with Cm_alpha x -1 on the whole alpha-moment of the physical reading's orbit (alpha_0 = -0.07)
        # departs at 2.1 s (docs/model.md sec 6): this lane stops, the others fly on
        "pd_cma_neg_one_diverges": _spec("pd_cma_neg_one_diverges", "pd", adapt=False,
                                         fail=[{"t_s": 0.0, "cm_alpha_scale": -1.0}],
                                         aircraft_overrides={"mass.reading": "physical", "tail.cm_alpha_error": "whole"}),
        "pi_abc_options_midflight": _spec("pi_abc_options_midflight",
                                          over={"adaptive_bias": {"dead_zone_radps2": 0.05, "sigma_per_s": 0.1,
                                                                  "projection_limit_radps2": 0.3, "anti_windup": True,
                                                                  "learning_rate": 2.0}},
                                          fail=[{"t_s": 1.2, "tail_effectiveness": 0.6},
                                                {"t_s": 0.7, "cm_alpha_scale": 0.0}]),
        "pi_substeps2_step": _spec("pi_substeps2_step", rates={"physics_dt_s": 0.0025, "substeps": 2},
                                   pilot={"type": "step", "amplitude_radps": 0.05, "start_s": 0.5}, dur=3.0),
        "pi_multibody_ramp": _spec("pi_multibody_ramp", over={"inverse": {"inertia_model": "multibody"}},
                                   pilot={"type": "ramp", "slope_radps2": 0.05, "start_s": 0.5, "end_s": 2.0}),
        "pd_csv_pilot": _spec("pd_csv_pilot", "pd", pilot={"type": "csv", "file": str(csv)}, dur=3.0),
        # the lateral loop off with a side-velocity kick: departs at 3.05 s
        "lateral_off_diverges": _spec("lateral_off_diverges", adapt=False, over={"lateral": {"enabled": False}},
                                      ic={"type": "explicit", "v_fts": 0.5}, pilot={"type": "none"}, dur=5.0),
        "open_loop_explicit": _spec("open_loop_explicit", adapt=False, feedback=False,
                                    ic={"type": "explicit", "q_radps": 0.05, "tail_pitch_rad": 0.2}, dur=2.0),
    }
    return s


# ------------------------------------------------------------------ the SIL loop, in Python
def _row(out, st, failures) -> tuple:
    """One sample as the recording holds it (SERIES_UNITS order), from the plant's output and the status."""
    return (out.t_s, *out.vel_body_fts, out.airspeed_fts, out.alpha_rad, out.beta_rad, *out.euler_rad,
            *out.omega_body_radps, out.omega_dot_body_radps2[1], *out.pos_ned_ft, out.flap_angle_rad,
            out.moment_port_lbf_ft[1] + out.moment_stbd_lbf_ft[1], out.moment_tail_lbf_ft[1],
            out.tail_pitch_rad, out.tail_roll_rad,
            st.q_cmd_radps, st.q_model_radps, st.qdot_model_radps2, st.tracking_error_radps, st.u_pid_radps2,
            st.u_ad_radps2, st.v_radps2, st.modelling_error_radps2, st.control_effectiveness_lbf_ft_per_rad,
            st.tail_pitch_cmd_rad, st.tail_roll_cmd_rad, st.sideslip_error_rad,
            st.tail_pitch_saturated, st.tail_pitch_rate_limited, st.tail_roll_saturated,
            st.inverse_guard_active, st.adaptive_bias_limited,
            failures["cm_alpha_scale"], failures["tail_effectiveness"])


def sil_loop(spec, controller=None):
    """The lockstep SIL graph without ROS: the plant node's PlantEpisode (failures, the command gate,
    divergence), the State through frames.plant_output_to_ros -> ros_to_model (the mrac node's input),
    the mrac node's MRAC, the pilot node's CommandSchedule times.  Returns (series, end state, gate)."""
    ac = spec.plant.aircraft()
    ps = spec.plant.episode(spec.plant.build_plant(ac))
    ctrl = controller or spec.controller.build(ac)
    pilot = spec.pilot.build()
    sched = CommandSchedule(pilot, spec.pilot.control_dt_s, 200)
    rows = np.full((spec.plant.n_steps + 1, len(SERIES_UNITS)), np.nan)
    res = StepResult.CONTINUE
    k = 0
    while True:
        out = ps.begin_step()
        inp = controller_input_from_model(frames.ros_to_model(frames.plant_output_to_ros(out)))
        cmd = ctrl.update(inp, pilot.command(sched.t_of(out.step)))
        rows[k] = _row(out, cmd.status, ps.plant.failures)
        if res is StepResult.FINAL:
            break
        ps.gate.offer(out.step, cmd.tail_pitch_rad, cmd.tail_roll_rad, out.step)
        res = ps.advance(*ps.gate.take_answer(out.t_s))
        if res is StepResult.ENDED:
            break
        k += 1
    return {key: rows[:, j].copy() for j, key in enumerate(SERIES_UNITS)}, ps.end, ps.gate


def _same_series(a: dict, b: dict) -> list:
    """Names of the series whose bytes differ (NaN tails included)."""
    assert set(a) == set(b)
    return [k for k in a if np.asarray(a[k], dtype=np.float64).tobytes() != np.asarray(b[k], dtype=np.float64).tobytes()]


@pytest.fixture(scope="module")
def lanes(sample):
    """The whole sample in ONE compiled call."""
    return dict(zip(sample, L.run_lanes(list(sample.values()), lanes_per_call=len(sample), metrics_only=False)))


# ------------------------------------------------------------------ bit-identity
def test_every_lane_is_bit_identical_to_the_sil_loop(sample, lanes):
    diverged = []
    for name, spec in sample.items():
        r = lanes[name]
        ref, end, gate = sil_loop(spec)
        assert _same_series(r.series, ref) == [], name
        assert r.diverged == end.diverged and r.divergence_time_s == end.divergence_time_s, name
        assert r.divergence_reason == end.divergence_reason, name
        assert r.meta["commands_rejected"] == gate.rejected == 0, name
        m = compute_metrics(ref, doublet_window_s=spec.pilot.build().window_s(), diverged=end.diverged,
                            divergence_time_s=end.divergence_time_s)
        assert r.metrics == m, name
        if r.diverged:
            diverged.append(name)
    # the two departing lanes stop alone: their series end in NaN after the departed state, and every
    # other lane of the same call flies its whole duration
    assert sorted(diverged) == ["lateral_off_diverges", "pd_cma_neg_one_diverges"]
    for name in diverged:
        r = lanes[name]
        q = r.series["q_radps"]
        last = int(np.where(np.isfinite(q))[0][-1])
        assert np.all(np.isnan(q[last + 1:])) and last + 1 < len(q)
        assert r.series["t_s"][last] == r.divergence_time_s and r.sim_time_s == r.divergence_time_s
        assert r.divergence_reason in ("|theta| > 1.2 rad", "|alpha| > 1.0 rad")
    assert lanes["pd_cma_neg_one_diverges"].divergence_time_s == pytest.approx(2.25, abs=0.01)
    assert lanes["lateral_off_diverges"].divergence_time_s == pytest.approx(3.875, abs=0.02)
    for name, r in lanes.items():
        if name not in diverged:
            assert np.all(np.isfinite(r.series["q_radps"])) and r.sim_time_s == pytest.approx(
                sample[name].plant.duration_s, abs=1e-9), name
    # the sample really varies what it claims to vary
    s = {n: lanes[n].series for n in lanes}
    assert s["pi_cma_half_abc"]["cm_alpha_scale"][0] == 0.5 and s["pd_tail_half_abc"]["tail_effectiveness"][0] == 0.5
    te = s["pi_abc_options_midflight"]["tail_effectiveness"]
    assert te[239] == 1.0 and te[240] == 0.6                      # onset 1.2 s at step 240
    assert np.max(np.abs(s["pi_nominal_no_abc"]["adaptive_bias_radps2"])) == 0.0
    assert np.max(np.abs(s["pi_cma_half_abc"]["adaptive_bias_radps2"])) > 0.0
    assert np.max(np.abs(s["pi_abc_options_midflight"]["adaptive_bias_radps2"])) <= 0.3
    assert np.max(np.abs(s["pd_csv_pilot"]["q_cmd_radps"])) == pytest.approx(0.05, abs=1e-3)
    assert np.max(s["pi_multibody_ramp"]["q_cmd_radps"]) == pytest.approx(0.075)
    assert lanes["pi_substeps2_step"].control_dt_s == 0.005 and len(s["pi_substeps2_step"]["t_s"]) == 601


def test_episode_and_orni_sim_are_one_lane(sample, lanes):
    """Episode.run / run_scenario (orni sim) give a lane's bits whatever else shares its call, and in
    calls of any size."""
    names = list(sample)
    for name in ("pd_tail_half_abc", "pd_cma_neg_one_diverges"):
        alone = L.run_lane(sample[name])
        assert _same_series(alone.series, lanes[name].series) == [] and alone.metrics == lanes[name].metrics
    small = dict(zip(names, L.run_lanes([sample[n] for n in names], lanes_per_call=3, metrics_only=False)))
    for n in names:
        assert _same_series(small[n].series, lanes[n].series) == [], n
        assert small[n].metrics == lanes[n].metrics and small[n].divergence_reason == lanes[n].divergence_reason
    r = run_scenario("default")
    assert r.sim_time_s == pytest.approx(30.0, abs=1e-9) and not r.diverged and r.meta["commands_rejected"] == 0
    # `orni sim default` with the issue-22 model (Table 13's masses, hinge loads, Cm_alpha about the trim,
    # per-step ABC; 2026-12-21): a change of any number of the default run shows here
    assert r.metrics["rms_tracking_error_radps"] == pytest.approx(0.0024774913719461246, rel=1e-12)


def test_metrics_only_gives_the_same_metrics_without_series(sample, lanes):
    specs = list(sample.values())
    mo = L.run_lanes(specs, lanes_per_call=4, metrics_only=True)
    for name, r in zip(sample, mo):
        assert r.series == {} and r.metrics == lanes[name].metrics, name
        assert (r.diverged, r.divergence_time_s, r.sim_time_s) == (lanes[name].diverged, lanes[name].divergence_time_s,
                                                                    lanes[name].sim_time_s)
        assert r.wall_time_s > 0.0
    assert [r.metrics for r in L.run_lanes(specs[:2])] == [lanes[n].metrics for n in list(sample)[:2]]   # the default
    assert L.run_lanes(specs[:1])[0].series == {} and "compiled" in L.ENGINE
    # compute_metrics reads nothing else when the window is given
    full = lanes["pi_cma_half_abc"].series
    sub = {k: full[k] for k in METRIC_SERIES}
    assert compute_metrics(sub, doublet_window_s=(1.0, 2.5)) == compute_metrics(full, doublet_window_s=(1.0, 2.5))


def test_python_fallback_gives_the_compiled_bits(sample, lanes):
    """docs/model.md sec 7: the kernels' plain-Python form is bit-identical to numba (measured here on
    whole closed-loop lanes: max |difference| 0, every series, every metric)."""
    names = ["pd_tail_half_abc", "pd_cma_neg_one_diverges", "pi_abc_options_midflight"]
    specs = []
    for n in names:
        sp = sample[n]
        specs.append(sp if n.endswith("diverges") else _shorten(sp, 1.5))
    py = L.run_lanes(specs, backend="python", metrics_only=False)
    nb = L.run_lanes(specs, backend="numba", metrics_only=False)
    for n, a, b in zip(names, py, nb):
        assert _same_series(a.series, b.series) == [], n
        assert a.metrics == b.metrics and a.divergence_time_s == b.divergence_time_s, n


_NO_NUMBA_RUN = textwrap.dedent("""
    import dataclasses, hashlib, json
    import numpy as np
    from orni_sim.base import kernelkit
    from orni_control.core import kernels as CK
    from orni import lane_kernels as LK
    from orni.lanes import run_lanes
    from orni.runspec import resolve_run
    assert kernelkit.NUMBA_ERROR and not hasattr(CK.mrac_step, "py_func") and not hasattr(LK.run_lane, "py_func")
    assert CK.kernels("python") is CK and LK.kernels("numba") is LK
    sp = resolve_run("pd_tail_half_abc")
    sp = dataclasses.replace(sp, plant=dataclasses.replace(sp.plant, duration_s=0.5),
                             pilot=dataclasses.replace(sp.pilot, duration_s=0.5))
    r = run_lanes([sp], metrics_only=False)[0]
    print(json.dumps({"sha": hashlib.sha256(np.array([r.series[k] for k in sorted(r.series)]).tobytes()).hexdigest(),
                      "alpha": r.metrics["max_abs_alpha_rad"]}))
""")


def test_without_numba_the_same_kernel_source_runs_as_plain_python(tmp_path):
    """numba missing (a stub that fails to import): the controller and lane kernels are the plain
    functions themselves, one warning line, and a lane gives the compiled bits."""
    fake = tmp_path / "fake" / "numba"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('No module named numba (test stub)')\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path / "fake"), str(REPO), str(REPO / "orni_sim"),
                                         str(REPO / "orni_control")] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.pop("ORNI_BACKEND", None)
    r = subprocess.run([sys.executable, "-c", _NO_NUMBA_RUN], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    warn = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(warn) == 1 and warn[0].startswith("orni: warning: numba unavailable"), r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    sp = _shorten(resolve_run("pd_tail_half_abc"), 0.5)
    mine = L.run_lanes([sp], backend="numba", metrics_only=False)[0]
    sha = hashlib.sha256(np.array([mine.series[k] for k in sorted(mine.series)]).tobytes()).hexdigest()
    assert got["sha"] == sha and got["alpha"] == mine.metrics["max_abs_alpha_rad"] is not None


def _shorten(spec, duration_s):
    return dataclasses.replace(spec, plant=dataclasses.replace(spec.plant, duration_s=duration_s),
                               pilot=dataclasses.replace(spec.pilot, duration_s=duration_s))


# ------------------------------------------------------------------ the command gate
def test_rejected_commands_are_held_and_counted_like_the_plant_gate(sample):
    """A controller whose inverse may ask beyond the plant's limits (its own limits widened to +-3 rad, a
    stiff PI): the lane rejects exactly the commands CommandGate rejects, flies the held command, and
    counts them; the series equal the SIL loop's with the same controller."""
    spec = _spec("wide", over={"pi": {"kp_per_s": 60.0}}, pilot={"type": "step", "amplitude_radps": 1.5,
                                                                  "start_s": 0.2}, dur=1.5)
    lane = L.pack_lane(spec)
    lane.cp[CK.CP_INV_MIN_RAD], lane.cp[CK.CP_INV_MAX_RAD] = -3.0, 3.0
    rows, row0, res, _ = L._call([lane], L.SERIES_KEYS, "numba")
    got = {k: rows[:lane.n_rows, j] for j, k in enumerate(L.SERIES_KEYS)}
    ctrl = spec.controller.build()
    ctrl._cp[CK.CP_INV_MIN_RAD], ctrl._cp[CK.CP_INV_MAX_RAD] = -3.0, 3.0
    ref, end, gate = sil_loop(spec, controller=ctrl)
    assert gate.rejected > 10 and res[0, LK.LR_REJECTED] == gate.rejected
    assert _same_series(got, ref) == []
    cmd, applied = ref["tail_pitch_cmd_rad"], ref["tail_pitch_rad"]
    bad = np.where((cmd[:-1] > 1.4) | (cmd[:-1] < -0.8))[0]            # beyond tail.actuator
    assert len(bad) == gate.rejected and np.all((applied[bad + 1] <= 1.4) & (applied[bad + 1] >= -0.8))
    assert np.all(applied[bad + 1] == applied[bad])               # the last valid command held
    limits = TailLimits.of(spec.plant.aircraft())
    assert limits.pitch_max_rad == 1.4 and isinstance(gate, CommandGate)


def test_divergence_reason_is_the_plant_episodes(sample, lanes):
    r = lanes["pd_cma_neg_one_diverges"]
    ac = sample["pd_cma_neg_one_diverges"].plant.aircraft()
    assert r.divergence_reason == "|theta| > 1.2 rad"
    p = sample["pd_cma_neg_one_diverges"].plant.build_plant(ac)
    assert diverged_reason(p.reset()) == ""


# ------------------------------------------------------------------ bad input
def test_bad_lane_input_is_a_one_line_error(sample):
    spec = sample["pi_nominal_no_abc"]
    with pytest.raises(ConfigError, match="lanes_per_call"):
        L.run_lanes([spec], lanes_per_call=0)
    with pytest.raises(ConfigError, match="duration_s"):
        L.run_lanes([_shorten(spec, 0.0)])
    assert L.run_lanes([]) == []


# ------------------------------------------------------------------ one source
@pytest.mark.parametrize("mod", [CK, LK], ids=["controller", "lanes"])
def test_plain_form_is_the_compiled_kernels_code(mod):
    """The python form is not a transcription: each plain kernel is the compiled kernel's code object,
    and every kernel -- or kernel module, through its alias -- it calls is bound to the plain twin."""
    plain_of = {"_sk": physics_kernels("python"), "_ek": EK.plain, "_ck": CK.kernels("python")}
    py, nb = mod.kernels("python"), mod.kernels("numba")
    assert nb is mod and py is not nb and len(mod.kernel.names) >= 4
    aliases = set()
    for name in mod.kernel.names:
        f, d = getattr(py, name), getattr(nb, name)
        assert f.__code__ is d.py_func.__code__, name
        for callee in f.__code__.co_names:
            if callee in mod.kernel.names:
                assert f.__globals__[callee] is getattr(py, callee), (name, callee)
            if callee in plain_of:
                assert f.__globals__[callee] is plain_of[callee], (name, callee)
                aliases.add(callee)
    assert aliases == ({"_sk"} if mod is CK else {"_sk", "_ek", "_ck"})
    assert not hasattr(plain_of["_sk"].step_eval, "signatures") and not hasattr(plain_of["_ck"].mrac_step, "signatures")


def test_classes_call_the_kernels(sample):
    """The MRAC and its parts run the kernels: the MRAC's state vector is what its parts show."""
    spec = sample["pi_cma_half_abc"]
    ctrl = spec.controller.build()
    out = spec.plant.build_plant().reset()
    inp = controller_input_from_model(frames.controller_view(out))
    for _ in range(5):
        ctrl.update(inp, 0.1)
    assert ctrl.pid.integral_rad == ctrl._cs[CK.CS_PI_INTEGRAL_RAD] != 0.0
    assert ctrl.ref.q_m_radps == ctrl._cs[CK.CS_REF_Q_M_RADPS] > 0.0
    assert ctrl.abc.u_ad_radps2 == ctrl._cs[CK.CS_ABC_U_AD_RADPS2]
    assert ctrl.inverse._prev[0] == ctrl._cs[CK.CS_INV + CK.IS_PREV] == inp.airspeed_fts
    assert ctrl.it_prev == ctrl._cs[CK.CS_IT_PREV_RAD]


def test_kernel_caches_depend_on_the_kernels_they_call():
    """numba keys a cache on its own file only: every kernel module's cache is stamped with the content of
    every kernel file it calls, transitively: editing any file of the flight model (orni_sim/model/kernels/)
    recompiles the controller and the lane loop, editing the wing or the layouts recompiles the dynamics."""
    SK = physics_kernels("numba")
    f = {p.__name__.rsplit(".", 1)[1]: os.path.abspath(p.__file__) for p in SK.PARTS}
    offsets = str(Path(kernelkit.__file__).resolve().with_name("layout.py"))    # orni_sim.base.layout
    model = set(f.values()) | {os.path.abspath(SK.__file__), offsets}
    assert len(model) == 7 and len({Path(p).parent for p in model}) == 2
    assert set(kernelkit.dependency_files(CK.__file__)) >= model
    assert set(kernelkit.dependency_files(LK.__file__)) >= model | {os.path.abspath(EK.__file__),
                                                                    os.path.abspath(CK.__file__)}
    # the layouts the compiled code's offsets come from are dependencies too (editing one recompiles)
    import orni.results as R
    from orni_control.core import controller as CT, indi as ND
    from orni_sim.ros import frames as FR
    tables = {os.path.abspath(m.__file__) for m in (CT, R, FR)}
    assert set(kernelkit.dependency_files(LK.__file__)) >= tables
    assert os.path.abspath(CT.__file__) in kernelkit.dependency_files(CK.__file__)
    assert os.path.abspath(CT.__file__) in kernelkit.dependency_files(ND.__file__)
    assert set(kernelkit.dependency_files(f["dynamics"])) == {f["layout"], f["wing"], f["tail"], f["multibody"],
                                                              offsets}
    assert set(kernelkit.dependency_files(f["wing"])) == {f["layout"], offsets}
    for k, n in ((LK.run_lanes, 12), (SK.step_eval_cached, 5), (SK.wing_loads, 2)):
        loc = k._cache._impl.locator
        assert type(loc).__name__ == "_DependentLocator"
        stamp = loc.get_source_stamp()
        assert len(stamp[1]) == n and all(len(h) == 64 for _, h in stamp[1])
        assert {p for p, _ in stamp[1]} == set(kernelkit.dependency_files(k.py_func.__code__.co_filename))
    assert math.isfinite(LK.TWO_PI)
