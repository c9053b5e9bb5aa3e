# Pilot command: commanded body pitch rate.
std_msgs/Header header                # stamp = sim time the command is for (s)
uint64 step                           # step index k of the State this command is for (lockstep key)
float64 pitch_rate_cmd_flu_radps      # commanded body angular rate about body FLU +y (rad/s).
                                      # REP-103 sign: a nose-up command is NEGATIVE; the thesis's q_cmd = -this.
