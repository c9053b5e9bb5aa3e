# ROS --params-file for the three SIL nodes, lockstep (the default timing).
#   ros2 run orni_control pilot --ros-args --params-file config/params/sil_lockstep.yaml
#   ros2 run orni_control mrac  --ros-args --params-file config/params/sil_lockstep.yaml
#   ros2 run orni_sim plant     --ros-args --params-file config/params/sil_lockstep.yaml
# Each node reads its own section.  Unset values come from the scenario (docs/nodes.md).
plant:
  ros__parameters:
    scenario: default            # name (config/scenarios/<name>.yaml) or path
    timing: lockstep
    command_timeout_s: 0.5       # wall time without a valid tail command -> failsafe
    failsafe_command: hold       # hold (last valid command) | trim
    failsafe_action: end         # end (after failsafe_end_after_s of sim time, exit 3) | continue
    failsafe_end_after_s: 2.0
    min_state_subscribers: 2     # the mrac and the pilot (+1 per recorder / viewer that must see state 0)
    min_clock_subscribers: 0     # no orni node subscribes /clock (the pilot follows /orni/state)
    result_file: ""              # e.g. state.npz
mrac:
  ros__parameters:
    scenario: default
    timing: lockstep
    # mode: pi                   # override the scenario's controller.mode
    # adaptation: true           # override controller.adaptation
    # pi.kp_per_s: 10.386        # a gain, by the controller file's own key (see mrac_params.py)
    pilot_timeout_s: 0.5
pilot:
  ros__parameters:
    scenario: default
    timing: lockstep
    lookahead: true              # publish commands ahead of the plant, topped up twice per sim second
    lookahead_steps: 200         # how far ahead (steps)
