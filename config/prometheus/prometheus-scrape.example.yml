# Example Prometheus configuration for a telematics box running tfdaemon.
#
#   promtool check config config/prometheus/prometheus-scrape.example.yml
#
# Layout: a small Prometheus on the box scrapes tfdaemon on loopback (127.0.0.1:9712, the
# only address the sandboxed daemon accepts connections on, see systemd/README.md), keeps a
# couple of days locally, evaluates the alert rules (so alerts also work while the cellular
# link is down) and forwards the samples, including the ALERTS series, to the fleet server
# with remote_write. Install on Debian (package `prometheus`):
#
#   install -m 0644 prometheus-scrape.example.yml /etc/prometheus/prometheus.yml
#   install -m 0644 tfdaemon-alerts.yml /etc/prometheus/tfdaemon-alerts.yml
#   # /etc/default/prometheus: listen on loopback only (Debian's default is every
#   # interface, which on a box with a cellular modem is the internet) and keep 2 days:
#   ARGS="--web.listen-address=127.0.0.1:9090 --storage.tsdb.retention.time=2d"
#   systemctl restart prometheus
#
# From a wheel install the files are under /opt/tfdaemon/share/tfdaemon/config/prometheus/.
#
# Alternatives:
#   * Agent mode (`prometheus --enable-feature=agent`): no local queries and no rule
#     evaluation, a smaller footprint. Delete rule_files and alerting below and load
#     tfdaemon-alerts.yml on the fleet server instead.
#   * Federation instead of remote_write: the fleet server pulls from the box. Only works
#     when the fleet server can reach the box (VPN; cellular NAT usually prevents it), and
#     samples of an offline period are lost unless the box keeps them long enough to be
#     pulled again. On the fleet server:
#
#       scrape_configs:
#         - job_name: federate-tfdaemon
#           honor_labels: true          # keep the box's job/instance/vehicle labels
#           metrics_path: /federate
#           scrape_interval: 60s
#           params:
#             'match[]': ['{job="tfdaemon"}', 'ALERTS{category=~"tire|telematics"}']
#           static_configs:
#             - targets: ['van-042.vpn.example.net:9090']
#
#     (the box's Prometheus must then listen on the VPN address, not only on loopback).

global:
  scrape_interval: 15s
  scrape_timeout: 5s
  evaluation_interval: 15s
  # Identify the box. On the fleet server every box's tfdaemon target is
  # instance="127.0.0.1:9712"; these labels are what tells the boxes apart (the alert
  # rules keep them and name the box by `vehicle`). One value per box, e.g. the fleet
  # number or the VIN, written by the provisioning.
  external_labels:
    vehicle: VAN-042
    fleet: example-fleet

rule_files:
  - tfdaemon-alerts.yml

# Where the box's own alerts go. Either an Alertmanager reachable from the box (it resends
# while the link is down), or none at all and the fleet server alerts on the remote-written
# ALERTS series (ALERTS{alertstate="firing",category="tire"}).
# alerting:
#   alertmanagers:
#     - scheme: https
#       static_configs:
#         - targets: ['alertmanager.fleet.example.com:443']

scrape_configs:
  - job_name: tfdaemon            # the alert rules expect job="tfdaemon"
    # Wheel states change within a second or two, and a JUMP_FAULT may clear after
    # rules.clear_samples clean samples: scrape more often than the global 15 s.
    # (TfdaemonTireAlarmTransient catches faults that come and go between scrapes.)
    scrape_interval: 5s
    scrape_timeout: 3s
    metrics_path: /metrics
    static_configs:
      - targets: ['127.0.0.1:9712']   # the literal address: "localhost" may resolve to ::1
    metric_relabel_configs:
      # prometheus_client's *_created series (counter/histogram creation times) are of no
      # use here; dropping them saves about a third of the series.
      - source_labels: [__name__]
        regex: 'tfdaemon_.*_created'
        action: drop

  # The box's own Prometheus, for "is the forwarding healthy" questions
  # (prometheus_remote_storage_* on the fleet side shows a box's backlog).
  - job_name: prometheus
    scrape_interval: 60s
    static_configs:
      - targets: ['127.0.0.1:9090']

remote_write:
  - url: https://metrics.fleet.example.com/api/v1/write
    # One credential per box; the file must be readable by the prometheus user only.
    basic_auth:
      username: VAN-042
      password_file: /etc/prometheus/remote-write.password
    remote_timeout: 30s
    # Cellular link: few connections, big batches, patient retries. Prometheus replays
    # from its WAL after an outage; what is older than the WAL (about 2 hours) is lost for
    # the fleet, but stays queryable on the box for the retention time.
    queue_config:
      capacity: 10000
      min_shards: 1
      max_shards: 2
      max_samples_per_send: 2000
      batch_send_deadline: 30s
      min_backoff: 1s
      max_backoff: 5m
    metadata_config:
      send: true
      send_interval: 10m
    # Only what the fleet needs: tfdaemon's series, the scrape health and the alerts.
    write_relabel_configs:
      - source_labels: [__name__]
        regex: 'tfdaemon_.*|up|ALERTS|ALERTS_FOR_STATE|prometheus_remote_storage_.*'
        action: keep
