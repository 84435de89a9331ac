# Petukhov (2019) case F: fuel-optimal transfer to GEO in 10 revolutions at constant thrust,
# from an orbit inclined 48.8 deg with perigee 70 deg from the node (true anomaly at
# departure 80 deg: docs/method.md#true-longitude-is-not-the-true-anomaly).
name: seed-ot-10rev
problem: fuel_optimal
revolutions: 10
central_body: {mu_km3_s2: 398600.44, radius_km: 6371.0}
initial_orbit: {perigee_altitude_km: 10000.0, apogee_altitude_km: 60000.0,
                inclination_deg: 48.8, raan_deg: 0.0, arg_perigee_deg: 70.0,
                true_longitude_deg: 150.0}
target_orbit: {perigee_altitude_km: 35793.0, apogee_altitude_km: 35793.0,
               inclination_deg: 0.0, raan_deg: 0.0, arg_perigee_deg: 0.0}
spacecraft: {mass_kg: 1000.0, thrust_n: 3.0, isp_s: 1520.0}
