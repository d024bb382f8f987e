# tfdaemon configuration: the reference vehicle of dbc/tfdaemon.dbc.
#
# Check it with `tfdaemon check-config -c config/tfdaemon.yaml`: every problem is reported
# at once with its key path and line. Relative paths resolve against the directory of this
# file. Installed, the daemon reads /etc/tfdaemon/tfdaemon.yaml; give `dbc` as an absolute
# path there (installed from the wheel: /opt/tfdaemon/share/tfdaemon/dbc/tfdaemon.dbc).
# Units are SI unless a key's name says otherwise (_rad_s, _m_s, _s, _kg, ...).

bus:
  interface: socketcan          # python-can interface (socketcan, virtual, pcan, ...)
  channel: can0                 # CAN channel (can0, vcan0, ...)
  fd: false                     # open the bus in CAN FD mode
  receive_own_messages: false   # receive our own alarm frames back
  # bitrate: 500000             # [bit/s] only for interfaces that set it; socketcan's bit
  #                             # rate is set with `ip link set can0 type can bitrate ...`

dbc: ../dbc/tfdaemon.dbc        # vehicle DBC (any format cantools loads)
dbc_strict: true                # cantools strict loading (false tolerates overlapping signals)

signals:
  # Wheel speed per wheel (FL, FR, RL, RR; at least one). unit is one of rad/s, rpm, km/h,
  # m/s; it defaults to the DBC signal's unit when that is one of these (or KPH, kph, ...).
  # Linear units are circumferential speed: omega = v / vehicle.wheel_radius_m.
  # A message may be given by name or by frame ID (0x1A0).
  speed:
    FL: {message: ABS_WHEEL_SPEEDS_F, signal: WHEEL_SPEED_FL, unit: km/h}
    FR: {message: ABS_WHEEL_SPEEDS_F, signal: WHEEL_SPEED_FR, unit: km/h}
    RL: {message: ABS_WHEEL_SPEEDS_R, signal: WHEEL_SPEED_RL, unit: km/h}
    RR: {message: ABS_WHEEL_SPEEDS_R, signal: WHEEL_SPEED_RR, unit: km/h}

  # Torque on each wheel [N m], positive = braking, negative = driving. Three forms, the
  # first two combinable in one mapping (contributions to a wheel are summed):
  #   per wheel:  FL: {message, signal, scale: 1, sign: +1}   (N m = value * scale * sign;
  #               a list of such entries sums several signals onto one wheel)
  #   shared:     sources: [{message, signal, gain, wheels: [FL, FR]}]
  #               (N m on each listed wheel = value * gain, e.g. engine torque * overall
  #               drive ratio / 2 * -1, or brake pressure * brake gain)
  #   none:       torque: none  -> 0 N m with every speed sample (a warning is logged)
  # A wheel fed by several messages gets a torque once every one of them is current.
  torque:
    FL: {message: WHEEL_TORQUES_F, signal: WHEEL_TORQUE_FL, scale: 1, sign: 1}
    FR: {message: WHEEL_TORQUES_F, signal: WHEEL_TORQUE_FR, scale: 1, sign: 1}
    RL: {message: WHEEL_TORQUES_R, signal: WHEEL_TORQUE_RL, scale: 1, sign: 1}
    RR: {message: WHEEL_TORQUES_R, signal: WHEEL_TORQUE_RR, scale: 1, sign: 1}

  # Optional integrity checks per input message (by name):
  #   counter:  rolling-counter signal; it must advance by 1 modulo its range
  #   checksum: {signal: one whole byte, algorithm: crc8_sae_j1850 | crc8_sae_j1850_data_id
  #             | toyota | subaru, data_id: for crc8_sae_j1850_data_id, default = frame ID}
  #   timeout_periods: the message times out after this many periods without a frame
  #   period_s: the period [s]; default the DBC's GenMsgCycleTime
  integrity:
    ABS_WHEEL_SPEEDS_F:
      counter: ABS_F_COUNTER
      checksum: {signal: ABS_F_CRC, algorithm: crc8_sae_j1850_data_id}
      timeout_periods: 5
    ABS_WHEEL_SPEEDS_R:
      counter: ABS_R_COUNTER
      checksum: {signal: ABS_R_CRC, algorithm: crc8_sae_j1850_data_id}
      timeout_periods: 5
    WHEEL_TORQUES_F:
      counter: TRQ_F_COUNTER
      checksum: {signal: TRQ_F_CRC, algorithm: crc8_sae_j1850_data_id}
      timeout_periods: 5
    WHEEL_TORQUES_R:
      counter: TRQ_R_COUNTER
      checksum: {signal: TRQ_R_CRC, algorithm: crc8_sae_j1850_data_id}
      timeout_periods: 5

