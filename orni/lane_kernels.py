"""THE closed loop of a batch run, compiled: N lanes (scenarios) per call (``orni.lanes`` drives it).

Per lane and control step k (t_k accumulated as the plant accumulates it), :func:`run_lane` runs exactly
the loop ``orni_sim.plant_run.PlantEpisode`` + the mrac node + the pilot node run in lockstep:

1. the failures due at t_k (``orni_sim.model.kernels.episode.failure_due``, alias ``_ek``; NaN = leave
   that scale unchanged);
2. the controller's view of state k (:func:`_view`): every value through its ROS field and back
   (``_ek.ros_round_trip`` with the ``orni_sim.ros.frames`` factors: the bits the mrac node reads), the
   Euler angles of the quaternion (``orni_sim.model.kernels.quat_to_euler``, alias ``_sk``, as ``Plant``);
3. the pilot's q_cmd(t_k) (``orni_control.core.kernels.pilot_command``, alias ``_ck``) and ONE call of the
   lane's controller step ``step`` (a function of ``orni_control.core.controller.STEP_SIGNATURE``: the
   MRAC's ``mrac_step``, INDI's step, or a controller's Python ``update`` in :func:`python_lanes`);
4. the sample recorded (:func:`_record`; columns of ``orni.results.SERIES_UNITS``; ``col`` maps each
   series to its column, -1 = not kept);
5. unless the run ends here (state k = n_steps, or a divergence at state k): the command gate (a
   command outside the actuator limits, NaN or inf, is rejected and counted, the last valid one is
   held: ``_sk.command_within_limits``), then ONE control step of the plant (``_sk.step_eval_cached``:
   the substeps' RK4 with stall location, the outputs and the wing cache) and the divergence check
   (``_ek.divergence_code``); a departed state is recorded (steps 1-4) and the lane stops -- the
   other lanes of the call (:func:`run_lanes`) go on.

Every function called here is the one implementation of its equation; this file holds only the
loop and the packing layout.  The plain-Python form (:func:`kernels` ``("python")``) is the same code
objects calling the plain twins of every kernel module.

Per-lane inputs (rows of 2-D arrays; lanes may differ in every value):
``step`` (the controller's step function), ``lf`` (:data:`LANE_FLOATS`), ``P`` (flight-model parameter vector, zero-padded to the widest lane: the
kernels read only their ``n`` sections), ``Pc`` (the controller's nominal vector), ``cp`` / ``cs``
(controller parameters / state), ``x`` (the initial 14-state), ``pp`` / ``tab`` (pilot), ``fail``
(``[t_s, cm_alpha_scale, tail_effectiveness]`` rows sorted by onset, NaN = unchanged).
Outputs: ``rows[row0[l] + k]`` for k = 0 .. n_steps (the series; the samples a lane never reached are set
to NaN), ``res`` (:data:`LANE_RESULTS`).  Every offset comes from a declared layout (``orni_sim.base.layout``).
"""
from __future__ import annotations

import math
import sys

import numpy as np

from orni_sim.base.kernelkit import KernelSet
from orni_sim.base.layout import F, Layout
from orni_sim.model import kernels as _sk
from orni_sim.model.backend import kernels as _physics_kernels, resolve_backend
from orni_sim.model.kernels import episode as _ek
from orni_sim.ros import frames
from orni_sim.ros.frames import FT_TO_M, LBFFT_TO_NM, M_TO_FT, NM_TO_LBFFT, STATUS_FLAGS, STATUS_SCHEMA

from orni_control.core import kernels as _ck
from orni_control.core import controller as _controller
from orni_control.core.controller import STATUS, STEP_SIGNATURE

from orni import results as _results
from orni.results import SERIES

# stamped with every file its compiled code reads: the kernels it calls, and the layouts and tables the
# offsets and the status-to-series columns come from (controller.py, results.py, frames.py)
kernel = KernelSet(__name__, __file__, depends_on=(_sk, _ek, _ck, _controller, _results, frames))

TWO_PI = 2.0 * math.pi

# ---------------------------------------------------------------- per-lane floats and results
LANE_FLOATS = Layout("lane floats", [
    F("dt", unit="s", doc="physics step"), F("substeps", kind="int"), F("cdt", unit="s", doc="control step"),
    F("omega", unit="rad/s", doc="flap angular frequency 2 pi f, exactly Plant._params"), F("flap_hz", unit="Hz"),
    F("nsteps", kind="int"), F("t0", unit="s"), F("it0", unit="rad"), F("roll0", unit="rad"),
    F("pitch_min", unit="rad"), F("pitch_max", unit="rad"), F("roll_limit", unit="rad"),
    F("nfail", kind="int"), F("stop_on_divergence", kind="flag"), F("locate_stall", kind="flag"),
    F("div_alpha", unit="rad"), F("div_theta", unit="rad"), F("div_q", unit="rad/s"),
    F("div_vmin", unit="ft/s"), F("div_vmax", unit="ft/s")])
