# Plant that flies on through a controller outage and lets a restarted controller take over.
#   ros2 run orni_sim plant --ros-args --params-file config/params/plant_failsafe_continue.yaml
plant:
  ros__parameters:
    scenario: default
    command_timeout_s: 0.3
    failsafe_command: hold
    failsafe_action: continue
    failsafe_step_wait_s: 0.05   # lockstep failsafe: wait up to 50 ms per 5-ms step for a command (10x slower than real time)
