"""The plant side of an episode without ROS (orni_sim.plant_run): failure schedule, command gate,
failsafe entry and exit, rejected commands, divergence, end of scenario."""
import math

import pytest

from orni_sim.ros.env import ensure_ros_env
from orni_sim.plant_run import (EXIT_FAILSAFE, CommandGate, FailsafePolicy, FailureSchedule, Offer, PlantEpisode,
                              StepResult, TailLimits)
from orni_sim.base.errors import ConfigError
from orni_sim.model.aircraft import load_aircraft
from orni_sim.model.plant import Plant, PlantState
from orni_sim.scenario import Failure

ensure_ros_env()
AC = load_aircraft()
LIM = TailLimits(-0.8, 1.4, 0.5)


def _gate(policy=FailsafePolicy()):
    return CommandGate(LIM, policy, initial_cmd=(0.12, 0.0), trim_cmd=(0.2, 0.0))


# ------------------------------------------------------------------ the command gate
def test_rejected_commands_are_counted_and_still_answer():
    g = _gate()
    g.new_state()
    assert g.offer(0, float("nan"), 0.0, current_step=0) is Offer.REJECTED
    assert g.answer == (0, False, 0.12, 0.0)                 # answers with the held command
    assert g.offer(0, 1.4000001, 0.0, 0) is Offer.REJECTED   # beyond the limit
    assert g.offer(0, 0.3, 0.6, 0) is Offer.REJECTED         # roll beyond its limit
    assert g.offer(1, 0.3, 0.0, 0) is Offer.REJECTED         # a step ahead of the plant
    assert g.rejected == 4 and g.held == (0.12, 0.0)
    assert g.take_answer(0.0) == (0.12, 0.0)
    g.new_state()
    assert g.offer(1, 1.4, -0.5, 1) is Offer.ANSWER          # ON the limits: accepted
    assert g.held == (1.4, -0.5) and g.take_answer(0.005) == (1.4, -0.5)


def test_stale_commands_are_ignored():
    g = _gate()
    g.new_state()
    assert g.offer(5, 0.3, 0.0, 5) is Offer.ANSWER
    g.new_state()
    assert g.offer(3, 0.5, 0.0, 6) is Offer.STALE and g.held == (0.3, 0.0) and g.answer is None


def test_failsafe_entry_hold_and_exit():
    g = _gate()
    g.new_state()
    assert g.missed(1.0) == (0.12, 0.0)          # hold: the last valid command
    assert g.failsafe and g.failsafe_since_t == 1.0 and g.late == 1 and g.failsafe_steps == 1
    g.new_state()
    assert g.missed(1.005) == (0.12, 0.0) and g.late == 2 and g.failsafe_since_t == 1.0
    g.new_state()
    assert g.offer(202, 0.25, 0.0, 202) is Offer.ANSWER
    assert g.take_answer(1.01) == (0.25, 0.0) and not g.failsafe
    assert g.events == [("enter", 1.0), ("leave", 1.01)]


def test_failsafe_trim_command_and_recovery_by_an_older_answer():
    g = _gate(FailsafePolicy(command="trim"))
    g.new_state()
    assert g.missed(0.5) == (0.2, 0.0)           # trim: the trim tail angle, roll 0
    g.new_state()
    # a restarted controller answers an older state: accepted, held, and the failsafe ends at the
    # next missed deadline (that step flies the newest valid command)
    assert g.offer(99, 0.3, 0.01, current_step=101) is Offer.ACCEPTED and g.recovered
    assert g.missed(0.51) == (0.3, 0.01) and not g.failsafe and g.late == 2


def test_failsafe_end_after_sim_time_and_policy_validation():
    g = _gate(FailsafePolicy(action="end", end_after_s=2.0))
    g.missed(3.0)
    assert not g.failsafe_over(4.99) and g.failsafe_over(5.0)
    g2 = _gate(FailsafePolicy(action="continue", end_after_s=2.0))
    g2.missed(3.0)
    assert not g2.failsafe_over(100.0)
    with pytest.raises(ConfigError, match="failsafe_command"):
        FailsafePolicy(command="brake")
    with pytest.raises(ConfigError, match="failsafe_end_after_s"):
        FailsafePolicy(end_after_s=-1.0)


def test_realtime_tick():
    g = _gate()
    assert g.realtime_tick(0.0, 0, timed_out=False) == (0.12, 0.0) and g.late == 1   # no answer yet: late
    g.offer(1, 0.3, 0.0, 1)
    assert g.realtime_tick(0.005, 1, timed_out=False) == (0.3, 0.0) and g.late == 1
    assert g.realtime_tick(0.5, 2, timed_out=True) == (0.3, 0.0) and g.failsafe and g.failsafe_steps == 1
    g.offer(3, 0.4, 0.0, 3)
    assert g.realtime_tick(0.51, 3, timed_out=False) == (0.4, 0.0) and not g.failsafe


