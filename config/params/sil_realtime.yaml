# ROS --params-file for the three SIL nodes in real time (the plant steps on the wall clock).
# Start pilot and mrac first, then the plant (it waits for them: startup_timeout_s).
plant:
  ros__parameters:
    scenario: default
    timing: realtime
    command_timeout_s: 0.1       # 20 control steps without a command -> failsafe
    failsafe_command: hold
    failsafe_action: end
    min_state_subscribers: 2     # the mrac and the pilot (+1 per recorder / viewer that must see state 0)
    min_clock_subscribers: 0     # no orni node subscribes /clock (the pilot follows /orni/state)
    spin_margin_s: 0.0005        # wake 0.5 ms before each deadline, then busy-spin
mrac:
  ros__parameters:
    scenario: default
    timing: realtime
pilot:
  ros__parameters:
    scenario: default
    timing: realtime
    rate_hz: 200.0