# The car (tfdaemon.core.params.VehicleParams); defaults: the passenger car PASSENGER_CAR.
vehicle:
  mass_kg: 1600.0               # vehicle mass m; each wheel carries m g / 4
  wheel_radius_m: 0.3           # rolling radius r (also converts km/h and m/s to rad/s)
  wheel_inertia_kg_m2: 1.0      # wheel + driveline share inertia J
  sigma_v: 0.0005               # rolling-resistance coefficient [s/m], eq. (4)
  track_m: 1.55                 # distance between the wheels of an axle [m] (curves)
  wheelbase_m: 2.7              # distance between the axles [m] (curves)

# LuGre tire/road parameters (TireParams); defaults: Canudas-de-Wit passenger-car set.
tire:
  sigma0_per_m: 40.0            # rubber longitudinal stiffness [1/m]
  sigma1_s_per_m: 4.9487        # rubber longitudinal damping [s/m]
  sigma2_s_per_m: 0.0018        # viscous relative damping [s/m]
  mu_c: 0.5                     # normalised Coulomb friction
  mu_s: 0.9                     # normalised static friction (mu_c <= mu_s <= 1)
  vs_m_s: 12.5                  # Stribeck velocity [m/s]

# The normal band of theta (ThetaBand), rule 2 and Theorem 1.
band:
  theta_bar: 2.5                # expected theta
  dtheta_max: 2.0               # rule 2 fires when |theta_hat - theta_bar| > dtheta_max
  tau_per_s: 0.1                # bound on |theta_dot| [1/s]
  theta_e_max: 0.2              # bound on the estimation error used by Theorem 1

# Adaptive observer (11)-(13). The defaults are tuned for the passenger car on the
# simulator (docs/theory.md, "What the paper's observer needed on a real car"): the paper's gamma1 = 20000 and k = max 2 theta_max |phi|
# belong to its 5 kg example and make theta_hat bang between its bounds on a car.
observer:
  gamma1: 200.0                 # adaptation gain of eq. (12)
  k_sgn: 0.05                   # gain of the switching term k B sgn(y - y_hat)
  boundary_layer_rad_s: 0.1     # sgn boundary layer [rad/s]; 0 = exact (implicit) sgn
  theta_min: 0.2                # projection bounds of theta_hat
  theta_max: 6.0
  # theta_init: 2.5             # initial theta_hat; default band.theta_bar
  max_substep_s: 0.01           # largest integration sub-step [s], in (0, 0.1]: one per
  #                             # 10 ms ABS frame (L-stable, so accuracy, not stability, sets it)
  adapt_min_slip_m_s: 0.05      # adaptation dead-zone: theta_hat frozen while |vr_hat| < this
  speed_ref_gain_per_s: 30.0    # pull v_hat to r x median wheel speed at this rate [1/s]
  #                             # (0: the paper's single-wheel observer exactly)
  adapt_bandwidth_per_s: 300.0  # normalised adaptation: caps the theta_hat loop rate [1/s]
  #                             # (0: the paper's law; it jumps to a bound when a wheel slides)
  slip_substep_s: 0.001         # sub-step while the wheel slips [s] (<= max_substep_s; 0: off):
  #                             # 10 ms steps let theta_hat run to a bound at the grip limit
  grip_bound: true              # a rolling wheel bounds theta_hat: its measured friction
  #                             # |x1| proves theta <= mu_s/|x1| (false: the paper's observer)
  grip_bound_trigger: 0.03      # once theta_hat > mu_s/((1+t)|x1|) (model nearly at its limit)
  grip_bound_margin: 0.3        # ... it is set to mu_s/((1+m)|x1|): headroom for the model
  design_objective: printed     # gains: design -> "printed" (smallest Theorem 1 dbar; L ~ 0 for
  #                             # a car: v_ref injection does the tracking), "lemma", "margin"
  gains: design                 # "design": L, P, gamma2 from the LMI (17)-(18) at start-up
  #                             # (cached in the state directory); or given:
  #                             # {L: [l1, l2, l3], P: [[..],[..],[..]], gamma2: g}