LANE_RESULTS = Layout("lane results", [
    F("rows", kind="int", doc="samples written"), F("end", kind="code", doc="END_*"), F("div_code", kind="code"),
    F("div_t", unit="s"), F("rejected", kind="int"), F("t_last", unit="s"), F("bad_it", unit="rad"),
    F("bad_roll", unit="rad")])
LANE_FLOATS.export(globals(), "LF_")
LANE_RESULTS.export(globals(), "LR_")
#: how a lane ended (LR_END)
END_SCENARIO, END_DIVERGENCE, END_BAD_COMMAND, END_PLANT_ERROR = range(4)

# ---------------------------------------------------------------- the recorded series
SERIES.export(globals(), "S_")
N_SERIES = N_S
#: the series a step's status fills: (STATUS offset, series column), from the one ROS mapping
#: (orni_sim.ros.frames.STATUS_SCHEMA: status field -> series key; the flags keep their names)
_ST_PAIRS = [(STATUS.offset(attr), SERIES.offset(key)) for _w, attr, key, _s, _f in STATUS_SCHEMA if key] + \
    [(STATUS.offset(f), SERIES.offset(f)) for f in STATUS_FLAGS]
ST_SRC = np.array([a for a, _ in _ST_PAIRS], dtype=np.int64)
ST_COL = np.array([b for _, b in _ST_PAIRS], dtype=np.int64)


@kernel
def _put(rows, r, col, j, value):
    c = col[j]
    if c >= 0:
        rows[r, c] = value


@kernel
def _view(x, lo, euler, k, t, flap_hz, it_app, roll_app, inp):
    """The controller input of state k as the mrac node rebuilds it from the State message (INPUT)."""
    rt = _ek.ros_round_trip
    inp[_ck.IN_STEP] = k
    inp[_ck.IN_T_S] = t
    inp[_ck.IN_VEL_BODY_FTS_U] = rt(x[7], FT_TO_M, M_TO_FT)
    inp[_ck.IN_VEL_BODY_FTS_V] = rt(x[8], FT_TO_M, M_TO_FT)
    inp[_ck.IN_VEL_BODY_FTS_W] = rt(x[9], FT_TO_M, M_TO_FT)
    inp[_ck.IN_OMEGA_BODY_RADPS_P] = x[10]
    inp[_ck.IN_OMEGA_BODY_RADPS_Q] = x[11]
    inp[_ck.IN_OMEGA_BODY_RADPS_R] = x[12]
    inp[_ck.IN_OMEGA_DOT_BODY_RADPS2_P] = lo[_sk.O_WDOT]
    inp[_ck.IN_OMEGA_DOT_BODY_RADPS2_Q] = lo[_sk.O_WDOT + 1]
    inp[_ck.IN_OMEGA_DOT_BODY_RADPS2_R] = lo[_sk.O_WDOT + 2]
    inp[_ck.IN_EULER_RAD_PHI] = euler[0]
    inp[_ck.IN_EULER_RAD_THETA] = euler[1]
    inp[_ck.IN_EULER_RAD_PSI] = euler[2]
    inp[_ck.IN_AIRSPEED_FTS] = rt(lo[_sk.O_V], FT_TO_M, M_TO_FT)
    inp[_ck.IN_ALPHA_RAD] = lo[_sk.O_ALPHA]
    inp[_ck.IN_BETA_RAD] = lo[_sk.O_BETA]
    inp[_ck.IN_FLAP_ANGLE_RAD] = lo[_sk.O_GAMMA]
    inp[_ck.IN_FLAP_RATE_RADPS] = lo[_sk.O_GD]
    inp[_ck.IN_FLAP_PHASE_RAD] = x[13] % TWO_PI
    inp[_ck.IN_FLAP_FREQ_HZ] = flap_hz
    for i in range(3):
        inp[_ck.IN_MOMENT_PORT_LBF_FT + i] = rt(lo[_sk.O_M_PORT + i], LBFFT_TO_NM, NM_TO_LBFFT)
        inp[_ck.IN_MOMENT_STBD_LBF_FT + i] = rt(lo[_sk.O_M_STBD + i], LBFFT_TO_NM, NM_TO_LBFFT)
        inp[_ck.IN_MOMENT_TAIL_LBF_FT + i] = rt(lo[_sk.O_M_TAIL + i], LBFFT_TO_NM, NM_TO_LBFFT)
    inp[_ck.IN_TAIL_PITCH_RAD] = it_app
    inp[_ck.IN_TAIL_ROLL_RAD] = roll_app


