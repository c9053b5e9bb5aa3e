# Tail command from the controller to the plant.
std_msgs/Header header       # stamp = sim time of the State this command answers (s)
uint64 step                  # step index k of the State this command answers (lockstep key)
uint32 run_id                # the run this message belongs to (orni_sim.ros.topics.RUN_ID); nodes ignore, and count, another run's
float64 tail_pitch_rad       # tail setting angle i_t (rad); positive adds to tail angle of attack (thesis sign)
float64 tail_roll_rad        # tail roll angle (rad); rotation of the tail about body x, positive right-side down
