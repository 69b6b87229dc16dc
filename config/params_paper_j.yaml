# Variant of params.yaml written by python -m susp_ros.calibrate: the paper's printed roll inertia
# (J = 4000) with the speed and the valve areas refitted for it; everything else, the controller
# settings included (tuned for the fitted J), as in params.yaml.
# susp_ros parameters: every value of docs/model.md section 7, SI units, one source per value.
# ROS 2 params-file format, so the same file feeds `python -m susp_ros.sim --config` and
# `ros2 run susp_ros <node> --ros-args --params-file config/params.yaml` (groups become
# dotted parameter names, e.g. vehicle.body_mass).
/**:
  ros__parameters:
    vehicle:
      half_track: 1.0            # a [m]; paper Table 1 (cylinder installation distance)
      body_mass: 12000.0         # m_b [kg]; paper Table 1
      roll_inertia: 4000.0       # J [kg m^2]; the paper's printed value (Table 1, "Nm^2"), held by python -m susp_ros.calibrate (variant paper_j)
      wheel_mass: 500.0          # m_w [kg] per wheel; paper Table 1
      tire_stiffness: 3.0e6      # K_t [N/m]; paper Table 1
      gravity: 9.81              # g [m/s^2]; standard value
      tire_contact: linear       # linear (the paper's: the tire also pulls) | unilateral (no tension: a wheel
                                 # off the road flies until it lands; for rough roads); docs/model.md 3
    strut:
      bore: 0.11                 # D [m]; paper Table 1
      rod: 0.09                  # d [m]; paper Table 1
      stroke_limit: 0.10         # [m] from equilibrium, either way; assumption (docs/model.md 7)
      end_stop_stiffness: 5.0e7  # [N/m] beyond the stroke limit; assumption (docs/model.md 7)
    gas:
      precharge_pressure: 9.25e6 # P0 [Pa]; paper Table 1 (balance pressure of accumulator)
      gas_volume: 1.3e-3         # V0 [m^3]; paper Table 1 (1.3 L)
      polytropic_exponent: 1.4   # n [-]; adiabatic, paper section 3.1
      topology: connected        # connected (paper) | independent (each strut its own accumulator, same V0)
    valve:
      oil_density: 870.0         # rho [kg/m^3]; Shock and Vibration 2021, art. 5526106, Table 1
      orifice_cd: 0.7            # c_z [-]; same source
      check_valve_cd: 0.6        # c_d [-]; same source
      nominal_orifice_area: 1.41e-5  # A_nominal [m^2]; same source
      check_valve_area: 3.93315e-05 # A_d [m^2]; assumption, fitted with the paper's J by python -m susp_ros.calibrate
      orifice_area_min: 2.82e-6  # A_min [m^2] = 0.2 A_nominal; assumption (valve design)
      orifice_area_max: 4.23e-5  # A_max [m^2] = 3 A_nominal; assumption (valve design)
      pipe_diameter: 0.013       # d_g = d_g1 = d_g2 [m]; Shock and Vibration 2021, art. 5526106
      pipe_length_1: 0.5         # l_g1 [m] (bore-side run); same source
      pipe_length_2: 2.5         # l_g2 [m] (cross run to the annulus); same source
      friction_factor: 0.03      # lambda [-]; assumption (turbulent steel pipe)
      friction_model: constant   # constant | reynolds (laminar 64/Re, turbulent Blasius)
      oil_viscosity: 3.0e-5      # nu [m^2/s], used only by friction_model reynolds; assumption (ISO VG 32 at 40 C)
      time_constant: 0.0         # tau [s] of the first-order lag of the applied orifice area behind its command;
                                 # 0 = the ideal valve of the paper; proportional valves of this size: 0.005-0.02
    road:
      speed: 20.2425             # [m/s] (72.9 km/h); fitted with the paper's J by python -m susp_ros.calibrate
      bump_height: 0.04          # h [m]; paper Fig. 4
      bump_length: 0.4           # L [m]; paper Fig. 4
      first_bump_time: 0.5       # [s] left wheel (and right, same_time) reaches the bump; docs/model.md 8
      second_bump_time: 1.5      # [s] right wheel reaches the bump in different_time; docs/model.md 8
      duration: 5.0              # [s] run length; docs/model.md 8
    sim:
      control_rate: 1000.0       # [Hz]; docs/model.md 7 choice
      substeps: 4                # RK4 steps per control period (docs/model.md 10); see test_plant.py for accuracy
      initial_condition: equilibrium  # equilibrium | unloaded_tires (the paper's drop start, docs/model.md 3)
    control:
      # LQR weights of docs/model.md 5: q on (z_b, theta, mean deflection, left/right wheel acceleration),
      # r on (nu1, nu2). Set by python -m susp_ros.tune (see its header for the objective).
      q: [1.0, 1.0, 157179000.0, 0.269189, 0.269189]
      r: [1.0, 100.0]   # python -m susp_ros.tune --seed 0 --objective pattern: pattern error 23.4 pp, margin +27.26 % (< 0 = all targets met)
      epsilon: 1.0e-3            # regularization of Q, docs/model.md 5
      velocity_threshold: 1.0e-4 # [m/s] below |s_dot| the inverter returns the nominal k, docs/model.md 6
      inverter: least_squares    # fl_lqr, bounded_hybrid, knee_hybrid: least_squares over the feasible strut forces | per_strut (the paper's clip)
      heave_priority: 0.5        # weight of the heave acceleration error in least_squares (1 - it: roll's)
      skyhook_gain: 1.0e5        # c_sky [N s/m] per strut (skyhook / hybrid)
      groundhook_gain: 1.0e5     # c_gnd [N s/m] per strut (groundhook / hybrid)
      hybrid_alpha: 0.5          # [-] blend: 1 = pure skyhook, 0 = pure groundhook
      shadd_alpha: 12.566        # [rad/s] Mixed SH-ADD switching frequency, 2 pi 2 Hz: above the body modes, below wheel hop
      # preview_lqr (susp_ros/control/preview.py): LQR on the linearized model with the road ahead known
      preview_horizon: 0.25      # h [s] road ahead under both tires the law reads; 0 = no preview (0-2)
      # preview_q, preview_r: weights as q and r, for preview_lqr; chosen from 5 random draws of
      # tune's log-weight box on 4 ISO 8608 cases (C, D at 15 m/s, 9 and 15 t) and the bumps, at h = 0.25 s
      preview_q: [4246.03, 11.8123, 1678.43, 0.00166238, 0.00166238]  # on (z_b, theta, mean deflection, wheel acc l, r)
      preview_r: [1.0, 0.112009]  # on (nu1, nu2)
      # bounded_hybrid (susp_ros/control/bounded_hybrid.py); set by
      # python -m susp_ros.tune --controller bounded_hybrid (same objective as the LQR weights).
      bh_passive_scale: 5.15382      # beta [-], multiple of the passive orifice force; tuned
      bh_relative_damping: -199045.0 # c_rel [N s/m] on the strut rate; tuned
      bh_roll_relative_damping: 208824.0  # c_rr [N s/m] on (s_dot_l - s_dot_r)/2; tuned
      bh_heave_skyhook: 933532.0     # c_h [N s/m] on z_b'; tuned
      bh_roll_skyhook: 0.0           # c_r [N s/m] on a theta'; tuned
      bh_groundhook: 244920.0        # c_g [N s/m] on the wheel velocity; tuned
      bh_deflection_stiffness: 2674020.0 # k_e [N/m] on the strut compression; tuned
      bh_force_compression: 60510.7  # F_comp [N] bound on the total dynamic strut force (up); tuned
      bh_force_rebound: 29126.7      # F_reb [N] bound on the total dynamic strut force (down); tuned
      # knee_hybrid (susp_ros/control/knee_hybrid.py): bounded_hybrid's terms with knees, designed for
      # the bumps and the roads together by python -m susp_ros.tune --controller knee_hybrid --objective robust.
      kh_passive_scale: 1.4261       # beta [-], multiple of the passive force beyond the rate knee
      kh_passive_knee: 0.178541      # v_k [m/s] strut rate below which the passive-like term is silent
      kh_relative_damping: -5457.95  # c_rel [N s/m] on the strut rate
      kh_roll_relative_damping: 33175.7 # c_rr [N s/m] on (s_dot_l - s_dot_r)/2
      kh_heave_skyhook: 71730.0      # c_h [N s/m] on z_b'
      kh_roll_skyhook: 10107.4       # c_r [N s/m] on a theta'
      kh_groundhook: 0.0             # c_g [N s/m] on the wheel velocity
      kh_deflection_stiffness: 356127.0 # k_e [N/m] on the strut compression beyond the stroke knee
      kh_stroke_knee: 0.0232338      # e_k [m] strut compression below which the stiffening is silent
      kh_force_compression: 99884.5  # F_comp [N] bound on the total dynamic strut force (up)
      kh_force_rebound: 105544.0     # F_reb [N] bound on the total dynamic strut force (down)
      kh_reference_mass: 12000.0     # m_ref [kg] the body mass the gains and bounds hold for
      kh_mass_exponent: 1.0          # p [-] the gains and bounds scale with (body_mass / m_ref)^p
      # preview_mpc (susp_ros/control/preview_mpc.py): a linear MPC on the road ahead, a box QP on the
      # damping forces per period; docs/model.md, "Preview MPC".
      mpc_horizon: 0.15              # h [s] predicted and road ahead under both tires the law reads
      mpc_blocks: 8                  # decision blocks over h: forces held 1, 1, 2, 4, ... periods
      mpc_q_tire: 3.0                # weight of (dynamic tire force / static tire load)^2
      mpc_q_travel: 30.0             # weight of (strut compression / stroke limit)^2
      mpc_force_weight: 0.004        # weight of (damping force / static tire load)^2 per period
      mpc_rate_cap: 0.3              # [m/s] predicted strut rates for the later blocks' force intervals clipped to this
      mpc_obstacle_law: bounded_hybrid  # blend toward it when the road ahead shows an obstacle (preview_hybrid's schedule) | none
      # preview_hybrid (susp_ros/control/preview_hybrid.py): the knee hybrid kernel on its road design
      # (phr_* below, named as kh_*) blended toward bounded_hybrid's values (bh_*) when the road ahead
      # shows an obstacle; docs/model.md, "Preview hybrid".
      ph_horizon: 0.1                # h [s] road ahead under both tires the law reads; 0 = no preview
      ph_obstacle_length: 0.2        # d [m] indicator: the largest road height change over d ahead, either tire
      ph_onset_height: 0.028         # [m] indicator at which the blend starts (the study's class D roads reach 0.0245)
      ph_full_height: 0.036          # [m] indicator at which the blend is all bounded_hybrid (the bumps: 0.04)
      ph_attack_time: 0.03           # [s] least time of the blend from 0 to 1
      ph_hold_time: 1.0              # [s] the blend holds this long once the obstacle has left the horizon
      ph_release_time: 0.5           # [s] least time of the blend from 1 back to 0 after the hold
      ph_valve_lead: first_order     # command what brings the lagging valve (valve.time_constant) to the law's area | none
      phr_passive_scale: 0.900912     # beta [-], multiple of the passive force beyond the rate knee
      phr_passive_knee: 0.238019      # v_k [m/s] strut rate below which the passive-like term is silent
      phr_relative_damping: 4170.14   # c_rel [N s/m] on the strut rate
      phr_roll_relative_damping: 48834.8 # c_rr [N s/m] on (s_dot_l - s_dot_r)/2
      phr_heave_skyhook: 87238.1      # c_h [N s/m] on z_b'
      phr_roll_skyhook: 9870.09       # c_r [N s/m] on a theta'
      phr_groundhook: 0.0             # c_g [N s/m] on the wheel velocity
      phr_deflection_stiffness: 1087910.0 # k_e [N/m] on the strut compression beyond the stroke knee
      phr_stroke_knee: 0.0195947      # e_k [m] strut compression below which the stiffening is silent
      phr_force_compression: 103705.0 # F_comp [N] bound on the total dynamic strut force (up)
      phr_force_rebound: 116165.0     # F_reb [N] bound on the total dynamic strut force (down)
      phr_reference_mass: 12000.0     # m_ref [kg] the body mass the gains and bounds hold for
      phr_mass_exponent: 0.252178     # p [-] the gains and bounds scale with (body_mass / m_ref)^p

# Node parameters (plant mode/duration, controller_type, road scenario, ...) are not set here:
# they keep their declared defaults unless given on the command line or by a launch file, so
# `ros2 run susp_ros plant --ros-args --params-file config/params.yaml -p mode:=realtime` and
# `ros2 launch susp_ros suspension.launch.py mode:=realtime` do what they say. Their names,
# defaults and ranges: `ros2 param describe /<node> <name>` or docs/ros.md.
