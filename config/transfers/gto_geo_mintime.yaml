# pyqlaw's GTO-to-GEO example: minimum time over any number of revolutions, free arrival longitude.
name: gto-geo-mintime
problem: min_time
revolutions: 80
angular_range: free
final_longitude: free
central_body: {mu_km3_s2: 398600.44, radius_km: 6378.0}
initial_orbit: {semi_major_axis_km: 24371.0, eccentricity: 0.7300890402527594,
                inclination_deg: 23.0, raan_deg: 0.0, arg_perigee_deg: 0.0,
                true_longitude_deg: 0.0}
target_orbit: {semi_major_axis_km: 42164.0, eccentricity: 0.0,
               inclination_deg: 3.0, raan_deg: 0.0, arg_perigee_deg: 0.0}
spacecraft: {mass_kg: 1000.0, thrust_n: 0.45, isp_s: 1500.5124073970214}
