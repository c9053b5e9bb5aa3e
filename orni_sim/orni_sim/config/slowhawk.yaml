# Slow Hawk ornithopter: every aircraft parameter of the flight model.
# Units are thesis US-customary (ft, slug, lbf, s; angles in deg where the key says _deg).
# Body axes FRD (x forward, y starboard, z down), world NED.
# Source in each comment: "T4" = thesis Table 4, "AppA" = Appendix A code, etc.;
# "reconstructed" = see docs/model.md (chosen with numbers there).
# Loaded and validated by orni_sim.model.aircraft.load_aircraft(): unknown keys are rejected.

air:
  density_slug_ft3: 0.00238            # sea-level density (eq 81 constant 0.0016812 = 0.5*rho*0.4306*0.656168*5)
  kinematic_viscosity_ft2_s: 1.57e-4    # not given in the thesis; standard sea-level value (reconstructed)
  gravity_fts2: 32.174                  # standard gravity

wing:
  chords_ft: [1.18, 1.14, 1.11, 1.082, 1.049, 1.01, 0.984, 0.95, 0.91, 0.88, 0.78, 0.49]  # T8, root to tip
  semi_span_ft: 2.001                   # T5 span b = 1.22 m -> 4.0026 ft / 2 ; dy = semi_span/12 (reconstructed, Fig 25 lost)
  surface_area_ft2: 3.22917             # AppA SurfaceArea (used only in dMac)
  aspect_ratio: 4.40                    # AppA AR (C(k) constants and downwash)
  alpha0_deg: 0.5                       # T4 zero-lift-line angle; enters Cn = 2 pi (alpha' + alpha0 + theta_bar)
  eta_s: 0.98                           # T4 leading-edge suction efficiency
  cmac: 0.025                           # T4 moment coefficient about the aerodynamic centre
  stall_angle_deg: 13.0                 # T4 MaxAlphaStall
  crossflow_drag_coeff: 1.98            # AppA Ccfd (Hoerner high-AR flat plate)
  flap_amplitude_deg: 35.0              # T7/T9 GammaIn
  flap_axis_pitch_deg: 5.2              # T7 ThetaAIn: mean pitch of the flapping axis w.r.t. U
  chord_pitch_deg: 5.0                  # T9 ThetaWIn: mean pitch of the chord w.r.t. the flapping axis
  dynamic_twist_deg_per_ft: 35.0        # T9 Beta0 (deg/ft, ~70 deg at the tip; T5 range 0-70)
  flap_frequency_hz: 3.24               # T9 f
  moment_wings: 2                       # reconstructed: total wing pitching moment = 2 x AppA dM_t (per-wing = dM_t); Fig 28
  pitch_rate_in_aero: false             # AppA has no body pitch rate; true adds q to the section pitch rate (extension, off)
  load_application: hinge               # hinge: each wing's resultant at its hinge (= its cg; chosen on the campaign with
                                        # the table13 masses) | strips: each strip's force at its own position on the
                                        # flapping wing (r x F summed over the 12 sections) -- docs/model.md sec 1