# Fault rules (RuleParams).
rules:
  residual_threshold_rad_s: 5.0 # rule 1 threshold [rad/s]: a number (calibrated on fault-
  #                             # free drives: `tfdaemon calibrate`), or "theory" for Theorem
  #                             # 1's (2/r) dbar (48.7 rad/s for this car: `tfdaemon design`)
  jump_trigger_samples: 3       # consecutive rule-1 violations that raise JUMP_FAULT
  shift_trigger_samples: 10     # consecutive rule-2 violations that raise SHIFT_FAULT
  clear_samples: 100            # consecutive clean samples that clear a fault
  latch: true                   # keep a fault until reset (persisted in state_dir); false:
  #                             # clear after clear_samples clean excited samples
  excitation_min_slip_m_s: 0.5  # slip against the median wheel that counts as excited [m/s]
  min_speed_m_s: 3.0            # below this vehicle speed no rule is judged [m/s]
  common_mode_wheels: 2         # this many wheels slipping (ABS/TCS on the car, pulling
  #                             # away): a vehicle-level event, no wheel is judged ...
  common_mode_hold_s: 1.0       # ... counting the wheels that slipped within this long [s],
  #                             # at once or in turn (ABS cycles the wheels out of phase)
  lone_slip_min_s: 0.15         # a lone slip is confirmed this long after it began unless
  #                             # another wheel slipped first; rule 1 judges its samples then
  differential_residual: true   # rule 1 on the residual against the axle mate's
  arm_learning_s: 0.3           # rule 1 armed after this much excited (learning) time [s];
  #                             # 0: at once (faster detection, more false alarms: docs/history.md)
  breakaway_dtheta_min: 0.75    # rule 1 judges a lone slip only if the theta it broke away
  #                             # at (mu_s / max |x1_meas|) is this much above theta_hat: a
  #                             # loss of grip, not the wheel at its limit (not in the paper;
  #                             # half the smallest jump of interest, 1.5); 0: judge all
  breakaway_window_s: 0.3       # ... reading the largest friction of the last 0.15-0.3 s [s]
  breakaway_drift_per_s: 0.1    # ... and this much more per second [1/s] above the wheel's
  #                             # last reading that was no such step (every slip is
  #                             # read): the road may change while a wheel does not slip
  breakaway_step_readings: 2    # this many such steps of a wheel in a row, lone or in ABS
  #                             # stops, raise JUMP_FAULT (not in the paper); 0: off
  breakaway_step_at_once_dtheta: 1.5  # ... one step this large (over the reference and
  #                             # the axle mate's reading) at once; 0: never
  breakaway_step_at_once_ratio: 0.5  # ... or one step this fraction of the reference
  #                             # (and of the mate's reading) at once; 0: never
  breakaway_step_at_once_lone: true  # ... or one step read while the wheel slips alone
  #                             # (any step at once: only of a slip the way the torque
  #                             # pushes the wheel; docs/history.md, eighth change)
  breakaway_theta_max: 12.0     # a reading above this (peak friction below mu_s/12) is
  #                             # no grip reading: an ABS release, no torque signal
  breakaway_band_readings: 2    # this many readings in a row breakaway_dtheta_min above
  #                             # the band raise SHIFT_FAULT (not in the paper); 0: off
  breakaway_gain_readings: 1    # this many steps of more grip in a row (against an axle
  #                             # mate that reads less) raise JUMP_FAULT; 0: off
  slide_error: 0.1              # the slide test: a lone slip whose sliding friction reads
  #                             # theta (1 + this) above the rolling bound raises JUMP_FAULT
  #                             # (the reading's relative error; docs/detection.md); 0: off
  excitation_hold_s: 0.5        # rule 2 judges theta_hat this long after excitation [s]
  stale_timeout_s: 0.1          # no speed sample for this long: the wheel is STALE [s]
  sensor_fault_s: 2.0           # a speed signal that reads 0, freezes, or is 50 % off the
                                # others with no torque to explain it, this long: SENSOR_FAULT
                                # (not a tire fault; not judged meanwhile) [s]; 0: off

# Alarm frames on the bus (layout: tfdaemon/canio/alarm.py and dbc/tfdaemon.dbc).
alarm:
  enabled: true                 # send alarm frames
  # dbc: ../dbc/tfdaemon.dbc    # DBC with the alarm messages; default: the vehicle dbc
  # dbc_strict: true            # strict loading of alarm.dbc
  status_message: TFD_STATUS    # summary: every wheel's state and rule, counter, CRC
  wheel_messages:               # per-wheel detail (theta_hat, residual); null = none
    FL: TFD_WHEEL_FL
    FR: TFD_WHEEL_FR
    RL: TFD_WHEEL_RL
    RR: TFD_WHEEL_RR
  cycle_s: 0.1                  # cyclic send period [s], timed from the last send: never shorter
  send_on_change: true          # also send at once when a state or rule changes

# Prometheus metrics endpoint.
metrics:
  enabled: true
  address: 127.0.0.1            # loopback only: a box has a cellular modem; never 0.0.0.0
  port: 9712

# Directory for persisted state (latched faults). Unset: $STATE_DIRECTORY (systemd
# StateDirectory=, resolved when the daemon starts, not when the config is checked), else
# /var/lib/tfdaemon.
# state_dir: /var/lib/tfdaemon

queue_size: 4096                # bounded queue of decoded samples from reader to engine
