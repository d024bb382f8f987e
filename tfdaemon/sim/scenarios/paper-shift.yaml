name: paper-shift
description: >
  The paper's shift fault (Section 4, Figs. 4-5) on a passenger car on a wet road
  (theta 2.5 on all wheels): from t = 5 s theta of the front-left wheel drifts upward
  at 0.4/s (four times the normal |theta_dot| <= tau = 0.1) until it reaches 5.5 at
  12.5 s; it leaves the normal band theta_bar + dtheta_max = 4.5 at t = 10 s.
  Excitation: on wet asphalt a wheel holds |mu| < mu_s/theta = 0.36, so FL alone is
  braked (a wheel-individual test manoeuvre, like an ESC intervention) with 520 N m
  from 2 s to the end (|mu| demand about 0.43, ABS cycling): FL slips against the
  other wheels, which carry no torque and roll freely (stuck, vr about 0), from about
  2 s to 14 s -- before the drift, so theta_hat can settle near 2.5, and throughout
  the drift. Speed falls from 30 to about 22 m/s.
duration_s: 14
seed: 2
vehicle: passenger-car
initial:
  speed_m_s: 30
inputs:
  torque_nm:
    FL:
      start: 0
      segments:
        - hold: 1.8
        - ramp: {to: 520, duration_s: 0.2}
        - hold: 12.0
  slip_control: true
theta:
  all: wet
  FL:
    base: wet
    faults:
      - drift: {onset_s: 5.0, rate_per_s: 0.4, limit: 5.5}
sensor:
  speed: {period_s: 0.01, jitter_s: 0.0003, drop_prob: 0.001, noise_rad_s: 0.01,
          resolution_km_h: 0.01}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 1000
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults:
    - {wheel: FL, type: shift, onset_s: 5.0, leaves_band_s: 10.0}
  excited:
    - {wheel: FL, from_s: 2.1, to_s: 5.0}
    - {wheel: FL, from_s: 5.0, to_s: 14.0}
