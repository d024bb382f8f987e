# tfdaemon for the Toyota RAV4 2017-18 (opendbc toyota_new_mc_pt_generated.dbc).
# Keys not given take the defaults documented in config/tfdaemon.yaml.
#
# The DBC is opendbc's (commaai/opendbc, MIT) and is not shipped with tfdaemon: put
# toyota_new_mc_pt_generated.dbc beside this file, or point `dbc` at it, e.g.
#   tfdaemon check-config -c config/rav4.yaml --set dbc=/path/to/toyota_new_mc_pt_generated.dbc
# (the tests load this file with that override onto ../shared/realdata/toyota-rav4/).

bus:
  channel: can0                  # the car's powertrain bus (comma's bus 0)

dbc: toyota_new_mc_pt_generated.dbc
dbc_strict: false                # opendbc's generated DBC overlaps signals (PCS_HUD, ...)

signals:
  # WHEEL_SPEEDS 0xAA: 15-bit unsigned big-endian, 0.01 km/h, offset -67.67 (negative when
  # reversing); about 80 Hz (11.2 ms median). No counter or checksum in this message.
  speed:
    FL: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_FL, unit: km/h}
    FR: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_FR, unit: km/h}
    RL: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_RL, unit: km/h}
    RR: {message: WHEEL_SPEEDS, signal: WHEEL_SPEED_RR, unit: km/h}

  # Engine torque GAS_PEDAL 0x2C1 ETQREAL [N m] (signed 16-bit, 0.03125 N m) as a shared
  # drive-torque source on the front wheels, times the overall drive ratio measured from
  # ENGINE_RPM 0x1C4 RPM over the front wheels' speed (2.3-9 in this log: the gears
  # change). gain = -1/2: the sign makes it "positive brakes" (drive torque is
  # negative), the half splits it over two wheels (AWD rear share neglected). A fixed
  # top-gear ratio (~2.0) here made `check-config --log` find the torques 0.38 of what
  # the car's acceleration needs; with the measured ratio the slope is 1.26.
  # No brake torque: BRAKE_MODULE 0x224 BRAKE_PRESSURE is raw (no unit, no known gain), so
  # braking phases are seen with drive torque only.
  torque:
    sources:
      - message: GAS_PEDAL
        signal: ETQREAL
        gain: -0.5
        wheels: [FL, FR]
        ratio: {message: ENGINE_RPM, signal: RPM, unit: rpm}

  integrity:
    WHEEL_SPEEDS:                # no counter/checksum; timeout from the measured period
      period_s: 0.0112
      timeout_periods: 5
    GAS_PEDAL:                   # Toyota sum checksum (valid on every frame of the log)
      checksum: {signal: CHECKSUM, algorithm: toyota}
      period_s: 0.0327
      timeout_periods: 5

vehicle:
  mass_kg: 1600.0                # RAV4 XA40 curb mass ~1.55-1.65 t plus a driver
  wheel_radius_m: 0.35           # 225/65R17 (unloaded 0.362 m), rolling radius
  wheel_inertia_kg_m2: 1.2
  sigma_v: 0.0005
  track_m: 1.57                  # XA40: 1570 mm front and rear
  wheelbase_m: 2.66              # XA40: 2660 mm

# tire, band, observer, rules: the passenger-car defaults (see config/tfdaemon.yaml).

alarm:
  enabled: true
  dbc: ../dbc/tfdaemon.dbc       # tfdaemon's own frames 0x6E0..0x6E4 (free on this car)
  status_message: TFD_STATUS

metrics:
  address: 127.0.0.1
  port: 9712
