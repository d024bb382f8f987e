# tfdaemon for the Subaru WRX/STI (VA) with opendbc's subaru_outback_2015_generated.dbc.
# Keys not given take the defaults documented in config/tfdaemon.yaml.
#
# The DBC is opendbc's (commaai/opendbc, MIT) and is not shipped with tfdaemon: put
# subaru_outback_2015_generated.dbc beside this file, or point `dbc` at it, e.g.
#   tfdaemon check-config -c config/wrx.yaml --set dbc=/path/to/subaru_outback_2015_generated.dbc

bus:
  channel: can0

dbc: subaru_outback_2015_generated.dbc
dbc_strict: true                 # this DBC loads strictly

signals:
  # Wheel_Speeds 0xD4: 16-bit unsigned little-endian, factor 0.0592, unit "KPH" (= km/h);
  # 50 Hz. The factor is opendbc's for the Outback: on this WRX the wheels read 5.4 %
  # above Brake_Pedal.Speed (factor 0.05625), so the calibration is open; if the 0.05625
  # scale is right, set vehicle.wheel_radius_m 5.4 % larger to compensate (omega = v / r).
  speed:
    FL: {message: Wheel_Speeds, signal: FL, unit: km/h}
    FR: {message: Wheel_Speeds, signal: FR, unit: km/h}
    RL: {message: Wheel_Speeds, signal: RL, unit: km/h}
    RR: {message: Wheel_Speeds, signal: RR, unit: km/h}

  # Engine 0x141 Engine_Torque and Wheel_Torque are raw and unscaled (not N m; no known
  # gain), so no torque is used: torque is 0 N m (a warning is logged) and the observer
  # sees free-rolling wheels, so rule 1 residuals during acceleration are not meaningful.
  torque: none

  integrity:
    Wheel_Speeds:                # no counter/checksum in this message
      period_s: 0.02
      timeout_periods: 5

vehicle:
  mass_kg: 1600.0                # WRX VA curb ~1.5 t plus a driver
  wheel_radius_m: 0.31           # 235/45R17 (unloaded 0.322 m), rolling radius
  wheel_inertia_kg_m2: 1.0
  sigma_v: 0.0005
  track_m: 1.53                  # VA: 1530 mm front, 1540 mm rear
  wheelbase_m: 2.65              # VA: 2650 mm

alarm:
  enabled: true
  dbc: ../dbc/tfdaemon.dbc       # tfdaemon's own frames 0x6E0..0x6E4 (free on this car)

metrics:
  address: 127.0.0.1
  port: 9712
