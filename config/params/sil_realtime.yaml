# ROS --params-file for the three SIL nodes in real time (the plant steps on the wall clock).
# Start pilot and mrac first, then the plant (it waits for them: startup_timeout_s).
plant:
  ros__parameters:
    scenario: default
    timing: realtime
    command_timeout_s: 0.1       # 20 control steps without a command -> failsafe
    failsafe_command: hold
    failsafe_action: end
    min_state_subscribers: 1     # the mrac (the pilot follows /clock)
    min_clock_subscribers: 1     # the pilot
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