# ------------------------------------------------------------------ the failure schedule
def test_failure_schedule_onsets_and_requests():
    p = Plant(AC)
    p.reset()
    s = FailureSchedule([Failure(t_s=12.0, tail_effectiveness=0.5), Failure(t_s=0.0, cm_alpha_scale=0.5)])
    assert [f.t_s for f in s.apply_due(p, 0.0)] == [0.0] and p.failures == {"cm_alpha_scale": 0.5, "tail_effectiveness": 1.0}
    assert s.apply_due(p, 11.995) == [] and p.failures["tail_effectiveness"] == 1.0
    # t_k accumulates k * dt: 2400 steps of 5 ms reach 12 s only to within rounding
    t = 0.0
    for _ in range(2400):
        t = t + 0.005
    assert t != 12.0 and len(s.apply_due(p, t)) == 1 and p.failures["tail_effectiveness"] == 0.5
    s.request(None, 0.8)                           # the set_failure service: at the next step boundary
    assert p.failures["tail_effectiveness"] == 0.5
    s.apply_due(p, t + 0.005)
    assert p.failures == {"cm_alpha_scale": 0.5, "tail_effectiveness": 0.8}


# ------------------------------------------------------------------ the plant episode
def test_episode_end_of_scenario_and_a_failure_at_t_gt_0():
    ep = PlantEpisode(Plant(AC), failures=[Failure(t_s=0.1, tail_effectiveness=0.5)], n_steps=40)
    seen = []
    while True:
        out = ep.begin_step()
        seen.append((out.step, ep.plant.failures["tail_effectiveness"]))
        r = ep.advance(out.tail_pitch_rad, 0.0)
        if r is not StepResult.CONTINUE:
            break
    assert r is StepResult.ENDED and ep.end.ended_by == "end of scenario" and ep.end.exit_status == 0
    assert seen[-1][0] == 40 and len(seen) == 41
    assert [te for k, te in seen if k < 20] == [1.0] * 20 and all(te == 0.5 for k, te in seen if k >= 20)


def test_episode_failsafe_ends_the_run_with_exit_3():
    ep = PlantEpisode(Plant(AC), n_steps=None, policy=FailsafePolicy(action="end", end_after_s=0.05))
    r = StepResult.CONTINUE
    n = 0
    while r is StepResult.CONTINUE:
        out = ep.begin_step()
        r = ep.advance(*ep.gate.missed(out.t_s))    # no controller at all
        n += 1
    assert r is StepResult.ENDED and ep.end.ended_by == "failsafe" and ep.end.exit_status == EXIT_FAILSAFE
    assert n == 11 and ep.gate.late == 11 and "no valid tail command for 0.050 s" in ep.end.failsafe_message


def test_episode_divergence_final_state():
    ac = AC
    p = Plant(ac)
    tr = p.trim.state
    start = PlantState(pos_ned_ft=(0.0, 0.0, 0.0), euler_rad=(0.0, tr.euler_rad[1], 0.0),
                       vel_body_fts=tr.vel_body_fts, omega_body_radps=(0.0, 4.9, 0.0), tail_pitch_rad=1.4)
    ep = PlantEpisode(p, n_steps=2000, initial=start)
    r = StepResult.CONTINUE
    while r is StepResult.CONTINUE:
        ep.begin_step()
        r = ep.advance(1.4, 0.0)                    # full nose-down tail with a big pitch rate
    assert r is StepResult.FINAL and ep.end.diverged and ep.end.ended_by == "divergence"
    assert "|" in ep.end.divergence_reason and ep.end.divergence_time_s == pytest.approx(ep.out.t_s)
    assert ep.end.exit_status == 0


def test_episode_plant_error_ends_without_a_new_state():
    ep = PlantEpisode(Plant(AC), n_steps=10)
    ep.begin_step()
    r = ep.advance(float("inf"), 0.0)              # the core rejects it (the gate would have)
    assert r is StepResult.ENDED and ep.end.diverged and ep.end.divergence_reason.startswith("plant:")
    assert math.isclose(ep.end.divergence_time_s, 0.005)


def test_set_failure_request_checked():
    """The set_failure service's rule (FailureSchedule.request_checked): NaN = unchanged, clear = 1, 1,
    a value not finite or outside [-10, 10] refused with one line naming it, nothing requested."""
    import math

    from orni_sim.plant_run import FailureSchedule

    fs = FailureSchedule()
    assert fs.request_checked((0.5, 1.0), False, math.nan, 0.7) == ((0.5, 0.7), "") and fs.requested == (0.5, 0.7)
    fs.requested = None
    for bad in (math.inf, -math.inf, 10.0000001, -11.0):
        active, why = fs.request_checked((0.5, 1.0), False, bad, math.nan)
        assert active == (0.5, 1.0) and why.startswith("cm_alpha_scale: ") and "[-10, 10]" in why
        assert fs.requested is None
    assert fs.request_checked((0.5, 0.7), True, 3.0, math.inf) == ((1.0, 1.0), "") and fs.requested == (1.0, 1.0)
    assert fs.request_checked((1.0, 1.0), False, -10.0, 10.0) == ((-10.0, 10.0), "")
