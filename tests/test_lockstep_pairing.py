"""The controller side of a lockstep run (orni_control.core.lockstep.LockstepPairing), without ROS:
States answered with the PilotCommand of their step, the start-up wait, fallbacks, repeats,
time mismatches and non-finite pilot commands."""
from __future__ import annotations

import math

import pytest

from orni_control.core.lockstep import ANSWER_HISTORY, LockstepPairing


def _p(pilot_timeout_s=0.5, startup_timeout_s=10.0):
    return LockstepPairing(pilot_timeout_s, startup_timeout_s)


def test_state_waits_for_its_own_pilot_command():
    pg = _p()
    pg.add_pilot(0, 0.1, (0, 0))
    pg.add_pilot(1, 0.2, (0, 5_000_000))
    assert pg.add_state(1, (0, 5_000_000), "s1", now_s=1.0) is None
    pair = pg.take(now_s=1.0)
    assert (pair.step, pair.q_cmd, pair.payload, pair.fallback, pair.time_mismatch) == (1, 0.2, "s1", False, False)
    assert pg.pilot == {} and not pg.waiting       # the command for 0 went with it (older than 1)
    assert pg.take(now_s=1.0) is None


def test_first_pilot_command_may_take_the_startup_timeout():
    """Before any pilot command has come, a state waits startup_timeout_s, not pilot_timeout_s:
    no fallback at t = 0 on a slow start (issue 19, case 3)."""
    pg = _p(pilot_timeout_s=0.5, startup_timeout_s=10.0)
    pg.add_state(0, (0, 0), "s0", now_s=100.0)
    assert pg.wait_limit_s() == 10.0
    assert pg.take(now_s=100.6) is None and pg.take(now_s=109.9) is None and pg.fallbacks == 0
    pg.add_pilot(0, -0.05, (0, 0))
    pair = pg.take(now_s=103.25)
    assert pair.step == 0 and pair.q_cmd == -0.05 and not pair.fallback
    assert pg.first_pilot_wait_s == pytest.approx(3.25)
    assert pg.wait_limit_s() == 0.5                  # from now on the per-step timeout
    pg.answered(0, (0.01, 0.0))
    pg.add_state(1, (0, 5_000_000), "s1", now_s=104.0)
    assert pg.take(now_s=104.49) is None
    pair = pg.take(now_s=104.51)
    assert pair.fallback and pair.q_cmd == -0.05 and pg.fallbacks == 1    # the last one held


def test_startup_timeout_then_fallback_with_zero():
    pg = _p(pilot_timeout_s=0.5, startup_timeout_s=2.0)
    pg.add_state(0, (0, 0), "s0", now_s=0.0)
    assert pg.take(now_s=1.99) is None
    pair = pg.take(now_s=2.01)
    assert pair.fallback and pair.q_cmd == 0.0 and pg.counters()["pilot_fallbacks"] == 1
    assert pg.first_pilot_wait_s is None


def test_newest_waiting_state_is_answered_older_dropped():
    pg = _p()
    pg.add_state(3, (0, 15_000_000), "s3", now_s=0.0)
    pg.add_state(4, (0, 20_000_000), "s4", now_s=0.1)
    pg.add_pilot(4, 0.4, (0, 20_000_000))
    pair = pg.take(now_s=0.1)
    assert pair.step == 4 and not pg.waiting


def test_repeated_state_gets_the_same_answer_and_stale_commands_are_dropped():
    pg = _p()
    pg.add_pilot(0, 0.1, (0, 0))
    pg.add_state(0, (0, 0), "s0", now_s=0.0)
    pg.answered(pg.take(0.0).step, (0.03, -0.01))
    assert pg.add_state(0, (0, 0), "s0", now_s=1.0) == (0.03, -0.01)     # published again: same answer
    assert not pg.waiting
    pg.add_pilot(0, 9.9, (0, 0))                                          # stale: step 0 is answered
    assert 0 not in pg.pilot
    for k in range(1, ANSWER_HISTORY + 5):
        pg.answered(k, (k, 0.0))
    assert len(pg.answers) == ANSWER_HISTORY and 0 not in pg.answers


def test_time_mismatch_is_counted():
    pg = _p()
    pg.add_pilot(2, 0.1, (0, 9_999_999))
    pg.add_state(2, (0, 10_000_000), "s2", now_s=0.0)
    pair = pg.take(0.0)
    assert pair.time_mismatch and pg.time_mismatches == 1 and pair.q_cmd == 0.1


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_pilot_command_is_rejected_and_the_last_held(bad):
    pg = _p()
    pg.add_pilot(0, 0.2, (0, 0))
    pg.add_state(0, (0, 0), "s0", now_s=0.0)
    pg.answered(pg.take(0.0).step, (0.0, 0.0))
    pg.add_pilot(1, bad, (0, 5_000_000))
    pg.add_state(1, (0, 5_000_000), "s1", now_s=0.0)
    pair = pg.take(0.0)
    assert pair.q_cmd == 0.2 and not pair.fallback and pg.rejected == 1
    assert pg.checked(-0.3) == -0.3 and pg.rejected == 1


def test_bad_timeouts_refused():
    with pytest.raises(ValueError):
        LockstepPairing(0.0, 1.0)
    with pytest.raises(ValueError):
        LockstepPairing(0.5, -1.0)
