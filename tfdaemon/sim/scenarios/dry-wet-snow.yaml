name: dry-wet-snow
description: >
  Fault-free drive through changing weather: theta of all wheels moves from dry (1)
  to wet (2.5) between 20 s and 35 s and from wet to snow (4) between 50 s and 65 s,
  at the normal-band rate limit tau = 0.1/s (theta stays inside the band 0.5..4.5, so
  neither rule may fire). The PI driver (front-wheel drive, brakes 60/40, ABS/TCS)
  cruises at 25 m/s, brakes at about 3 m/s^2 to 18 m/s at 10 s (dry), 40 s (wet) and
  75 s (snow) and accelerates back each time (about 1.75 m/s^2 on the front axle).
  Per front wheel the braking asks |mu| about 0.37 and the acceleration about 0.36;
  per rear wheel the braking asks about 0.25. Excitation therefore follows the
  friction limit mu_s/theta (0.9 dry, 0.36 wet, 0.225 snow): on dry every wheel stays
  stuck (vr about 0, theta unobservable) the whole time; on wet the front wheels slip
  (ABS/TCS) during the braking (about 40.0-42.3 s) and the acceleration (45.0-49.5 s);
  on snow the front wheels slip from 75.0 s to 77.8 s and from 80.0 s to 88.0 s and
  the rear wheels from 75.1 s to 77.3 s. Cruising is unobservable on every surface.
duration_s: 90
seed: 4
vehicle: passenger-car
initial:
  speed_m_s: 25
inputs:
  driver:
    target_speed_m_s:
      knots: [[0, 25], [10, 25], [12.3, 18], [15, 18], [19, 25],
              [40, 25], [42.3, 18], [45, 18], [49, 25],
              [75, 25], [77.3, 18], [80, 18], [84, 25], [90, 25]]
    driven_axle: front
    brake_front_share: 0.6
  slip_control: true
theta:
  all:
    road:
      transition_rate_per_s: 0.1
      surfaces: [[0, dry], [20, wet], [50, snow]]
sensor:
  speed: {period_s: 0.01, jitter_s: 0.0003, drop_prob: 0.001, noise_rad_s: 0.01,
          resolution_km_h: 0.01}
  torque: {period_s: 0.01, jitter_s: 0.0003, noise_nm: 1.0, resolution_nm: 1.0}
sim:
  truth_rate_hz: 200
expect:
  band: {theta_bar: 2.5, dtheta_max: 2.0, tau_per_s: 0.1, theta_e_max: 0.2}
  faults: []
  excited:
    - {wheel: FL, from_s: 40.1, to_s: 42.2}
    - {wheel: FL, from_s: 45.1, to_s: 49.4}
    - {wheel: FL, from_s: 75.1, to_s: 77.7}
    - {wheel: FL, from_s: 80.1, to_s: 87.9}
    - {wheel: RL, from_s: 75.2, to_s: 77.2}
