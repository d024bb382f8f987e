# Prometheus alerting rules for tfdaemon (tire fault detection on a telematics box).
#
#   promtool check rules config/prometheus/tfdaemon-alerts.yml
#   promtool test rules  config/prometheus/tfdaemon-alerts.test.yml
#
# Load them in the Prometheus that evaluates the box's samples (see
# prometheus-scrape.example.yml): a Prometheus on the box itself, or the fleet server that
# receives every box's samples by remote_write or federation.
#
# Box identity: on a fleet server every box's target is instance="127.0.0.1:9712", so boxes
# are told apart only by the external labels their Prometheus adds (the example sets
# `vehicle`). The expressions therefore never aggregate `by (job, instance)`: they keep every
# label (`without (...)`, `ignoring (...)`), so whatever identifies a box (vehicle, fleet,
# depot, ...) ends up in the alert and two boxes are never mixed. The annotations name the
# box by its `vehicle` label when it has one, else by its instance.
#
# Labels on every alert:
#   severity: critical    a tire is (probably) failing: the driver must act now
#             warning     the monitoring is degraded or blind, or a past alarm needs a check;
#                         the vehicle is not known to be unsafe
#   category: tire        about the vehicle (route to the fleet operator / driver app)
#             telematics  about the box, the daemon or the CAN link (route to operations)
#
# Annotations: summary, description, and `runbook` (short hints for the driver, the fleet
# operator and the telematics operator). RUNBOOK.md beside this file has the details, one
# section per alert.
#
# Metric names are the daemon's (tfdaemon/metrics.py); tests/test_observability.py checks
# that every tfdaemon_* name used here is exported by a real daemon.
#
# Wheel states (tfdaemon_wheel_state_code = the alarm frame's VAL_ table):
#   0 INIT  1 OK  2 UNOBSERVABLE  3 STALE  4 JUMP_FAULT  5 SHIFT_FAULT

