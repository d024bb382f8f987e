name: launch-snow
description: >
  Fault-free drive on snow (theta 4 on all wheels) that pulls away from rest, driven
  by the PI driver (front-wheel drive, brakes split 60/40) with ABS/TCS. The slip
  controller acts only above 2 m/s, so at the launch (from 2 s) the front wheels spin
  up to 150 m/s of slip (the plant has no engine-speed limit) while the car is below
  min_speed_m_s; the engine can first read them when the car passes it, deep in the
  slide. The car then cruises at
  15 m/s, brakes to 5 m/s at about 3 m/s^2 from 20 s (ABS on every wheel), pulls away
  again and brakes to a stop from 36 s. The front wheels are excited (slip by more than
  0.5 m/s, in turn with gaps under 1 s) from 2.1 s to 16.9 s, from 20.1 s to 24.3 s and
  from 26.2 s to 41.9 s, the rear wheels from 20.3 s to 23.8 s and from 37.1 s to 41.6 s:
  vehicle events throughout, no wheel slips alone. Nothing may be raised: a slide's
  friction is an upper bound of theta like any reading, once its viscous share sigma2 vr
  (0.1-0.28 at such slips) is not taken for bristle friction.
duration_s: 45
seed: 5
vehicle: passenger-car
initial:
  speed_m_s: 0
inputs:
  driver:
    target_speed_m_s:
      knots: [[0, 0], [2, 0], [7, 15], [20, 15], [23.3, 5], [26, 5], [32, 15],
              [36, 15], [41, 0], [45, 0]]
    driven_axle: front
    brake_front_share: 0.6
    max_accel_m_s2: 3.0
    max_decel_m_s2: 3.0
  slip_control: true
theta:
  all: snow
sensor:
  speed: {period_s: 0.01, jitter_s: 0.0003, drop_prob: 0.001, noise_rad_s: 0.01,
          resolution_km_h: 0.01}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 200
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults: []
