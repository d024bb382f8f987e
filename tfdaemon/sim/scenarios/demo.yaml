name: demo
description: >
  The built-in demo drive (tfdaemon demo): 30 s of a passenger car on dry asphalt
  with the front-left tire failing at t = 20 s. Coasting from 33 m/s, a gentle brake
  (3-4.5 s, stuck: unobservable), an acceleration (4.5-8 s), an emergency stop pulse
  with ABS on every wheel (10-10.8 s: all wheels slip together, a vehicle-level event
  that is not judged), then a brake at 450 N m per wheel from 19 s. Before all that,
  a brake pulse on FL alone (1-1.7 s, as in paper-jump): the healthy tire slips alone
  under ABS, theta_hat learns the road and rule 1 is armed, with no alarm. At 20 s theta of FL jumps from 1 to 3: its
  friction limit mu_s/theta = 0.3 falls below the demand (|mu| about 0.38), FL slides
  under ABS while the other wheels stay stuck, and the breakaway step raises JUMP_FAULT on FL.
duration_s: 30
seed: 7
vehicle: passenger-car
initial:
  speed_m_s: 33
inputs:
  torque_nm:
    all:
      start: 0
      segments:
        - hold: 3.0
        - ramp: {to: 450, duration_s: 0.3}
        - hold: 1.2
        - ramp: {to: -250, duration_s: 0.3}
        - hold: 3.2
        - ramp: {to: 0, duration_s: 0.3}
        - hold: 1.7
        - ramp: {to: 1300, duration_s: 0.1}
        - hold: 0.6
        - ramp: {to: 0, duration_s: 0.1}
        - hold: 8.2
        - ramp: {to: 450, duration_s: 0.3}
        - hold: 3.7
        - ramp: {to: 0, duration_s: 0.3}
        - hold: 6.7
    FL:                         # as all, after a brake pulse on FL alone at 1 s
      start: 0
      segments:
        - hold: 1.0
        - ramp: {to: 1300, duration_s: 0.1}
        - hold: 0.5
        - ramp: {to: 0, duration_s: 0.1}
        - hold: 1.3
        - ramp: {to: 450, duration_s: 0.3}
        - hold: 1.2
        - ramp: {to: -250, duration_s: 0.3}
        - hold: 3.2
        - ramp: {to: 0, duration_s: 0.3}
        - hold: 1.7
        - ramp: {to: 1300, duration_s: 0.1}
        - hold: 0.6
        - ramp: {to: 0, duration_s: 0.1}
        - hold: 8.2
        - ramp: {to: 450, duration_s: 0.3}
        - hold: 3.7
        - ramp: {to: 0, duration_s: 0.3}
        - hold: 6.7
  slip_control: true
theta:
  all: dry
  FL:
    base: dry
    faults:
      - jump: {at_s: 20.0, to: 3.0}
sensor:
  speed: {period_s: 0.01, jitter_s: 0.0003, drop_prob: 0.001, noise_rad_s: 0.01,
          resolution_km_h: 0.01}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 100
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults:
    - {wheel: FL, type: jump, onset_s: 20.0}
