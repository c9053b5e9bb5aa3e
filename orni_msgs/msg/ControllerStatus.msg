# MRAC controller internals, published once per control step.
# Pitch-axis signals are about body FLU +y (REP-103): nose-up is NEGATIVE.
# The thesis's (FRD) q, q_model, ... are the negatives of these fields.
std_msgs/Header header                  # stamp = sim time of the State answered (s)
uint64 step                             # step index k of the State answered
uint32 run_id                           # the run this message belongs to (orni_sim.ros.topics.RUN_ID); nodes ignore, and count, another run's
string mode                             # "pi" or "pd"
bool adaptation_enabled                 # Adaptive Bias Corrector on/off

float64 pitch_rate_cmd_flu_radps        # pilot command q_cmd (rad/s)
float64 pitch_rate_model_flu_radps      # reference-model output q_m (rad/s)
float64 pitch_accel_model_flu_radps2    # reference-model derivative dq_m/dt, fed forward (rad/s^2)
float64 pitch_rate_flu_radps            # measured body pitch rate q (rad/s)
float64 pid_output_flu_radps2           # PI or PD output u_pid (rad/s^2)
float64 adaptive_bias_flu_radps2        # Adaptive Bias Corrector output u_ad (rad/s^2)
float64 pseudo_control_flu_radps2       # v = dq_m/dt + u_pid + u_ad, commanded pitch acceleration (rad/s^2)
float64 tracking_error_flu_radps        # e = q_m - q (rad/s)
float64 modelling_error_flu_radps2      # e_m = v - measured pitch acceleration (rad/s^2)
float64 control_effectiveness_nm_per_rad # dM/di_t of the nominal tail model (N m / rad), thesis (FRD) sign
float64 tail_pitch_cmd_rad              # commanded tail setting angle i_t (rad), thesis sign
float64 tail_roll_cmd_rad               # commanded tail roll angle (rad)
float64 sideslip_error_rad              # lateral loop error, beta_ref - beta (rad)

bool tail_pitch_saturated               # i_t hit its angle limit
bool tail_pitch_rate_limited            # i_t hit its rate limit
bool tail_roll_saturated                # tail roll hit its angle limit
bool inverse_guard_active               # |dM/di_t| was below its floor; the inverse used the guarded value
bool adaptive_bias_limited              # projection or anti-windup held u_ad
