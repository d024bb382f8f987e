name: paper-jump
description: >
  The paper's jump fault (Section 4, Figs. 2-3) on a passenger car: theta of the
  front-left wheel jumps from 1 (dry) to 3 at t = 5 s; the other wheels stay at 1.
  Excitation: a hard brake pulse on FL alone (1300 N m, demand |mu| about 1.1 >
  mu_s/theta = 0.9, ABS cycling) makes FL slip against the other wheels from about
  1.05 s to 1.7 s, so theta_hat of FL can settle near 1 before the fault (afterwards
  FL takes about a second to roll freely again). From 3 s the car brakes at 450 N m
  per wheel (|mu| about 0.37, 0.38 g): below mu_s/theta = 0.9 on dry, so every wheel
  is stuck (vr about 0, theta unobservable) until the jump. Once theta_FL = 3 the
  friction limit mu_s/theta = 0.3 is below the demand: FL slides within about 25 ms
  of 5 s and keeps slipping against the others (ABS cycling) to the end, while FR, RL
  and RR stay stuck (|vr| < 1e-3 m/s). The car is at about 9 m/s at 10 s.
duration_s: 10
seed: 1
vehicle: passenger-car
initial:
  speed_m_s: 36
inputs:
  torque_nm:
    all:
      start: 0
      segments:
        - hold: 2.7
        - ramp: {to: 450, duration_s: 0.3}
        - hold: 7.0
    FL:
      start: 0
      segments:
        - hold: 1.0
        - ramp: {to: 1300, duration_s: 0.1}
        - hold: 0.5
        - ramp: {to: 0, duration_s: 0.1}
        - hold: 1.0
        - ramp: {to: 450, duration_s: 0.3}
        - hold: 7.0
  slip_control: true
theta:
  all: dry
  FL:
    base: dry
    faults:
      - jump: {at_s: 5.0, to: 3.0}
sensor:
  speed: {period_s: 0.01, jitter_s: 0.0003, drop_prob: 0.001, noise_rad_s: 0.01,
          resolution_km_h: 0.01}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 1000
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults:
    - {wheel: FL, type: jump, onset_s: 5.0}
  excited:
    - {wheel: FL, from_s: 1.1, to_s: 1.6}
    - {wheel: FL, from_s: 5.05, to_s: 9.5}