@kernel
def _record(rows, r, col, t, x, lo, euler, it_app, roll_app, st, cma, te):
    """One sample of every series (orni.results.SERIES, by name; thesis units, FRD)."""
    _put(rows, r, col, S_T_S, t)
    _put(rows, r, col, S_U_FTS, x[7])
    _put(rows, r, col, S_V_FTS, x[8])
    _put(rows, r, col, S_W_FTS, x[9])
    _put(rows, r, col, S_AIRSPEED_FTS, lo[_sk.O_V])
    _put(rows, r, col, S_ALPHA_RAD, lo[_sk.O_ALPHA])
    _put(rows, r, col, S_BETA_RAD, lo[_sk.O_BETA])
    _put(rows, r, col, S_PHI_RAD, euler[0])
    _put(rows, r, col, S_THETA_RAD, euler[1])
    _put(rows, r, col, S_PSI_RAD, euler[2])
    _put(rows, r, col, S_P_RADPS, x[10])
    _put(rows, r, col, S_Q_RADPS, x[11])
    _put(rows, r, col, S_R_RADPS, x[12])
    _put(rows, r, col, S_QDOT_RADPS2, lo[_sk.O_WDOT + 1])
    _put(rows, r, col, S_X_NED_FT, x[0])
    _put(rows, r, col, S_Y_NED_FT, x[1])
    _put(rows, r, col, S_Z_NED_FT, x[2])
    _put(rows, r, col, S_FLAP_ANGLE_RAD, lo[_sk.O_GAMMA])
    _put(rows, r, col, S_WING_MOMENT_LBF_FT, lo[_sk.O_M_PORT + 1] + lo[_sk.O_M_STBD + 1])
    _put(rows, r, col, S_TAIL_MOMENT_LBF_FT, lo[_sk.O_M_TAIL + 1])
    _put(rows, r, col, S_TAIL_PITCH_RAD, it_app)
    _put(rows, r, col, S_TAIL_ROLL_RAD, roll_app)
    for j in range(len(ST_SRC)):
        _put(rows, r, col, ST_COL[j], st[ST_SRC[j]])
    _put(rows, r, col, S_CM_ALPHA_SCALE, cma)
    _put(rows, r, col, S_TAIL_EFFECTIVENESS, te)


