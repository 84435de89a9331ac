# Parameters of the lowthrust_optimiser node: the default transfer (Petukhov 2019 case A,
# power-limited, 20 revolutions) in the transfer schema of lowthrust_core, as ROS 2
# parameters. Doubles are written with a decimal point (an integer for a double parameter
# stops the node at start-up). solver.* take lowthrust_core.spec.SOLVER_DEFAULTS unless set
# here. An orbit may be given by semi_major_axis_km + eccentricity instead of the altitudes.
/**:
  ros__parameters:
    request_id: default
    sample_step_deg: 5.0
    trajectory_frame_id: earth_inertial
    name: seed-om-20rev
    problem: power_limited
    revolutions: 20.0
    central_body:
      mu_km3_s2: 398600.44
      radius_km: 6371.0
    initial_orbit:
      perigee_altitude_km: 10000.0
      apogee_altitude_km: 60000.0
      inclination_deg: 30.0
      raan_deg: 0.0
      arg_perigee_deg: 0.0
      true_longitude_deg: 150.0
    target_orbit:
      perigee_altitude_km: 35793.0
      apogee_altitude_km: 35793.0
      inclination_deg: 0.0
      raan_deg: 0.0
      arg_perigee_deg: 0.0
    spacecraft:
      mass_kg: 1000.0
      thrust_n: 0.29
      isp_s: 1800.0
