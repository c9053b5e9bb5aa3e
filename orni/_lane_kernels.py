"""THE closed loop of a batch run, compiled: N lanes (scenarios) per call (``orni.lanes`` drives it).

Per lane and control step k (t_k accumulated as the plant accumulates it), exactly the loop
``orni_sim.episode.PlantEpisode`` + the mrac node + the pilot node run in lockstep:

1. the failures due at t_k (``_episode_kernels.failure_due``; NaN = leave that scale unchanged);
2. the controller's view of state k: every value through its ROS field and back
   (``_episode_kernels.ros_round_trip`` with the ``orni_sim.ros.frames`` factors: the bits the mrac node
   reads), the Euler angles of the quaternion (``model._kernels.quat_to_euler``, as ``Plant``);
3. the pilot's q_cmd(t_k) (``core._kernels.pilot_command``) and the MRAC step (``core._kernels.mrac_step``);
4. the sample recorded (columns of ``orni.results.SERIES_UNITS``; ``col`` maps each series to its
   column, -1 = not kept);
5. unless the run ends here (state k = n_steps, or a divergence at state k): the command gate (a
   command outside the actuator limits, NaN or inf, is rejected and counted, the last valid one is
   held: ``model._kernels.command_within_limits``), then ONE control step of the plant
   (``model._kernels.step_eval``: the substeps' RK4 with stall location and the outputs) and the
   divergence check (``_episode_kernels.divergence_code``); a departed state is recorded (step 1-4)
   and the lane stops -- the other lanes go on.

Every function called here is the one implementation of its equation; this file holds only the
loop and the packing layout.  The plain-Python form (:func:`kernels` ``("python")``) is the same code
objects calling the plain twins of every kernel module.

Per-lane inputs (rows of 2-D arrays; lanes may differ in every value):
``lf`` (``LF_*`` floats), ``P`` (flight-model parameter vector, zero-padded to the widest lane: the
kernels read only their ``n`` sections), ``Pc`` (the controller's nominal vector), ``cp`` / ``cs``
(controller parameters / state), ``x`` (the initial 14-state), ``pp`` / ``tab`` (pilot), ``fail``
(``[t_s, cm_alpha_scale, tail_effectiveness]`` rows sorted by onset, NaN = unchanged).
Outputs: ``rows[row0[l] + k]`` for k = 0 .. n_steps (the series; the samples a lane never reached are set
to NaN), ``res`` (``LR_*``).
"""
from __future__ import annotations

import math
import sys

import numpy as np

from orni_sim.model.kernels import episode as _ek
from orni_sim.base.kernelkit import KernelSet
from orni_sim.model import kernels as _sk
from orni_sim.model.backend import kernels as _physics_kernels, resolve_backend
from orni_sim.ros.frames import FT_TO_M, LBFFT_TO_NM, M_TO_FT, NM_TO_LBFFT

from orni_control.core import _kernels as _ck

kernel = KernelSet(__name__, __file__, depends_on=(_sk, _ek, _ck))

TWO_PI = 2.0 * math.pi

# ---------------------------------------------------------------- per-lane floats
(LF_DT, LF_SUBSTEPS, LF_CDT, LF_OMEGA, LF_FLAP_HZ, LF_NSTEPS, LF_T0, LF_IT0, LF_ROLL0,
 LF_PITCH_MIN, LF_PITCH_MAX, LF_ROLL_LIMIT, LF_NFAIL, LF_STOP_ON_DIVERGENCE, LF_LOCATE_STALL,
 LF_DIV_ALPHA, LF_DIV_THETA, LF_DIV_Q, LF_DIV_VMIN, LF_DIV_VMAX) = range(20)
N_LF = 20

# ---------------------------------------------------------------- per-lane results
(LR_ROWS, LR_END, LR_DIV_CODE, LR_DIV_T, LR_REJECTED, LR_T_LAST, LR_BAD_IT, LR_BAD_ROLL) = range(8)
N_LR = 8
#: how a lane ended (LR_END)
END_SCENARIO, END_DIVERGENCE, END_BAD_COMMAND, END_PLANT_ERROR = range(4)

#: number of recorded series (orni.results.SERIES_UNITS, in order)
N_SERIES = 41


@kernel
def _put(rows, r, col, j, value):
    c = col[j]
    if c >= 0:
        rows[r, c] = value


@kernel
def _view(x, lo, euler, k, t, flap_hz, it_app, roll_app, inp):
    """The controller input of state k as the mrac node rebuilds it from the State message (IN_*)."""
    rt = _ek.ros_round_trip
    inp[_ck.IN_STEP] = k
    inp[_ck.IN_T] = t
    inp[_ck.IN_U] = rt(x[7], FT_TO_M, M_TO_FT)
    inp[_ck.IN_V] = rt(x[8], FT_TO_M, M_TO_FT)
    inp[_ck.IN_W] = rt(x[9], FT_TO_M, M_TO_FT)
    inp[_ck.IN_P] = x[10]
    inp[_ck.IN_Q] = x[11]
    inp[_ck.IN_R] = x[12]
    inp[_ck.IN_PDOT] = lo[_sk.O_WDOT]
    inp[_ck.IN_QDOT] = lo[_sk.O_WDOT + 1]
    inp[_ck.IN_RDOT] = lo[_sk.O_WDOT + 2]
    inp[_ck.IN_PHI] = euler[0]
    inp[_ck.IN_THETA] = euler[1]
    inp[_ck.IN_PSI] = euler[2]
    inp[_ck.IN_AIRSPEED] = rt(lo[_sk.O_V], FT_TO_M, M_TO_FT)
    inp[_ck.IN_ALPHA] = lo[_sk.O_ALPHA]
    inp[_ck.IN_BETA] = lo[_sk.O_BETA]
    inp[_ck.IN_FLAP] = lo[_sk.O_GAMMA]
    inp[_ck.IN_FLAP_RATE] = lo[_sk.O_GD]
    inp[_ck.IN_FLAP_PHASE] = x[13] % TWO_PI
    inp[_ck.IN_FLAP_FREQ] = flap_hz
    for i in range(3):
        inp[_ck.IN_MPORT_X + i] = rt(lo[_sk.O_M_PORT + i], LBFFT_TO_NM, NM_TO_LBFFT)
        inp[_ck.IN_MSTBD_X + i] = rt(lo[_sk.O_M_STBD + i], LBFFT_TO_NM, NM_TO_LBFFT)
        inp[_ck.IN_MTAIL_X + i] = rt(lo[_sk.O_M_TAIL + i], LBFFT_TO_NM, NM_TO_LBFFT)
    inp[_ck.IN_IT] = it_app
    inp[_ck.IN_ROLL] = roll_app


