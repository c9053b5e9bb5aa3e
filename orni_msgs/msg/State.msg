# Plant state, published once per control step by the plant node.
# Units: SI. Frames (REP-103): body = FLU (x forward, y left, z up) at the
# body centre of gravity; world = ENU (x east, y north, z up).
# The model core works in the thesis's US-customary FRD/NED axes; the one
# conversion lives in orni_sim/orni_sim/ros/frames.py.

std_msgs/Header header            # stamp = sim time (s since run start); frame_id = "world" (ENU)
uint64 step                       # control-step index k; a TailCommand answering this state carries the same k
uint32 run_id                     # the run this message belongs to (orni_sim.ros.topics.RUN_ID); nodes ignore, and count, another run's
float64 sim_time_s                # sim time t_k (s), same as header.stamp

# --- pose -------------------------------------------------------------------
geometry_msgs/Point position_enu_m          # body cg position in world ENU (m)
geometry_msgs/Quaternion orientation_enu_flu # rotation taking body-FLU vectors into world ENU (unitless)
geometry_msgs/Vector3 euler_ned_frd_rad     # for people: aerospace roll phi, pitch theta, yaw psi (rad),
                                            # ZYX of body FRD w.r.t. NED; nose-up theta > 0 as in the thesis plots

# --- motion -----------------------------------------------------------------
geometry_msgs/Vector3 velocity_body_flu_mps            # cg velocity w.r.t. air/world, in body FLU (m/s)
geometry_msgs/Vector3 velocity_world_enu_mps           # cg velocity in world ENU (m/s)
geometry_msgs/Vector3 angular_velocity_body_flu_radps  # body angular rate, body FLU (rad/s); nose-up pitch rate q = -y
geometry_msgs/Vector3 angular_acceleration_body_flu_radps2  # body angular acceleration, body FLU (rad/s^2); the adaptive law uses -y
float64 airspeed_mps              # |v_body| (m/s)
float64 alpha_rad                 # angle of attack atan2(w_FRD, u_FRD) (rad), positive nose above the wind
float64 beta_rad                  # sideslip asin(v_FRD / V) (rad), positive wind from the right (starboard)

# --- flapping ---------------------------------------------------------------
float64 flap_angle_rad            # flapping (dihedral) angle gamma = Gamma cos(phase) (rad), positive wing tip up
float64 flap_rate_radps           # d gamma / dt (rad/s)
float64 flap_phase_rad            # flapping phase omega t, wrapped to [0, 2 pi) (rad)
float64 flap_frequency_hz         # flapping frequency f (Hz)

# --- loads, each about the body cg, in body FLU ---------------------------
geometry_msgs/Wrench wrench_port_wing_flu       # port (left) wing: force (N), torque (N m)
geometry_msgs/Wrench wrench_starboard_wing_flu  # starboard (right) wing: force (N), torque (N m)
geometry_msgs/Wrench wrench_tail_flu            # tail: force (N), torque (N m)

# --- actuation actually applied during the step that produced this state --
float64 tail_pitch_applied_rad    # tail setting angle i_t (rad); positive adds to tail angle of attack (thesis sign)
float64 tail_roll_applied_rad     # tail roll angle (rad); positive rolls the tail right-side down (rotation about body x)

# --- failures and health ----------------------------------------------------
orni_msgs/FailureState failures   # the failure settings active for this step
bool failsafe_active              # true while the plant is in its command-timeout failsafe
uint32 commands_rejected          # running count of rejected (NaN, inf, out-of-range) tail commands
uint32 commands_late              # running count of commands that missed their deadline
uint32 step_overruns              # running count of real-time step overruns (0 in lockstep)
