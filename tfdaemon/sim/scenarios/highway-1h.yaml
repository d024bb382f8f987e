name: highway-1h
description: >
  One hour on a dry highway, fault-free. The PI driver (front-wheel drive, ABS/TCS)
  follows a target speed: 25 -> 33 m/s in the first minute, then every 10 minutes an
  overtake (to 38 m/s at about 0.6 m/s^2 and back) and a slowdown in traffic (to
  20 m/s at about 1.3 m/s^2, one minute, back at about 0.9 m/s^2). theta of each wheel
  is dry asphalt (1) plus an independent, seeded, band-limited road variation with
  |theta - 1| <= 0.3 and |theta_dot| <= 0.05/s (within the paper's tau = 0.1), so
  theta stays inside the normal band 0.5..4.5 and neither rule may fire. The demands
  stay below |mu| = 0.2, far under mu_s/theta (about 0.7 or more): every wheel is
  stuck (vr about 0) for the whole hour and theta is never observable; this scenario
  measures false alarms and the unobservable-state logic. The truth is recorded at
  10 Hz to keep it small.
duration_s: 3600
seed: 5
vehicle: passenger-car
initial:
  speed_m_s: 25
inputs:
  driver:
    target_speed_m_s:
      knots: [
              [0, 25], [60, 33], [180, 33], [188, 38], [208, 38], [218, 33],
              [360, 33], [370, 20], [430, 20], [445, 33], [780, 33], [788, 38],
              [808, 38], [818, 33], [960, 33], [970, 20], [1030, 20], [1045, 33],
              [1380, 33], [1388, 38], [1408, 38], [1418, 33], [1560, 33], [1570, 20],
              [1630, 20], [1645, 33], [1980, 33], [1988, 38], [2008, 38], [2018, 33],
              [2160, 33], [2170, 20], [2230, 20], [2245, 33], [2580, 33], [2588, 38],
              [2608, 38], [2618, 33], [2760, 33], [2770, 20], [2830, 20], [2845, 33],
              [3180, 33], [3188, 38], [3208, 38], [3218, 33], [3360, 33], [3370, 20],
              [3430, 20], [3445, 33], [3600, 33]]
    driven_axle: front
    brake_front_share: 0.6
  slip_control: true
theta:
  all:
    base: dry
    variation: {amplitude: 0.3, tau_per_s: 0.05, correlation_s: 60, knot_spacing_s: 1.0}
sensor:
  speed: {period_s: 0.01, jitter_s: 0.0003, drop_prob: 0.001, noise_rad_s: 0.01,
          resolution_km_h: 0.01}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 10
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults: []
