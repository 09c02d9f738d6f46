# Alerting rules for the centre's Prometheus, on fgmcal-web's /metrics (docs/dashboard.md).
# Checked with `promtool check rules` and exercised, each alert firing, by
# fgmcal-rules.test.yml (`promtool test rules`, tests/functional/test_deploy_units.cpp).
groups:
  - name: fgmcal
    rules:
      - alert: FgmcalScrapeFailing
        expr: up{job="fgmcal"} == 0 or fgmcal_database_readable == 0
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "fgmcal's dashboard or its database cannot be read"
          description: "/metrics of {{ $labels.instance }} has not been scraped, or the pipeline database is unreadable, for 5 minutes."
      - alert: FgmcalServiceDown
        expr: fgmcal_service_up == 0
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "fgmcal service {{ $labels.service }} is not running"
          description: "The {{ $labels.service }} service has not been running and recording its state for 5 minutes (fgmcal history status)."
      - alert: FgmcalServiceSilent
        expr: fgmcal_service_heartbeat_age_seconds > 120
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "fgmcal service {{ $labels.service }} is silent"
          description: "{{ $labels.service }} last recorded its state {{ $value | humanizeDuration }} ago (it records every few seconds while it runs)."
      - alert: FgmcalBehindIngest
        expr: fgmcal_service_dates_behind{service!="products"} > 1
        for: 1h
        labels:
          severity: warning
        annotations:
          summary: "fgmcal {{ $labels.service }} is {{ $value }} days behind ingest"
          description: "{{ $value }} complete days of data have no {{ $labels.service }} result after an hour; see the failing units (fgmcal history failures)."
      - alert: FgmcalProductsNotWritten
        expr: fgmcal_service_dates_behind{service="products"} > 1
        for: 2h
        labels:
          severity: warning
        annotations:
          summary: "fgmcal products are {{ $value }} days behind ingest"
          description: "{{ $value }} complete days have no daily product after two hours (fgmcal history products, fgmcal history failures)."
      - alert: FgmcalUnitsFailing
        expr: fgmcal_units_failed > 0
        for: 30m
        labels:
          severity: warning
        annotations:
          summary: "fgmcal: {{ $value }} {{ $labels.kind }} units failing"
          description: "Units of kind {{ $labels.kind }} have been failing for 30 minutes; their reasons are in fgmcal history failures."
      - alert: FgmcalRejectRateHigh
        # The last hour's share of rejected packets against the last day's, with a floor of one
        # packet in 10 000 so that a quiet link's first reject does not fire it.
        expr: >
          (sum without (reason) (rate(fgmcal_packets_rejected_total[1h]))
            / sum without (apid) (rate(fgmcal_packets_accepted_total[1h])))
          > 3 * (sum without (reason) (rate(fgmcal_packets_rejected_total[1d]))
            / sum without (apid) (rate(fgmcal_packets_accepted_total[1d]))) + 1e-4
        for: 15m
        labels:
          severity: warning
        annotations:
          summary: "fgmcal ingest rejects more packets than usual"
          description: "{{ $value | humanizePercentage }} of the last hour's packets were rejected, more than three times the day's share (fgmcal_packets_rejected_total by reason)."