@kernel
def run_lane(step, lf, P, Pc, cp, cs, x0, pp, tab, fail, col, rows, row0, res):
    """One lane from its initial state to its end (see the module docstring); results into ``res``.
    ``step``: the controller's step (``controller.STEP_SIGNATURE``) on its ``cp`` / ``cs``."""
    dt = lf[LF_DT]
    nsub = np.int64(lf[LF_SUBSTEPS])
    cdt = lf[LF_CDT]
    om = lf[LF_OMEGA]
    flap_hz = lf[LF_FLAP_HZ]
    nsteps = np.int64(lf[LF_NSTEPS])
    nfail = np.int64(lf[LF_NFAIL])
    pmin = lf[LF_PITCH_MIN]
    pmax = lf[LF_PITCH_MAX]
    rlim = lf[LF_ROLL_LIMIT]
    stop_div = lf[LF_STOP_ON_DIVERGENCE] != 0.0
    locate = lf[LF_LOCATE_STALL] != 0.0
    inp = np.empty(_ck.N_IN)
    st = np.empty(_ck.N_ST)
    lo = np.empty(_sk.N_OUT)
    euler = np.empty(3)
    x = x0.copy()
    t = lf[LF_T0]
    it_app = lf[LF_IT0]
    roll_app = lf[LF_ROLL0]
    cma = 1.0
    te = 1.0
    wc = np.zeros(_sk.wing_cache_size(np.int64(P[_sk.I_N])))     # the wing cache (step_eval_cached)
    _sk.evaluate_c(P, x, (it_app, roll_app, cma, te, om), lo, wc, 1.0)
    euler[0], euler[1], euler[2] = _sk.quat_to_euler(x[3], x[4], x[5], x[6])
    fi = np.int64(0)
    rejected = 0.0
    final = False
    end = END_SCENARIO
    res[LR_DIV_CODE] = 0.0
    res[LR_DIV_T] = np.nan
    res[LR_BAD_IT] = np.nan
    res[LR_BAD_ROLL] = np.nan
    k = np.int64(0)
    written = np.int64(0)
    while True:
        # 1. failures due at t_k (they act from the next physics step)
        while fi < nfail and _ek.failure_due(fail[fi, 0], t):
            if not math.isnan(fail[fi, 1]):
                cma = fail[fi, 1]
            if not math.isnan(fail[fi, 2]):
                te = fail[fi, 2]
            fi += 1
        # 2.-3. the controller answers state k with the pilot's command for t_k
        _view(x, lo, euler, k, t, flap_hz, it_app, roll_app, inp)
        step(cp, cs, Pc, inp, _ck.pilot_command(pp, tab, t), st)
        # 4. the sample
        _record(rows, row0 + k, col, t, x, lo, euler, it_app, roll_app, st, cma, te)
        written = k + 1
        res[LR_ROWS] = written
        res[LR_T_LAST] = t
        if final or k >= nsteps:
            break
        # 5. the command gate, one control step, the divergence check
        it_c = st[_ck.ST_TAIL_PITCH_CMD_RAD]
        roll_c = st[_ck.ST_TAIL_ROLL_CMD_RAD]
        if _sk.command_within_limits(it_c, roll_c, pmin, pmax, rlim):
            it_app = it_c
            roll_app = roll_c
        else:
            rejected += 1.0
            if not _sk.command_within_limits(it_app, roll_app, pmin, pmax, rlim):
                # the held command itself is outside the limits (an initial condition): the plant refuses it
                end = END_BAD_COMMAND
                res[LR_BAD_IT] = it_app
                res[LR_BAD_ROLL] = roll_app
                res[LR_DIV_T] = t + cdt
                break
        try:
            x = _sk.step_eval_cached(P, x, dt, nsub, (it_app, roll_app, cma, te, om), locate, lo, wc)
        except Exception:  # noqa: BLE001 -- a plant error ends this lane only (PlantEpisode.advance)
            end = END_PLANT_ERROR
            res[LR_DIV_T] = t + cdt
            break
        t = t + cdt
        k += 1
        euler[0], euler[1], euler[2] = _sk.quat_to_euler(x[3], x[4], x[5], x[6])
        if stop_div:
            code = _ek.divergence_code(lo[_sk.O_ALPHA], euler[1], x[11], lo[_sk.O_V], lf[LF_DIV_ALPHA],
                                       lf[LF_DIV_THETA], lf[LF_DIV_Q], lf[LF_DIV_VMIN], lf[LF_DIV_VMAX])
            if code != _ek.DIV_NONE:
                final = True
                end = END_DIVERGENCE
                res[LR_DIV_CODE] = code
                res[LR_DIV_T] = t
    res[LR_END] = end
    res[LR_REJECTED] = rejected
    # the samples never reached (a lane that ended early) are NaN
    for r in range(written, nsteps + 1):
        for c in range(rows.shape[1]):
            rows[row0 + r, c] = np.nan


def _lanes_signature():
    if STEP_SIGNATURE is None:
        return None
    from numba import types
    f1, f2, f3, i1 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1], types.int64[::1]
    return types.void(types.FunctionType(STEP_SIGNATURE), f2, f2, f2, f2, f2, f2, f2, f3, f3, i1, f2, i1, f2)


@kernel.typed(_lanes_signature())
def run_lanes(step, lf, P, Pc, cp, cs, x0, pp, tab, fail, col, rows, row0, res):
    """Every lane of the call (rows of the per-lane arrays), each to its own end; ``cs`` is advanced.
    ``step``: the lanes' controller step, a compiled function of ``controller.STEP_SIGNATURE`` (the
    signature is explicit, so this loop compiles and caches once for every controller)."""
    for lane in range(lf.shape[0]):
        run_lane(step, lf[lane], P[lane], Pc[lane], cp[lane], cs[lane], x0[lane], pp[lane], tab[lane], fail[lane], col,
                 rows, row0[lane], res[lane])


def kernels(backend: "str | None" = None):
    """The lane kernels of a backend: this module (compiled) for ``numba``, the plain twin otherwise."""
    if resolve_backend(backend) == "numba":
        return sys.modules[__name__]
    return kernel.plain_module({"_sk": _physics_kernels("python"), "_ek": _ek.plain, "_ck": _ck.kernels("python")})


def python_lanes():
    """The loop as plain Python calling the COMPILED flight model, episode rules and pilot: the lanes of a
    controller without a compiled step (its Python ``update`` is the ``step``).  The same code objects
    as :func:`kernels`; without numba, the plain twin."""
    if resolve_backend(None) != "numba" and resolve_backend("numba") != "numba":
        return kernels("python")
    return kernel.plain_module({"_sk": _physics_kernels("numba"), "_ek": _ek, "_ck": _ck.kernels("numba")},
                               variant="python lanes")