groups:
  - name: tfdaemon-tire
    rules:
      # A wheel in a fault state. The Enum series (tfdaemon_wheel_state) is preferred; the
      # numeric code is the fallback (a box whose Enum series is missing, e.g. dropped by a
      # relabelling), joined with `or ignoring (fault)` so one fault gives one alert.
      # Label fault: JUMP_FAULT, SHIFT_FAULT, or UNKNOWN_FAULT for a code above 5.
      # No `for:`: the daemon already debounces (rules.jump_trigger_samples /
      # shift_trigger_samples consecutive violations), and a tire fault must not wait.
      - alert: TfdaemonTireFault
        expr: |
          max without (tfdaemon_wheel_state) (
            label_replace(
              tfdaemon_wheel_state{tfdaemon_wheel_state=~"JUMP_FAULT|SHIFT_FAULT"} == 1,
              "fault", "$1", "tfdaemon_wheel_state", "(.*)"
            )
          )
          or ignoring (fault)
          max without () (
              label_replace(tfdaemon_wheel_state_code == 4, "fault", "JUMP_FAULT", "", "")
            or
              label_replace(tfdaemon_wheel_state_code == 5, "fault", "SHIFT_FAULT", "", "")
            or
              label_replace(tfdaemon_wheel_state_code > 5, "fault", "UNKNOWN_FAULT", "", "")
          )
        labels:
          severity: critical
          category: tire
        annotations:
          summary: >-
            Tire fault on wheel {{ $labels.wheel }} of {{ with $labels.vehicle }}vehicle
            {{ . }}{{ else }}{{ $labels.instance }}{{ end }} ({{ $labels.fault }})
          description: >-
            tfdaemon reports {{ $labels.fault }} on wheel {{ $labels.wheel }}
            (JUMP_FAULT: sudden change such as a puncture; SHIFT_FAULT: lasting change
            such as under-inflation or wear).
          runbook: >-
            Driver: slow down, avoid hard braking, stop safely and inspect the
            {{ $labels.wheel }} tire. Fleet operator: contact the driver and keep the
            vehicle off duty until the tire is checked.

      # A tire alarm was raised in the last 15 minutes but the wheel is no longer in a
      # fault state: the fault cleared again (rules.clear_samples clean samples), perhaps
      # between two scrapes so the state gauge never showed it. Counts from
      # tfdaemon_alarms_total; a wheel still in fault is TfdaemonTireFault's.
      - alert: TfdaemonTireAlarmTransient
        expr: |
          increase(tfdaemon_alarms_total[15m]) > 0
          unless ignoring (rule)
            tfdaemon_wheel_state_code >= 4
        labels:
          severity: warning
          category: tire
        annotations:
          summary: >-
            Transient {{ $labels.rule }} tire alarm on wheel {{ $labels.wheel }} of
            {{ with $labels.vehicle }}vehicle {{ . }}{{ else }}{{ $labels.instance }}{{ end }}
          description: >-
            {{ $value | printf "%.0f" }} {{ $labels.rule }} alarm(s) on wheel
            {{ $labels.wheel }} in the last 15 minutes; the wheel is no longer in a fault
            state.
          runbook: >-
            Fleet operator: have the {{ $labels.wheel }} tire checked at the next stop;
            repeated transient alarms usually precede a lasting fault.

  - name: tfdaemon-telematics
    rules:
      # One wheel STALE for more than 30 s while another wheel of the same box still gets
      # samples: that wheel's speed signal is missing (sensor, ABS ECU, DBC mapping). The
      # "another wheel is fresh" condition keeps ignition-off quiet (all wheels go STALE).
      - alert: TfdaemonWheelStale
        expr: |
          max without (tfdaemon_wheel_state) (
            tfdaemon_wheel_state{tfdaemon_wheel_state="STALE"} == 1
          )
          and ignoring (wheel)
            count without (wheel) (
              tfdaemon_wheel_state_code != 0 and tfdaemon_wheel_state_code != 3
            )
        for: 30s
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            No wheel-speed data for wheel {{ $labels.wheel }} of
            {{ with $labels.vehicle }}vehicle {{ . }}{{ else }}{{ $labels.instance }}{{ end }}
          description: >-
            Wheel {{ $labels.wheel }} has been STALE for more than 30 s while other wheels
            report; tire faults on it cannot be detected.
          runbook: >-
            Driver: drive normally; report an ABS/ESC warning light. Telematics operator:
            check the {{ $labels.wheel }} wheel-speed message on the bus and the signal
            mapping (tfdaemon check-config).

      # One wheel in SENSOR_FAULT for more than 1 min: its speed signal reads 0, is frozen,
      # or is more than 50 % off the other wheels with no torque to explain it (the engine
      # needs rules.sensor_fault_s, 2 s, to enter the state). Not a tire fault, but that
      # wheel cannot be judged; a short one (a dropout) leaves the state by itself.
      - alert: TfdaemonWheelSpeedSensorFault
        expr: |
          max without (tfdaemon_wheel_state) (
            tfdaemon_wheel_state{tfdaemon_wheel_state="SENSOR_FAULT"} == 1
          )
        for: 1m
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            Implausible wheel-speed signal for wheel {{ $labels.wheel }} of
            {{ with $labels.vehicle }}vehicle {{ . }}{{ else }}{{ $labels.instance }}{{ end }}
          description: >-
            Wheel {{ $labels.wheel }} has been in SENSOR_FAULT for more than 1 min: its
            speed reads 0, is frozen, or is far off the other wheels with no torque to
            explain it. Tire faults on it cannot be detected; this is not a tire fault.
          runbook: >-
            Driver: drive normally; report an ABS/ESC warning light. Service: check the
            {{ $labels.wheel }} wheel-speed sensor, tone ring and harness, and the signal
            mapping (tfdaemon check-config).

      # Wheels STALE and none fresh although CAN frames still arrive: the wheel-speed
      # messages are gone but the bus is alive (ABS ECU offline, a gateway filtering them,
      # wrong IDs). The 1 m rate plus `for: 2m` keeps ignition-off quiet: the traffic stops
      # too, and the 1 m rate is 0 long before 2 minutes have passed.
      - alert: TfdaemonAllWheelsStale
        expr: |
          count without (wheel, tfdaemon_wheel_state) (
            tfdaemon_wheel_state{tfdaemon_wheel_state="STALE"} == 1
          )
          unless
            count without (wheel) (
              tfdaemon_wheel_state_code != 0 and tfdaemon_wheel_state_code != 3
            )
          and
            rate(tfdaemon_frames_received_total[1m]) > 0
        for: 2m
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            No wheel-speed data at all on {{ with $labels.vehicle }}vehicle
            {{ . }}{{ else }}{{ $labels.instance }}{{ end }} while CAN frames arrive
          description: >-
            {{ $value | printf "%.0f" }} wheel(s) STALE and none reporting for 2 minutes
            although the CAN bus carries traffic; tire monitoring is blind.
          runbook: >-
            Driver: drive normally; report an ABS/ESC warning light. Telematics operator:
            compare a candump of the bus with the DBC's wheel-speed message IDs and check
            where the box is connected (behind a gateway?).

      - alert: TfdaemonBusDown
        expr: tfdaemon_bus_up == 0
        for: 30s
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            CAN bus down on {{ with $labels.vehicle }}vehicle {{ . }}{{ else }}{{
            $labels.instance }}{{ end }}
          description: >-
            tfdaemon has had no open CAN bus for more than 30 s (interface down, bus-off,
            adapter unplugged); it keeps reopening it, and until then no tire is monitored.
          runbook: >-
            Driver: nothing to do. Telematics operator: on the box check `ip -details link
            show can0`, `journalctl -u tfdaemon` and the CAN adapter and wiring.

      # A flapping link: the bus is reopened again and again.
      - alert: TfdaemonBusFlapping
        expr: increase(tfdaemon_bus_reconnects_total[15m]) > 3
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            CAN bus of {{ with $labels.vehicle }}vehicle {{ . }}{{ else }}{{
            $labels.instance }}{{ end }} reconnects repeatedly
          description: >-
            tfdaemon reopened the CAN bus {{ $value | printf "%.0f" }} times in 15 minutes.
          runbook: >-
            Telematics operator: look for bus-off in tfdaemon_bus_error_frames_total; check
            the connector, the termination and the bit rate (systemd/80-can.network).

      # The daemon does not answer scrapes, or no tfdaemon target exists at all. On a
      # fleet server fed by remote_write, absent() also fires while every vehicle is
      # switched off (nothing is sent): drop that half there if the whole fleet parks.
      - alert: TfdaemonDown
        expr: up{job="tfdaemon"} == 0 or absent(up{job="tfdaemon"})
        for: 1m
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            {{ if $labels.instance }}tfdaemon is down on {{ with $labels.vehicle }}vehicle
            {{ . }}{{ else }}{{ $labels.instance }}{{ end }}{{ else }}No tfdaemon target is
            being scraped{{ end }}
          description: >-
            {{ if $labels.instance }}Scrapes of {{ $labels.instance }} have failed for more
            than 1 minute{{ else }}There has been no job="tfdaemon" target for more than 1
            minute{{ end }}: tire faults are not detected and no alarm frames are sent.
          runbook: >-
            Driver: nothing to do. Telematics operator: on the box `systemctl status
            tfdaemon` and `journalctl -u tfdaemon -b` (exit status 2: configuration error,
            see `tfdaemon check-config`).

      # CAN frames rejected (crc, counter, bad_dlc, out_of_range, timeout, error_frame)
      # above 1 % of the frames received, per reason. `and ... > 0` drops the division by
      # zero of a quiet bus (ignition off: no frames, only message timeouts).
      - alert: TfdaemonFramesRejectedHigh
        expr: |
          (
            rate(tfdaemon_frames_rejected_total[5m])
            / ignoring (reason) group_left
            rate(tfdaemon_frames_received_total[5m])
          ) > 0.01
          and ignoring (reason)
            rate(tfdaemon_frames_received_total[5m]) > 0
        for: 5m
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            {{ $value | humanizePercentage }} of CAN frames rejected ({{ $labels.reason }})
            on {{ with $labels.vehicle }}vehicle {{ . }}{{ else }}{{ $labels.instance }}{{ end }}
          description: >-
            For 5 minutes more than 1 % of the received CAN frames were rejected for reason
            {{ $labels.reason }}; rejected frames are not used for tire detection.
          runbook: >-
            Telematics operator: crc/counter point to a wrong signals.integrity setting (ECU
            software update?) or noise, bad_dlc/out_of_range to a DBC that does not match
            the vehicle, error_frame to the wiring.

      # The daemon did not keep up with the bus: its engine queue overflowed, or the
      # kernel dropped frames at its socket because the reader fell behind (the socket
      # counter is absent on older daemons: then the queue counter alone).
      - alert: TfdaemonQueueOverrun
        expr: |
          (
              increase(tfdaemon_frames_dropped_total[5m])
              + increase(tfdaemon_socket_frames_dropped_total[5m])
            or
              increase(tfdaemon_frames_dropped_total[5m])
          ) > 0
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            tfdaemon on {{ with $labels.vehicle }}vehicle {{ . }}{{ else }}{{
            $labels.instance }}{{ end }} drops CAN frames (queue overrun)
          description: >-
            About {{ $value | printf "%.0f" }} frames dropped in 5 minutes because the
            daemon did not keep up (its engine queue, queue_size, or its socket's receive
            queue was full); detection runs on incomplete data.
          runbook: >-
            Telematics operator: check the box's CPU load and the loop latency panel; a
            high tfdaemon_frames_unmapped_total means the kernel CAN filters are missing.

      # Frames lost below the daemon: in the CAN controller (receive overruns, FIFO
      # overruns) or in the kernel, before any socket read them (the kernel's counters of
      # the interface, tfdaemon_can_*_total, read from sysfs at each scrape).
      - alert: TfdaemonCanFramesLost
        expr: |
          sum without (counter) (
              label_replace(increase(tfdaemon_can_rx_over_errors_total[5m]), "counter", "over", "", "")
            or
              label_replace(increase(tfdaemon_can_rx_fifo_errors_total[5m]), "counter", "fifo", "", "")
            or
              label_replace(increase(tfdaemon_can_rx_dropped_total[5m]), "counter", "dropped", "", "")
          ) > 0
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            CAN interface {{ $labels.interface }} of {{ with $labels.vehicle }}vehicle {{ .
            }}{{ else }}{{ $labels.instance }}{{ end }} loses frames
          description: >-
            About {{ $value | printf "%.0f" }} frames lost in 5 minutes in the CAN
            controller or the kernel (receive overruns or drops), before tfdaemon could
            read them; detection runs on incomplete data.
          runbook: >-
            Telematics operator: check `ip -details -statistics link show {{
            $labels.interface }}`; controller overruns point to interrupt latency (CPU
            load, other drivers), drops to a receive buffer too small for bursts.

      # Alarm/status frames cannot be sent although the bus is up (ENOBUFS, full TX queue).
      - alert: TfdaemonAlarmSendFailing
        expr: |
          rate(tfdaemon_alarm_send_failures_total[5m]) > 0
          and
            tfdaemon_bus_up == 1
        for: 5m
        labels:
          severity: warning
          category: telematics
        annotations:
          summary: >-
            tfdaemon on {{ with $labels.vehicle }}vehicle {{ . }}{{ else }}{{
            $labels.instance }}{{ end }} cannot send alarm frames
          description: >-
            {{ $value | printf "%.2f" }} alarm frames per second fail to be sent while the
            CAN bus is up; in-vehicle displays may miss tire alarms.
          runbook: >-
            Telematics operator: check `ip -details -statistics link show can0` for TX
            errors; no other node acknowledging frames also fills the TX queue.
