name: brake-accel
description: >
  Fault-free drive on dry asphalt (theta 1 on all wheels) with accelerations and
  braking, driven by the PI driver (front-wheel drive, brakes split 60/40) with
  ABS/TCS. Pull away from 10 to 25 m/s (about 1.5 m/s^2), cruise, brake at about
  3 m/s^2 to 15 m/s, accelerate, and from t = 36 s an emergency stop request: the
  driver saturates at 9 m/s^2, the front wheels are asked for |mu| about 1.1 >
  mu_s/theta = 0.9 and slip under ABS from about 36.0 s to 38.5 s (excited) while the
  rear wheels (|mu| about 0.7) slip only during the first 0.35 s; the car stops at
  about 41.5 s and pulls away again at 42 s. Everywhere else every wheel is stuck (vr about 0):
  on dry asphalt only demands above 0.9 g make a wheel slip, so theta is unobservable
  outside the emergency stop.
duration_s: 60
seed: 3
vehicle: passenger-car
initial:
  speed_m_s: 10
inputs:
  driver:
    target_speed_m_s:
      knots: [[0, 10], [2, 10], [12, 25], [20, 25], [23.3, 15], [28, 15], [33, 22],
              [36, 22], [38.5, 0], [42, 0], [52, 15], [60, 15]]
    kp_per_s: 1.0
    ki_per_s2: 0.1
    driven_axle: front
    brake_front_share: 0.6
    max_accel_m_s2: 3.0
    max_decel_m_s2: 9.0
  slip_control: true
theta:
  all: dry
sensor:
  speed: {period_s: 0.01, jitter_s: 0.0003, drop_prob: 0.001, noise_rad_s: 0.01,
          resolution_km_h: 0.01}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 1000
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults: []
  excited:
    - {wheel: FL, from_s: 36.1, to_s: 38.4}
    - {wheel: FR, from_s: 36.1, to_s: 38.4}
