# Pilot command: commanded body pitch rate.
std_msgs/Header header                # stamp = sim time (s)
float64 pitch_rate_cmd_flu_radps      # commanded body angular rate about body FLU +y (rad/s).
                                      # REP-103 sign: a nose-up command is NEGATIVE; the thesis's q_cmd = -this.