@kernel
def _record(rows, r, col, t, x, lo, euler, it_app, roll_app, st, cma, te):
    """One sample of every series (orni.results.SERIES_UNITS order; thesis units, FRD)."""
    _put(rows, r, col, 0, t)
    _put(rows, r, col, 1, x[7])
    _put(rows, r, col, 2, x[8])
    _put(rows, r, col, 3, x[9])
    _put(rows, r, col, 4, lo[_sk.O_V])
    _put(rows, r, col, 5, lo[_sk.O_ALPHA])
    _put(rows, r, col, 6, lo[_sk.O_BETA])
    _put(rows, r, col, 7, euler[0])
    _put(rows, r, col, 8, euler[1])
    _put(rows, r, col, 9, euler[2])
    _put(rows, r, col, 10, x[10])
    _put(rows, r, col, 11, x[11])
    _put(rows, r, col, 12, x[12])
    _put(rows, r, col, 13, lo[_sk.O_WDOT + 1])
    _put(rows, r, col, 14, x[0])
    _put(rows, r, col, 15, x[1])
    _put(rows, r, col, 16, x[2])
    _put(rows, r, col, 17, lo[_sk.O_GAMMA])
    _put(rows, r, col, 18, lo[_sk.O_M_PORT + 1] + lo[_sk.O_M_STBD + 1])
    _put(rows, r, col, 19, lo[_sk.O_M_TAIL + 1])
    _put(rows, r, col, 20, it_app)
    _put(rows, r, col, 21, roll_app)
    _put(rows, r, col, 22, st[_ck.ST_Q_CMD])
    _put(rows, r, col, 23, st[_ck.ST_Q_M])
    _put(rows, r, col, 24, st[_ck.ST_QDOT_M])
    _put(rows, r, col, 25, st[_ck.ST_E])
    _put(rows, r, col, 26, st[_ck.ST_U_PID])
    _put(rows, r, col, 27, st[_ck.ST_U_AD])
    _put(rows, r, col, 28, st[_ck.ST_V])
    _put(rows, r, col, 29, st[_ck.ST_E_M])
    _put(rows, r, col, 30, st[_ck.ST_EFFECTIVENESS])
    _put(rows, r, col, 31, st[_ck.ST_IT_CMD])
    _put(rows, r, col, 32, st[_ck.ST_ROLL_CMD])
    _put(rows, r, col, 33, st[_ck.ST_SIDESLIP_ERROR])
    _put(rows, r, col, 34, st[_ck.ST_SATURATED])
    _put(rows, r, col, 35, st[_ck.ST_RATE_LIMITED])
    _put(rows, r, col, 36, st[_ck.ST_ROLL_SATURATED])
    _put(rows, r, col, 37, st[_ck.ST_GUARD])
    _put(rows, r, col, 38, st[_ck.ST_ABC_LIMITED])
    _put(rows, r, col, 39, cma)
    _put(rows, r, col, 40, te)


@kernel
def run_lane(lf, P, Pc, cp, cs, x0, pp, tab, fail, col, rows, row0, res):
    """One lane from its initial state to its end (see the module docstring); results into ``res``."""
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
        _ck.mrac_step(cp, cs, Pc, inp, _ck.pilot_command(pp, tab, t), st)
        # 4. the sample
        _record(rows, row0 + k, col, t, x, lo, euler, it_app, roll_app, st, cma, te)
        written = k + 1
        res[LR_ROWS] = written
        res[LR_T_LAST] = t
        if final or k >= nsteps:
            break
        # 5. the command gate, one control step, the divergence check
        it_c = st[_ck.ST_IT_CMD]
        roll_c = st[_ck.ST_ROLL_CMD]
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
    # the samples never reached (a lane that ended early) are NaN, as the former batch loop left them
    for r in range(written, nsteps + 1):
        for c in range(rows.shape[1]):
            rows[row0 + r, c] = np.nan


@kernel
def run_lanes(lf, P, Pc, cp, cs, x0, pp, tab, fail, col, rows, row0, res):
    """Every lane of the call (rows of the per-lane arrays), each to its own end; ``cs`` is advanced."""
    for lane in range(lf.shape[0]):
        run_lane(lf[lane], P[lane], Pc[lane], cp[lane], cs[lane], x0[lane], pp[lane], tab[lane], fail[lane], col,
                 rows, row0[lane], res[lane])


def kernels(backend: "str | None" = None):
    """The lane kernels of a backend: this module (compiled) for ``numba``, the plain twin otherwise."""
    if resolve_backend(backend) == "numba":
        return sys.modules[__name__]
    return kernel.plain_module({"_sk": _physics_kernels("python"), "_ek": _ek.plain, "_ck": _ck.kernels("python")})
