# Pilot command: commanded body pitch rate.
std_msgs/Header header                # stamp = sim time the command is for (s)
uint64 step                           # step index k of the State this command is for (lockstep key)
uint32 run_id                         # the run this message belongs to (orni_sim.ros.topics.RUN_ID); nodes ignore, and count, another run's
float64 pitch_rate_cmd_flu_radps      # commanded body angular rate about body FLU +y (rad/s).
                                      # REP-103 sign: a nose-up command is NEGATIVE; the thesis's q_cmd = -this.