tail:
  ref_area_ft2: 0.4306                  # AppB S_t
  ref_chord_ft: 0.656168                # AppB c_t
  cx0: -0.3181                          # AppB X = qS (cx0 + cx_alpha2 alpha_t^2)
  cx_alpha2: -0.2310
  cy_alpha_beta: 0.1153                 # AppB Y = qS cy_alpha_beta alpha_t beta
  cz0: 0.3346                           # AppB Z = qS (cz0 + cz_alpha alpha_t + cz_beta beta)
  cz_alpha: -0.2729
  cz_beta: 0.0884
  cm0: -0.3486                          # AppB / Grauer
  cm0_scale: 3.0                        # AppB: Cm0 x 3 to bring trim i_t into range (sec 5.7.2)
  cm_alpha: 3.3182                      # AppB "Original version": +3.3182 alpha_t
  cm_alpha_v_per_fts: -0.3053           # AppB "Original version": -0.3053 alpha_t V  (V in ft/s)
  cm_beta: 0.0975
  cm_beta2: -0.4184
  cn_beta: -0.5094                      # AppB N = 5 qSc cn_beta beta + yaw_arm * F_y
  moment_scale: 5.0                     # AppB: M and N x 5 (tail five times bigger, sec 5.7.2)
  yaw_arm_ft: 2.0                       # AppB: N gets + 2 F_y (eq 48)
  cm_form: original                     # original | changed  (AppB comments; reconstructed choice, Table 10 evidence)
  cm_alpha_error: about_trim            # where a Cm_alpha failure acts (docs/model.md sec 2): whole = s_A scales the whole
                                        # alpha_body term | about_trim = it scales alpha_body's departure from the trim
                                        # alpha, so the failure leaves the trim alone (sec 11.3.1)
  tail_angle_gain: 1.0                  # k in alpha_t = alpha_body + k i_t (text: "added"; AppB prints 0.5) (reconstructed)
  actuator:                             # tail servo limits: the plant rejects commands beyond them, the inverse saturates
    pitch_min_rad: -0.8                 # the envelope of every tail input the thesis plots: up to 1.4 rad with half
    pitch_max_rad: 1.4                  # the tail effectiveness (Fig 71, an effective 0.7 rad), 0.8 rad nominally (Fig 41;
                                        # a flat-plate tail of aspect ratio ~1 stalls near 40-45 deg = 0.7-0.8 rad), and
                                        # -0.8 rad mirrored on the nose-up side (no run needs below -0.5). docs/model.md sec 2
    pitch_rate_max_radps: 30.0          # a fast micro servo (0.035 s / 60 deg; common ones 10-20 rad/s).  The thesis models
                                        # no actuator dynamics (sec 12.4); nominal runs touch it < 0.1 % of the steps
    roll_limit_rad: 0.5                 # |tail roll| (rad), the lateral loop's authority

mass:
  reading: table13                      # how T13's "lbs" are read (docs/model.md sec 3): physical = pound-mass, inertial
                                        # mass = lbm / 32.174 slug | table13 = the numbers used as given, as inertial
                                        # masses in slug beside the inertias in slug ft^2 (the thesis's model as built).
                                        # The weight is the same under both: 0.9324 lbf (AppA's global W)
  body_lbm: 0.75                        # T13 "Mass_body 0.75 lbs"
  wing_lbm: 0.0912                      # T13 "Mass_wing 0.0912 lbs", each wing
  inertia_unit: slug_ft2                # slug_ft2 (as given, chosen) | lbm_ft2 (divide T13 numbers by 32.174)
  body_inertia: [0.0026713267, 0.09015876, 0.08873731]   # T13 diagonal Ixx Iyy Izz about body cg, body FRD axes
  wing_inertia: [0.0217147, 0.0100256, 0.03173936]       # T13 diagonal about each wing cg, wing axes (= body axes at gamma = 0)
  hinge_port_ft: [0.0, -0.1, 0.0]       # T14 r1, body cg -> port hinge, FRD
  hinge_stbd_ft: [0.0, 0.1, 0.0]        # T14 r2, body cg -> starboard hinge, FRD
  wing_cg_port_ft: [0.0, 0.0, 0.0]      # T14 rho1, hinge -> port wing cg, wing axes
  wing_cg_stbd_ft: [0.0, 0.0, 0.0]      # T14 rho2, hinge -> starboard wing cg, wing axes

simulation:
  physics_dt_s: 0.005                   # RK4 physics step (chosen with benchmarks/bench_model.py, docs/model.md)
  substeps: 1                           # physics steps per control step: control step = 5 ms (200 Hz)
  trim_airspeed_fts: 15.65              # T9 U: the periodic trim is sought at this cycle-mean airspeed
  trim_mode: level                      # level: f fixed (T9 3.24 Hz), level flight, V free (chosen on the campaign evidence,
                                        # docs/model.md sec 6) | airspeed: f and mean V fixed, climbs | frequency: level
                                        # at mean V = trim_airspeed_fts, f solved
