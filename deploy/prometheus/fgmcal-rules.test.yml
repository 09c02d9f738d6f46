# Each alert of fgmcal-rules.yml fires on the series that should fire it, and not on healthy
# ones (`promtool test rules fgmcal-rules.test.yml`). Series every minute.
rule_files:
  - fgmcal-rules.yml
evaluation_interval: 1m
tests:
  - interval: 1m
    input_series:
      - series: 'up{job="fgmcal", instance="dc:8600"}'
        values: '1x10 0x20'
      - series: 'fgmcal_database_readable{job="fgmcal", instance="dc:8600"}'
        values: '1x30'
      - series: 'fgmcal_service_up{service="euler"}'
        values: '1x10 0x20'
      - series: 'fgmcal_service_up{service="scalar"}'
        values: '1x30'
      - series: 'fgmcal_service_heartbeat_age_seconds{service="products"}'
        values: '2x10 60+60x20'
      - series: 'fgmcal_service_heartbeat_age_seconds{service="scalar"}'
        values: '2x30'
    alert_rule_test:
      - eval_time: 9m
        alertname: FgmcalServiceDown
        exp_alerts: []
      - eval_time: 25m
        alertname: FgmcalScrapeFailing
        exp_alerts:
          - exp_labels: {severity: critical, job: fgmcal, instance: "dc:8600"}
            exp_annotations:
              summary: "fgmcal's dashboard or its database cannot be read"
              description: "/metrics of dc:8600 has not been scraped, or the pipeline database is unreadable, for 5 minutes."
      - eval_time: 25m
        alertname: FgmcalServiceDown
        exp_alerts:
          - exp_labels: {severity: critical, service: euler}
            exp_annotations:
              summary: "fgmcal service euler is not running"
              description: "The euler service has not been running and recording its state for 5 minutes (fgmcal history status)."
      - eval_time: 25m
        alertname: FgmcalServiceSilent
        exp_alerts:
          - exp_labels: {severity: critical, service: products}
            exp_annotations:
              summary: "fgmcal service products is silent"
              description: "products last recorded its state 15m 0s ago (it records every few seconds while it runs)."
  - interval: 1m
    input_series:
      - series: 'fgmcal_service_dates_behind{service="euler"}'
        values: '0x60 2x180'
      - series: 'fgmcal_service_dates_behind{service="scalar"}'
        values: '1x240'
      - series: 'fgmcal_service_dates_behind{service="products"}'
        values: '0x30 3x210'
      - series: 'fgmcal_units_failed{kind="product"}'
        values: '0x30 2x210'
      - series: 'fgmcal_units_failed{kind="scalar_day"}'
        values: '0x240'
    alert_rule_test:
      - eval_time: 90m
        alertname: FgmcalBehindIngest
        exp_alerts: []
      - eval_time: 3h
        alertname: FgmcalBehindIngest
        exp_alerts:
          - exp_labels: {severity: warning, service: euler}
            exp_annotations:
              summary: "fgmcal euler is 2 days behind ingest"
              description: "2 complete days of data have no euler result after an hour; see the failing units (fgmcal history failures)."
      - eval_time: 2h
        alertname: FgmcalProductsNotWritten
        exp_alerts: []
      - eval_time: 3h
        alertname: FgmcalProductsNotWritten
        exp_alerts:
          - exp_labels: {severity: warning, service: products}
            exp_annotations:
              summary: "fgmcal products are 3 days behind ingest"
              description: "3 complete days have no daily product after two hours (fgmcal history products, fgmcal history failures)."
      - eval_time: 50m
        alertname: FgmcalUnitsFailing
        exp_alerts: []
      - eval_time: 70m
        alertname: FgmcalUnitsFailing
        exp_alerts:
          - exp_labels: {severity: warning, kind: product}
            exp_annotations:
              summary: "fgmcal: 2 product units failing"
              description: "Units of kind product have been failing for 30 minutes; their reasons are in fgmcal history failures."
  # A day at 1 Hz with the usual 1 reject in 20 000, then two hours at 1 in 100.
  - interval: 5m
    input_series:
      - series: 'fgmcal_packets_accepted_total{apid="FGM"}'
        values: '0+300x312'
      - series: 'fgmcal_packets_rejected_total{reason="crc"}'
        values: '0+0.015x288 4.32+3x24'
    alert_rule_test:
      - eval_time: 1d
        alertname: FgmcalRejectRateHigh
        exp_alerts: []
      - eval_time: 26h
        alertname: FgmcalRejectRateHigh
        exp_alerts:
          - exp_labels: {severity: warning}
            exp_annotations:
              summary: "fgmcal ingest rejects more packets than usual"
              description: "1% of the last hour's packets were rejected, more than three times the day's share (fgmcal_packets_rejected_total by reason)."
