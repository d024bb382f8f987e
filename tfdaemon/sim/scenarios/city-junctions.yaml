name: city-junctions
description: >
  Fault-free city drive on dry asphalt (theta 1 on all wheels) through tight turns, for
  false alarms in them: in a curve each wheel rolls on its own path (the path section),
  so the wheel speeds differ by up to 27 % while no wheel slips. The PI driver
  (front-wheel drive, brakes split 60/40, ABS/TCS) cruises at 12 m/s between four
  junction turns of about 90 deg, each taken accelerating out of it with drive torque on:
  right R 10 m from 5 m/s at 7.5-11.35 s; left R 8 m pulling away from a stop (24-26 s)
  at about 4 m/s, 26.3-30.7 s; right R 12 m from 6 m/s at 90.0-93.9 s; left R 10 m from
  5 m/s at 104.0-107.85 s. A roundabout at 7 m/s takes the third exit (42.5-55.4 s: 45 deg
  right on R 12 m, half a circle left on R 15 m, 48 deg right out while accelerating),
  and in a 90 deg left bend on R 25 m (67.5-74.8 s) the driver brakes from 10 to 5 m/s at
  2.5 m/s^2 (70-72 s) with the curvature held. The outer front wheel turns 1.27 times as
  fast as the inner rear one at R 8 m (1.20 at R 10 m, 1.16 at R 12 m): up to 0.75 m/s
  between a wheel's circumferential speed and the vehicle's. The demands stay below
  |mu| = 0.43 (the front wheels accelerating out), under mu_s/theta = 0.9: every wheel is
  stuck against its own ground speed for the whole drive (true slip vr below 0.08 m/s,
  the model's brief micro-slip when the torque changes), nothing is excited and nothing
  may be raised. The lateral acceleration (up to 5 m/s^2 on the exits) takes no share of
  the friction in the plant, and every wheel carries m g / 4.
duration_s: 120
seed: 11
vehicle: passenger-car
initial:
  speed_m_s: 12
inputs:
  driver:
    target_speed_m_s:
      knots: [[0, 12], [4, 12], [7, 5], [9, 5], [13.5, 12],
              [20, 12], [24, 0], [26, 0], [28, 4], [29, 4], [33, 12],
              [40, 12], [42.5, 7], [54, 7], [57.5, 12],
              [66, 12], [67, 10], [70, 10], [72, 5], [73.5, 5], [77.5, 12],
              [88, 12], [90.4, 6], [91.5, 6], [95.5, 12],
              [102, 12], [104.3, 5], [105.5, 5], [110, 12], [120, 12]]
    driven_axle: front
    brake_front_share: 0.6
    max_accel_m_s2: 3.0
    max_decel_m_s2: 9.0
  slip_control: true
theta:
  all: dry
path:
  track_m: 1.55
  wheelbase_m: 2.7
  turns:
    - {at_s: 7.5, duration_s: 3.85, radius_m: 10, direction: right, ramp_s: 1.2}
    - {at_s: 26.3, duration_s: 4.4, radius_m: 8, direction: left, ramp_s: 1.2}
    - {at_s: 42.5, duration_s: 2.35, radius_m: 12, direction: right, ramp_s: 1.0}
    - {at_s: 44.85, duration_s: 8.2, radius_m: 15, direction: left, ramp_s: 1.5}
    - {at_s: 53.05, duration_s: 2.35, radius_m: 12, direction: right, ramp_s: 1.0}
    - {at_s: 67.5, duration_s: 7.3, radius_m: 25, direction: left, ramp_s: 2.0}
    - {at_s: 90.0, duration_s: 3.9, radius_m: 12, direction: right, ramp_s: 1.2}
    - {at_s: 104.0, duration_s: 3.85, radius_m: 10, direction: left, ramp_s: 1.2}
sensor:
  speed: {period_s: 0.01, jitter_s: 0.0003, drop_prob: 0.001, noise_rad_s: 0.01,
          resolution_km_h: 0.01}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 100
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults: []
