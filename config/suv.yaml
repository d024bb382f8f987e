# tfdaemon: a 2400 kg SUV on the reference DBC (dbc/tfdaemon.dbc), the evaluation's
# second vehicle (`tfdaemon evaluate -c config/suv.yaml`). Everything not given here
# takes its default, which is what config/tfdaemon.yaml states for the passenger car
# (docs/configuration.md lists every key): the tire, band, observer and rule settings
# are the car's, and the observer gains are designed for this vehicle at start-up
# (`gains: design`, Theorem 1's LMI; `tfdaemon design -c config/suv.yaml` shows them).
# A copy of this file with your own vehicle's numbers is how to start on another car.

dbc: ../dbc/tfdaemon.dbc

signals:
  speed:
    FL: {message: ABS_WHEEL_SPEEDS_F, signal: WHEEL_SPEED_FL, unit: km/h}
    FR: {message: ABS_WHEEL_SPEEDS_F, signal: WHEEL_SPEED_FR, unit: km/h}
    RL: {message: ABS_WHEEL_SPEEDS_R, signal: WHEEL_SPEED_RL, unit: km/h}
    RR: {message: ABS_WHEEL_SPEEDS_R, signal: WHEEL_SPEED_RR, unit: km/h}
  torque:
    FL: {message: WHEEL_TORQUES_F, signal: WHEEL_TORQUE_FL}
    FR: {message: WHEEL_TORQUES_F, signal: WHEEL_TORQUE_FR}
    RL: {message: WHEEL_TORQUES_R, signal: WHEEL_TORQUE_RL}
    RR: {message: WHEEL_TORQUES_R, signal: WHEEL_TORQUE_RR}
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

# Assumed values of a mid-size SUV, not measured on one: 2400 kg; 265/65 R17 tires,
# loaded rolling radius 0.37 m (unloaded 0.388 m); wheel, tire, brake disc and the
# driveline's share 1.8 kg m^2 per wheel; the car's rolling resistance.
vehicle:
  mass_kg: 2400.0
  wheel_radius_m: 0.37
  wheel_inertia_kg_m2: 1.8
  sigma_v: 0.0005
  track_m: 1.65
  wheelbase_m: 2.9
