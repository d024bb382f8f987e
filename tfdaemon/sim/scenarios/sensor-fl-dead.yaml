name: sensor-fl-dead
description: >
  Fault-free drive on dry asphalt (theta 1 on all wheels) with a broken wheel-speed
  sensor: the PI driver (front-wheel drive, brakes split 60/40, ABS/TCS) pulls away
  from 10 to 25 m/s, cruises, slows to 15 m/s and speeds up again. From t = 10 s to
  20 s the FL speed signal reads 0 (a broken sensor or harness; the wheel itself rolls
  on), then it is good again. tfdaemon enters SENSOR_FAULT on FL rules.sensor_fault_s
  (2 s) after the signal broke, leaves it 2 s after it is back, and raises no tire alarm
  on any wheel. Between the two, FL is left out of the other wheels' reference speed and
  learns nothing. On dry asphalt at these demands every wheel is stuck (vr about 0):
  no wheel is excited, so no wheel is judged and the rules have nothing to say; a
  broken sensor must not make it look otherwise.
duration_s: 30
seed: 5
vehicle: passenger-car
initial:
  speed_m_s: 10
inputs:
  driver:
    target_speed_m_s:
      knots: [[0, 10], [2, 10], [12, 25], [17, 25], [20.3, 15], [24, 15], [30, 22]]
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
  speed:
    period_s: 0.01
    jitter_s: 0.0003
    drop_prob: 0.001
    noise_rad_s: 0.01
    resolution_km_h: 0.01
    failures:
      - {wheel: FL, from_s: 10.0, to_s: 20.0, mode: zero}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 100
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults: []
