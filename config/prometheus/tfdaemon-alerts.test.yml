# Unit tests of tfdaemon-alerts.yml:  promtool test rules config/prometheus/tfdaemon-alerts.test.yml
#
# Every alert is tested firing and not firing. The series carry the labels a fleet server
# sees: job/instance from the box's scrape (every box is instance="127.0.0.1:9712") and the
# box's external label `vehicle`; several tests run two vehicles side by side to show that
# the rules never mix boxes. Samples every 15 s (a typical scrape interval), rules
# evaluated every 15 s. Expected annotations are the fully rendered templates.

rule_files:
  - tfdaemon-alerts.yml

evaluation_interval: 15s

tests:
  # ---------------------------------------------------------------- TfdaemonTireFault
  - name: tire fault from the enum, from the code fallback, per vehicle
    interval: 15s
    input_series:
      # VAN-042 FL: JUMP_FAULT from 30 s to 60 s (enum and code agree: one alert, not two).
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL",tfdaemon_wheel_state="OK"}'
        values: '1 1 0 0 0 1 1 1'
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL",tfdaemon_wheel_state="JUMP_FAULT"}'
        values: '0 0 1 1 1 0 0 0'
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL",tfdaemon_wheel_state="SHIFT_FAULT"}'
        values: '0 0 0 0 0 0 0 0'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL"}'
        values: '1 1 4 4 4 1 1 1'
      # VAN-042 FR: UNOBSERVABLE (2) throughout: never a fault.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR",tfdaemon_wheel_state="JUMP_FAULT"}'
        values: '0 0 0 0 0 0 0 0'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR"}'
        values: '2 2 2 2 2 2 2 2'
      # VAN-042 RR: only the numeric code (Enum series dropped): SHIFT_FAULT from 45 s.
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="RR"}'
        values: '1 1 1 5 5 5 5 5'
      # VAN-042 RL: a scrape between the daemon's two updates (Enum already SHIFT_FAULT,
      # code still 4) gives one alert, from the Enum, not two.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="RL",tfdaemon_wheel_state="JUMP_FAULT"}'
        values: '0 0 0 0 1 0 0 0'
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="RL",tfdaemon_wheel_state="SHIFT_FAULT"}'
        values: '0 0 0 0 0 1 0 0'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="RL"}'
        values: '1 1 1 1 4 4 1 1'
      # VAN-043, same instance label on another box: SHIFT_FAULT on FL from 60 s.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FL",tfdaemon_wheel_state="SHIFT_FAULT"}'
        values: '0 0 0 0 1 1 1 1'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FL"}'
        values: '1 1 1 1 5 5 5 5'
    alert_rule_test:
      - eval_time: 15s
        alertname: TfdaemonTireFault
      - eval_time: 30s
        alertname: TfdaemonTireFault
        exp_alerts:
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: FL, fault: JUMP_FAULT}
            exp_annotations: &tire_FL_042_jump
              summary: 'Tire fault on wheel FL of vehicle VAN-042 (JUMP_FAULT)'
              description: 'tfdaemon reports JUMP_FAULT on wheel FL (JUMP_FAULT: sudden change such as a puncture; SHIFT_FAULT: lasting change such as under-inflation or wear).'
              runbook: 'Driver: slow down, avoid hard braking, stop safely and inspect the FL tire. Fleet operator: contact the driver and keep the vehicle off duty until the tire is checked.'
      - eval_time: 60s
        alertname: TfdaemonTireFault
        exp_alerts:
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: FL, fault: JUMP_FAULT}
            exp_annotations: *tire_FL_042_jump
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: RL, fault: JUMP_FAULT}
            exp_annotations: &tire_RL_042_jump
              summary: 'Tire fault on wheel RL of vehicle VAN-042 (JUMP_FAULT)'
              description: 'tfdaemon reports JUMP_FAULT on wheel RL (JUMP_FAULT: sudden change such as a puncture; SHIFT_FAULT: lasting change such as under-inflation or wear).'
              runbook: 'Driver: slow down, avoid hard braking, stop safely and inspect the RL tire. Fleet operator: contact the driver and keep the vehicle off duty until the tire is checked.'
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: RR, fault: SHIFT_FAULT}
            exp_annotations: &tire_RR_042_shift
              summary: 'Tire fault on wheel RR of vehicle VAN-042 (SHIFT_FAULT)'
              description: 'tfdaemon reports SHIFT_FAULT on wheel RR (JUMP_FAULT: sudden change such as a puncture; SHIFT_FAULT: lasting change such as under-inflation or wear).'
              runbook: 'Driver: slow down, avoid hard braking, stop safely and inspect the RR tire. Fleet operator: contact the driver and keep the vehicle off duty until the tire is checked.'
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-043, wheel: FL, fault: SHIFT_FAULT}
            exp_annotations: &tire_FL_043_shift
              summary: 'Tire fault on wheel FL of vehicle VAN-043 (SHIFT_FAULT)'
              description: 'tfdaemon reports SHIFT_FAULT on wheel FL (JUMP_FAULT: sudden change such as a puncture; SHIFT_FAULT: lasting change such as under-inflation or wear).'
              runbook: 'Driver: slow down, avoid hard braking, stop safely and inspect the FL tire. Fleet operator: contact the driver and keep the vehicle off duty until the tire is checked.'
      - eval_time: 75s
        alertname: TfdaemonTireFault
        exp_alerts:
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: RL, fault: SHIFT_FAULT}
            exp_annotations: &tire_RL_042_shift
              summary: 'Tire fault on wheel RL of vehicle VAN-042 (SHIFT_FAULT)'
              description: 'tfdaemon reports SHIFT_FAULT on wheel RL (JUMP_FAULT: sudden change such as a puncture; SHIFT_FAULT: lasting change such as under-inflation or wear).'
              runbook: 'Driver: slow down, avoid hard braking, stop safely and inspect the RL tire. Fleet operator: contact the driver and keep the vehicle off duty until the tire is checked.'
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: RR, fault: SHIFT_FAULT}
            exp_annotations: *tire_RR_042_shift
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-043, wheel: FL, fault: SHIFT_FAULT}
            exp_annotations: *tire_FL_043_shift
      - eval_time: 90s
        alertname: TfdaemonTireFault
        exp_alerts:
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: RR, fault: SHIFT_FAULT}
            exp_annotations: *tire_RR_042_shift
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-043, wheel: FL, fault: SHIFT_FAULT}
            exp_annotations: *tire_FL_043_shift

  - name: tire fault without a vehicle label (box-local Prometheus), unknown code
    interval: 15s
    input_series:
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",wheel="RL"}'
        values: '1 7 7'
    alert_rule_test:
      - eval_time: 0s
        alertname: TfdaemonTireFault
      - eval_time: 15s
        alertname: TfdaemonTireFault
        exp_alerts:
          - exp_labels: {severity: critical, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, wheel: RL, fault: UNKNOWN_FAULT}
            exp_annotations:
              summary: 'Tire fault on wheel RL of 127.0.0.1:9712 (UNKNOWN_FAULT)'
              description: 'tfdaemon reports UNKNOWN_FAULT on wheel RL (JUMP_FAULT: sudden change such as a puncture; SHIFT_FAULT: lasting change such as under-inflation or wear).'
              runbook: 'Driver: slow down, avoid hard braking, stop safely and inspect the RL tire. Fleet operator: contact the driver and keep the vehicle off duty until the tire is checked.'

  # ------------------------------------------------------- TfdaemonTireAlarmTransient
  - name: transient tire alarm
    interval: 15s
    input_series:
      # FL: one jump alarm at 30 s, in fault at 30 s only, clear from 45 s.
      - series: 'tfdaemon_alarms_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL",rule="jump"}'
        values: '0 0 1x100'
      - series: 'tfdaemon_alarms_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL",rule="shift"}'
        values: '0x102'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL"}'
        values: '1 1 4 1x100'
      # FR: a shift alarm at 30 s that is still active: TfdaemonTireFault's job, not this one.
      - series: 'tfdaemon_alarms_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR",rule="shift"}'
        values: '0 0 1x100'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR"}'
        values: '1 1 5x100'
    alert_rule_test:
      - eval_time: 15s
        alertname: TfdaemonTireAlarmTransient
      - eval_time: 30s
        alertname: TfdaemonTireAlarmTransient
      - eval_time: 45s
        alertname: TfdaemonTireAlarmTransient
        exp_alerts:
          - exp_labels: {severity: warning, category: tire, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: FL, rule: jump}
            exp_annotations:
              summary: 'Transient jump tire alarm on wheel FL of vehicle VAN-042'
              description: '1 jump alarm(s) on wheel FL in the last 15 minutes; the wheel is no longer in a fault state.'
              runbook: 'Fleet operator: have the FL tire checked at the next stop; repeated transient alarms usually precede a lasting fault.'
      - eval_time: 20m
        alertname: TfdaemonTireAlarmTransient

  # ---------------------------------------------------------------- TfdaemonWheelStale
  - name: one wheel stale while the others report; ignition off stays quiet
    interval: 15s
    input_series:
      # VAN-042: FL STALE from 15 s, FR OK.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL",tfdaemon_wheel_state="STALE"}'
        values: '0 1x20'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL"}'
        values: '1 3x20'
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR",tfdaemon_wheel_state="STALE"}'
        values: '0x20'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR"}'
        values: '1x20'
      # VAN-043: ignition off at 15 s, both wheels STALE.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FL",tfdaemon_wheel_state="STALE"}'
        values: '0 1x20'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FL"}'
        values: '1 3x20'
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FR",tfdaemon_wheel_state="STALE"}'
        values: '0 1x20'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FR"}'
        values: '1 3x20'
    alert_rule_test:
      - eval_time: 30s
        alertname: TfdaemonWheelStale
      - eval_time: 60s
        alertname: TfdaemonWheelStale
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: FL}
            exp_annotations: &stale_fl_042
              summary: 'No wheel-speed data for wheel FL of vehicle VAN-042'
              description: 'Wheel FL has been STALE for more than 30 s while other wheels report; tire faults on it cannot be detected.'
              runbook: 'Driver: drive normally; report an ABS/ESC warning light. Telematics operator: check the FL wheel-speed message on the bus and the signal mapping (tfdaemon check-config).'
      - eval_time: 5m
        alertname: TfdaemonWheelStale
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: FL}
            exp_annotations: *stale_fl_042

  # ---------------------------------------------------- TfdaemonWheelSpeedSensorFault
  - name: a wheel-speed sensor fault that lasts alerts; a short one does not
    interval: 15s
    input_series:
      # VAN-042: FL in SENSOR_FAULT from 15 s on.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL",tfdaemon_wheel_state="SENSOR_FAULT"}'
        values: '0 1x20'
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR",tfdaemon_wheel_state="SENSOR_FAULT"}'
        values: '0x20'
      # VAN-043: FL in SENSOR_FAULT from 15 s to 45 s (a dropout), then fine.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FL",tfdaemon_wheel_state="SENSOR_FAULT"}'
        values: '0 1 1 0x18'
    alert_rule_test:
      - eval_time: 60s
        alertname: TfdaemonWheelSpeedSensorFault
      - eval_time: 90s
        alertname: TfdaemonWheelSpeedSensorFault
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, wheel: FL}
            exp_annotations:
              summary: 'Implausible wheel-speed signal for wheel FL of vehicle VAN-042'
              description: 'Wheel FL has been in SENSOR_FAULT for more than 1 min: its speed reads 0, is frozen, or is far off the other wheels with no torque to explain it. Tire faults on it cannot be detected; this is not a tire fault.'
              runbook: 'Driver: drive normally; report an ABS/ESC warning light. Service: check the FL wheel-speed sensor, tone ring and harness, and the signal mapping (tfdaemon check-config).'

  # ------------------------------------------------------------ TfdaemonAllWheelsStale
  - name: all wheels stale while frames arrive; ignition off stays quiet
    interval: 15s
    input_series:
      # VAN-042: wheel speeds gone from 15 s, torque frames keep coming (40 frames/s).
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL",tfdaemon_wheel_state="STALE"}'
        values: '0 1x40'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FL"}'
        values: '1 3x40'
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR",tfdaemon_wheel_state="STALE"}'
        values: '0 1x40'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",wheel="FR"}'
        values: '1 3x40'
      - series: 'tfdaemon_frames_received_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042"}'
        values: '0+600x40'
      # VAN-043: ignition off at 60 s: traffic stops, then every wheel goes STALE.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FL",tfdaemon_wheel_state="STALE"}'
        values: '0 0 0 0 1x37'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FL"}'
        values: '1 1 1 1 3x37'
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FR",tfdaemon_wheel_state="STALE"}'
        values: '0 0 0 0 1x37'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",wheel="FR"}'
        values: '1 1 1 1 3x37'
      - series: 'tfdaemon_frames_received_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043"}'
        values: '0+600x4 2400x36'
      # VAN-044: FL stale but FR fresh: TfdaemonWheelStale's job, not this one.
      - series: 'tfdaemon_wheel_state{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-044",wheel="FL",tfdaemon_wheel_state="STALE"}'
        values: '0 1x40'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-044",wheel="FL"}'
        values: '1 3x40'
      - series: 'tfdaemon_wheel_state_code{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-044",wheel="FR"}'
        values: '1x40'
      - series: 'tfdaemon_frames_received_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-044"}'
        values: '0+600x40'
    alert_rule_test:
      - eval_time: 90s
        alertname: TfdaemonAllWheelsStale
      - eval_time: 3m
        alertname: TfdaemonAllWheelsStale
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042}
            exp_annotations: &allstale_042
              summary: 'No wheel-speed data at all on vehicle VAN-042 while CAN frames arrive'
              description: '2 wheel(s) STALE and none reporting for 2 minutes although the CAN bus carries traffic; tire monitoring is blind.'
              runbook: "Driver: drive normally; report an ABS/ESC warning light. Telematics operator: compare a candump of the bus with the DBC's wheel-speed message IDs and check where the box is connected (behind a gateway?)."
      - eval_time: 9m
        alertname: TfdaemonAllWheelsStale
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042}
            exp_annotations: *allstale_042

  # ------------------------------------------------------------------- TfdaemonBusDown
  - name: bus down for more than 30 s
    interval: 15s
    input_series:
      - series: 'tfdaemon_bus_up{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042"}'
        values: '1 1 0 0 0 0 1 1 1'
      # VAN-043: a 15 s blip (bus-off and automatic restart) is not an alert.
      - series: 'tfdaemon_bus_up{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043"}'
        values: '1 1 0 1 1 1 1 1 1'
    alert_rule_test:
      - eval_time: 45s
        alertname: TfdaemonBusDown
      - eval_time: 60s
        alertname: TfdaemonBusDown
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042}
            exp_annotations:
              summary: 'CAN bus down on vehicle VAN-042'
              description: 'tfdaemon has had no open CAN bus for more than 30 s (interface down, bus-off, adapter unplugged); it keeps reopening it, and until then no tire is monitored.'
              runbook: 'Driver: nothing to do. Telematics operator: on the box check `ip -details link show can0`, `journalctl -u tfdaemon` and the CAN adapter and wiring.'
      - eval_time: 90s
        alertname: TfdaemonBusDown

  # --------------------------------------------------------------- TfdaemonBusFlapping
  - name: bus reconnects more than 3 times in 15 minutes
    interval: 15s
    input_series:
      - series: 'tfdaemon_bus_reconnects_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042"}'
        values: '0 1 2 3 4 5 5x80'
    alert_rule_test:
      - eval_time: 45s
        alertname: TfdaemonBusFlapping
      - eval_time: 75s
        alertname: TfdaemonBusFlapping
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042}
            exp_annotations:
              summary: 'CAN bus of vehicle VAN-042 reconnects repeatedly'
              description: 'tfdaemon reopened the CAN bus 5 times in 15 minutes.'
              runbook: 'Telematics operator: look for bus-off in tfdaemon_bus_error_frames_total; check the connector, the termination and the bit rate (systemd/80-can.network).'
      - eval_time: 20m
        alertname: TfdaemonBusFlapping

  # ---------------------------------------------------------------------- TfdaemonDown
  - name: daemon not answering scrapes
    interval: 15s
    input_series:
      - series: 'up{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042"}'
        values: '1 1 0x10'
      - series: 'up{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043"}'
        values: '1x11'
      # Another job being down is not tfdaemon's business.
      - series: 'up{job="node",instance="127.0.0.1:9100",vehicle="VAN-042"}'
        values: '0x11'
    alert_rule_test:
      - eval_time: 75s
        alertname: TfdaemonDown
      - eval_time: 90s
        alertname: TfdaemonDown
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042}
            exp_annotations:
              summary: 'tfdaemon is down on vehicle VAN-042'
              description: 'Scrapes of 127.0.0.1:9712 have failed for more than 1 minute: tire faults are not detected and no alarm frames are sent.'
              runbook: 'Driver: nothing to do. Telematics operator: on the box `systemctl status tfdaemon` and `journalctl -u tfdaemon -b` (exit status 2: configuration error, see `tfdaemon check-config`).'

  - name: no tfdaemon target at all
    interval: 15s
    input_series:
      - series: 'up{job="node",instance="127.0.0.1:9100"}'
        values: '1x10'
    alert_rule_test:
      - eval_time: 45s
        alertname: TfdaemonDown
      - eval_time: 60s
        alertname: TfdaemonDown
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon}
            exp_annotations:
              summary: 'No tfdaemon target is being scraped'
              description: 'There has been no job="tfdaemon" target for more than 1 minute: tire faults are not detected and no alarm frames are sent.'
              runbook: 'Driver: nothing to do. Telematics operator: on the box `systemctl status tfdaemon` and `journalctl -u tfdaemon -b` (exit status 2: configuration error, see `tfdaemon check-config`).'

  # -------------------------------------------------------- TfdaemonFramesRejectedHigh
  - name: frame rejections above 1 % of received frames
    interval: 15s
    input_series:
      # VAN-042: 40 frames/s received; crc rejections 2 % (alert), counter 0.17 % (none).
      - series: 'tfdaemon_frames_received_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042"}'
        values: '0+600x40'
      - series: 'tfdaemon_frames_rejected_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",reason="crc"}'
        values: '0+12x40'
      - series: 'tfdaemon_frames_rejected_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",reason="counter"}'
        values: '0+1x40'
      # VAN-043: a bus without traffic whose message timeouts keep counting: the ratio
      # would be +Inf, but a bus without frames is TfdaemonAllWheelsStale/BusDown's job.
      - series: 'tfdaemon_frames_received_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043"}'
        values: '5000x40'
      - series: 'tfdaemon_frames_rejected_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",reason="timeout"}'
        values: '0+1x40'
    alert_rule_test:
      - eval_time: 4m
        alertname: TfdaemonFramesRejectedHigh
      - eval_time: 6m
        alertname: TfdaemonFramesRejectedHigh
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, reason: crc}
            exp_annotations:
              summary: '2% of CAN frames rejected (crc) on vehicle VAN-042'
              description: 'For 5 minutes more than 1 % of the received CAN frames were rejected for reason crc; rejected frames are not used for tire detection.'
              runbook: 'Telematics operator: crc/counter point to a wrong signals.integrity setting (ECU software update?) or noise, bad_dlc/out_of_range to a DBC that does not match the vehicle, error_frame to the wiring.'

  # ------------------------------------------------------------- TfdaemonQueueOverrun
  - name: queue overruns
    interval: 15s
    input_series:
      - series: 'tfdaemon_frames_dropped_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042"}'
        values: '0 0 0 5x40'
      - series: 'tfdaemon_frames_dropped_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043"}'
        values: '0x43'
      - series: 'tfdaemon_socket_frames_dropped_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043"}'
        values: '0x43'
      # VAN-044: the queue kept up, the kernel dropped 4 frames at the socket
      - series: 'tfdaemon_frames_dropped_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-044"}'
        values: '0x43'
      - series: 'tfdaemon_socket_frames_dropped_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-044"}'
        values: '0 0 0 4x40'
    alert_rule_test:
      - eval_time: 30s
        alertname: TfdaemonQueueOverrun
      - eval_time: 45s
        alertname: TfdaemonQueueOverrun
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042}
            exp_annotations:
              summary: 'tfdaemon on vehicle VAN-042 drops CAN frames (queue overrun)'
              description: 'About 5 frames dropped in 5 minutes because the daemon did not keep up (its engine queue, queue_size, or its socket''s receive queue was full); detection runs on incomplete data.'
              runbook: "Telematics operator: check the box's CPU load and the loop latency panel; a high tfdaemon_frames_unmapped_total means the kernel CAN filters are missing."
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-044}
            exp_annotations:
              summary: 'tfdaemon on vehicle VAN-044 drops CAN frames (queue overrun)'
              description: 'About 4 frames dropped in 5 minutes because the daemon did not keep up (its engine queue, queue_size, or its socket''s receive queue was full); detection runs on incomplete data.'
              runbook: "Telematics operator: check the box's CPU load and the loop latency panel; a high tfdaemon_frames_unmapped_total means the kernel CAN filters are missing."
      - eval_time: 6m
        alertname: TfdaemonQueueOverrun

  # ------------------------------------------------------------ TfdaemonCanFramesLost
  - name: frames lost in the controller or the kernel
    interval: 15s
    input_series:
      # VAN-042: 7 controller overruns and 3 kernel drops, once
      - series: 'tfdaemon_can_rx_over_errors_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",interface="can0"}'
        values: '0 0 0 7x40'
      - series: 'tfdaemon_can_rx_fifo_errors_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",interface="can0"}'
        values: '0x43'
      - series: 'tfdaemon_can_rx_dropped_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042",interface="can0"}'
        values: '0 0 0 3x40'
      # VAN-043: counters flat (a busy but loss-free bus)
      - series: 'tfdaemon_can_rx_over_errors_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",interface="can0"}'
        values: '12x43'
      - series: 'tfdaemon_can_rx_dropped_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043",interface="can0"}'
        values: '0x43'
    alert_rule_test:
      - eval_time: 30s
        alertname: TfdaemonCanFramesLost
      - eval_time: 45s
        alertname: TfdaemonCanFramesLost
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042, interface: can0}
            exp_annotations:
              summary: 'CAN interface can0 of vehicle VAN-042 loses frames'
              description: 'About 10 frames lost in 5 minutes in the CAN controller or the kernel (receive overruns or drops), before tfdaemon could read them; detection runs on incomplete data.'
              runbook: 'Telematics operator: check `ip -details -statistics link show can0`; controller overruns point to interrupt latency (CPU load, other drivers), drops to a receive buffer too small for bursts.'
      - eval_time: 6m
        alertname: TfdaemonCanFramesLost

  # --------------------------------------------------------- TfdaemonAlarmSendFailing
  - name: alarm frames failing while the bus is up
    interval: 15s
    input_series:
      - series: 'tfdaemon_alarm_send_failures_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042"}'
        values: '0+2x40'
      - series: 'tfdaemon_bus_up{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-042"}'
        values: '1x40'
      # VAN-043: sends fail because the bus is down: TfdaemonBusDown's job.
      - series: 'tfdaemon_alarm_send_failures_total{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043"}'
        values: '0+2x40'
      - series: 'tfdaemon_bus_up{job="tfdaemon",instance="127.0.0.1:9712",vehicle="VAN-043"}'
        values: '0x40'
    alert_rule_test:
      - eval_time: 4m
        alertname: TfdaemonAlarmSendFailing
      - eval_time: 6m
        alertname: TfdaemonAlarmSendFailing
        exp_alerts:
          - exp_labels: {severity: warning, category: telematics, job: tfdaemon, instance: 127.0.0.1:9712, vehicle: VAN-042}
            exp_annotations:
              summary: 'tfdaemon on vehicle VAN-042 cannot send alarm frames'
              description: '0.13 alarm frames per second fail to be sent while the CAN bus is up; in-vehicle displays may miss tire alarms.'
              runbook: 'Telematics operator: check `ip -details -statistics link show can0` for TX errors; no other node acknowledging frames also fills the TX queue.'
