# GTO to GEO, the cheapest transfer in 60 days: fuel-optimal at a fixed flight time over any
# number of revolutions, arriving anywhere on GEO (the data of pyqlaw's example: a Q-law peer
# always thrusting takes 59.39 days and ends at 843.09 kg). `revolutions` is only the guess of
# the minimum-time transfer the solve starts from (docs/method.md, "The path in the flight time").
name: gto-geo-fixed-time
problem: fuel_optimal
time_of_flight_days: 60
angular_range: free
final_longitude: free
revolutions: 85
central_body: {mu_km3_s2: 398600.44, radius_km: 6378.0}
initial_orbit: {semi_major_axis_km: 24371.0, eccentricity: 0.7300890402527594,
                inclination_deg: 23.0, raan_deg: 0.0, arg_perigee_deg: 0.0,
                true_longitude_deg: 0.0}
target_orbit: {semi_major_axis_km: 42164.0, eccentricity: 0.0,
               inclination_deg: 3.0, raan_deg: 0.0, arg_perigee_deg: 0.0}
spacecraft: {mass_kg: 1000.0, thrust_n: 0.45, isp_s: 1500.5124073970214}
