# Petukhov (2019) case A with the Earth's oblateness: power-limited transfer to GEO in 20
# revolutions, J2 = 1.08262668e-3 with its reference radius 6378.137 km (EGM96).
name: seed-om-20rev-j2
problem: power_limited
revolutions: 20
central_body: {mu_km3_s2: 398600.44, radius_km: 6371.0,
               j2: 1.08262668e-3, j2_radius_km: 6378.137}
initial_orbit: {perigee_altitude_km: 10000.0, apogee_altitude_km: 60000.0,
                inclination_deg: 30.0, raan_deg: 0.0, arg_perigee_deg: 0.0,
                true_longitude_deg: 150.0}
target_orbit: {perigee_altitude_km: 35793.0, apogee_altitude_km: 35793.0,
               inclination_deg: 0.0, raan_deg: 0.0, arg_perigee_deg: 0.0}
spacecraft: {mass_kg: 1000.0, thrust_n: 0.29, isp_s: 1800.0}
